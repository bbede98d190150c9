//! The eye-in-hand webcam: a V4L2 device (`/dev/video0`, through [`V4l2Camera`]) or a stream
//! URL (MJPEG over HTTP, as IP cameras and `wmra emulate` serve, through [`MjpegClient`]). A
//! capture thread keeps only the newest frame, so a slow controller never reads stale images from
//! a queue.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::mjpeg_client::MjpegClient;
use super::pixel_format::{decode_jpeg, resize_rgb};
use super::v4l2_camera::V4l2Camera;
use crate::backend::CameraFrame;

/// Why the webcam failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WebcamError {
    /// The device or stream did not open.
    #[error("camera {source_name}: could not open ({detail})")]
    Open {
        /// The device path or URL.
        source_name: String,
        /// What the device or server said.
        detail: String,
    },
    /// No frame arrived for longer than the stall timeout.
    #[error("camera {source_name}: no frame for {silent_s:.2} s (stall timeout {timeout_s:.2} s)")]
    Stalled {
        /// The device path or URL.
        source_name: String,
        /// Time since the last frame (s).
        silent_s: f64,
        /// The configured stall timeout (s).
        timeout_s: f64,
    },
    /// The device or stream failed or closed.
    #[error("camera {source_name}: lost ({detail})")]
    Lost {
        /// The device path or URL.
        source_name: String,
        /// What failed.
        detail: String,
    },
    /// A frame arrived in a format that cannot be used.
    #[error("camera {source_name}: {detail}")]
    Format {
        /// The device path or URL.
        source_name: String,
        /// What was wrong.
        detail: String,
    },
}

/// Where the frames come from and how they are delivered.
#[derive(Debug, Clone, PartialEq)]
pub struct WebcamSettings {
    /// A V4L2 device path (`/dev/videoN`) or a stream URL (`http://...`).
    pub source: String,
    /// Width the controller receives (px); frames are resized to it.
    pub width_px: u32,
    /// Height the controller receives (px).
    pub height_px: u32,
    /// No frame for this long is a fault (s).
    pub stall_timeout_s: f64,
    /// Bound on opening the device or stream (s).
    pub open_timeout_s: f64,
}

/// A frame as the camera delivered it.
struct NativeFrame {
    width_px: u32,
    height_px: u32,
    /// RGB bytes, row-major from the top-left.
    rgb: Vec<u8>,
}

/// What the capture thread shares with the backend.
#[derive(Default)]
struct Latest {
    /// The newest frame, not yet taken.
    frame: Option<NativeFrame>,
    /// When the newest frame arrived.
    at: Option<Instant>,
    /// The capture thread's failure, if it stopped.
    error: Option<WebcamError>,
    /// Native size of the newest frame (px; 0 x 0 before the first frame of a stream).
    native_px: (u32, u32),
}

/// An open webcam with its capture thread.
pub struct Webcam {
    settings: WebcamSettings,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    opened_at: Instant,
    /// Frame rate the device reported (Hz; 0 when unknown, as for HTTP streams).
    rate_hz: f64,
    /// How the frames arrive: "v4l2 MJPG", "v4l2 YUYV" or "http mjpeg".
    backend: String,
}

/// Where the frames come from.
enum Source {
    V4l2(V4l2Camera),
    Http(MjpegClient),
}

impl Source {
    /// The next frame; `Ok(None)` when none arrived within the read timeout. A V4L2 decode
    /// failure counts as lost: the driver's buffer and its decoding are one step.
    fn next(&mut self, source_name: &str) -> Result<Option<NativeFrame>, WebcamError> {
        let lost = |detail| WebcamError::Lost {
            source_name: source_name.to_string(),
            detail,
        };
        let decoded = match self {
            Source::V4l2(cam) => cam.next_rgb().map_err(lost)?,
            Source::Http(client) => match client.next_jpeg().map_err(lost)? {
                Some(jpeg) => Some(decode_jpeg(&jpeg).map_err(|detail| WebcamError::Format {
                    source_name: source_name.to_string(),
                    detail,
                })?),
                None => None,
            },
        };
        Ok(decoded.map(|(width_px, height_px, rgb)| NativeFrame {
            width_px,
            height_px,
            rgb,
        }))
    }
}

/// Opens the source with its native size (px), rate (Hz, 0 unknown) and backend name.
fn open_source(
    settings: &WebcamSettings,
) -> Result<(Source, (u32, u32), f64, String), WebcamError> {
    let open_err = |detail: String| WebcamError::Open {
        source_name: settings.source.clone(),
        detail,
    };
    let read_timeout = Duration::from_secs_f64(settings.stall_timeout_s);
    if settings.source.starts_with("/dev/") {
        let cam = V4l2Camera::open(
            &settings.source,
            settings.width_px,
            settings.height_px,
            read_timeout,
        )
        .map_err(open_err)?;
        let native = (cam.width_px, cam.height_px);
        let (rate, backend) = (cam.rate_hz, format!("v4l2 {}", cam.fourcc()));
        Ok((Source::V4l2(cam), native, rate, backend))
    } else {
        let open_timeout = Duration::from_secs_f64(settings.open_timeout_s);
        let client =
            MjpegClient::open(&settings.source, open_timeout, read_timeout).map_err(open_err)?;
        Ok((Source::Http(client), (0, 0), 0.0, "http mjpeg".into()))
    }
}

impl Webcam {
    /// Opens the camera and starts capturing; fails within `open_timeout_s`.
    pub fn open(settings: WebcamSettings) -> Result<Webcam, WebcamError> {
        let (mut source, native, rate_hz, backend) = open_source(&settings)?;
        let latest = Arc::new(Mutex::new(Latest {
            native_px: native,
            ..Latest::default()
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (latest, stop) = (latest.clone(), stop.clone());
            let name = settings.source.clone();
            std::thread::Builder::new()
                .name("webcam".into())
                .spawn(move || capture_loop(&mut source, &name, &latest, &stop))
                .map_err(|e| WebcamError::Open {
                    source_name: settings.source.clone(),
                    detail: format!("capture thread: {e}"),
                })?
        };
        Ok(Webcam {
            settings,
            latest,
            stop,
            thread: Some(thread),
            opened_at: Instant::now(),
            rate_hz,
            backend,
        })
    }

    /// The native format: width (px) and height (px) of the newest frame (0 before the first
    /// frame of a stream), frame rate (Hz, 0 when unknown) and how the frames arrive.
    pub fn format(&self) -> (u32, u32, f64, &str) {
        let (w, h) = self
            .latest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .native_px;
        (w, h, self.rate_hz, &self.backend)
    }

    /// Waits up to `timeout` for the first frame (for `hw check` and start-up).
    pub fn wait_first_frame(&self, timeout: Duration) -> Result<(), WebcamError> {
        let start = Instant::now();
        loop {
            {
                let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
                if l.at.is_some() {
                    return Ok(());
                }
                if let Some(e) = &l.error {
                    return Err(e.clone());
                }
            }
            if start.elapsed() > timeout {
                return Err(WebcamError::Stalled {
                    source_name: self.settings.source.clone(),
                    silent_s: start.elapsed().as_secs_f64(),
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn format_error(&self, detail: String) -> WebcamError {
        WebcamError::Format {
            source_name: self.settings.source.clone(),
            detail,
        }
    }

    /// The newest frame since the previous call, resized and converted to RGB, stamped `t_s`;
    /// `Ok(None)` when none arrived; an error when the stream stalled or the thread failed.
    pub fn take(&mut self, t_s: f64) -> Result<Option<CameraFrame>, WebcamError> {
        let (frame, at, error) = {
            let mut l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
            (l.frame.take(), l.at, l.error.clone())
        };
        if let Some(e) = error {
            return Err(e);
        }
        let silent = at.map_or(self.opened_at.elapsed(), |a| a.elapsed());
        if frame.is_none() && silent.as_secs_f64() > self.settings.stall_timeout_s {
            return Err(WebcamError::Stalled {
                source_name: self.settings.source.clone(),
                silent_s: silent.as_secs_f64(),
                timeout_s: self.settings.stall_timeout_s,
            });
        }
        frame
            .map(|native| self.to_frame(native, t_s))
            .transpose()
            .map_err(|e| self.format_error(e))
    }

    fn to_frame(&self, native: NativeFrame, t_s: f64) -> Result<CameraFrame, String> {
        let (w, h) = (self.settings.width_px, self.settings.height_px);
        let rgb = if (native.width_px, native.height_px) == (w, h) {
            native.rgb
        } else {
            resize_rgb(native.width_px, native.height_px, &native.rgb, (w, h))?
        };
        Ok(CameraFrame {
            t_s,
            width_px: w,
            height_px: h,
            rgb,
        })
    }
}

fn capture_loop(source: &mut Source, source_name: &str, latest: &Mutex<Latest>, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        match source.next(source_name) {
            Ok(Some(frame)) => {
                let mut l = latest.lock().unwrap_or_else(|e| e.into_inner());
                l.native_px = (frame.width_px, frame.height_px);
                l.frame = Some(frame);
                l.at = Some(Instant::now());
            }
            // Nothing within the read timeout (a stall): keep waiting; `take` reports the stall
            // once it exceeds the stall timeout.
            Ok(None) => {}
            Err(e) => {
                latest.lock().unwrap_or_else(|e| e.into_inner()).error = Some(e);
                break;
            }
        }
    }
}

impl Drop for Webcam {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

//! The eye-in-hand webcam through OpenCV's `VideoCapture`: a V4L2 device (`/dev/video0`) or a
//! stream URL (MJPEG over HTTP, as IP cameras and `wmra emulate` serve). A capture thread keeps
//! only the newest frame, so a slow controller never reads stale images from a queue.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use opencv::core::{Mat, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};

use crate::backend::CameraFrame;

/// Why the webcam failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WebcamError {
    /// The device or stream did not open.
    #[error("camera {source_name}: could not open ({detail})")]
    Open {
        /// The device path or URL.
        source_name: String,
        /// What OpenCV said.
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

/// What the capture thread shares with the backend.
#[derive(Default)]
struct Latest {
    /// The newest frame, not yet taken.
    frame: Option<Mat>,
    /// When the newest frame arrived.
    at: Option<Instant>,
    /// The capture thread's failure, if it stopped.
    error: Option<String>,
}

/// An open webcam with its capture thread.
pub struct Webcam {
    settings: WebcamSettings,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    opened_at: Instant,
    /// Native format as the device reported it: (width px, height px, fps, backend name).
    format: (i32, i32, f64, String),
}

fn open_capture(settings: &WebcamSettings) -> Result<VideoCapture, WebcamError> {
    let open_err = |detail: String| WebcamError::Open {
        source_name: settings.source.clone(),
        detail,
    };
    let open_ms = (settings.open_timeout_s * 1000.0).round() as i32;
    let read_ms = (settings.stall_timeout_s * 1000.0).round() as i32;
    let params = Vector::<i32>::from_slice(&[
        videoio::CAP_PROP_OPEN_TIMEOUT_MSEC,
        open_ms,
        videoio::CAP_PROP_READ_TIMEOUT_MSEC,
        read_ms,
    ]);
    let api = if settings.source.starts_with("/dev/") {
        videoio::CAP_V4L2
    } else {
        videoio::CAP_FFMPEG
    };
    let cap = VideoCapture::from_file_with_params(&settings.source, api, &params)
        .map_err(|e| open_err(e.message))?;
    if !cap.is_opened().map_err(|e| open_err(e.message))? {
        return Err(open_err("VideoCapture reports it is not opened".into()));
    }
    Ok(cap)
}

impl Webcam {
    /// Opens the camera and starts capturing; fails within `open_timeout_s`.
    pub fn open(settings: WebcamSettings) -> Result<Webcam, WebcamError> {
        let mut cap = open_capture(&settings)?;
        let prop = |cap: &VideoCapture, p: i32| cap.get(p).unwrap_or(0.0);
        let backend = cap.get_backend_name().unwrap_or_default();
        let format = (
            prop(&cap, videoio::CAP_PROP_FRAME_WIDTH) as i32,
            prop(&cap, videoio::CAP_PROP_FRAME_HEIGHT) as i32,
            prop(&cap, videoio::CAP_PROP_FPS),
            backend,
        );
        let latest = Arc::new(Mutex::new(Latest::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let latest = latest.clone();
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("webcam".into())
                .spawn(move || capture_loop(&mut cap, &latest, &stop))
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
            format,
        })
    }

    /// The native format: width (px), height (px), frame rate (Hz, 0 when unknown) and the
    /// OpenCV backend serving it.
    pub fn format(&self) -> (i32, i32, f64, &str) {
        (self.format.0, self.format.1, self.format.2, &self.format.3)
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
                    return Err(self.format_error(e.clone()));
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
            return Err(self.format_error(e));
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
            .map(|bgr| self.to_frame(&bgr, t_s))
            .transpose()
            .map_err(|e| self.format_error(e))
    }

    fn to_frame(&self, bgr: &Mat, t_s: f64) -> Result<CameraFrame, String> {
        if bgr.typ() != opencv::core::CV_8UC3 {
            return Err(format!("frame type {} is not 8-bit BGR", bgr.typ()));
        }
        let size = Size::new(
            self.settings.width_px as i32,
            self.settings.height_px as i32,
        );
        let mut resized = Mat::default();
        let source = if bgr.size().map_err(|e| e.message)? == size {
            bgr
        } else {
            imgproc::resize(bgr, &mut resized, size, 0.0, 0.0, imgproc::INTER_AREA)
                .map_err(|e| e.message)?;
            &resized
        };
        let mut rgb = Mat::default();
        imgproc::cvt_color_def(source, &mut rgb, imgproc::COLOR_BGR2RGB).map_err(|e| e.message)?;
        crate::vision::image::mat_to_frame(&rgb, t_s).map_err(|e| e.to_string())
    }
}

fn capture_loop(cap: &mut VideoCapture, latest: &Mutex<Latest>, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        let mut frame = Mat::default();
        match cap.read(&mut frame) {
            Ok(true) if !frame.empty() => {
                let mut l = latest.lock().unwrap_or_else(|e| e.into_inner());
                l.frame = Some(frame);
                l.at = Some(Instant::now());
            }
            Ok(_) => {
                // No frame within the read timeout (a stall) or end of stream: keep trying;
                // `take` reports the stall once it exceeds the stall timeout.
                std::thread::sleep(Duration::from_millis(10));
                if cap.is_opened().ok() != Some(true) {
                    break;
                }
            }
            Err(e) => {
                latest.lock().unwrap_or_else(|e| e.into_inner()).error = Some(e.message);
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

//! A V4L2 capture device (`/dev/videoN`, the eye-in-hand Logitech C910) through the `v4l`
//! crate's memory-mapped streaming: MJPEG when the device offers it (the C910's full-rate mode),
//! else YUYV. Not exercised by the tests: this machine has no video device. The stream lives on
//! the webcam's capture thread, so that the v4l crate's `Drop`, which panics when stopping the
//! stream fails other than by the device's removal, runs only once that thread's loop has ended
//! (on a reported failure or at shutdown) and cannot reach the control loop.

use std::time::Duration;

use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::{CaptureStream, Stream as _};
use v4l::video::Capture;
use v4l::{Device, FourCC};

use super::pixel_format::{decode_jpeg, yuyv_to_rgb};

/// Driver buffers: one being filled while the controller's side decodes the other.
const BUFFER_COUNT: u32 = 2;

/// An open, streaming V4L2 device.
pub struct V4l2Camera {
    stream: Stream<'static>,
    /// How long one read waits for a filled buffer (ms).
    timeout_ms: i32,
    fourcc: FourCC,
    /// Negotiated width (px).
    pub width_px: u32,
    /// Negotiated height (px).
    pub height_px: u32,
    /// Negotiated frame rate (Hz; 0 when the driver reports none).
    pub rate_hz: f64,
}

impl V4l2Camera {
    /// Opens `path` asking for `width_px` x `height_px` (the driver picks the nearest size it
    /// has); each read waits at most `read_timeout`.
    pub fn open(
        path: &str,
        width_px: u32,
        height_px: u32,
        read_timeout: Duration,
    ) -> Result<V4l2Camera, String> {
        let dev = Device::with_path(path).map_err(|e| e.to_string())?;
        let mut format = dev.format().map_err(|e| format!("VIDIOC_G_FMT: {e}"))?;
        format.width = width_px;
        format.height = height_px;
        let mut chosen = None;
        for fourcc in [FourCC::new(b"MJPG"), FourCC::new(b"YUYV")] {
            format.fourcc = fourcc;
            let got = dev
                .set_format(&format)
                .map_err(|e| format!("VIDIOC_S_FMT: {e}"))?;
            if got.fourcc == fourcc {
                chosen = Some(got);
                break;
            }
        }
        let format = chosen.ok_or_else(|| {
            format!(
                "the device offers neither MJPG nor YUYV (it chose {})",
                format.fourcc
            )
        })?;
        let interval = dev.params().map(|p| p.interval).ok();
        let rate_hz = interval
            .filter(|i| i.numerator > 0)
            .map_or(0.0, |i| f64::from(i.denominator) / f64::from(i.numerator));
        let mut stream = Stream::with_buffers(&dev, Type::VideoCapture, BUFFER_COUNT)
            .map_err(|e| format!("VIDIOC_REQBUFS: {e}"))?;
        // The v4l crate's `next` first re-queues the buffer it handed out last (index 0 before
        // the first call) and cannot resume after a timeout of its own (it would queue that
        // buffer twice). So the other buffers are queued and the stream started here, and each
        // read polls for a filled buffer before calling `next`, which then never waits.
        for index in 1..BUFFER_COUNT as usize {
            CaptureStream::queue(&mut stream, index).map_err(|e| format!("VIDIOC_QBUF: {e}"))?;
        }
        stream
            .start()
            .map_err(|e| format!("VIDIOC_STREAMON: {e}"))?;
        Ok(V4l2Camera {
            stream,
            timeout_ms: i32::try_from(read_timeout.as_millis()).unwrap_or(i32::MAX),
            fourcc: format.fourcc,
            width_px: format.width,
            height_px: format.height,
            rate_hz,
        })
    }

    /// The pixel format in use, as its four-character code.
    pub fn fourcc(&self) -> String {
        self.fourcc.to_string()
    }

    /// The next frame as RGB bytes (`width_px` x `height_px`); `Ok(None)` when none arrived
    /// within the read timeout.
    pub fn next_rgb(&mut self) -> Result<Option<(u32, u32, Vec<u8>)>, String> {
        let ready = self
            .stream
            .handle()
            .poll(libc::POLLIN, self.timeout_ms)
            .map_err(|e| format!("poll: {e}"))?;
        if ready == 0 {
            return Ok(None);
        }
        let (buf, meta) = self
            .stream
            .next()
            .map_err(|e| format!("VIDIOC_DQBUF: {e}"))?;
        let used = (meta.bytesused as usize).min(buf.len());
        let bytes = &buf[..used];
        if self.fourcc == FourCC::new(b"MJPG") {
            decode_jpeg(bytes).map(Some)
        } else {
            yuyv_to_rgb(self.width_px, self.height_px, bytes)
                .map(|rgb| Some((self.width_px, self.height_px, rgb)))
        }
    }
}

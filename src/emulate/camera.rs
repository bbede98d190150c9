//! An MJPEG-over-HTTP camera (as IP cameras serve it): every client that sends a request gets a
//! `multipart/x-mixed-replace` stream of the newest JPEG frames the simulator rendered.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::backend::CameraFrame;

/// The multipart boundary of the stream.
const BOUNDARY: &str = "wmraframe";
/// JPEG quality of the served frames (0-100): a webcam's MJPEG mode is lossy too.
const JPEG_QUALITY: u8 = 90;

/// The newest encoded frame and its sequence number.
#[derive(Default)]
struct Slot {
    seq: u64,
    jpeg: Arc<Vec<u8>>,
    /// Fault injection: while set, no frame is sent (the stream stalls, the socket stays open).
    stalled: bool,
}

struct Shared {
    slot: Mutex<Slot>,
    changed: Condvar,
    stop: AtomicBool,
}

/// The MJPEG camera server.
pub struct MjpegCamera {
    shared: Arc<Shared>,
    addr: SocketAddr,
    accept: Option<JoinHandle<()>>,
}

/// Encodes an RGB frame as JPEG.
pub fn encode_jpeg(frame: &CameraFrame) -> Result<Vec<u8>, String> {
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, JPEG_QUALITY)
        .encode(
            &frame.rgb,
            frame.width_px,
            frame.height_px,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| format!("{}x{} frame: {e}", frame.width_px, frame.height_px))?;
    Ok(jpeg)
}

impl MjpegCamera {
    /// Listens on `addr` (port 0 picks a free one).
    pub fn start(addr: SocketAddr) -> std::io::Result<MjpegCamera> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot::default()),
            changed: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let accept = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("mjpeg-accept".into())
                .spawn(move || accept_loop(&listener, &shared))?
        };
        Ok(MjpegCamera {
            shared,
            addr,
            accept: Some(accept),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a client opens.
    pub fn url(&self) -> String {
        format!("http://{}/stream.mjpg", self.addr)
    }

    /// Publishes a new frame to every client.
    pub fn publish(&self, frame: &CameraFrame) -> Result<(), String> {
        let jpeg = Arc::new(encode_jpeg(frame)?);
        let mut slot = self.shared.slot.lock().unwrap_or_else(|e| e.into_inner());
        slot.seq += 1;
        slot.jpeg = jpeg;
        self.shared.changed.notify_all();
        Ok(())
    }

    /// Fault injection: while `stalled`, clients stay connected but receive nothing.
    pub fn set_stalled(&self, stalled: bool) {
        self.shared
            .slot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .stalled = stalled;
        self.shared.changed.notify_all();
    }
}

impl Drop for MjpegCamera {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        self.shared.changed.notify_all();
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let shared = shared.clone();
                let _ = std::thread::Builder::new()
                    .name("mjpeg-client".into())
                    .spawn(move || {
                        if let Err(e) = serve(stream, &shared) {
                            tracing::debug!("mjpeg client left: {e}");
                        }
                    });
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                tracing::warn!("mjpeg accept failed: {e}");
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

fn serve(mut stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(Duration::from_secs(2)))?;
    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
    // Read the request head (any path serves the stream).
    let mut head = Vec::new();
    let mut buf = [0u8; 1024];
    while !head.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = stream.read(&mut buf)?;
        if n == 0 || head.len() > 16 * 1024 {
            return Ok(());
        }
        head.extend_from_slice(&buf[..n]);
    }
    write!(
        stream,
        "HTTP/1.0 200 OK\r\nCache-Control: no-cache\r\nConnection: close\r\n\
         Content-Type: multipart/x-mixed-replace; boundary={BOUNDARY}\r\n\r\n"
    )?;
    let mut sent = 0u64;
    loop {
        let jpeg = {
            let mut slot = shared.slot.lock().unwrap_or_else(|e| e.into_inner());
            while (slot.seq == sent || slot.stalled) && !shared.stop.load(Ordering::Relaxed) {
                slot = shared
                    .changed
                    .wait_timeout(slot, Duration::from_millis(100))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
            if shared.stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            sent = slot.seq;
            slot.jpeg.clone()
        };
        write!(
            stream,
            "--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
            jpeg.len()
        )?;
        stream.write_all(&jpeg)?;
        stream.write_all(b"\r\n")?;
    }
}

//! The webcam client against the MJPEG camera emulator on loopback.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use wmra::backend::hw::webcam::{Webcam, WebcamError, WebcamSettings};
use wmra::backend::CameraFrame;
use wmra::emulate::camera::MjpegCamera;

fn frame(w: u32, h: u32, rgb: [u8; 3]) -> CameraFrame {
    CameraFrame {
        t_s: 0.0,
        width_px: w,
        height_px: h,
        rgb: rgb
            .iter()
            .copied()
            .cycle()
            .take((w * h * 3) as usize)
            .collect(),
    }
}

fn settings(url: String, w: u32, h: u32) -> WebcamSettings {
    WebcamSettings {
        source: url,
        width_px: w,
        height_px: h,
        stall_timeout_s: 0.5,
        open_timeout_s: 2.0,
    }
}

/// Publishes a frame every 40 ms until dropped, as the camera emulator does at its rate.
struct Feeder {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Feeder {
    fn start(server: Arc<MjpegCamera>, f: CameraFrame) -> Feeder {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                server.publish(&f).unwrap();
                std::thread::sleep(Duration::from_millis(40));
            }
        });
        Feeder {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Feeder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.take().map(|t| t.join());
    }
}

fn next_frame(cam: &mut Webcam) -> CameraFrame {
    for _ in 0..400 {
        if let Some(f) = cam.take(1.0).expect("camera") {
            return f;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("no frame within 2 s");
}

#[test]
fn mjpeg_stream_delivers_rgb_frames_resized() {
    let server = Arc::new(MjpegCamera::start("127.0.0.1:0".parse().unwrap()).unwrap());
    let _feed = Feeder::start(server.clone(), frame(640, 480, [200, 40, 30]));
    let mut cam = Webcam::open(settings(server.url(), 320, 240)).expect("open");
    let f = next_frame(&mut cam);
    assert_eq!((f.width_px, f.height_px), (320, 240));
    assert_eq!(f.t_s, 1.0);
    let (r, g, b) = (f.rgb[0] as i32, f.rgb[1] as i32, f.rgb[2] as i32);
    assert!(
        (r - 200).abs() < 8 && (g - 40).abs() < 8 && (b - 30).abs() < 8,
        "RGB order kept through JPEG: {r} {g} {b}"
    );
    let (w, h, _, backend) = cam.format();
    assert_eq!((w, h), (640, 480), "native format reported by {backend}");
}

#[test]
fn stalled_stream_is_reported_as_stalled() {
    let server = Arc::new(MjpegCamera::start("127.0.0.1:0".parse().unwrap()).unwrap());
    let feed = Feeder::start(server.clone(), frame(64, 48, [10, 200, 10]));
    let mut cam = Webcam::open(settings(server.url(), 64, 48)).expect("open");
    next_frame(&mut cam);
    server.set_stalled(true);
    std::thread::sleep(Duration::from_millis(800));
    let _ = cam.take(1.0);
    let err = cam.take(1.0).expect_err("stalled");
    assert!(matches!(err, WebcamError::Stalled { .. }), "{err}");
    assert!(err.to_string().contains(&server.url()), "{err}");
    drop(feed);
}

#[test]
fn missing_stream_is_an_open_error_naming_the_url() {
    let url = "http://127.0.0.1:9/none.mjpg".to_string();
    let err = Webcam::open(settings(url.clone(), 64, 48))
        .err()
        .expect("error");
    assert!(matches!(err, WebcamError::Open { .. }));
    assert!(err.to_string().contains(&url), "{err}");
}

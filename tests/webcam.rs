//! The webcam client against the MJPEG camera emulator on loopback.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use wmra::backend::hw::webcam::{Webcam, WebcamError, WebcamSettings};
use wmra::backend::CameraFrame;
use wmra::emulate::camera::{encode_jpeg, MjpegCamera};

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

/// A one-connection HTTP server that answers any request with `response` and then holds the
/// socket open for `hold` (or closes it at once when `hold` is zero).
fn canned_server(response: Vec<u8>, hold: Duration) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/video", listener.local_addr().unwrap());
    std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut head = Vec::new();
        let mut buf = [0u8; 512];
        while !head.windows(4).any(|w| w == b"\r\n\r\n") {
            let n = s.read(&mut buf).unwrap();
            head.extend_from_slice(&buf[..n]);
        }
        assert!(head.starts_with(b"GET /video HTTP/1.0\r\n"), "{head:?}");
        s.write_all(&response).unwrap();
        std::thread::sleep(hold);
    });
    url
}

const MULTIPART_HEAD: &[u8] =
    b"HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=--cam\r\n\r\n";

#[test]
fn a_foreign_stream_without_part_lengths_is_read() {
    // mjpg-streamer style: the head, then parts delimited by the boundary alone, all arriving
    // in the same segment as the response head.
    let mut response = MULTIPART_HEAD.to_vec();
    for rgb in [[10u8, 20, 230], [240, 240, 20]] {
        response.extend_from_slice(b"--cam\r\nContent-Type: image/jpeg\r\n\r\n");
        response.extend_from_slice(&encode_jpeg(&frame(32, 24, rgb)).unwrap());
        response.extend_from_slice(b"\r\n");
    }
    response.extend_from_slice(b"--cam\r\n");
    let url = canned_server(response, Duration::from_secs(2));
    let mut cam = Webcam::open(settings(url, 32, 24)).expect("open");
    let f = next_frame(&mut cam);
    // Only the newest frame is kept: usually the yellow one, the blue one if taken in between.
    let px = [f.rgb[0] as i32, f.rgb[1] as i32, f.rgb[2] as i32];
    let near = |want: [i32; 3]| px.iter().zip(want).all(|(g, w)| (g - w).abs() < 10);
    assert!(near([10, 20, 230]) || near([240, 240, 20]), "{px:?}");
    assert_eq!(cam.format().0, 32);
}

#[test]
fn a_closed_stream_is_reported_as_lost() {
    let url = canned_server(MULTIPART_HEAD.to_vec(), Duration::ZERO);
    let mut cam = Webcam::open(settings(url.clone(), 32, 24)).expect("open");
    let err = (0..400)
        .find_map(|_| {
            std::thread::sleep(Duration::from_millis(5));
            cam.take(1.0).err()
        })
        .expect("an error within 2 s");
    assert!(matches!(err, WebcamError::Lost { .. }), "{err}");
    assert!(err.to_string().contains(&url), "{err}");
}

#[test]
fn a_corrupt_frame_is_a_format_error() {
    let mut response = MULTIPART_HEAD.to_vec();
    response.extend_from_slice(b"--cam\r\nContent-Length: 4\r\n\r\nnope\r\n--cam\r\n");
    let url = canned_server(response, Duration::from_secs(2));
    let cam = Webcam::open(settings(url, 32, 24)).expect("open");
    let err = cam
        .wait_first_frame(Duration::from_secs(2))
        .expect_err("corrupt");
    assert!(matches!(err, WebcamError::Format { .. }), "{err}");
    assert!(err.to_string().contains("JPEG"), "{err}");
}

#[test]
fn a_server_that_is_not_a_stream_is_an_open_error() {
    let url = canned_server(
        b"HTTP/1.1 404 Not Found\r\nContent-Type: text/html\r\n\r\n".to_vec(),
        Duration::from_secs(1),
    );
    let err = Webcam::open(settings(url, 32, 24)).err().expect("error");
    assert!(matches!(err, WebcamError::Open { .. }), "{err}");
    assert!(err.to_string().contains("404"), "{err}");
}

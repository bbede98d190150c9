//! The operator console end to end: `wmra console` runs in a child process on a free loopback
//! port; headless Chromium, driven through chromedriver (WebDriver, `fantoccini`), is the
//! person at the page; a plain WebSocket client watches the session's state as a second page.
//! Needs Debian's `chromium` and `chromium-driver` (scripts/setup.sh installs them).
//!
//! With `WMRA_CONSOLE_SCREENSHOTS=DIR` the page's screenshots (selection, approach with the
//! ellipse, grasp with the matches) are also written to DIR (docs/ keeps them).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use fantoccini::actions::{
    InputSource, KeyAction, KeyActions, MouseActions, PointerAction, MOUSE_BUTTON_LEFT,
};
use fantoccini::{Client, ClientBuilder, Locator};
use futures_util::{SinkExt, StreamExt};
use nalgebra::{Point3, Vector3};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;
use wmra::backend::hw::HwConfig;
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{ChairDriveLimits, SimWorld};
use wmra::control::operator::Answer;
use wmra::model::{scaled_intrinsics, RobotModel};
use wmra::record::{replay, Recording};
use wmra::trial::operator::project;

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
/// The console's pacing in these tests (simulated seconds per wall second).
const SPEED: &str = "4";

/// The tests run one at a time: each starts a console (and one a browser), and the hardware
/// path's real-time deadlines do not stand two of them on a two-core machine.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn scene_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml")
}

/// A child process killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `wmra console ARGS`, and the address it printed (`http://127.0.0.1:PORT/...`).
fn console(args: &[&str]) -> (Proc, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_wmra"))
        .arg("console")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("wmra console starts");
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let url = line
        .trim()
        .strip_prefix("console: ")
        .unwrap_or_else(|| panic!("the console printed {line:?}, not its address"))
        .to_string();
    (Proc(child), url)
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The browser's processes: chromedriver, and on drop also every Chromium process started with
/// this test's own profile directory (a panicking test cannot close its WebDriver session, and
/// Chromium outlives a killed chromedriver).
struct Browser {
    _driver: Proc,
    profile: tempdir::Dir,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let mark = format!("--user-data-dir={}", self.profile.0.display());
        let Ok(procs) = std::fs::read_dir("/proc") else {
            return;
        };
        for p in procs.flatten() {
            let Ok(pid) = p.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            let cmdline = std::fs::read(p.path().join("cmdline")).unwrap_or_default();
            if cmdline.split(|b| *b == 0).any(|arg| arg == mark.as_bytes()) {
                let _ = Command::new("kill").arg("-9").arg(pid.to_string()).status();
            }
        }
    }
}

/// chromedriver on a free port, and a headless Chromium session through it.
async fn browser() -> (Browser, Client) {
    for exe in [CHROMIUM, CHROMEDRIVER] {
        assert!(
            Path::new(exe).exists(),
            "{exe} is missing: run scripts/setup.sh (Debian chromium and chromium-driver)"
        );
    }
    let port = free_port();
    let driver = Proc(
        Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts"),
    );
    let profile = tempdir::Dir::new("wmra-console-chromium");
    let caps = json!({
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", "--window-size=1000,820",
                format!("--user-data-dir={}", profile.0.display()),
            ]
        }
    });
    let caps = caps.as_object().unwrap().clone();
    let webdriver = format!("http://127.0.0.1:{port}");
    let deadline = Instant::now() + Duration::from_secs(20);
    let client = loop {
        let connector = hyper_util::client::legacy::connect::HttpConnector::new();
        match ClientBuilder::new(connector)
            .capabilities(caps.clone())
            .connect(&webdriver)
            .await
        {
            Ok(c) => break c,
            Err(e) if Instant::now() > deadline => panic!("no WebDriver session: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
        }
    };
    (
        Browser {
            _driver: driver,
            profile,
        },
        client,
    )
}

/// A fresh directory removed when dropped (the browser's profile).
mod tempdir {
    use std::path::PathBuf;

    pub struct Dir(pub PathBuf);

    impl Dir {
        pub fn new(prefix: &str) -> Dir {
            let p = std::env::temp_dir().join(format!("{prefix}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            Dir(p)
        }
    }

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A second page, as a plain WebSocket client: everything the server sent it, and a way to
/// send.
struct Watcher {
    texts: Arc<Mutex<Vec<Value>>>,
    /// Camera frames received (binary messages).
    frames: Arc<AtomicUsize>,
    tx: tokio::sync::mpsc::UnboundedSender<String>,
}

impl Watcher {
    async fn connect(url: &str) -> Watcher {
        // http://127.0.0.1:PORT/?token=T -> ws://127.0.0.1:PORT/ws?token=T
        let (page, query) = url.split_once('?').unwrap_or((url, ""));
        let mut ws_url = format!("{}ws", page.replacen("http://", "ws://", 1));
        if !query.is_empty() {
            ws_url = format!("{ws_url}?{query}");
        }
        let (ws, _) = tokio_tungstenite::connect_async(ws_url)
            .await
            .expect("the watcher connects");
        let (mut sink, mut stream) = ws.split();
        let texts = Arc::new(Mutex::new(Vec::new()));
        let frames = Arc::new(AtomicUsize::new(0));
        let (seen, counted) = (texts.clone(), frames.clone());
        tokio::spawn(async move {
            while let Some(Ok(m)) = stream.next().await {
                match m {
                    Message::Text(t) => {
                        if let Ok(v) = serde_json::from_str::<Value>(t.as_str()) {
                            seen.lock().unwrap().push(v);
                        }
                    }
                    Message::Binary(_) => {
                        counted.fetch_add(1, Ordering::SeqCst);
                    }
                    _ => {}
                }
            }
        });
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<String>();
        tokio::spawn(async move {
            while let Some(m) = rx.recv().await {
                if sink.send(Message::Text(m.into())).await.is_err() {
                    break;
                }
            }
        });
        Watcher { texts, frames, tx }
    }

    fn send(&self, v: Value) {
        self.tx.send(v.to_string()).unwrap();
    }

    /// Sends a heartbeat every 0.1 s from now on, as the page does.
    fn beat(&self) {
        let tx = self.tx.clone();
        tokio::spawn(async move {
            let beat = json!({"type": "heartbeat"}).to_string();
            while tx.send(beat.clone()).is_ok() {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        });
    }

    /// The messages of `kind` received so far.
    fn of(&self, kind: &str) -> Vec<Value> {
        self.texts
            .lock()
            .unwrap()
            .iter()
            .filter(|v| v["type"] == kind)
            .cloned()
            .collect()
    }

    fn states(&self) -> Vec<Value> {
        self.of("state")
    }

    fn latest(&self) -> Option<Value> {
        self.states().pop()
    }

    /// Waits (up to `limit`) for a state, among those after the first `from`, that satisfies
    /// `ok`, and returns it.
    async fn wait_state(
        &self,
        from: usize,
        what: &str,
        limit: Duration,
        ok: impl Fn(&Value) -> bool,
    ) -> Value {
        let deadline = Instant::now() + limit;
        loop {
            let states = self.states();
            if let Some(s) = states.into_iter().skip(from).find(|s| ok(s)) {
                return s;
            }
            assert!(
                Instant::now() < deadline,
                "no state with {what} within {limit:?}; latest: {}",
                self.latest().map_or("none".into(), |s| brief(&s))
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Takes control and keeps the heartbeat going; the first state that names a holder.
    async fn take_control(&self) -> Value {
        self.send(json!({"type": "take_control"}));
        self.beat();
        self.wait_state(0, "a holder", Duration::from_secs(60), |s| {
            !s["holder"].is_null()
        })
        .await
    }

    /// Waits up to 20 s for `n` video frames; `source` names where they come from.
    async fn wait_frames(&self, n: usize, source: &str) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while self.frames.load(Ordering::SeqCst) < n {
            assert!(Instant::now() < deadline, "no frames from {source}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Releases the latched stop and waits for the robot to move again: the moving state.
    async fn release_until_moving(&self) -> Value {
        let before_release = self.states().len();
        self.send(json!({"type": "release"}));
        self.wait_state(
            before_release,
            "motion after the release",
            Duration::from_secs(20),
            |s| s["step"] != "held" && motion(s) > 0.02,
        )
        .await
    }

    /// Clicks the goal's projected centre at 320x240 (then a little above and below it) until
    /// a click starts the approach, and waits for the robot to move in it.
    async fn click_goal_until_moving(&self, model: &RobotModel) {
        let mut approach = None;
        for lift in [0.0, 0.25, -0.25, 0.4] {
            let (u, v) = goal_pixel(model, 320, 240, lift);
            let from = self.states().len();
            let notices = self.of("notice").len();
            self.send(json!({"type": "click", "u_px": u, "v_px": v}));
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline && self.of("notice").len() == notices {
                if self.states()[from..]
                    .iter()
                    .any(|s| s["phase"] == "approach")
                {
                    approach = Some(from);
                    break;
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            if approach.is_some() {
                break;
            }
        }
        let from = approach.expect("no click on the goal started the approach");
        self.wait_state(
            from,
            "motion in the approach",
            Duration::from_secs(30),
            |s| s["phase"] == "approach" && motion(s) > 0.02,
        )
        .await;
    }

    /// Presses STOP and waits for the held step: the count of states before the press and
    /// the held state's time (s).
    async fn stop(&self) -> (usize, f64) {
        let before_stop = self.states().len();
        self.send(json!({"type": "stop"}));
        let held = self
            .wait_state(before_stop, "the STOP", Duration::from_secs(5), |s| {
                s["step"] == "held"
            })
            .await;
        (before_stop, f(&held["t_s"]))
    }

    /// Waits for a `refused` reply received after `before` replies.
    async fn wait_refused(&self, before: usize) -> String {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(r) = self.of("refused").get(before) {
                return r["reason"].as_str().unwrap_or_default().to_string();
            }
            assert!(Instant::now() < deadline, "no refusal came");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

fn brief(s: &Value) -> String {
    format!(
        "t {} phase {} step {} hold {} v {} w {}",
        s["t_s"], s["phase"], s["step"], s["hold"], s["chair_v_m_s"], s["chair_omega_rad_s"]
    )
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The largest measured speed in a state: chair (m/s, rad/s) and arm joints (rad/s).
fn motion(s: &Value) -> f64 {
    let arm = s["arm_rates_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| f(r).abs())
        .fold(0.0, f64::max);
    arm.max(f(&s["chair_v_m_s"]).abs())
        .max(f(&s["chair_omega_rad_s"]).abs())
}

/// The joint and wheel angles of a state (rad).
fn pose(s: &Value) -> Vec<f64> {
    let mut p: Vec<f64> = s["arm_q_rad"].as_array().unwrap().iter().map(f).collect();
    p.extend(s["wheel_angles_rad"].as_array().unwrap().iter().map(f));
    p
}

/// The largest change between two poses (rad).
fn drift(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A robot at rest moves its joints and wheels less than this (rad): the simulated chair
/// settles on its wheels by some 1e-4 rad at a standstill.
const REST_RAD: f64 = 1e-3;
/// ... and its measured rates stay below this (m/s, rad/s).
const REST_RATE: f64 = 5e-3;

/// The largest measured arm joint rate in a state (rad/s).
fn arm_motion(s: &Value) -> f64 {
    s["arm_rates_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| f(r).abs())
        .fold(0.0, f64::max)
}

/// Whether a state's command is all zero (rates and chair).
fn zero_command(s: &Value) -> bool {
    let c = &s["command"];
    c["arm_rates_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| f(r) == 0.0)
        && f(&c["chair_v_m_s"]) == 0.0
        && f(&c["chair_omega_rad_s"]) == 0.0
}

/// The simulator's time from a stop's first held cycle to the arm at rest (s): two control
/// periods, as the command of the cycle before may still be in force for one.
const SIM_SETTLE_S: f64 = 0.1;

/// Checks a stop whose first held cycle was at `t_stop` (s), in the states after it (the
/// watcher's; there must be some): every one is held with a zero command; the arm is at rest
/// from `settle_s` after the stop; the chair, whose own drive ramps its speed down at its
/// acceleration limits (1 m/s^2, 2 rad/s^2: `ChairDriveLimits`), slows monotonically from
/// `settle_s` after the stop (the command of the cycle before the stop may still be in force
/// for a while) and is at rest once that ramp has had time to end, plus `settle_s`; from then
/// on nothing moves. `settle_s` is [`SIM_SETTLE_S`] for the simulator and the hw.toml's
/// `control.stop_within_s` on the hardware path, whose devices answer on a wall clock.
/// Returns the measured time from the stop to the chair at rest (s).
fn assert_stopped(states: &[Value], t_stop: f64, settle_s: f64, what: &str) -> f64 {
    let before = states
        .iter()
        .rev()
        .find(|s| f(&s["t_s"]) < t_stop)
        .expect("a state before the stop");
    assert!(
        before["step"] != "held",
        "{what}: held before the stop: {}",
        brief(before)
    );
    let after: Vec<&Value> = states.iter().filter(|s| f(&s["t_s"]) >= t_stop).collect();
    let peak = |key: &str| {
        after
            .iter()
            .filter(|s| f(&s["t_s"]) < t_stop + settle_s)
            .map(|s| f(&s[key]).abs())
            .fold(f(&before[key]).abs(), f64::max)
    };
    let (v0, w0) = (peak("chair_v_m_s"), peak("chair_omega_rad_s"));
    let limits = ChairDriveLimits::default();
    let ramp = (v0 / limits.max_accel_m_s2).max(w0 / limits.max_alpha_rad_s2);
    let t_rest = t_stop + ramp + settle_s;
    assert!(
        after.iter().any(|s| f(&s["t_s"]) >= t_rest + 0.5),
        "{what}: no states 0.5 s after the chair should be at rest"
    );
    let (mut v_prev, mut w_prev) = (v0, w0);
    let after: Vec<&Value> = after
        .into_iter()
        .filter(|s| {
            let early = f(&s["t_s"]) < t_stop + settle_s;
            assert_eq!(s["step"], "held", "{what}: {}", brief(s));
            assert!(
                zero_command(s),
                "{what}: a command while held: {}",
                s["command"]
            );
            !early
        })
        .collect();
    let mut chair_at_rest = None;
    let mut p0 = None;
    for s in &after {
        let t = f(&s["t_s"]);
        assert!(
            arm_motion(s) < REST_RATE,
            "{what}: the arm moves: {}",
            brief(s)
        );
        let (v, w) = (f(&s["chair_v_m_s"]).abs(), f(&s["chair_omega_rad_s"]).abs());
        assert!(
            v <= v_prev + 0.01 && w <= w_prev + 0.01,
            "{what}: the chair sped up while stopping: {}",
            brief(s)
        );
        (v_prev, w_prev) = (v, w);
        if motion(s) < REST_RATE {
            chair_at_rest.get_or_insert(t - t_stop);
        }
        if t >= t_rest {
            assert!(
                motion(s) < REST_RATE,
                "{what}: still moving {:.3} s after the stop (ramp {ramp:.3} s): {}",
                t - t_stop,
                brief(s)
            );
            let p = p0.get_or_insert_with(|| pose(s));
            let d = drift(&pose(s), p);
            assert!(
                d < REST_RAD,
                "{what}: moved {d} rad while held: {}",
                brief(s)
            );
        }
    }
    let stopped = chair_at_rest.expect("the chair came to rest");
    eprintln!(
        "{what}: from {v0:.3} m/s and {w0:.3} rad/s at rest {stopped:.2} s after the stop \
         (the drive's ramp alone takes {ramp:.2} s); {} held states",
        after.len()
    );
    stopped
}

async fn js(c: &Client, expr: &str) -> Value {
    c.execute(&format!("return {expr};"), vec![]).await.unwrap()
}

async fn wait_js(c: &Client, expr: &str, limit: Duration) -> Value {
    let deadline = Instant::now() + limit;
    loop {
        let v = js(c, expr).await;
        if v.as_bool() == Some(true) {
            return v;
        }
        assert!(
            Instant::now() < deadline,
            "`{expr}` not true within {limit:?}; page state: {}",
            js(c, "JSON.stringify({frames: wmra.frames, phase: wmra.state && wmra.state.phase, msgs: wmra.messages.slice(-3)})").await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Saves a screenshot of the page as `name`.png (under the test's target folder, and under
/// `WMRA_CONSOLE_SCREENSHOTS` when set), made small: at most 720 px wide, < 200 KB.
async fn screenshot(c: &Client, name: &str) {
    c.execute("window.scrollTo(0, 0);", vec![]).await.unwrap();
    let png = c.screenshot().await.unwrap();
    let img = image::load_from_memory(&png).unwrap();
    let img = if img.width() > 720 {
        img.resize(
            720,
            720 * img.height() / img.width(),
            image::imageops::FilterType::Triangle,
        )
    } else {
        img
    };
    let mut dirs = vec![PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("console")];
    if let Ok(d) = std::env::var("WMRA_CONSOLE_SCREENSHOTS") {
        dirs.push(PathBuf::from(d));
    }
    for d in dirs {
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join(format!("{name}.png"));
        img.to_rgb8().save(&path).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size < 200_000, "{} is {size} bytes", path.display());
    }
}

/// Where the goal object's centre (raised by `lift` of its height) appears in the first frame
/// of the scene at `seed`, from ground truth, as the trials' scripted operator computes it.
fn goal_pixel(model: &RobotModel, width: u32, height: u32, lift: f64) -> (f64, f64) {
    let base = Scenario::load(&scene_path()).unwrap();
    let scenario = base.randomized(base.seed);
    let goal = scenario.goal().unwrap().clone();
    let world = SimWorld::new(model, &scenario).unwrap();
    let camera = world.frame_pose(model, "camera_optical").unwrap();
    let centre = world.object_pose(&goal.id).unwrap();
    let point = Point3::from(centre.translation.vector) + Vector3::z() * (lift * goal.height_m());
    let native = model.sensors.camera("camera_optical").unwrap().intrinsics;
    let k = scaled_intrinsics(&native, width, height);
    project(&camera, &k, &point).expect("the goal is in view at the start")
}

/// Clicks the video at frame pixel `(u, v)` with the mouse.
async fn click_frame(c: &Client, u: f64, v: f64) {
    let video = c.find(Locator::Id("video")).await.unwrap();
    let size = js(
        c,
        "(v => [v.getBoundingClientRect().width, v.getBoundingClientRect().height, v.width, v.height])(document.getElementById('video'))",
    )
    .await;
    let s: Vec<f64> = size.as_array().unwrap().iter().map(f).collect();
    let (x, y) = (u / s[2] * s[0] - s[0] / 2.0, v / s[3] * s[1] - s[1] / 2.0);
    let mouse = MouseActions::new("mouse".into())
        .then(PointerAction::MoveToElement {
            element: video,
            duration: None,
            x: x.round(),
            y: y.round(),
        })
        .then(PointerAction::Down {
            button: MOUSE_BUTTON_LEFT,
        })
        .then(PointerAction::Up {
            button: MOUSE_BUTTON_LEFT,
        });
    c.perform_actions(mouse).await.unwrap();
}

/// Clicks the goal, trying higher and lower on it when the task refuses a click (as the
/// scripted operator does), until the approach starts.
async fn select_goal(c: &Client, watcher: &Watcher, model: &RobotModel) {
    let (w, h) = (
        f(&js(c, "wmra.frameW").await) as u32,
        f(&js(c, "wmra.frameH").await) as u32,
    );
    for lift in [0.0, 0.25, -0.25, 0.4] {
        let (u, v) = goal_pixel(model, w, h, lift);
        let notices = watcher.of("notice").len();
        click_frame(c, u, v).await;
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if watcher.latest().is_some_and(|s| s["phase"] == "approach") {
                return;
            }
            if watcher.of("notice").len() > notices {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    panic!("no click on the goal started the approach");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_runs_the_task_from_the_browser_and_stop_holds_the_robot() {
    let _one = ONE_AT_A_TIME.lock().await;
    let started = Instant::now();
    let model = RobotModel::load_default().unwrap();
    let scene = scene_path();
    let out = tempdir::Dir::new("wmra-console-browser-out");
    let (_console, url) = console(&[
        "--scene",
        scene.to_str().unwrap(),
        "--speed",
        SPEED,
        "--bind",
        "127.0.0.1:0",
        "--out",
        out.0.to_str().unwrap(),
    ]);
    let (_browser, c) = browser().await;
    c.goto(&url).await.unwrap();

    // The page loads, takes control, and frames arrive and change.
    wait_js(
        &c,
        "wmra.frames >= 3 && wmra.id !== null && wmra.holder === wmra.id",
        Duration::from_secs(60),
    )
    .await;
    let (n0, t0) = (
        f(&js(&c, "wmra.frames").await),
        f(&js(&c, "wmra.lastFrameT").await),
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    let (n1, t1) = (
        f(&js(&c, "wmra.frames").await),
        f(&js(&c, "wmra.lastFrameT").await),
    );
    // 20 a second when the simulator keeps up; fewer on a loaded machine.
    assert!(n1 >= n0 + 3.0, "{} frames in a wall second", n1 - n0);
    assert!(t1 > t0, "the frames' times do not advance: {t0} -> {t1}");
    eprintln!(
        "frames: {} in 1 s of wall time ({t0:.2} -> {t1:.2} s simulated)",
        n1 - n0
    );
    let picture0 = js(&c, "document.getElementById('video').toDataURL()").await;

    // A second page watches and cannot command.
    let watcher = Watcher::connect(&url).await;
    let s = watcher
        .wait_state(0, "a holder", Duration::from_secs(10), |s| {
            !s["holder"].is_null()
        })
        .await;
    let welcome = watcher
        .of("welcome")
        .pop()
        .expect("the watcher is welcomed");
    assert_ne!(
        s["holder"], welcome["id"],
        "the watcher must not hold control"
    );
    for m in [
        json!({"type": "take_control"}),
        json!({"type": "click", "u_px": 160, "v_px": 120}),
        json!({"type": "jog", "tool_twist": [0, 0, 0, 0, 0, 0], "chair_v_m_s": 0.2, "chair_omega_rad_s": 0}),
        json!({"type": "restart"}),
    ] {
        let before = watcher.of("refused").len();
        watcher.send(m.clone());
        let why = watcher.wait_refused(before).await;
        assert!(why.contains("has control"), "{m}: {why}");
    }

    // The page's own bad commands are refused with a message, and nothing moves.
    let at_rest = pose(&watcher.latest().unwrap());
    for (m, expect) in [
        (
            json!({"type": "click", "u_px": 400, "v_px": 100}),
            "outside",
        ),
        (
            json!({"type": "jog", "tool_twist": [0, 0, 0, 0, 0, 0], "chair_v_m_s": 3.0, "chair_omega_rad_s": 0}),
            "within",
        ),
        (json!({"type": "fly"}), "not a console message"),
    ] {
        let before = f(&js(&c, "wmra.messages.length").await) as usize;
        c.execute("wmra.send(arguments[0]);", vec![m.clone()])
            .await
            .unwrap();
        let cond = format!("wmra.messages.length > {before} && wmra.messages[wmra.messages.length - 1].includes('Refused')");
        wait_js(&c, &cond, Duration::from_secs(5)).await;
        let last = js(&c, "wmra.messages[wmra.messages.length - 1]").await;
        assert!(last.as_str().unwrap().contains(expect), "{m}: {last}");
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let still = pose(&watcher.latest().unwrap());
    assert!(
        drift(&at_rest, &still) < REST_RAD,
        "a refused command moved the robot: {at_rest:?} -> {still:?}"
    );

    // The jog pad, held for 0.6 s (wall): the chair drives forward through the session's jog
    // (`jog_command`), and stops when it is let go.
    let before_jog = watcher.states().len();
    let forward = c
        .find(Locator::Css("#jog button[data-jog*='chair_v_m_s\":0.2']"))
        .await
        .unwrap();
    let hold = MouseActions::new("mouse".into())
        .then(PointerAction::MoveToElement {
            element: forward,
            duration: None,
            x: 0.0,
            y: 0.0,
        })
        .then(PointerAction::Down {
            button: MOUSE_BUTTON_LEFT,
        })
        .then(PointerAction::Pause {
            duration: Duration::from_millis(600),
        })
        .then(PointerAction::Up {
            button: MOUSE_BUTTON_LEFT,
        });
    c.perform_actions(hold).await.unwrap();
    let jogged = watcher
        .wait_state(
            before_jog,
            "the chair jogged",
            Duration::from_secs(10),
            |s| s["step"] == "jogged" && f(&s["chair_v_m_s"]) > 0.05,
        )
        .await;
    assert_eq!(
        f(&jogged["command"]["chair_v_m_s"]),
        0.2,
        "{}",
        jogged["command"]
    );
    let jog_t = f(&jogged["t_s"]);
    watcher
        .wait_state(
            before_jog,
            "the chair at rest after the jog",
            Duration::from_secs(10),
            |s| f(&s["t_s"]) > jog_t && s["step"] == "waited" && motion(s) < REST_RATE,
        )
        .await;
    // Start again (the chair has moved: the goal's pixel from ground truth is that of the start).
    let before_restart = watcher.states().len();
    c.execute("wmra.send({type: 'restart'});", vec![])
        .await
        .unwrap();
    watcher
        .wait_state(before_restart, "a new run", Duration::from_secs(60), |s| {
            f(&s["t_s"]) < jog_t && s["phase"] == "await_selection"
        })
        .await;
    wait_js(&c, "wmra.outcome === null", Duration::from_secs(10)).await;
    screenshot(&c, "console-selection").await;

    // Clicking the goal's pixel (from ground truth) starts the approach; the ellipse is drawn.
    select_goal(&c, &watcher, &model).await;
    wait_js(&c, "wmra.ellipsesDrawn >= 5", Duration::from_secs(20)).await;
    let e = js(&c, "wmra.lastEllipse").await;
    assert!(f(&e["size_px"][0]) > 2.0, "ellipse {e}");
    let moving = watcher
        .wait_state(
            before_restart,
            "the chair under way",
            Duration::from_secs(30),
            |s| s["phase"] == "approach" && f(&s["chair_v_m_s"]) > 0.15,
        )
        .await;
    eprintln!("approach under way: {}", brief(&moving));
    screenshot(&c, "console-approach").await;
    assert_ne!(
        js(&c, "document.getElementById('video').toDataURL()").await,
        picture0,
        "the picture never changed"
    );

    // STOP (the Space key) during the approach: at rest within 0.1 s of simulated time, and
    // nothing moves until released.
    let before_stop = watcher.states().len();
    let keys = KeyActions::new("keys".into())
        .then(KeyAction::Down { value: ' ' })
        .then(KeyAction::Up { value: ' ' });
    c.perform_actions(keys).await.unwrap();
    let first = watcher
        .wait_state(before_stop, "the STOP", Duration::from_secs(5), |s| {
            s["step"] == "held"
        })
        .await;
    let t_stop = watcher.states()[before_stop..]
        .iter()
        .find(|s| s["step"] == "held")
        .map(|s| f(&s["t_s"]))
        .unwrap();
    assert!(first["stop"].as_str().unwrap().contains("STOP"), "{first}");
    watcher
        .wait_state(
            before_stop,
            "2 s after the STOP",
            Duration::from_secs(30),
            |s| f(&s["t_s"]) > t_stop + 2.0,
        )
        .await;
    assert_stopped(
        &watcher.states()[before_stop.saturating_sub(5)..],
        t_stop,
        SIM_SETTLE_S,
        "STOP",
    );
    assert_eq!(watcher.latest().unwrap()["phase"], "approach");
    // Releasing (the page's button) lets the approach go on where it was.
    c.find(Locator::Id("release"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let resumed = watcher
        .wait_state(
            before_stop,
            "motion after the release",
            Duration::from_secs(20),
            |s| f(&s["t_s"]) > t_stop + 0.2 && s["step"] != "held" && motion(s) > 0.02,
        )
        .await;
    eprintln!("resumed: {}", brief(&resumed));

    // The run goes on to the grasp (SIFT matches shown) and to done, with success on the page.
    wait_js(&c, "wmra.matchFramesDrawn >= 2", Duration::from_secs(90)).await;
    screenshot(&c, "console-grasp").await;
    wait_js(&c, "wmra.outcome !== null", Duration::from_secs(120)).await;
    let outcome = js(&c, "wmra.outcome").await;
    assert_eq!(outcome["success"], true, "{outcome}");
    let shown = c
        .find(Locator::Id("outcome-text"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(shown.contains("SUCCESS"), "{shown}");
    let phases: Vec<String> = watcher
        .states()
        .iter()
        .map(|s| s["phase"].as_str().unwrap().to_string())
        .collect();
    assert!(phases.iter().any(|p| p == "done"), "never done");
    let speeds: Vec<f64> = watcher
        .states()
        .iter()
        .filter_map(|s| s["speed"].as_f64())
        .collect();
    eprintln!(
        "done: {outcome}; speed achieved {:.2}..{:.2}x; {:.0} s of wall time so far",
        speeds.iter().cloned().fold(f64::INFINITY, f64::min),
        speeds.iter().cloned().fold(0.0, f64::max),
        started.elapsed().as_secs_f64()
    );
    // Each run has its own file, closed when the run ended (before the page is told); the
    // successful run replays command for command.
    let first = Recording::open(&out.0.join("run.mcap")).unwrap();
    assert!(
        first.outcome["end"].starts_with("started again"),
        "{:?}",
        first.outcome
    );
    let done = Recording::open(&out.0.join("run_2.mcap")).unwrap();
    assert!(
        done.outcome["end"].starts_with("SUCCESS"),
        "{:?}",
        done.outcome
    );
    let replayed = replay(
        &done,
        &done.model().unwrap(),
        done.setup.task_config().unwrap(),
    )
    .unwrap();
    assert!(replayed.identical(), "{replayed:#?}");
    assert_eq!(replayed.commands_compared, done.ticks.len());
    eprintln!(
        "run_2.mcap: {} ticks, {:.1} s, {} bytes; replay: {} commands, {} differ",
        done.ticks.len(),
        done.duration_s(),
        std::fs::metadata(out.0.join("run_2.mcap")).unwrap().len(),
        replayed.commands_compared,
        replayed.commands_differing
    );

    // Start again; closing the tab mid-approach stops the robot (the dead-man).
    c.find(Locator::Id("restart"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    wait_js(&c, "wmra.outcome === null && wmra.state !== null && wmra.state.phase === 'await_selection' && wmra.frames > 0", Duration::from_secs(60)).await;
    let runs_before = watcher.states().len();
    select_goal(&c, &watcher, &model).await;
    watcher
        .wait_state(
            runs_before,
            "the chair under way again",
            Duration::from_secs(30),
            |s| s["phase"] == "approach" && f(&s["chair_v_m_s"]) > 0.15,
        )
        .await;
    let before_close = watcher.states().len();
    let page = c.window().await.unwrap();
    let other = c.new_window(true).await.unwrap();
    c.switch_to_window(page).await.unwrap();
    c.close_window().await.unwrap();
    c.switch_to_window(other.handle).await.unwrap();
    let closed = watcher
        .wait_state(
            before_close,
            "the dead-man after the tab closed",
            Duration::from_secs(5),
            |s| s["step"] == "held" && s["hold"].as_str().is_some_and(|r| r.contains("closed")),
        )
        .await;
    let t_closed = watcher.states()[before_close..]
        .iter()
        .find(|s| s["step"] == "held")
        .map(|s| f(&s["t_s"]))
        .expect("a held cycle after the tab closed");
    assert!(closed["holder"].is_null());
    watcher
        .wait_state(
            runs_before,
            "2 s after the tab closed",
            Duration::from_secs(30),
            |s| f(&s["t_s"]) > t_closed + 2.0,
        )
        .await;
    assert_stopped(
        &watcher.states()[before_close.saturating_sub(5)..],
        t_closed,
        SIM_SETTLE_S,
        "tab closed",
    );

    // Control passes only when the holder has let go: now the watcher may take it, must
    // release the latched stop, and its silence trips the dead-man.
    watcher.send(json!({"type": "take_control"}));
    watcher.send(json!({"type": "release"}));
    let silent = watcher
        .wait_state(
            runs_before,
            "the heartbeat dead-man",
            Duration::from_secs(10),
            |s| s["stop"].as_str().is_some_and(|r| r.contains("heartbeat")),
        )
        .await;
    eprintln!("silent holder stopped: {}", brief(&silent));
    let _ = c.close().await;
    eprintln!(
        "browser test: {:.0} s of wall time",
        started.elapsed().as_secs_f64()
    );
}

/// `wmra console --backend hw --config tests/hil.toml`: the same console drives the hardware
/// path against the emulators (in real time), with a plain WebSocket client as the page: frames
/// arrive, the goal's pixel starts the approach, STOP holds the robot and releasing it lets the
/// approach go on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_hardware_path_runs_behind_the_same_console() {
    let _one = ONE_AT_A_TIME.lock().await;
    let model = RobotModel::load_default().unwrap();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hil.toml");
    let hw = HwConfig::load(&config, &model).unwrap();
    let out = tempdir::Dir::new("wmra-console-hw-out");
    let (mut console, url) = console(&[
        "--backend",
        "hw",
        "--config",
        config.to_str().unwrap(),
        "--bind",
        "127.0.0.1:0",
        "--out",
        out.0.to_str().unwrap(),
    ]);
    let page = Watcher::connect(&url).await;
    let id = page.take_control().await["holder"].clone();
    assert_eq!(
        page.of("welcome")[0]["id"],
        id,
        "the page did not get control"
    );
    page.wait_frames(5, "the emulated camera").await;
    page.click_goal_until_moving(&model).await;
    let (before_stop, t_stop) = page.stop().await;
    page.wait_state(
        before_stop,
        "2 s after the STOP",
        Duration::from_secs(10),
        |s| f(&s["t_s"]) > t_stop + 2.0,
    )
    .await;
    assert_stopped(
        &page.states()[before_stop.saturating_sub(5)..],
        t_stop,
        hw.control.stop_within_s,
        "hardware path STOP",
    );
    page.release_until_moving().await;
    let faults = page.of("outcome");
    assert!(faults.is_empty(), "the run ended: {faults:?}");

    // Ctrl-C closes the run's recording, which replays command for command.
    let status = interrupt(&mut console);
    assert!(status.success(), "the console exited with {status}");
    let rec = Recording::open(&out.0.join("run.mcap")).unwrap();
    assert_eq!(rec.meta["kind"], "hil");
    assert!(rec.hw_config.is_some(), "no hw.toml in the recording");
    let replayed = replay(
        &rec,
        &rec.model().unwrap(),
        rec.setup.task_config().unwrap(),
    )
    .unwrap();
    assert!(replayed.identical(), "{replayed:#?}");
}

/// One HTTP/1.1 request to `127.0.0.1:port`; the status code of the answer.
fn status(port: u16, request: &str) -> u16 {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).unwrap();
    std::str::from_utf8(&head[9..12]).unwrap().parse().unwrap()
}

#[test]
fn a_non_loopback_bind_needs_the_token() {
    let _one = ONE_AT_A_TIME.blocking_lock();
    let scene = scene_path();
    let (_console, url) = console(&[
        "--scene",
        scene.to_str().unwrap(),
        "--bind",
        "0.0.0.0:0",
        "--token",
        "s3cret",
        "--no-record",
    ]);
    // http://HOST:PORT/?token=s3cret
    let port: u16 = url
        .rsplit(':')
        .next()
        .and_then(|p| p.split('/').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {url}"));
    assert!(url.ends_with("/?token=s3cret"), "{url}");
    let get = |path: &str, headers: &str| {
        format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n{headers}\r\n")
    };
    let plain = "Connection: close\r\n";
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                   Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    assert_eq!(status(port, &get("/", plain)), 401);
    assert_eq!(status(port, &get("/?token=wrong", plain)), 401);
    assert_eq!(status(port, &get("/ws", upgrade)), 401);
    assert_eq!(status(port, &get("/?token=s3cret", plain)), 200);
    assert_eq!(status(port, &get("/ws?token=s3cret", upgrade)), 101);

    // Without --token, a non-loopback bind makes one up and prints it.
    let (_console, url) = console(&[
        "--scene",
        scene.to_str().unwrap(),
        "--bind",
        "0.0.0.0:0",
        "--no-record",
    ]);
    let token = url.split("?token=").nth(1).unwrap_or_default();
    assert!(token.len() >= 16, "no token printed: {url}");
}

/// Bad flags end `wmra console` with status 1 and a message naming the flag and the value,
/// before anything is served or moved.
#[test]
fn bad_console_flags_are_named() {
    let _one = ONE_AT_A_TIME.blocking_lock();
    let hw = Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
    // A file where the output folder should be.
    let not_a_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    let cases: [(&[&str], &str); 6] = [
        (&["--out", not_a_dir.to_str().unwrap()], "--out"),
        (&["--speed", "0"], "--speed"),
        (&["--speed", "nan"], "--speed"),
        (&["--token", ""], "--token"),
        (&["--backend", "hw"], "--config"),
        (
            &["--backend", "hw", "--config", hw.to_str().unwrap()],
            "[emulator]",
        ),
    ];
    for (args, named) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_wmra"))
            .arg("console")
            .args(args)
            .args(["--bind", "127.0.0.1:0"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
    }
}

/// Ends the console as Ctrl-C does (SIGINT) and waits (up to 60 s) for it to exit: its status.
fn interrupt(console: &mut Proc) -> std::process::ExitStatus {
    let sent = Command::new("kill")
        .arg("-INT")
        .arg(console.0.id().to_string())
        .status()
        .unwrap();
    assert!(sent.success(), "kill -INT failed");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = console.0.try_wait().unwrap() {
            return status;
        }
        assert!(
            Instant::now() < deadline,
            "the console did not exit within 60 s of Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The payloads of `topic`'s messages in the MCAP file `bytes`.
fn messages_on(bytes: &[u8], topic: &str) -> Vec<Vec<u8>> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| m.data.into_owned())
        .collect()
}

fn contains(haystack: &[u8], needle: &str) -> bool {
    haystack
        .windows(needle.len())
        .any(|w| w == needle.as_bytes())
}

/// A short simulated console session, driven through the console's own protocol by a
/// WebSocket page (take control, click the goal, STOP, release) and ended by Ctrl-C, leaves
/// `<out>/run.mcap`: a complete file (it replaces a stale one) with the recording's channels,
/// the operator's events on `/log` (a second page's refused click among them), and
/// observations and answers that `wmra replay` feeds to the identical controller with not one
/// command differing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_console_session_is_recorded_and_replays_bit_identically() {
    let _one = ONE_AT_A_TIME.lock().await;
    let model = RobotModel::load_default().unwrap();
    let scene = scene_path();
    let out = tempdir::Dir::new("wmra-console-record");
    let path = out.0.join("run.mcap");
    std::fs::write(&path, b"a stale file the console must replace").unwrap();
    let (mut console, url) = console(&[
        "--scene",
        scene.to_str().unwrap(),
        "--speed",
        SPEED,
        "--bind",
        "127.0.0.1:0",
        "--out",
        out.0.to_str().unwrap(),
    ]);
    let page = Watcher::connect(&url).await;
    page.take_control().await;
    page.wait_frames(3, "the simulator").await;
    // A second page, not in control, clicks: the server refuses it, and the recording says so.
    let bystander = Watcher::connect(&url).await;
    bystander.send(json!({"type": "click", "u_px": 10.0, "v_px": 10.0}));
    let refusal = bystander.wait_refused(0).await;
    page.click_goal_until_moving(&model).await;
    let (before_stop, t_stop) = page.stop().await;
    page.wait_state(
        before_stop,
        "1 s after the STOP",
        Duration::from_secs(10),
        |s| f(&s["t_s"]) > t_stop + 1.0,
    )
    .await;
    let moving = page.release_until_moving().await;
    let t_end = f(&moving["t_s"]);
    let status = interrupt(&mut console);
    assert!(status.success(), "the console exited with {status}");

    // The file is complete (a truncated one does not open) and holds the session.
    let rec = Recording::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(rec.meta["kind"], "sim");
    let base = Scenario::load(&scene).unwrap();
    assert_eq!(rec.meta["seed"], base.seed.to_string());
    assert_eq!(rec.meta["scene_name"], base.name);
    assert!(
        rec.outcome["end"].starts_with("interrupted"),
        "{:?}",
        rec.outcome
    );
    assert!(
        rec.duration_s() >= t_end,
        "the recording spans {} s, the session ran to {t_end} s",
        rec.duration_s()
    );
    assert!(rec.ticks.iter().any(|t| t.obs.camera.is_some()));
    assert!(rec
        .ticks
        .iter()
        .any(|t| matches!(t.answer, Some(Answer::Select(_)))));
    let held_ticks = rec
        .ticks
        .iter()
        .filter(|t| t.command.as_ref().is_some_and(|c| c.step == "held"))
        .count();
    assert!(held_ticks > 10, "{held_ticks} held ticks");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    for topic in [
        "/camera/eye",
        "/camera/eye/calibration",
        "/joints",
        "/ir",
        "/odometry",
        "/tf",
        "/command",
        "/controller",
        "/observation",
        "/operator",
        "/log",
        "/ground_truth",
    ] {
        assert!(topics.contains(&topic), "no {topic} in {topics:?}");
    }
    let log = messages_on(&bytes, "/log");
    for event in [
        "prompt ",
        "phase: approach",
        "held: STOP pressed on console",
        "released",
        "end: interrupted",
        format!("refused: {refusal}").as_str(),
    ] {
        assert!(
            log.iter().any(|m| contains(m, event)),
            "no {event:?} on /log ({} messages)",
            log.len()
        );
    }

    // The identical controller reproduces every command, through the library and the CLI.
    let replayed = replay(
        &rec,
        &rec.model().unwrap(),
        rec.setup.task_config().unwrap(),
    )
    .unwrap();
    assert!(replayed.identical(), "{replayed:#?}");
    assert_eq!(replayed.commands_differing, 0);
    assert_eq!(replayed.commands_compared + 1, rec.ticks.len());
    let cli = Command::new(env!("CARGO_BIN_EXE_wmra"))
        .arg("replay")
        .arg(&path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&cli.stdout);
    assert!(
        cli.status.success() && stdout.contains(" 0 differ"),
        "{stdout}{}",
        String::from_utf8_lossy(&cli.stderr)
    );
    eprintln!(
        "console recording: {} ticks, {:.1} s simulated, {} bytes ({:.2} MB per simulated minute); replay: {} commands, {} differ",
        rec.ticks.len(),
        rec.duration_s(),
        bytes.len(),
        bytes.len() as f64 / 1e6 / rec.duration_s() * 60.0,
        replayed.commands_compared,
        replayed.commands_differing
    );
}

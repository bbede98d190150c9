//! The host killed mid-motion: SIGKILL, so no unwinding, no `Drop`, no watchdog thread, and
//! the TCP connections closed by the kernel. Only the devices' own failsafes are left: the
//! LabJack's Lua script must idle the chair and the Galil's DMC program must stop every axis
//! (`ST`, `AM`, `MO`), both within 150 ms of the kill, measured on the emulated devices.
//!
//! The host is a child process: this test binary run again with `--ignored --exact
//! host_process`, driving the chair forward and every arm joint at its URDF rate limit
//! through `HardwareBackend` until it is killed. Without the Galil program the axes would jog
//! on at their last speed after the kill (a TCP close stops nothing on a Galil), and this test
//! fails.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use wmra::backend::hw::{HardwareBackend, HwConfig};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::{Backend, Command};
use wmra::emulate::rig::Rig;
use wmra::model::RobotModel;
use wmra::trial::hil::loopback_addrs;

/// The environment variable that makes `host_process` run, naming its hw.toml.
const CHILD_CONFIG: &str = "WMRA_TEST_HOST_CONFIG";
/// What the child prints once it has been driving for a while.
const DRIVING: &str = "host: driving";
/// The stop deadline after the kill (the target).
const WITHIN: Duration = Duration::from_millis(150);
/// Kills measured.
const KILLS: usize = 3;

/// tests/hil.toml with the real chair's watchdog (two periods, 0.1 s) and a stop deadline of
/// 0.13 s with 0.05 s device timeouts: the Galil's ramps stop an axis at its rate limit in
/// 0.03 s.
fn config_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hil.toml");
    std::fs::read_to_string(path)
        .unwrap()
        .replace("watchdog_s = 0.2\n", "")
        .replace("stop_within_s = 0.4", "stop_within_s = 0.13")
        .replace("timeout_s = 0.2 ", "timeout_s = 0.05 ")
}

#[test]
#[ignore = "the host process that killing_the_host_mid_motion_... starts and kills"]
fn host_process() {
    let Ok(path) = std::env::var(CHILD_CONFIG) else {
        return;
    };
    let m = RobotModel::load_default().unwrap();
    let hw = HwConfig::load(Path::new(&path), &m).unwrap();
    let mut backend = HardwareBackend::connect(m.clone(), hw).unwrap();
    let mut drive = Command::stop();
    drive.chair_v_m_s = 0.3;
    for (i, j) in m.arm.joints.iter().enumerate() {
        drive.arm_rates_rad_s[i] = j.limits.velocity * if i % 2 == 0 { 1.0 } else { -1.0 };
    }
    for cycle in 0.. {
        backend.read().unwrap();
        backend.write(&drive).unwrap();
        if cycle == 10 {
            println!("{DRIVING}");
        }
    }
}

/// Whether the chair is idle (both joystick lines at the centre tap) and no Galil axis has a
/// profiled speed.
fn at_rest(rig: &Rig, hw: &HwConfig) -> (bool, bool) {
    let idle = {
        let s = rig.labjack().state();
        let s = s.lock().unwrap();
        let centre = s.ain_v[usize::from(hw.labjack.centre_tap_ain)];
        [hw.labjack.speed_tdac, hw.labjack.turn_tdac]
            .iter()
            .all(|&t| (s.tdac_v[usize::from(t)] - centre).abs() < 1e-3)
    };
    let still = {
        let g = rig.galil().state();
        let mut g = g.lock().unwrap();
        g.advance_to(Instant::now());
        g.speed_counts_s.iter().all(|v| *v == 0.0)
    };
    (idle, still)
}

/// One kill: starts the host, waits until it drives, kills it, and measures until the chair
/// is idle and every axis at rest for good (the next 0.3 s). `None` when the host faulted on
/// its own before the kill (its loop missed a deadline on the loaded machine).
fn kill_once(rig: &Rig, hw: &HwConfig, config: &Path) -> Option<(Duration, Duration)> {
    let mut child = Process::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "host_process", "--nocapture"])
        .env(CHILD_CONFIG, config)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.contains(DRIVING) {
                let _ = tx.send(());
            }
        }
    });
    let driving = rx.recv_timeout(Duration::from_secs(60)).is_ok();
    std::thread::sleep(Duration::from_millis(300));
    let alive = child.try_wait().unwrap().is_none();
    let moving = at_rest(rig, hw);
    if !(driving && alive && moving == (false, false)) {
        let _ = child.kill();
        let _ = child.wait();
        println!("host not driving before the kill (driving {driving}, alive {alive}, at rest {moving:?}); again");
        return None;
    }
    let killed = Instant::now();
    child.kill().unwrap();
    let mut samples = Vec::new();
    while killed.elapsed() < Duration::from_millis(600) {
        samples.push((killed.elapsed(), at_rest(rig, hw)));
        std::thread::sleep(Duration::from_millis(1));
    }
    child.wait().unwrap();
    // From the kill, when each was at rest for good.
    let settled = |which: fn(&(bool, bool)) -> bool| {
        let last_moving = samples.iter().rposition(|(_, r)| !which(r));
        match last_moving {
            None => Duration::ZERO,
            Some(i) => samples.get(i + 1).map_or(Duration::MAX, |s| s.0),
        }
    };
    let chair = settled(|r| r.0);
    let arm = settled(|r| r.1);
    assert!(
        samples.last().unwrap().0 > arm.max(chair) + Duration::from_millis(300),
        "not at rest for 0.3 s after the kill: chair {chair:?}, arm {arm:?}"
    );
    let g = rig.galil().state();
    let g = g.lock().unwrap();
    assert!(
        g.servo_on.iter().all(|on| !on),
        "MO after the stop: {:?}",
        g.servo_on
    );
    assert!(
        g.dmc.threads[1].is_none(),
        "the failsafe program ended after tripping"
    );
    Some((chair, arm))
}

#[test]
fn killing_the_host_mid_motion_idles_the_chair_and_stops_every_axis_within_150_ms() {
    let m = RobotModel::load_default().unwrap();
    let dir = std::env::temp_dir().join(format!("wmra-host-killed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hw_path = dir.join("hil.toml");
    std::fs::write(&hw_path, config_text()).unwrap();
    let hw = HwConfig::load(&hw_path, &m).unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml");
    let scenario = Scenario::load(&scene).unwrap();
    let rig = Rig::start(m, &scenario, scene.parent().unwrap(), &hw, loopback_addrs()).unwrap();
    let rig_config = dir.join("rig.toml");
    std::fs::write(&rig_config, toml::to_string(&rig.config_for(&hw)).unwrap()).unwrap();
    let mut stops = Vec::new();
    for _ in 0..3 * KILLS {
        if let Some(s) = kill_once(&rig, &hw, &rig_config) {
            println!(
                "killed mid-motion: chair idle {:.0} ms, every axis at rest {:.0} ms after the kill",
                s.0.as_secs_f64() * 1e3,
                s.1.as_secs_f64() * 1e3
            );
            stops.push(s);
        }
        if stops.len() == KILLS {
            break;
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(
        stops.len(),
        KILLS,
        "the host did not get to drive {KILLS} times"
    );
    for (chair, arm) in &stops {
        assert!(
            *chair <= WITHIN && *arm <= WITHIN,
            "chair idle after {chair:?}, arm at rest after {arm:?}: over {WITHIN:?}"
        );
    }
}

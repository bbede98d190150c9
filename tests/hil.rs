//! Hardware-in-the-loop: the identical controller through `HardwareBackend` -> TCP -> the
//! emulated LabJack, Galil and camera -> `SimWorld` in real time; and the safety faults.
//! These run in real time, one at a time (a shared lock), so a loaded machine does not make
//! the controller miss its deadlines.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use wmra::backend::hw::{HwConfig, HwConfigError};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::CameraConfig;
use wmra::control::task::Phase;
use wmra::emulate::labjack::LabJackFault;
use wmra::model::{default_sensors_path, default_urdf_path, RobotModel};
use wmra::trial::hil::{run_hil_trial, start_hil, HilPlant};
use wmra::trial::report::FailureCause;
use wmra::trial::runner::{drive_observed, run_trial, TrialOptions, TrialOutcome};

static SERIAL: Mutex<()> = Mutex::new(());

fn model() -> RobotModel {
    let urdf = default_urdf_path();
    RobotModel::load(&urdf, &default_sensors_path(&urdf)).unwrap()
}

fn hil_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hil.toml")
}

fn config(m: &RobotModel) -> HwConfig {
    HwConfig::load(&hil_path(), m).unwrap()
}

fn options(m: &RobotModel, seed: u64) -> TrialOptions {
    let c = m.sensors.camera("camera_optical").unwrap();
    TrialOptions::standard(seed, CameraConfig::thesis(&c.intrinsics))
}

/// Samples the emulated devices every 2 ms on its own thread, from its start until
/// [`StopProbe::finish`]: whether the robot was at rest (both joystick lines at the centre tap,
/// no Galil axis in motion) at each instant.
struct StopProbe {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Vec<(Instant, bool)>>>,
}

impl StopProbe {
    fn start(rig: &wmra::emulate::rig::Rig, hw: &HwConfig) -> StopProbe {
        let (lj, g) = (rig.labjack().state(), rig.galil().state());
        let tdacs = [
            usize::from(hw.labjack.turn_tdac),
            usize::from(hw.labjack.speed_tdac),
        ];
        let centre = usize::from(hw.labjack.centre_tap_ain);
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut samples = Vec::new();
                while !stop.load(Ordering::Relaxed) {
                    let idle = {
                        let s = lj.lock().unwrap();
                        tdacs
                            .iter()
                            .all(|&t| (s.tdac_v[t] - s.ain_v[centre]).abs() < 1e-3)
                    };
                    let still = {
                        let mut g = g.lock().unwrap();
                        g.advance_to(Instant::now());
                        g.speed_counts_s.iter().all(|v| *v == 0.0)
                    };
                    samples.push((Instant::now(), idle && still));
                    std::thread::sleep(Duration::from_millis(2));
                }
                samples
            })
        };
        StopProbe {
            stop,
            thread: Some(thread),
        }
    }

    /// Stops sampling; from `fault`, how long until the robot was at rest for good (every
    /// later sample at rest), or `None` if it never was.
    fn finish(mut self, fault: Instant) -> Option<Duration> {
        self.stop.store(true, Ordering::Relaxed);
        let samples = self.thread.take().unwrap().join().unwrap();
        let moving_after = samples.iter().rposition(|(_, rest)| !rest);
        let rest_from = match moving_after {
            None => samples.first()?.0,
            Some(i) => samples.get(i + 1)?.0,
        };
        Some(rest_from.saturating_duration_since(fault))
    }
}

/// Runs a HIL trial and calls `inject(plant)` once, 1 s into the approach, while a
/// [`StopProbe`] samples the devices; returns the outcome and the measured time from the
/// injection to the robot at rest for good.
fn trial_with_fault(inject: impl Fn(&HilPlant)) -> (TrialOutcome, Duration) {
    let m = model();
    let hw = config(&m);
    let dir = hil_path().parent().unwrap().to_path_buf();
    let opts = options(&m, 1);
    let (mut plant, setup) = start_hil(&m, &hw, &dir, &opts).expect("start");
    let probe = StopProbe::start(plant.rig(), &hw);
    let mut injected: Option<Instant> = None;
    let mut approach_t: Option<f64> = None;
    let outcome = drive_observed(&m, &mut plant, setup, &opts, |plant, phase, t| {
        if *phase == Phase::Approach {
            let since = *approach_t.get_or_insert(t);
            if injected.is_none() && t - since > 1.0 {
                inject(plant);
                injected = Some(Instant::now());
            }
        }
    });
    // Go on sampling a while after the trial ended: the robot must stay at rest.
    std::thread::sleep(Duration::from_millis(300));
    let Some(at) = injected else {
        let r = &outcome.report;
        panic!(
            "the trial ended before the fault: {:?} {} {:?}",
            r.cause, r.detail, r.phases
        );
    };
    let stopped = probe.finish(at).expect("the robot came to rest");
    println!(
        "{}: fault -> chair idle and every axis at rest in {stopped:?}",
        outcome.report.detail
    );
    (outcome, stopped)
}

/// The measured stop is within the configuration's `stop_within_s` (plus `detect_s`, the time
/// the fault takes to become one, e.g. a camera's stall timeout).
fn assert_stopped_within(stopped: Duration, hw: &HwConfig, detect_s: f64) {
    let limit = hw.control.stop_within_s + detect_s;
    assert!(
        stopped.as_secs_f64() <= limit,
        "at rest {stopped:?} after the fault; limit {limit} s"
    );
}

/// What the emulated devices show at one instant.
#[derive(Debug)]
struct HilPlantProbe {
    /// The joystick lines the chair's controller reads (V), turn then speed.
    tdac_v: [f64; 2],
    /// The centre tap (V).
    centre_v: f64,
    /// The profiled speed of axes A-H (counts/s): 0 at rest.
    speeds: [f64; 8],
}

impl HilPlantProbe {
    fn read_rig(rig: &wmra::emulate::rig::Rig, hw: &HwConfig) -> HilPlantProbe {
        let lj = rig.labjack().state();
        let lj = lj.lock().unwrap();
        let g = rig.galil().state();
        let mut g = g.lock().unwrap();
        g.advance_to(Instant::now());
        HilPlantProbe {
            tdac_v: [
                lj.tdac_v[usize::from(hw.labjack.turn_tdac)],
                lj.tdac_v[usize::from(hw.labjack.speed_tdac)],
            ],
            centre_v: lj.ain_v[usize::from(hw.labjack.centre_tap_ain)],
            speeds: g.speed_counts_s,
        }
    }

    fn assert_stopped(&self) {
        for v in self.tdac_v {
            assert!(
                (v - self.centre_v).abs() < 1e-3,
                "chair not at idle: {self:?}"
            );
        }
        assert!(
            self.speeds.iter().all(|v| *v == 0.0),
            "axes still moving: {self:?}"
        );
    }
}

fn assert_halted_with(outcome: &TrialOutcome, device: &str) {
    let r = &outcome.report;
    assert!(!r.success);
    assert_eq!(r.cause, Some(FailureCause::Fault), "{r:?}");
    assert!(
        r.detail.contains(device),
        "cause names {device}: {}",
        r.detail
    );
    assert_eq!(
        r.phases.last().map(|p| p.phase.as_str()),
        Some("halted"),
        "{:?}",
        r.phases
    );
}

/// The phases a trial went through, by name.
fn phase_names(outcome: &TrialOutcome) -> Vec<&str> {
    outcome
        .report
        .phases
        .iter()
        .map(|p| p.phase.as_str())
        .collect()
}

/// The same scripted operator through the same control loop (`control::session::Session`),
/// once against the simulator and once through the hardware backend and the emulators, goes
/// through the same phases and succeeds. One attempt: the real-time loop is not deterministic,
/// but a trial that only succeeds on a retry is a failure to look at, not to hide.
#[test]
fn a_trial_through_the_hardware_path_succeeds_with_the_phases_of_the_simulated_trial() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let m = model();
    let hw = config(&m);
    let dir = hil_path().parent().unwrap().to_path_buf();
    let scene = dir.join(&hw.emulator.as_ref().unwrap().scene);
    let base = Scenario::load(&scene).unwrap();
    let seed = 1;
    let sim = run_trial(&m, &base, scene.parent().unwrap(), &options(&m, seed))
        .expect("simulated trial runs");
    assert!(sim.report.success, "simulated: {:?}", sim.report);
    let outcome = run_hil_trial(&m, &hw, &dir, &options(&m, seed)).expect("trial runs");
    let r = &outcome.report;
    println!(
        "seed {seed}: success {} {:?} {}; phases {:?}, simulated {:?}",
        r.success,
        r.cause,
        r.detail,
        phase_names(&outcome),
        phase_names(&sim)
    );
    assert!(r.success, "{:?}: {} ({:?})", r.cause, r.detail, r.phases);
    assert_eq!(phase_names(&outcome), phase_names(&sim));
    assert_eq!(r.selections, sim.report.selections);
}

#[test]
fn killing_the_labjack_mid_approach_idles_the_chair_and_stops_every_axis() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (outcome, stopped) = trial_with_fault(|p| p.rig().labjack().kill());
    assert_halted_with(&outcome, "labjack");
    assert_stopped_within(stopped, &config(&model()), 0.0);
}

#[test]
fn a_malformed_modbus_reply_stops_the_robot() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (outcome, stopped) =
        trial_with_fault(|p| p.rig().labjack().set_fault(LabJackFault::MalformedReplies));
    assert_halted_with(&outcome, "labjack");
    assert_stopped_within(stopped, &config(&model()), 0.0);
}

#[test]
fn a_galil_rejection_stops_the_robot_with_the_controllers_error_text() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (outcome, stopped) = trial_with_fault(|p| {
        p.rig()
            .galil()
            .inject_rejection(21, "Begin not valid while running")
    });
    assert_halted_with(&outcome, "galil");
    assert!(outcome
        .report
        .detail
        .contains("Begin not valid while running"));
    assert_stopped_within(stopped, &config(&model()), 0.0);
}

#[test]
fn a_stalled_camera_stream_stops_the_robot() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (outcome, stopped) = trial_with_fault(|p| p.rig().camera().set_stalled(true));
    assert_halted_with(&outcome, "camera");
    assert!(
        outcome.report.detail.contains("no frame"),
        "{}",
        outcome.report.detail
    );
    let hw = config(&model());
    assert_stopped_within(stopped, &hw, hw.camera.stall_timeout_s);
}

fn hil_text_without(line_start: &str) -> String {
    std::fs::read_to_string(hil_path())
        .unwrap()
        .lines()
        .filter(|l| !l.trim_start().starts_with(line_start))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_config_missing_an_ir_channel_is_refused_naming_the_field() {
    let m = model();
    let text = hil_text_without("ir_gripper");
    let err = HwConfig::parse(Path::new("hw.toml"), &text, &m).unwrap_err();
    assert!(matches!(err, HwConfigError::Invalid { .. }), "{err}");
    assert!(
        err.to_string().contains("labjack.ir_ain.ir_gripper"),
        "{err}"
    );
}

#[test]
fn a_config_without_a_joystick_calibration_is_refused() {
    let m = model();
    let text = std::fs::read_to_string(hil_path()).unwrap();
    let cut = text.replace("[joystick]", "[joystick_unused]");
    let err = HwConfig::parse(Path::new("hw.toml"), &cut, &m).unwrap_err();
    assert!(err.to_string().contains("hw.toml"), "{err}");
    assert!(err.to_string().contains("joystick"), "{err}");
}

#[test]
fn an_offset_beyond_one_volt_in_the_calibration_is_refused() {
    let m = model();
    let text = std::fs::read_to_string(hil_path())
        .unwrap()
        .replace("max_offset_v = 1.0", "max_offset_v = 1.5");
    let err = HwConfig::parse(Path::new("hw.toml"), &text, &m).unwrap_err();
    assert!(err.to_string().contains("joystick.max_offset_v"), "{err}");
    assert!(err.to_string().contains("1.5"), "{err}");
}

/// The LabJack T7 reads quadrature only on the DIO pairs 0/1, 2/3 and 6/7 (LabJack T-series
/// datasheet 13.2.11); the shipped plan once put the right wheel on DIO4/5, which enabling
/// fails on the device.
#[test]
fn a_right_wheel_encoder_on_dio4_is_refused_naming_the_field_and_the_t7_pairs() {
    let m = model();
    for file in [
        hil_path(),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml"),
    ] {
        let text = std::fs::read_to_string(&file).unwrap();
        let shipped = HwConfig::parse(&file, &text, &m).unwrap();
        assert_eq!(shipped.wheels.right_dio, 6, "{}", file.display());
        let moved = text.replace("right_dio = 6", "right_dio = 4");
        let err = HwConfig::parse(Path::new("hw.toml"), &moved, &m).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("hw.toml: wheels.right_dio: DIO4"), "{msg}");
        assert!(msg.contains("0/1, 2/3 and 6/7"), "{msg}");
    }
}

#[test]
fn an_encoder_on_the_ljtick_dac_pins_or_on_the_other_wheels_pair_is_refused() {
    let m = model();
    let text = std::fs::read_to_string(hil_path()).unwrap();
    let on_tick = text.replace("left_dio = 2", "left_dio = 0");
    let err = HwConfig::parse(Path::new("hw.toml"), &on_tick, &m).unwrap_err();
    assert!(err.to_string().contains("wheels.left_dio"), "{err}");
    assert!(err.to_string().contains("LJTick-DAC"), "{err}");
    let shared = text.replace("right_dio = 6", "right_dio = 2");
    let err = HwConfig::parse(Path::new("hw.toml"), &shared, &m).unwrap_err();
    assert!(err.to_string().contains("wheels.right_dio"), "{err}");
    assert!(err.to_string().contains("left wheel"), "{err}");
}

/// A T4 has no FIO0-FIO3 (no LJTick-DAC block there, no DIO0-3 quadrature) and reads AIN4-11
/// only over 0-2.5 V, where the Sharp sensors reach about 3.1 V: the plan cannot work on it.
#[test]
fn a_t4_is_refused_naming_the_file_the_field_and_the_value() {
    let m = model();
    let text = std::fs::read_to_string(hil_path())
        .unwrap()
        .replace("product = \"T7\"", "product = \"T4\"");
    let err = HwConfig::parse(Path::new("hw.toml"), &text, &m).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("hw.toml: labjack.ir_ain."), "{msg}");
    assert!(msg.contains("AIN4 reads 0..2.5 V on a T4"), "{msg}");
    let unknown = text.replace("product = \"T4\"", "product = \"U6\"");
    let err = HwConfig::parse(Path::new("hw.toml"), &unknown, &m).unwrap_err();
    assert!(err.to_string().contains("U6"), "{err}");
    // A file without the field is a T7, as every file written before it.
    let old = std::fs::read_to_string(hil_path())
        .unwrap()
        .replace("product = \"T7\"", "");
    let c = HwConfig::parse(Path::new("hw.toml"), &old, &m).unwrap();
    assert_eq!(c.labjack.product, wmra::backend::hw::LabJackModel::T7);
}

/// The configuration says T7; a T4 answering at the address is refused before anything moves.
#[test]
fn a_t4_answering_for_a_t7_plan_is_refused_at_connect() {
    use wmra::backend::hw::HardwareBackend;
    use wmra::emulate::labjack::LabJackEmulator;
    let m = model();
    let mut hw = config(&m);
    let emulator = LabJackEmulator::start(([127, 0, 0, 1], 0).into()).unwrap();
    emulator.state().lock().unwrap().product_id = 4.0;
    hw.labjack.address = emulator.local_addr().to_string();
    let err = HardwareBackend::connect(m, hw).err().expect("refused");
    let msg = err.to_string();
    assert!(msg.contains("T4 (PRODUCT_ID 4)"), "{msg}");
    assert!(msg.contains("labjack.product"), "{msg}");
}

/// `stop_within_s` must cover noticing the fault (a period and the slower device timeout, or
/// the watchdog less a period) and a sane Galil ramp; the LabJack failsafe's timeout follows
/// the watchdog and must exceed the period.
#[test]
fn a_stop_deadline_shorter_than_noticing_a_fault_and_stopping_is_refused() {
    let m = model();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let shipped = HwConfig::parse(&file, &text, &m).unwrap();
    assert!((shipped.fault_detect_s() - 0.07).abs() < 1e-9);
    assert!((shipped.failsafe_timeout_s() - 0.08).abs() < 1e-9);
    let slow = text.replacen("timeout_s = 0.02", "timeout_s = 0.08", 1);
    let err = HwConfig::parse(Path::new("hw.toml"), &slow, &m).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("hw.toml: control.stop_within_s: 0.1 s"),
        "{err}"
    );
    let tight = text.replace(
        "stop_within_s = 0.1 ",
        "watchdog_s = 0.1\nstop_within_s = 0.088 ",
    );
    let err = HwConfig::parse(Path::new("hw.toml"), &tight, &m).unwrap_err();
    assert!(
        err.to_string().contains("control.stop_within_s: 0.088"),
        "{err}"
    );
    assert!(err.to_string().contains("failsafe"), "{err}");
}

#[test]
fn a_camera_source_that_is_neither_a_device_nor_an_http_stream_is_refused() {
    let m = model();
    let text = std::fs::read_to_string(hil_path())
        .unwrap()
        .replace("http://127.0.0.1:8081/stream.mjpg", "rtsp://cam/live");
    let err = HwConfig::parse(Path::new("hw.toml"), &text, &m).unwrap_err();
    assert!(err.to_string().contains("camera.source"), "{err}");
    assert!(err.to_string().contains("rtsp://cam/live"), "{err}");
}

#[test]
fn a_controller_that_stops_writing_is_stopped_by_the_watchdog() {
    use wmra::backend::hw::HardwareBackend;
    use wmra::backend::{Backend, Command};
    use wmra::emulate::rig::Rig;
    use wmra::trial::hil::loopback_addrs;

    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let m = model();
    let hw = config(&m);
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml");
    let scenario = Scenario::load(&scene).unwrap();
    let rig = Rig::start(
        m.clone(),
        &scenario,
        scene.parent().unwrap(),
        &hw,
        loopback_addrs(),
    )
    .unwrap();
    let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
    let mut forward = Command::stop();
    forward.chair_v_m_s = 0.2;
    forward.arm_rates_rad_s[0] = 0.05;
    for _ in 0..4 {
        backend.read().unwrap();
        backend.write(&forward).unwrap();
    }
    let lj = rig.labjack().state();
    let speed = usize::from(hw.labjack.speed_tdac);
    let driving = lj.lock().unwrap().tdac_v[speed];
    assert!(
        (driving - hw.joystick.centre_v - 0.2).abs() < 1e-3,
        "driving: {driving} V"
    );
    // The controller hangs: no command for longer than the watchdog and the stop.
    std::thread::sleep(Duration::from_secs_f64(
        hw.watchdog_s() + hw.control.stop_within_s,
    ));
    let probe = HilPlantProbe::read_rig(&rig, &hw);
    probe.assert_stopped();
    let err = backend.read().expect_err("the backend stays stopped");
    assert!(err.to_string().contains("watchdog"), "{err}");
    assert!(
        backend.write(&forward).is_err(),
        "no motion until reconnected"
    );
}

#[test]
fn hw_check_finds_the_emulated_devices_and_names_a_missing_one() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let free = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
    };
    let (lj, g, cam) = (free(), free(), free());
    let bin = env!("CARGO_BIN_EXE_wmra");
    let mut emulator = std::process::Command::new(bin)
        .args(["emulate", "--duration-s", "30", "--config"])
        .arg(hil_path())
        .args(["--labjack", &lj.to_string(), "--galil", &g.to_string()])
        .args(["--camera", &cam.to_string()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the banner (the servers are up once it prints).
    let mut out = std::io::BufReader::new(emulator.stdout.take().unwrap());
    let mut banner = String::new();
    std::io::BufRead::read_line(&mut out, &mut banner).unwrap();
    assert!(banner.contains("emulating"), "{banner}");
    let dir = std::env::temp_dir().join(format!("wmra-hwcheck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(hil_path())
        .unwrap()
        .replace("127.0.0.1:5020", &lj.to_string())
        .replace("127.0.0.1:2323", &g.to_string())
        .replace("127.0.0.1:8081", &cam.to_string());
    let good = dir.join("hw.toml");
    std::fs::write(&good, &text).unwrap();
    let run = std::process::Command::new(bin)
        .args(["hw", "check", "--config"])
        .arg(&good)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("labjack") && stdout.contains("T7"),
        "{stdout}"
    );
    assert!(stdout.contains("DMC"), "{stdout}");
    assert!(stdout.contains("320x240"), "{stdout}");
    let _ = emulator.kill();
    let _ = emulator.wait();
    // Nothing listens on the Galil's port any more.
    let run = std::process::Command::new(bin)
        .args(["hw", "check", "--config"])
        .arg(&good)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("galil"), "{stderr}");
}

/// The keep-out monitor through the hardware path: the tool driven straight at the user's lap
/// as fast as the joints go, through `HardwareBackend` -> TCP -> the emulated Galil, is
/// stopped short of it (ground truth in the rig's world) and stays stopped. With
/// `WMRA_TEST_BARE_LIMITER=1` the robot is driven behind the Limiter alone, and this fails.
#[test]
fn a_strike_at_the_lap_through_the_hardware_path_is_stopped_short_of_it() {
    use wmra::backend::hw::HardwareBackend;
    use wmra::backend::safety::{KeepOut, KeepOutConfig, SafetyStop};
    use wmra::backend::sim::scene::Scenario;
    use wmra::backend::{Backend, BackendError, Command, Limiter, LimiterConfig};
    use wmra::emulate::rig::Rig;
    use wmra::kinematics::{arm_frames, solve_wln, SrParams, Twist, UserWeights};
    use wmra::trial::hil::loopback_addrs;

    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let m = model();
    let hw = config(&m);
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml");
    let scenario = Scenario::load(&scene).unwrap();
    let rig = Rig::start(
        m.clone(),
        &scenario,
        scene.parent().unwrap(),
        &hw,
        loopback_addrs(),
    )
    .unwrap();
    let backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
    let keep_out = KeepOutConfig {
        control_period_s: hw.control.period_s,
        ..KeepOutConfig::default()
    };
    let limits = LimiterConfig {
        control_period_s: hw.control.period_s,
        ..LimiterConfig::default()
    };
    enum Robot {
        Guarded(Box<Limiter<KeepOut<HardwareBackend>>>),
        Bare(Box<Limiter<HardwareBackend>>),
    }
    impl Robot {
        fn read(&mut self) -> Result<wmra::backend::Observation, BackendError> {
            match self {
                Robot::Guarded(r) => r.read(),
                Robot::Bare(r) => r.read(),
            }
        }
        fn write(&mut self, c: &Command) -> Result<(), BackendError> {
            match self {
                Robot::Guarded(r) => r.write(c),
                Robot::Bare(r) => r.write(c),
            }
        }
    }
    let mut robot = if std::env::var_os("WMRA_TEST_BARE_LIMITER").is_some() {
        Robot::Bare(Box::new(Limiter::new(backend, limits)))
    } else {
        let guarded = Limiter::new(KeepOut::new(backend, keep_out).unwrap(), limits);
        Robot::Guarded(Box::new(guarded))
    };
    // The nearest moving link to the user (the first link is fixed 6 cm from the shins).
    let gap = || {
        rig.with_world(|w, _| {
            w.arm_user_clearances()
                .into_iter()
                .filter(|(l, _, _)| l != "arm_link_1")
                .map(|(_, _, d)| d)
                .fold(f64::INFINITY, f64::min)
        })
    };
    let lap = m.arm_base_in_chair.inverse() * nalgebra::Point3::new(0.15, 0.0, 0.375);
    let start = gap();
    let (mut nearest, mut stop) = (start, None);
    for tick in 0..300 {
        let obs = robot.read().unwrap();
        let p = arm_frames(&m.arm, &obs.arm_q_rad).tool.translation.vector;
        let dir = (lap.coords - p).normalize() * 0.1;
        let twist = Twist::new(dir.x, dir.y, dir.z, 0.0, 0.0, 0.0);
        let s = solve_wln(
            &m,
            &obs.arm_q_rad,
            &twist,
            &UserWeights::arm_only(),
            &SrParams::default(),
        );
        let fastest = (0..7).fold(0.0f64, |a, i| a.max(s.rates[i].abs()));
        let command = Command {
            arm_rates_rad_s: std::array::from_fn(|i| s.rates[i] / fastest * 0.2618),
            ..Command::stop()
        };
        match robot.write(&command) {
            Ok(()) => {}
            Err(BackendError::Safety(e)) => {
                stop.get_or_insert((e, tick));
            }
            Err(e) => panic!("{e}"),
        }
        nearest = nearest.min(gap());
        let contacts = rig.with_world(|w, _| w.arm_user_contacts());
        assert!(
            contacts.is_empty(),
            "hit the user at tick {tick}: {contacts:?}"
        );
        if stop.as_ref().is_some_and(|(_, at)| tick >= at + 20) {
            break;
        }
    }
    // Let the Galil's last jog settle, then look again.
    std::thread::sleep(Duration::from_millis(200));
    let rest = gap();
    println!(
        "HIL lap strike: clearance {start:.4} m at the start, {nearest:.4} m nearest, {rest:.4} m \
         at rest; stop {stop:?}"
    );
    assert!(
        matches!(stop, Some((SafetyStop::KeepOut { .. }, _))),
        "{stop:?}"
    );
    assert!(nearest.min(rest) >= 0.01, "{nearest} {rest}");
    let probe = HilPlantProbe::read_rig(&rig, &hw);
    assert!(
        probe.speeds.iter().all(|v| *v == 0.0),
        "axes still moving: {probe:?}"
    );
}

// ---- The on-device failsafe: generated from the config, loaded and proved at connect, run by
// ---- the emulated T7's own Lua interpreter.

mod failsafe {
    use super::*;
    use wmra::backend::hw::failsafe::{self, FailsafeError, FailsafeScript};
    use wmra::backend::hw::labjack::LabJack;
    use wmra::backend::hw::t7_map::{LUA_RUN, LUA_RUN_DEFAULT};
    use wmra::backend::hw::HardwareBackend;
    use wmra::backend::{Backend, Command};
    use wmra::emulate::labjack::{LabJackEmulator, RecordedRequest, T7State};
    use wmra::emulate::rig::Rig;
    use wmra::trial::hil::loopback_addrs;

    pub(super) fn kitchen_rig(m: &RobotModel, hw: &HwConfig) -> Rig {
        let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml");
        let scenario = Scenario::load(&scene).unwrap();
        Rig::start(
            m.clone(),
            &scenario,
            scene.parent().unwrap(),
            hw,
            loopback_addrs(),
        )
        .unwrap()
    }

    fn client(addr: std::net::SocketAddr) -> LabJack {
        LabJack::connect(addr, Duration::from_millis(500)).unwrap()
    }

    /// Samples `probe` every 2 ms until it holds or `limit` passes; the time it took.
    fn time_until(limit: Duration, mut probe: impl FnMut() -> bool) -> Option<Duration> {
        let start = Instant::now();
        while start.elapsed() < limit {
            if probe() {
                return Some(start.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }

    /// A bare T7 (no script) gets this configuration's failsafe at connect; with the link
    /// cut mid-drive, the script alone (the host can no longer write) idles the chair within
    /// `stop_within_s`, measured by sampling the emulated TDACs.
    #[test]
    fn connect_loads_the_failsafe_and_it_alone_idles_the_chair_when_the_link_is_cut() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = kitchen_rig(&m, &hw);
        let lj = rig.labjack().state();
        assert_eq!(lj.lock().unwrap().lua.run, 0, "the emulated T7 starts bare");
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        let script = FailsafeScript::generate(&rig.config_for(&hw));
        {
            let s = lj.lock().unwrap();
            assert_eq!(s.lua.run, 1);
            assert_eq!(s.user_ram_u32[1], script.version);
        }
        assert!(rig.labjack().lua_running());
        let mut forward = Command::stop();
        forward.chair_v_m_s = 0.2;
        for _ in 0..4 {
            backend.read().unwrap();
            backend.write(&forward).unwrap();
        }
        let speed = usize::from(hw.labjack.speed_tdac);
        let centre = hw.joystick.centre_v;
        assert!((lj.lock().unwrap().tdac_v[speed] - centre - 0.2).abs() < 1e-3);
        let cut = Instant::now();
        rig.labjack().kill();
        let idle = time_until(Duration::from_secs(1), || {
            let s = lj.lock().unwrap();
            s.tdac_v.iter().all(|v| (v - centre).abs() < 1e-3)
        })
        .map(|_| cut.elapsed())
        .expect("the failsafe idled the chair");
        println!("link cut -> both TDACs at the centre tap: {idle:?}");
        assert!(
            idle.as_secs_f64() <= hw.control.stop_within_s,
            "idle after {idle:?}, stop_within_s {}",
            hw.control.stop_within_s
        );
        // The host finds out at its next request and refuses to go on.
        let err = backend.read().and_then(|_| backend.write(&forward));
        assert!(err.is_err());
    }

    /// Loads `source` as if it were a failsafe reporting `version`, through the LUA_* registers.
    fn load(addr: std::net::SocketAddr, source: &str, version: u32) -> Result<(), FailsafeError> {
        let impostor = FailsafeScript {
            source: source.to_owned(),
            version,
        };
        failsafe::ensure_running(&mut client(addr), &impostor, false).map(|_| ())
    }

    #[test]
    fn another_script_running_is_stopped_and_replaced_by_this_configurations_failsafe() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = kitchen_rig(&m, &hw);
        let addr = rig.labjack().local_addr();
        load(
            addr,
            "MB.W(46102, 1, 77) while true do LJ.CheckInterval(0) end",
            77,
        )
        .unwrap();
        assert_eq!(rig.labjack().state().lock().unwrap().user_ram_u32[1], 77);
        let _backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        let expected = FailsafeScript::generate(&rig.config_for(&hw)).version;
        assert_eq!(
            rig.labjack().state().lock().unwrap().user_ram_u32[1],
            expected
        );
    }

    /// A script that reports the right version but does not idle the lines (edited on the
    /// device, say) fails the proof: the backend refuses to start and leaves the chair idle.
    #[test]
    fn a_failsafe_that_does_not_idle_the_lines_fails_the_proof_and_the_start_is_refused() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = kitchen_rig(&m, &hw);
        let version = FailsafeScript::generate(&rig.config_for(&hw)).version;
        let impostor = format!("MB.W(46102, 1, {version}) while true do LJ.CheckInterval(0) end");
        load(rig.labjack().local_addr(), &impostor, version).unwrap();
        let err = HardwareBackend::connect(m.clone(), rig.config_for(&hw))
            .err()
            .expect("refused");
        let msg = err.to_string();
        assert!(msg.contains("failsafe proof failed"), "{msg}");
        assert!(msg.contains("without a heartbeat"), "{msg}");
        let s = rig.labjack().state().lock().unwrap().clone();
        let centre = s.ain_v[usize::from(hw.labjack.centre_tap_ain)];
        assert!(s.tdac_v.iter().all(|v| (v - centre).abs() < 1e-3), "{s:?}");
    }

    #[test]
    fn a_script_that_does_not_compile_is_reported_as_not_started() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let emulator = LabJackEmulator::start(([127, 0, 0, 1], 0).into()).unwrap();
        let err = load(emulator.local_addr(), "this is not Lua", 5).unwrap_err();
        assert!(
            matches!(err, FailsafeError::NotStarted { lua_run: 0, .. }),
            "{err}"
        );
    }

    /// `--install-failsafe`: saved to flash with LUA_RUN_DEFAULT = 1, it runs after a power
    /// cycle with nobody connected.
    #[test]
    fn an_installed_failsafe_runs_from_power_up() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let emulator = LabJackEmulator::start(([127, 0, 0, 1], 0).into()).unwrap();
        let script = FailsafeScript::generate(&hw);
        let mut lj = client(emulator.local_addr());
        failsafe::ensure_running(&mut lj, &script, true).unwrap();
        assert_eq!(lj.read_u32(LUA_RUN_DEFAULT).unwrap(), 1);
        let saved: T7State = emulator.state().lock().unwrap().clone();
        drop(lj);
        drop(emulator);
        let rebooted = LabJackEmulator::start_with(([127, 0, 0, 1], 0).into(), saved).unwrap();
        let version = rebooted.state();
        time_until(Duration::from_secs(2), || {
            version.lock().unwrap().user_ram_u32[1] == script.version
        })
        .expect("the saved failsafe started at power-up");
        assert_eq!(client(rebooted.local_addr()).read_u32(LUA_RUN).unwrap(), 1);
    }

    /// Runs the configuration's failsafe on a bare emulated T7 with the centre tap at
    /// `centre_tap_v` and both lines driven at 7 V, no heartbeat: the volts it idles them to.
    fn idle_with_centre_tap_at(centre_tap_v: f64) -> [f64; 2] {
        let m = model();
        let hw = config(&m);
        let emulator = LabJackEmulator::start(([127, 0, 0, 1], 0).into()).unwrap();
        let state = emulator.state();
        {
            let mut s = state.lock().unwrap();
            s.ain_v[usize::from(hw.labjack.centre_tap_ain)] = centre_tap_v;
            s.tdac_v = [7.0, 7.0];
        }
        let script = FailsafeScript::generate(&hw);
        failsafe::ensure_running(&mut client(emulator.local_addr()), &script, false).unwrap();
        time_until(Duration::from_secs(1), || {
            state.lock().unwrap().tdac_v.iter().all(|v| *v != 7.0)
        })
        .expect("the failsafe idled the lines");
        std::thread::sleep(Duration::from_millis(30));
        let idle = state.lock().unwrap().tdac_v;
        idle
    }

    /// An open centre-tap wire must not become an offset: the failsafe idles to the centre tap
    /// only within `centre_tolerance_v` of the calibrated centre, else to the calibration.
    #[test]
    fn the_failsafe_idles_to_the_centre_tap_within_tolerance_else_to_the_calibrated_centre() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let near = hw.joystick.centre_v + 0.2;
        let idle = idle_with_centre_tap_at(near);
        assert!(idle.iter().all(|v| (v - near).abs() < 1e-5), "{idle:?}");
        let idle = idle_with_centre_tap_at(0.3);
        assert!(
            idle.iter().all(|v| (v - hw.joystick.centre_v).abs() < 1e-5),
            "open centre tap: idled to {idle:?}"
        );
    }

    /// Counts heartbeats from `first` every 20 ms for 0.6 s (with the lines at 7 V) against the
    /// failsafe on an emulated T7; true if it idled the lines although the counter kept
    /// counting.
    fn trips_counting_from(first: u32, next: fn(u32) -> u32) -> bool {
        let m = model();
        let hw = config(&m);
        let emulator = LabJackEmulator::start(([127, 0, 0, 1], 0).into()).unwrap();
        let state = emulator.state();
        let script = FailsafeScript::generate(&hw);
        let mut lj = client(emulator.local_addr());
        failsafe::ensure_running(&mut lj, &script, false).unwrap();
        let mut hb = first;
        lj.write_user_ram_u32(0, hb).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        state.lock().unwrap().tdac_v = [7.0, 7.0];
        let start = Instant::now();
        let mut tripped = false;
        while start.elapsed() < Duration::from_millis(600) {
            hb = next(hb);
            lj.write_user_ram_u32(0, hb).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            tripped |= state.lock().unwrap().tdac_v != [7.0, 7.0];
        }
        tripped
    }

    /// T7 Lua numbers are 32-bit floats: a heartbeat counted past 2^24 (2^28 here, ~155 days
    /// at 20 Hz) stops changing by 1 and the failsafe trips although the host is alive. The
    /// emulated interpreter shows it; the host's heartbeat wraps below 2^16 and never does.
    #[test]
    fn a_heartbeat_past_2_24_trips_the_32_bit_failsafe_and_the_wrapped_one_does_not() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        assert!(trips_counting_from(1 << 28, |h| h.wrapping_add(1)));
        assert!(!trips_counting_from(65_500, failsafe::next_heartbeat));
    }

    /// The write requests (Modbus function 16) of one stop command sent after connect and a
    /// read, in order, with the configuration.
    fn writes_of_a_command_after_connect() -> (HwConfig, Vec<RecordedRequest>) {
        let m = model();
        let hw = config(&m);
        let rig = kitchen_rig(&m, &hw);
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        backend.read().unwrap();
        rig.labjack().requests(true);
        backend.write(&Command::stop()).unwrap();
        let writes = rig
            .labjack()
            .requests(false)
            .into_iter()
            .filter(|r| r.function == 16)
            .collect();
        (hw, writes)
    }

    /// Every joystick update writes each LJTick-DAC channel in its own request (the LJTick-DAC
    /// updates one DAC channel per low-level communication), the speed line first.
    #[test]
    fn each_tdac_is_written_in_its_own_request_speed_line_first() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let (hw, writes) = writes_of_a_command_after_connect();
        let tdac_writes: Vec<(u16, u16)> = writes
            .iter()
            .filter(|r| (30000..30004).contains(&r.address))
            .map(|r| (r.address, r.count))
            .collect();
        let speed = 30000 + 2 * hw.labjack.speed_tdac;
        let turn = 30000 + 2 * hw.labjack.turn_tdac;
        assert_eq!(tdac_writes, [(speed, 2), (turn, 2)]);
    }

    /// The heartbeat is written before the lines in every command. After connect the
    /// failsafe's proof leaves the heartbeat silent on purpose, and while it is silent the
    /// script idles the lines every 10 ms: lines written before the heartbeat were idled again
    /// before it came, and the first command after connect read 6 V instead of 7 V in CI.
    #[test]
    fn the_heartbeat_comes_before_the_lines_so_the_first_command_after_connect_is_not_idled() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let (_, writes) = writes_of_a_command_after_connect();
        let heartbeat = wmra::backend::hw::t7_map::USER_RAM0_U32 + 2 * failsafe::HEARTBEAT_SLOT;
        let writes: Vec<u16> = writes.iter().map(|r| r.address).collect();
        let beat = writes.iter().position(|&a| a == heartbeat);
        let first_line = writes.iter().position(|a| (30000..30004).contains(a));
        assert!(
            beat.is_some() && beat < first_line,
            "writes in order: {writes:?} (heartbeat at {heartbeat})"
        );
    }
}

// ---- The backend's own refusals and stops, each through the emulated devices.

mod refusals {
    use super::*;
    use wmra::backend::hw::HardwareBackend;
    use wmra::backend::{Backend, Command};

    fn at_rest(rig: &wmra::emulate::rig::Rig, hw: &HwConfig, idle_v: f64) -> Result<(), String> {
        let probe = HilPlantProbe::read_rig(rig, hw);
        if probe.tdac_v.iter().any(|v| (v - idle_v).abs() > 1e-3) {
            return Err(format!("chair not at {idle_v} V: {probe:?}"));
        }
        if probe.speeds.iter().any(|v| *v != 0.0) {
            return Err(format!("axes moving: {probe:?}"));
        }
        Ok(())
    }

    fn wait_at_rest(rig: &wmra::emulate::rig::Rig, hw: &HwConfig, idle_v: f64) {
        let start = Instant::now();
        while let Err(e) = at_rest(rig, hw, idle_v) {
            assert!(
                start.elapsed().as_secs_f64() < hw.control.stop_within_s,
                "not at rest within stop_within_s: {e}"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn driving() -> Command {
        let mut c = Command::stop();
        c.chair_v_m_s = 0.2;
        c.arm_rates_rad_s[0] = 0.05;
        c
    }

    /// A read that comes later than the deadline by more than the watchdog less a period (the
    /// watchdog itself only arms at the first write) stops the robot and names the lateness.
    #[test]
    fn a_missed_deadline_stops_the_robot_and_it_stays_stopped() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = failsafe::kitchen_rig(&m, &hw);
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        backend.read().unwrap();
        std::thread::sleep(Duration::from_secs_f64(hw.watchdog_s() + 0.1));
        let err = backend.read().expect_err("late");
        assert!(err.to_string().contains("missed its deadline"), "{err}");
        wait_at_rest(&rig, &hw, hw.joystick.centre_v);
        assert!(
            backend.write(&driving()).is_err(),
            "no motion until reconnected"
        );
    }

    /// An open centre-tap wire (0.3 V) mid-drive is a fault naming the channel, and the chair
    /// idles at the last good centre tap, not at the broken one.
    #[test]
    fn a_centre_tap_off_its_calibration_stops_the_robot_at_the_last_good_centre() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = failsafe::kitchen_rig(&m, &hw);
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        for _ in 0..3 {
            backend.read().unwrap();
            backend.write(&driving()).unwrap();
        }
        rig.set_centre_tap_v(Some(0.3));
        std::thread::sleep(Duration::from_millis(60));
        let err = backend.read().expect_err("centre tap fault");
        let msg = err.to_string();
        assert!(msg.contains("centre tap AIN0 reads 0.300 V"), "{msg}");
        wait_at_rest(&rig, &hw, hw.joystick.centre_v);
    }

    /// The joystick offset never exceeds `max_offset_v` (at most 1 V): 1.5 m/s at 1 V per m/s,
    /// bypassing the Limiter that would clamp it, is sent as exactly the 1 V offset; an offset
    /// that is not a number is refused before anything is sent, and the robot is stopped.
    #[test]
    fn a_joystick_offset_is_held_to_one_volt_and_a_nan_one_is_refused_unsent() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = failsafe::kitchen_rig(&m, &hw);
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        let speed = usize::from(hw.labjack.speed_tdac);
        let mut fast = driving();
        fast.chair_v_m_s = 1.5;
        backend.read().unwrap();
        backend.write(&fast).unwrap();
        let sent = rig.labjack().state().lock().unwrap().tdac_v[speed];
        let limit = hw.joystick.centre_v + hw.joystick.max_offset_v;
        assert!((sent - limit).abs() < 1e-5, "{sent} V, limit {limit} V");
        let mut broken = driving();
        broken.chair_v_m_s = f64::NAN;
        backend.read().unwrap();
        rig.labjack().requests(true);
        let err = backend.write(&broken).expect_err("refused");
        assert!(
            err.to_string().contains("refused a speed offset of NaN"),
            "{err}"
        );
        // Nothing but the stop was sent: both lines to the centre tap.
        let sent = rig.labjack().state().lock().unwrap().tdac_v;
        assert!(sent.iter().all(|v| v.is_finite()), "{sent:?}");
        wait_at_rest(&rig, &hw, hw.joystick.centre_v);
    }

    /// Dropping the backend (normal exit, Ctrl-C, a panic's unwinding) idles the chair, stops
    /// every axis and turns the motors off. The arm joints run at their rate limit, so they
    /// decelerate for the ramps' 0.15 s after `ST`: the emulated Galil refuses `MO` meanwhile,
    /// and the backend must wait for them to be at rest.
    #[test]
    fn dropping_the_backend_idles_the_chair_stops_the_axes_and_turns_the_motors_off() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let m = model();
        let hw = config(&m);
        let rig = failsafe::kitchen_rig(&m, &hw);
        let mut backend = HardwareBackend::connect(m.clone(), rig.config_for(&hw)).unwrap();
        let mut fast = driving();
        for (i, j) in m.arm.joints.iter().enumerate() {
            fast.arm_rates_rad_s[i] = j.limits.velocity * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        for _ in 0..3 {
            backend.read().unwrap();
            backend.write(&fast).unwrap();
        }
        assert!(rig.galil().state().lock().unwrap().jogging[0]);
        drop(backend);
        at_rest(&rig, &hw, hw.joystick.centre_v).unwrap();
        assert_eq!(rig.galil().state().lock().unwrap().servo_on, [false; 8]);
    }
}

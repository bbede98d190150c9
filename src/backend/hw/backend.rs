//! `HardwareBackend`: the real WMRA behind the `Backend` trait — the LabJack (joystick
//! emulation, IR sensors, wheel encoders), the Galil arm controller and the webcam.
//!
//! Safety, beyond the `Limiter` that always wraps it: a device error or a missed deadline stops
//! everything (chair at the idle reference, every axis `ST`) before the error is reported; a
//! watchdog thread does the same when the controller stops writing; when the whole host is
//! gone, the LabJack's Lua failsafe idles the chair and the Galil's DMC failsafe stops the
//! arm ([`super::failsafe`], [`super::galil_failsafe`]); dropping the backend (on
//! exit, Ctrl-C handled by the caller, or a panic's unwinding) stops it and turns the motors off;
//! a joystick offset outside 0..`max_offset_v` (at most 1 V) is never sent. After a fault the
//! backend refuses to move until it is reconnected explicitly (a new `HardwareBackend`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::config::HwConfig;
use super::failsafe::{self, FailsafeScript, HEARTBEAT_SLOT};
use super::galil::Galil;
use super::galil_failsafe::{self, GalilFailsafe};
use super::labjack::{LabJack, LabJackError};
use super::webcam::{Webcam, WebcamSettings};
use crate::backend::joystick::JoystickVolts;
use crate::backend::{Backend, BackendError, Command, GripperCommand, Observation};
use crate::model::{RobotModel, ARM_DOF};

/// The gripper's Galil axis (H) index.
const GRIPPER_AXIS: usize = 7;
/// How often the watchdog thread checks the controller's last write.
const WATCHDOG_POLL: Duration = Duration::from_millis(5);

fn device(device: &str, message: impl std::fmt::Display) -> BackendError {
    BackendError::Device {
        device: device.into(),
        message: message.to_string(),
    }
}

/// The two TCP devices, shared with the watchdog thread.
struct Devices {
    labjack: LabJack,
    galil: Galil,
    /// TDAC outputs at idle: the centre-tap reference on both lines.
    idle: TdacOutputs,
}

/// What to write to the LJTick-DAC: (TDAC channel, V) per joystick line, speed first. Each
/// is its own request (the LJTick-DAC updates one channel per communication), and the speed
/// line goes first so that a link lost between the two leaves the chair turning, not driving.
type TdacOutputs = [(u16, f64); 2];

/// Writes `outputs` in order, one TDAC per request.
fn write_tdacs(labjack: &mut LabJack, outputs: &TdacOutputs) -> Result<(), LabJackError> {
    for &(tdac, volts) in outputs {
        labjack.write_tdac(tdac, volts)?;
    }
    Ok(())
}

impl Devices {
    /// Puts the chair at the idle reference and stops every axis; returns what failed.
    fn stop_all(&mut self) -> Vec<String> {
        let mut failures = Vec::new();
        if let Err(e) = write_tdacs(&mut self.labjack, &self.idle) {
            failures.push(format!("labjack idle: {e}"));
        }
        if let Err(e) = self.galil.stop() {
            failures.push(format!("galil ST: {e}"));
            if let Err(e) = self.galil.abort() {
                failures.push(format!("galil AB 1: {e}"));
            }
        }
        failures
    }
}

/// State the watchdog thread shares with the backend.
struct WatchState {
    /// When the controller last wrote a command (None before the first).
    last_write: Mutex<Option<Instant>>,
    /// Set when the watchdog stopped the robot.
    tripped: Mutex<Option<String>>,
    stop: AtomicBool,
}

/// The real robot.
pub struct HardwareBackend {
    model: RobotModel,
    config: HwConfig,
    devices: Arc<Mutex<Devices>>,
    camera: Webcam,
    watch: Arc<WatchState>,
    watchdog: Option<JoinHandle<()>>,
    start: Instant,
    /// When the next read is due.
    deadline: Instant,
    /// The AIN channels read each cycle: the centre tap, then the IR sensors in
    /// `model.sensors.ir` order.
    ain_channels: Vec<u16>,
    /// The centre-tap reference measured at the latest read (V).
    centre_v: f64,
    /// The first fault; while set, nothing moves.
    fault: Option<BackendError>,
    heartbeat: u32,
    timing: LoopTiming,
}

/// How well the control loop kept its period on this backend (wall clock).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopTiming {
    /// Commands written.
    pub cycles: u64,
    /// Longest time between two writes (s).
    pub max_gap_s: f64,
    /// Sum of the times between writes (s), for the mean.
    pub total_gap_s: f64,
    /// When the latest command was written.
    last: Option<Instant>,
}

impl LoopTiming {
    fn record(&mut self, now: Instant) {
        if let Some(last) = self.last {
            let gap = (now - last).as_secs_f64();
            self.max_gap_s = self.max_gap_s.max(gap);
            self.total_gap_s += gap;
        }
        self.cycles += 1;
        self.last = Some(now);
    }

    /// Mean time between writes (s).
    pub fn mean_gap_s(&self) -> f64 {
        self.total_gap_s / (self.cycles.saturating_sub(1).max(1)) as f64
    }
}

fn lock(devices: &Mutex<Devices>) -> MutexGuard<'_, Devices> {
    devices.lock().unwrap_or_else(|e| e.into_inner())
}

impl HardwareBackend {
    /// Connects to every device of `config`, checks them, puts the chair at idle, makes sure
    /// the LabJack runs this configuration's failsafe script and proves it works
    /// ([`failsafe`]), enables the wheel encoders and turns the arm's servos on. Every step is
    /// bounded by its timeout; anything that fails refuses the start.
    pub fn connect(model: RobotModel, config: HwConfig) -> Result<HardwareBackend, BackendError> {
        HardwareBackend::connect_with(model, config, false)
    }

    /// [`connect`](Self::connect), also saving the failsafe script to the LabJack's flash as
    /// its power-up script when `install_failsafe` (`wmra run --install-failsafe`).
    pub fn connect_with(
        model: RobotModel,
        config: HwConfig,
        install_failsafe: bool,
    ) -> Result<HardwareBackend, BackendError> {
        let lj_addr = config
            .labjack_addr()
            .map_err(|e| device("labjack", e.to_string()))?;
        let g_addr = config
            .galil_addr()
            .map_err(|e| device("galil", e.to_string()))?;
        let mut labjack = LabJack::connect(lj_addr, secs(config.labjack.timeout_s))
            .map_err(|e| device("labjack", e))?;
        let found = labjack.info().model;
        if found != config.labjack.product {
            return Err(device(
                "labjack",
                format!(
                    "the device at {lj_addr} is a {} (PRODUCT_ID {}), but labjack.product is \
                     {:?}: its pin plan was checked for that product",
                    found.pins().name,
                    labjack.info().product_id,
                    config.labjack.product.pins().name
                ),
            ));
        }
        let lj = &config.labjack;
        let centre = labjack
            .read_ain(&[lj.centre_tap_ain])
            .map_err(|e| device("labjack", e))?[0];
        check_centre(&config, centre)?;
        let idle = idle_tdac(&config, centre);
        write_tdacs(&mut labjack, &idle).map_err(|e| device("labjack", e))?;
        let script = FailsafeScript::generate(&config);
        failsafe::ensure_running(&mut labjack, &script, install_failsafe)
            .map_err(|e| device("labjack", e))?;
        let heartbeat = labjack
            .read_u32(super::t7_map::USER_RAM0_U32 + 2 * HEARTBEAT_SLOT)
            .map_err(|e| device("labjack", e))?;
        let heartbeat = failsafe::prove(&mut labjack, &config, centre, heartbeat)
            .map_err(|e| device("labjack", e))?;
        for dio in [config.wheels.left_dio, config.wheels.right_dio] {
            labjack
                .enable_quadrature(dio)
                .map_err(|e| device("labjack", e))?;
        }
        let mut galil =
            Galil::connect(g_addr, secs(config.galil.timeout_s)).map_err(|e| device("galil", e))?;
        galil_failsafe::start(&mut galil, &GalilFailsafe::generate(&config))
            .map_err(|e| device("galil", e))?;
        galil.servo_here().map_err(|e| device("galil", e))?;
        galil
            .set_ramps(&ramps(&model, &config)?)
            .map_err(|e| device("galil", e))?;
        let camera = Webcam::open(WebcamSettings {
            source: config.camera.source.clone(),
            width_px: config.camera.width_px,
            height_px: config.camera.height_px,
            stall_timeout_s: config.camera.stall_timeout_s,
            open_timeout_s: config.camera.open_timeout_s,
        })
        .map_err(|e| device("camera", e))?;
        let devices = Arc::new(Mutex::new(Devices {
            labjack,
            galil,
            idle,
        }));
        let watch = Arc::new(WatchState {
            last_write: Mutex::new(None),
            tripped: Mutex::new(None),
            stop: AtomicBool::new(false),
        });
        let limit = secs(config.watchdog_s());
        let watchdog = {
            let (devices, watch) = (devices.clone(), watch.clone());
            std::thread::Builder::new()
                .name("hw-watchdog".into())
                .spawn(move || watchdog_loop(&devices, &watch, limit))
                .map_err(|e| device("watchdog", e))?
        };
        let mut ain_channels = vec![config.labjack.centre_tap_ain];
        ain_channels.extend(config.ir_channels(&model));
        let now = Instant::now();
        Ok(HardwareBackend {
            model,
            config,
            devices,
            camera,
            watch,
            watchdog: Some(watchdog),
            start: now,
            deadline: now,
            ain_channels,
            centre_v: centre,
            fault: None,
            heartbeat,
            timing: LoopTiming::default(),
        })
    }

    /// Stops everything and remembers `error` as the fault; returns it for reporting.
    fn fail(&mut self, error: BackendError) -> BackendError {
        let failures = lock(&self.devices).stop_all();
        let error = if failures.is_empty() {
            error
        } else {
            tracing::error!(
                "stopping after a fault also failed: {}",
                failures.join("; ")
            );
            match error {
                BackendError::Device { device, message } => BackendError::Device {
                    device,
                    message: format!("{message} (stopping also failed: {})", failures.join("; ")),
                },
                other => other,
            }
        };
        tracing::error!("hardware stopped: {error}");
        self.fault.get_or_insert(error.clone());
        error
    }

    /// The loop's timing so far.
    pub fn timing(&self) -> LoopTiming {
        self.timing
    }

    /// The fault that stopped the robot, if any.
    pub fn fault(&self) -> Option<&BackendError> {
        self.fault.as_ref()
    }

    fn check_watchdog(&mut self) -> Result<(), BackendError> {
        if let Some(e) = &self.fault {
            return Err(e.clone());
        }
        let tripped = self
            .watch
            .tripped
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        match tripped {
            Some(why) => Err(self.fail(device("watchdog", why))),
            None => Ok(()),
        }
    }

    fn read_devices(&mut self) -> Result<Observation, BackendError> {
        let (volts, wheels, tp) = {
            let mut d = lock(&self.devices);
            let volts = d
                .labjack
                .read_ain(&self.ain_channels)
                .map_err(|e| device("labjack", e))?;
            let left = d
                .labjack
                .read_quadrature(self.config.wheels.left_dio)
                .map_err(|e| device("labjack", e))?;
            let right = d
                .labjack
                .read_quadrature(self.config.wheels.right_dio)
                .map_err(|e| device("labjack", e))?;
            let tp = d.galil.tell_position().map_err(|e| device("galil", e))?;
            galil_failsafe::check_running(&mut d.galil).map_err(|e| device("galil", e))?;
            (volts, [left, right], tp)
        };
        self.centre_v = volts[0];
        check_centre(&self.config, self.centre_v)?;
        let t_s = self.start.elapsed().as_secs_f64();
        let camera = self.camera.take(t_s).map_err(|e| device("camera", e))?;
        let arm_cpr = self.config.arm_counts_per_rad();
        let wheel_cpr = self.config.wheel_counts_per_rad();
        let g = &self.config.galil;
        Ok(Observation {
            t_s,
            arm_q_rad: std::array::from_fn(|i| {
                tp[i] as f64 / arm_cpr[i] + g.q_at_zero_counts_rad[i]
            }),
            wheel_angles_rad: std::array::from_fn(|k| f64::from(wheels[k]) / wheel_cpr[k]),
            gripper_opening_m: tp[GRIPPER_AXIS] as f64 / g.gripper_counts_per_m
                + g.gripper_opening_at_zero_m,
            ir_volts: volts[1..].to_vec(),
            camera,
            stereo: None,
        })
    }

    fn write_devices(&mut self, command: &Command) -> Result<(), BackendError> {
        let calibration = crate::backend::joystick::JoystickCalibration {
            centre_v: self.centre_v,
            ..self.config.joystick
        };
        let volts = calibration.volts_for(command.chair_v_m_s, command.chair_omega_rad_s);
        let tdac = tdac_outputs(&self.config, &volts);
        for (line, v) in [("speed", volts.speed_v), ("turn", volts.turn_v)] {
            let offset = (v - self.centre_v).abs();
            if !offset.is_finite() || offset > self.config.joystick.max_offset_v.min(1.0) + 1e-9 {
                return Err(device(
                    "labjack",
                    format!("refused a {line} offset of {offset} V (limit 0..1 V)"),
                ));
            }
        }
        let counts = jog_counts(&self.config, command);
        self.heartbeat = failsafe::next_heartbeat(self.heartbeat);
        let mut d = lock(&self.devices);
        d.idle = idle_tdac(&self.config, self.centre_v);
        // Each device's heartbeat before its outputs: while the heartbeat is stale (after
        // connect, the failsafe's proof leaves it silent on purpose) the LabJack's script
        // idles the lines every 10 ms, and lines written before the heartbeat were idled again
        // before it came (the first command after connect, under load).
        d.labjack
            .write_user_ram_u32(HEARTBEAT_SLOT, self.heartbeat)
            .map_err(|e| device("labjack", e))?;
        write_tdacs(&mut d.labjack, &tdac).map_err(|e| device("labjack", e))?;
        galil_failsafe::beat(&mut d.galil, self.heartbeat).map_err(|e| device("galil", e))?;
        d.galil.jog(&counts).map_err(|e| device("galil", e))?;
        Ok(())
    }
}

/// Faults when the centre tap is off the calibration by more than the tolerance.
fn check_centre(config: &HwConfig, centre_v: f64) -> Result<(), BackendError> {
    let off = (centre_v - config.joystick.centre_v).abs();
    if off.is_finite() && off <= config.labjack.centre_tolerance_v {
        Ok(())
    } else {
        Err(device(
            "labjack",
            format!(
                "joystick centre tap AIN{} reads {centre_v:.3} V, calibration centre_v {} V +/- {} V",
                config.labjack.centre_tap_ain,
                config.joystick.centre_v,
                config.labjack.centre_tolerance_v
            ),
        ))
    }
}

/// TDAC outputs for joystick-line volts, speed line first.
fn tdac_outputs(config: &HwConfig, volts: &JoystickVolts) -> TdacOutputs {
    let lj = &config.labjack;
    [(lj.speed_tdac, volts.speed_v), (lj.turn_tdac, volts.turn_v)]
}

/// TDAC outputs at idle: both lines at the centre tap.
fn idle_tdac(config: &HwConfig, centre_v: f64) -> TdacOutputs {
    tdac_outputs(
        config,
        &JoystickVolts {
            speed_v: centre_v,
            turn_v: centre_v,
        },
    )
}

/// The Galil's `AC`/`DC` per axis (counts/s^2): an axis at its velocity limit (the URDF's; the
/// gripper's jog speed) comes to rest in [`HwConfig::stop_ramp_s`] after `ST`, what
/// `control.stop_within_s` leaves after the fault is noticed. Galil takes multiples of 1024. A
/// ramp over the DMC-21x3's largest is an error: clamped, the axis would stop later than
/// `stop_within_s`.
fn ramps(model: &RobotModel, config: &HwConfig) -> Result<[u32; 8], BackendError> {
    let ramp_s = config.stop_ramp_s();
    let cpr = config.arm_counts_per_rad();
    let mut speeds = [0.0; 8];
    for (i, joint) in model.arm.joints.iter().enumerate().take(ARM_DOF) {
        speeds[i] = (cpr[i] * joint.limits.velocity).abs();
    }
    speeds[GRIPPER_AXIS] = config.galil.gripper_jog_counts_s;
    let mut ramps = [0; 8];
    for (i, (ramp, v)) in ramps.iter_mut().zip(speeds).enumerate() {
        let needed = (v / ramp_s / 1024.0).ceil().max(1.0) * 1024.0;
        if needed > GALIL_MAX_RAMP_COUNTS_S2 {
            return Err(device(
                "galil",
                format!(
                    "axis {} needs AC/DC {needed:.0} counts/s^2 to stop from {v:.0} counts/s in \
                     {ramp_s:.3} s (control.stop_within_s less the fault detection), over the \
                     DMC-21x3's {GALIL_MAX_RAMP_COUNTS_S2:.0}",
                    super::galil::AXIS_NAMES[i]
                ),
            ));
        }
        *ramp = needed as u32;
    }
    Ok(ramps)
}

/// The largest `AC`/`DC` a DMC-21x3 takes (counts/s^2; EPICS motorGalil's limit for the
/// DMC-2xxx models, 65,535 x 1024; the DMC-40x0 takes 1,073,740,800).
const GALIL_MAX_RAMP_COUNTS_S2: f64 = 67_107_840.0;

/// Galil jog speeds (counts/s, axes A-H) for a command.
fn jog_counts(config: &HwConfig, command: &Command) -> [i32; 8] {
    let cpr = config.arm_counts_per_rad();
    let mut counts = [0i32; 8];
    for i in 0..ARM_DOF {
        counts[i] = (command.arm_rates_rad_s[i] * cpr[i])
            .round()
            .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
    }
    let g = &config.galil;
    let open = (g.gripper_jog_counts_s * g.gripper_counts_per_m.signum()).round() as i32;
    counts[GRIPPER_AXIS] = match command.gripper {
        GripperCommand::Open => open,
        GripperCommand::Close => -open,
        GripperCommand::Hold => 0,
    };
    counts
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

fn watchdog_loop(devices: &Mutex<Devices>, watch: &WatchState, limit: Duration) {
    while !watch.stop.load(Ordering::Relaxed) {
        std::thread::sleep(WATCHDOG_POLL);
        let last = *watch.last_write.lock().unwrap_or_else(|e| e.into_inner());
        let Some(last) = last else { continue };
        let silent = last.elapsed();
        let already = watch
            .tripped
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_some();
        if silent > limit && !already {
            let failures = lock(devices).stop_all();
            let why = format!(
                "no command for {:.0} ms (limit {:.0} ms): chair idle, axes stopped{}",
                silent.as_secs_f64() * 1e3,
                limit.as_secs_f64() * 1e3,
                if failures.is_empty() {
                    String::new()
                } else {
                    format!(" (stopping failed: {})", failures.join("; "))
                }
            );
            tracing::error!("{why}");
            *watch.tripped.lock().unwrap_or_else(|e| e.into_inner()) = Some(why);
        }
    }
}

impl Backend for HardwareBackend {
    fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Waits for the next period, then reads every device. A deadline missed by more than one
    /// period, or any device error, stops the robot before the error is returned.
    fn read(&mut self) -> Result<Observation, BackendError> {
        self.check_watchdog()?;
        let period = secs(self.config.control.period_s);
        let now = Instant::now();
        if now < self.deadline {
            std::thread::sleep(self.deadline - now);
        } else if now - self.deadline > secs(self.config.watchdog_s()) - period {
            let late = (now - self.deadline).as_secs_f64() * 1e3;
            return Err(self.fail(device(
                "control loop",
                format!(
                    "missed its deadline by {late:.0} ms (period {:.0} ms)",
                    period.as_secs_f64() * 1e3
                ),
            )));
        }
        self.deadline = self.deadline.max(now - period) + period;
        match self.read_devices() {
            Ok(o) => Ok(o),
            Err(e) => Err(self.fail(e)),
        }
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.check_watchdog()?;
        match self.write_devices(command) {
            Ok(()) => {
                let now = Instant::now();
                *self
                    .watch
                    .last_write
                    .lock()
                    .unwrap_or_else(|e| e.into_inner()) = Some(now);
                self.timing.record(now);
                Ok(())
            }
            Err(e) => Err(self.fail(e)),
        }
    }
}

impl Drop for HardwareBackend {
    /// Stops the chair and every axis, waits until the axes are at rest, then turns the arm's
    /// motors off.
    fn drop(&mut self) {
        let t = self.timing;
        tracing::info!(
            cycles = t.cycles,
            mean_ms = t.mean_gap_s() * 1e3,
            max_ms = t.max_gap_s * 1e3,
            "hardware loop timing"
        );
        self.watch.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.watchdog.take() {
            let _ = t.join();
        }
        let mut d = lock(&self.devices);
        let failures = d.stop_all();
        if !failures.is_empty() {
            tracing::error!("shutdown stop failed: {}", failures.join("; "));
        }
        // `MO` may be refused while an axis still decelerates: wait until `_BGx` reads 0 on
        // every axis, as long as the ramps set at connect may take (`stop_within_s`), then
        // abort what still moves.
        if let Err(e) = d
            .galil
            .wait_until_at_rest(secs(self.config.control.stop_within_s))
        {
            tracing::error!("shutdown: {e}; aborting motion (AB 1) before MO");
            if let Err(e) = d.galil.abort() {
                tracing::error!("shutdown AB 1 failed: {e}");
            }
        }
        if let Err(e) = d.galil.motor_off() {
            tracing::error!("shutdown MO failed: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn galil_ramps_stop_in_time_and_never_exceed_the_dmc_21x3_maximum() {
        let model = RobotModel::load_default().unwrap();
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
        let config = HwConfig::load(&path, &model).unwrap();
        let shipped = ramps(&model, &config).unwrap();
        for r in shipped {
            assert!(
                r % 1024 == 0 && f64::from(r) <= GALIL_MAX_RAMP_COUNTS_S2,
                "{r}"
            );
        }
        // Joint 1: 13.2e6 counts/rev at 0.2618 rad/s (550,001 counts/s), to rest in 0.03 s.
        let speed = 13.2e6 / std::f64::consts::TAU * 0.2618;
        let needed = speed / config.stop_ramp_s();
        assert!(
            (0.0..1024.0).contains(&(f64::from(shipped[0]) - needed)),
            "{shipped:?}"
        );
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("[13.2e6, ", "[132.0e6, ");
        let fine = HwConfig::parse(&path, &text, &model).unwrap();
        let err = ramps(&model, &fine).unwrap_err().to_string();
        assert!(err.contains("axis A") && err.contains("67107840"), "{err}");
    }
}

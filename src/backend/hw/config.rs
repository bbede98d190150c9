//! `hw.toml`: the hardware backend's devices, channels, calibrations and limits.
//!
//! Every section is required: the backend refuses to start without a joystick calibration, a
//! channel for every IR sensor of the robot model, and the encoder scales. Errors name the file,
//! the field and the value.

use std::collections::BTreeMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::product::{tdac_block, LabJackModel, ProductPins};
use crate::backend::joystick::JoystickCalibration;
use crate::model::{data, RobotModel, ARM_DOF};

/// How often the LabJack failsafe script checks the host's heartbeat (s); part of the timing
/// budget checked here (`backend::hw::failsafe`).
pub const FAILSAFE_CHECK_S: f64 = 0.01;

/// A configuration that could not be read or accepted.
#[derive(Debug, thiserror::Error)]
pub enum HwConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The file.
        file: PathBuf,
        /// What the operating system said.
        message: String,
    },
    /// Not well-formed TOML, or a missing/unknown field (toml's message names the key).
    #[error("{file}: cannot parse: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A field's value is unusable.
    #[error("{file}: {field}: {problem}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The field path, e.g. `labjack.ir_ain.ir_left`.
        field: String,
        /// What is wrong, with the value.
        problem: String,
    },
}

/// The control loop's timing on hardware.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    /// Control period (s); the thesis's WMRA ran at 0.05 s.
    pub period_s: f64,
    /// After a missed deadline or a device error, the chair must be at idle and every axis
    /// stopped within this time (s).
    pub stop_within_s: f64,
    /// No command for this long stops the robot (the host's watchdog), and a read later than
    /// its deadline by more than this less a period is a missed deadline (s). Optional:
    /// two periods. The LabJack failsafe's timeout follows it ([`HwConfig::failsafe_timeout_s`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub watchdog_s: Option<f64>,
}

/// The LabJack T7/T4 and its pin plan (wmra-facts.md), checked against the product's pin table
/// ([`super::product`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabJackSection {
    /// The product wired to this plan (`"T7"`, the default, or `"T4"`); the device's PRODUCT_ID
    /// must match at connect.
    #[serde(default)]
    pub product: LabJackModel,
    /// `host:port` of the LabJack's Modbus TCP server (port 502 on the device).
    pub address: String,
    /// Bound on each Modbus request (s).
    pub timeout_s: f64,
    /// The joystick's centre-tap reference (green wire) read-back (AIN channel).
    pub centre_tap_ain: u16,
    /// The turn line (blue) read-back (AIN channel).
    pub turn_readback_ain: u16,
    /// The speed line (yellow) read-back (AIN channel).
    pub speed_readback_ain: u16,
    /// The LJTick-DAC output driving the turn line (0 = TDAC0 on FIO0, 1 = TDAC1 on FIO1).
    pub turn_tdac: u16,
    /// The LJTick-DAC output driving the speed line.
    pub speed_tdac: u16,
    /// The AIN channel of every IR sensor, keyed by its link in sensors.toml.
    pub ir_ain: BTreeMap<String, u16>,
    /// The centre tap may differ from the calibration's `centre_v` by at most this (V);
    /// beyond it the joystick wiring is suspect and the backend faults.
    pub centre_tolerance_v: f64,
}

/// The drive-wheel quadrature encoders on the LabJack's DIO extended features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelsSection {
    /// The even DIO of the left wheel's A/B pair (B on the next DIO): FIO2 -> 2. On a T7 only
    /// the pairs 0/1, 2/3 and 6/7 read quadrature, and 0/1 carries the LJTick-DAC.
    pub left_dio: u16,
    /// The even DIO of the right wheel's pair: FIO6 -> 6.
    pub right_dio: u16,
    /// Counts per wheel revolution, left then right, signed so that + is forward.
    pub counts_per_rev: [f64; 2],
}

/// The Galil arm controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GalilSection {
    /// `host:port` of the controller's ASCII TCP port (23 on the device).
    pub address: String,
    /// Bound on each command's reply (s).
    pub timeout_s: f64,
    /// Encoder counts per joint revolution, axes A-G, signed (wmra-facts.md: joint 6 inverted).
    pub counts_per_rev: [f64; ARM_DOF],
    /// Joint angles when the encoders read 0 (rad): the pose in which the controller was
    /// powered up or its positions were defined.
    pub q_at_zero_counts_rad: [f64; ARM_DOF],
    /// Gripper axis H: counts per metre of paddle opening (signed, + opens).
    pub gripper_counts_per_m: f64,
    /// Gripper opening when axis H reads 0 (m).
    pub gripper_opening_at_zero_m: f64,
    /// Jog speed of axis H when opening or closing (counts/s, > 0).
    pub gripper_jog_counts_s: f64,
}

/// The eye-in-hand webcam.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// A V4L2 device (`/dev/video0`) or an MJPEG-over-HTTP stream URL
    /// (`http://host:port/stream.mjpg`).
    pub source: String,
    /// Width the controller receives (px; the thesis processed 320x240).
    pub width_px: u32,
    /// Height the controller receives (px).
    pub height_px: u32,
    /// No frame for this long is a fault (s).
    pub stall_timeout_s: f64,
    /// Bound on opening the device or stream (s).
    pub open_timeout_s: f64,
}

/// Emulators to start in-process for a hardware-in-the-loop trial (absent on the real chair).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorSection {
    /// The scenario the emulated devices live in, relative to this file's directory.
    pub scene: PathBuf,
}

/// The whole `hw.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HwConfig {
    /// Loop timing and the stop deadline.
    pub control: ControlSection,
    /// The LabJack.
    pub labjack: LabJackSection,
    /// The joystick-emulation calibration (required: no calibration, no start).
    pub joystick: JoystickCalibration,
    /// The wheel encoders.
    pub wheels: WheelsSection,
    /// The arm controller.
    pub galil: GalilSection,
    /// The webcam.
    pub camera: CameraSection,
    /// In-process emulators for hardware-in-the-loop trials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emulator: Option<EmulatorSection>,
}

/// Resolves the `host:port` in `field` to its first socket address.
fn resolve(field: &str, address: &str) -> Result<SocketAddr, String> {
    address
        .to_socket_addrs()
        .ok()
        .and_then(|mut it| it.next())
        .ok_or_else(|| format!("{field}: {address:?} is not a host:port address"))
}

/// Checks fields and names the first bad one.
struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn fail(&self, field: impl Into<String>, problem: impl Into<String>) -> HwConfigError {
        HwConfigError::Invalid {
            file: self.file.to_path_buf(),
            field: field.into(),
            problem: problem.into(),
        }
    }

    fn within(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<(), HwConfigError> {
        if v.is_finite() && v > lo && v <= hi {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} is not in ({lo}, {hi}]")))
        }
    }

    fn nonzero(&self, field: &str, v: f64) -> Result<(), HwConfigError> {
        if v.is_finite() && v != 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be finite and non-zero")))
        }
    }

    fn address(&self, field: &str, a: &str) -> Result<SocketAddr, HwConfigError> {
        resolve(field, a).map_err(|_| self.fail(field, format!("{a:?} is not a host:port address")))
    }

    /// AIN `ch` exists on the product and reads 0..`needs_v` volts.
    fn ain(
        &self,
        field: &str,
        ch: u16,
        pins: &ProductPins,
        needs_v: f64,
    ) -> Result<(), HwConfigError> {
        match pins.ain_range_v(ch) {
            None => Err(self.fail(
                field,
                format!(
                    "AIN{ch} does not exist on a {} ({})",
                    pins.name,
                    pins.ain_text()
                ),
            )),
            Some((lo, hi)) if lo > 0.0 || hi < needs_v => Err(self.fail(
                field,
                format!(
                    "AIN{ch} reads {lo}..{hi} V on a {}; this signal reaches {needs_v:.2} V",
                    pins.name
                ),
            )),
            Some(_) => Ok(()),
        }
    }

    /// DIO `dio_a` and `dio_a + 1` read a quadrature encoder on the product and are free.
    fn quadrature(
        &self,
        field: &str,
        dio_a: u16,
        pins: &ProductPins,
        taken: &[(u16, String)],
    ) -> Result<(), HwConfigError> {
        if !pins.reads_quadrature_on(dio_a) {
            return Err(self.fail(
                field,
                format!(
                    "DIO{dio_a}: a {} reads quadrature only on the DIO pairs {} (LabJack \
                     T-series datasheet 13.2.11)",
                    pins.name,
                    pins.quadrature_pairs_text()
                ),
            ));
        }
        for (dio, user) in taken {
            if *dio == dio_a || *dio == dio_a + 1 {
                return Err(self.fail(
                    field,
                    format!(
                        "DIO{dio_a}/DIO{}: DIO{dio} already carries {user}",
                        dio_a + 1
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
impl HwConfig {
    /// The shipped `urdf/hw.toml`, validated against `model` (for unit tests).
    pub(crate) fn shipped(model: &RobotModel) -> HwConfig {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
        HwConfig::load(&path, model).unwrap()
    }
}

impl HwConfig {
    /// Reads and validates `file` against `model` (every IR sensor needs a channel).
    pub fn load(file: &Path, model: &RobotModel) -> Result<HwConfig, HwConfigError> {
        let (text, origin) = data::read_to_string(file).map_err(|e| HwConfigError::Io {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        HwConfig::parse(&origin.path_for_messages(file), &text, model)
    }

    /// Parses and validates `text` (named `file` in errors).
    pub fn parse(file: &Path, text: &str, model: &RobotModel) -> Result<HwConfig, HwConfigError> {
        let config: HwConfig = toml::from_str(text).map_err(|e| HwConfigError::Parse {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        config.validate(file, model)?;
        Ok(config)
    }

    /// The LabJack's address (resolved now; the error names the field).
    pub fn labjack_addr(&self) -> Result<SocketAddr, String> {
        resolve("labjack.address", &self.labjack.address)
    }

    /// The Galil's address (resolved now; the error names the field).
    pub fn galil_addr(&self) -> Result<SocketAddr, String> {
        resolve("galil.address", &self.galil.address)
    }

    /// The IR channels in the order of `model.sensors.ir` (the order of `Observation::ir_volts`).
    pub fn ir_channels(&self, model: &RobotModel) -> Vec<u16> {
        model
            .sensors
            .ir
            .iter()
            .filter_map(|s| self.labjack.ir_ain.get(&s.link).copied())
            .collect()
    }

    fn validate(&self, file: &Path, model: &RobotModel) -> Result<(), HwConfigError> {
        let c = Check { file };
        c.within("control.period_s", self.control.period_s, 0.0, 1.0)?;
        c.within(
            "control.stop_within_s",
            self.control.stop_within_s,
            0.0,
            1.0,
        )?;
        let period = self.control.period_s;
        let stop = self.control.stop_within_s;
        let watchdog = self.watchdog_s();
        if !(watchdog.is_finite() && watchdog >= 2.0 * period - 1e-12) {
            return Err(c.fail(
                "control.watchdog_s",
                format!(
                    "{watchdog} s is shorter than two periods ({} s)",
                    2.0 * period
                ),
            ));
        }
        // A fault is noticed within fault_detect_s, and the Galil's ramps stop an axis at its
        // velocity limit in what is left of stop_within_s; at least a fifth of it, so that
        // the ramps stay sane.
        if self.stop_ramp_s() < stop / 5.0 - 1e-12 {
            return Err(c.fail(
                "control.stop_within_s",
                format!(
                    "{stop} s: a fault is noticed within {:.3} s (the watchdog less a period, or \
                     a period and the slower device timeout), which leaves the Galil less than \
                     a fifth of it to stop the arm",
                    self.fault_detect_s()
                ),
            ));
        }
        if self.failsafe_timeout_s() <= period {
            return Err(c.fail(
                "control.watchdog_s",
                format!(
                    "{watchdog} s leaves the LabJack failsafe a timeout of {:.3} s, not longer \
                     than the {period} s period between heartbeats",
                    self.failsafe_timeout_s()
                ),
            ));
        }
        // After a lost link only the LabJack's failsafe idles the chair, at most its timeout
        // and one check after the last heartbeat.
        let failsafe_s = self.failsafe_timeout_s() + FAILSAFE_CHECK_S;
        if stop < failsafe_s - 1e-9 {
            return Err(c.fail(
                "control.stop_within_s",
                format!(
                    "{stop} s is shorter than the LabJack failsafe's {failsafe_s:.3} s (timeout \
                     and check)"
                ),
            ));
        }
        let j = &self.joystick;
        c.within("joystick.centre_v", j.centre_v, 0.0, 10.0)?;
        c.within("joystick.max_offset_v", j.max_offset_v, 0.0, 1.0)?;
        c.nonzero("joystick.speed_per_v", j.speed_per_v)?;
        c.nonzero("joystick.turn_per_v", j.turn_per_v)?;
        if j.centre_v + j.max_offset_v > 10.0 || j.centre_v - j.max_offset_v < 0.0 {
            return Err(c.fail(
                "joystick.centre_v",
                format!(
                    "{} +/- {} V leaves the LJTick-DAC's 0..10 V",
                    j.centre_v, j.max_offset_v
                ),
            ));
        }
        let lj = &self.labjack;
        let pins = lj.product.pins();
        c.address("labjack.address", &lj.address)?;
        c.within("labjack.timeout_s", lj.timeout_s, 0.0, 1.0)?;
        c.within(
            "labjack.centre_tolerance_v",
            lj.centre_tolerance_v,
            0.0,
            2.0,
        )?;
        for sensor in &model.sensors.ir {
            if !lj.ir_ain.contains_key(&sensor.link) {
                return Err(c.fail(
                    format!("labjack.ir_ain.{}", sensor.link),
                    "missing: every IR sensor of sensors.toml needs an AIN channel",
                ));
            }
        }
        // The joystick lines sit at the centre tap +/- the offset (or the tolerance, for a
        // drifted centre tap); an IR sensor reaches its curve's peak.
        let joystick_v = j.centre_v + j.max_offset_v.max(lj.centre_tolerance_v);
        let mut used: BTreeMap<u16, String> = BTreeMap::new();
        let named = [
            ("centre_tap_ain".to_string(), lj.centre_tap_ain, joystick_v),
            (
                "turn_readback_ain".to_string(),
                lj.turn_readback_ain,
                joystick_v,
            ),
            (
                "speed_readback_ain".to_string(),
                lj.speed_readback_ain,
                joystick_v,
            ),
        ];
        let mut irs = Vec::new();
        for (link, ch) in &lj.ir_ain {
            let field = format!("labjack.ir_ain.{link}");
            let Some(sensor) = model.sensors.ir_sensor(link) else {
                return Err(c.fail(&field, format!("no IR sensor on link {link:?}")));
            };
            let peak_v = sensor
                .model
                .curve_m_v
                .iter()
                .map(|p| p[1])
                .fold(0.0, f64::max);
            irs.push((format!("ir_ain.{link}"), *ch, peak_v));
        }
        for (name, ch, needs_v) in named.into_iter().chain(irs) {
            let field = format!("labjack.{name}");
            c.ain(&field, ch, &pins, needs_v)?;
            if let Some(other) = used.insert(ch, name.clone()) {
                return Err(c.fail(&field, format!("AIN{ch} is already labjack.{other}")));
            }
        }
        // The LJTick-DAC sits on the FIO0/FIO1 block: TDAC0 is its DACA, TDAC1 its DACB.
        let mut taken: Vec<(u16, String)> = Vec::new();
        for (field, v) in [
            ("labjack.turn_tdac", lj.turn_tdac),
            ("labjack.speed_tdac", lj.speed_tdac),
        ] {
            if v > 1 {
                return Err(c.fail(
                    field,
                    format!("TDAC{v}: the LJTick-DAC on FIO0/FIO1 is TDAC0 or TDAC1"),
                ));
            }
            for dio in tdac_block(v) {
                if !pins.dio.contains(&dio) {
                    return Err(c.fail(
                        field,
                        format!(
                            "TDAC{v} needs the LJTick-DAC on DIO{}/DIO{}; a {} has only {} \
                             (LabJack T-series datasheet 4.0)",
                            tdac_block(v)[0],
                            tdac_block(v)[1],
                            pins.name,
                            pins.dio_text()
                        ),
                    ));
                }
                taken.push((dio, "the LJTick-DAC".to_owned()));
            }
        }
        if lj.turn_tdac == lj.speed_tdac {
            return Err(c.fail(
                "labjack.speed_tdac",
                format!("TDAC{} already drives the turn line", lj.speed_tdac),
            ));
        }
        let w = &self.wheels;
        c.quadrature("wheels.left_dio", w.left_dio, &pins, &taken)?;
        taken.extend([w.left_dio, w.left_dio + 1].map(|d| (d, "the left wheel's encoder".into())));
        c.quadrature("wheels.right_dio", w.right_dio, &pins, &taken)?;
        for (i, v) in w.counts_per_rev.iter().enumerate() {
            c.nonzero(&format!("wheels.counts_per_rev[{i}]"), *v)?;
        }
        let g = &self.galil;
        c.address("galil.address", &g.address)?;
        c.within("galil.timeout_s", g.timeout_s, 0.0, 1.0)?;
        for i in 0..ARM_DOF {
            c.nonzero(&format!("galil.counts_per_rev[{i}]"), g.counts_per_rev[i])?;
            let q = g.q_at_zero_counts_rad[i];
            if !q.is_finite() {
                return Err(c.fail(format!("galil.q_at_zero_counts_rad[{i}]"), q.to_string()));
            }
        }
        c.nonzero("galil.gripper_counts_per_m", g.gripper_counts_per_m)?;
        c.within(
            "galil.gripper_jog_counts_s",
            g.gripper_jog_counts_s,
            0.0,
            1e7,
        )?;
        if !g.gripper_opening_at_zero_m.is_finite() {
            return Err(c.fail(
                "galil.gripper_opening_at_zero_m",
                g.gripper_opening_at_zero_m.to_string(),
            ));
        }
        let cam = &self.camera;
        if !(cam.source.starts_with("/dev/") || cam.source.starts_with("http://")) {
            return Err(c.fail(
                "camera.source",
                format!(
                    "{:?} is neither a V4L2 device (/dev/...) nor an http:// MJPEG stream",
                    cam.source
                ),
            ));
        }
        if cam.width_px == 0 || cam.height_px == 0 || cam.width_px > 4096 || cam.height_px > 4096 {
            return Err(c.fail(
                "camera.width_px",
                format!("{}x{} is not a usable size", cam.width_px, cam.height_px),
            ));
        }
        c.within("camera.stall_timeout_s", cam.stall_timeout_s, 0.0, 10.0)?;
        c.within("camera.open_timeout_s", cam.open_timeout_s, 0.0, 30.0)?;
        Ok(())
    }

    /// The host's watchdog (s): `control.watchdog_s`, or two periods.
    pub fn watchdog_s(&self) -> f64 {
        self.control
            .watchdog_s
            .unwrap_or(2.0 * self.control.period_s)
    }

    /// How soon a fault is noticed at the latest (s): a silent controller after the watchdog
    /// less the period it was due in; a device fault at the next request, up to a period
    /// later, after at most its timeout.
    pub fn fault_detect_s(&self) -> f64 {
        let period = self.control.period_s;
        let device = self.labjack.timeout_s.max(self.galil.timeout_s);
        (self.watchdog_s() - period).max(period + device)
    }

    /// The time the Galil's `AC`/`DC` give an axis at its velocity limit to stop after `ST`
    /// (s): what `control.stop_within_s` leaves after [`HwConfig::fault_detect_s`].
    pub fn stop_ramp_s(&self) -> f64 {
        self.control.stop_within_s - self.fault_detect_s()
    }

    /// The LabJack failsafe's heartbeat timeout (s): the host's watchdog less a check and a
    /// margin of 10 ms, so the script idles the chair no later than the host would have
    /// (0.08 s at the 0.05 s period).
    pub fn failsafe_timeout_s(&self) -> f64 {
        self.watchdog_s() - FAILSAFE_CHECK_S - 0.01
    }

    /// Encoder counts per radian of each arm joint (signed).
    pub fn arm_counts_per_rad(&self) -> [f64; ARM_DOF] {
        std::array::from_fn(|i| self.galil.counts_per_rev[i] / std::f64::consts::TAU)
    }

    /// Encoder counts per radian of each drive wheel (signed, left then right).
    pub fn wheel_counts_per_rad(&self) -> [f64; 2] {
        std::array::from_fn(|i| self.wheels.counts_per_rev[i] / std::f64::consts::TAU)
    }
}

//! Joystick emulation: how a chair velocity becomes the two voltages the wheelchair's own
//! controller reads (wmra-facts.md: LabJack LJTick-DAC on the joystick lines). The same mapping
//! serves the hardware backend (which writes the volts) and the simulator (which reads them back
//! as the chair's controller does).

use serde::{Deserialize, Serialize};

/// Calibration of the joystick emulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JoystickCalibration {
    /// The joystick's centre-tap reference, the idle output on both axes (V).
    pub centre_v: f64,
    /// Largest offset from the centre tap the emulation may send (V); wmra-facts.md: 0..1 V.
    pub max_offset_v: f64,
    /// Chair speed per volt of speed offset (m/s per V, + forward). ESTIMATE: 1 V ~ 1 m/s.
    pub speed_per_v: f64,
    /// Chair turn rate per volt of turn offset (rad/s per V, + offset turns right, i.e. negative
    /// yaw rate). ESTIMATE: 1 V ~ 60 deg/s.
    pub turn_per_v: f64,
}

impl Default for JoystickCalibration {
    /// The ESTIMATEs of wmra-facts.md: centre tap 6 V, offsets up to 1 V, 1 m/s and 60 deg/s per volt.
    fn default() -> Self {
        JoystickCalibration {
            centre_v: 6.0,
            max_offset_v: 1.0,
            speed_per_v: 1.0,
            turn_per_v: 60f64.to_radians(),
        }
    }
}

/// The two joystick-emulation outputs (absolute volts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoystickVolts {
    /// Speed axis output (V): centre tap + offset, + forward.
    pub speed_v: f64,
    /// Turn axis output (V): centre tap + offset, + right.
    pub turn_v: f64,
}

impl JoystickCalibration {
    /// The idle outputs: both axes at the centre tap.
    pub fn idle(&self) -> JoystickVolts {
        JoystickVolts {
            speed_v: self.centre_v,
            turn_v: self.centre_v,
        }
    }

    /// Volts for chair velocity `v` (m/s, + forward) and `omega` (rad/s, + left turn); the offsets
    /// are clamped to `max_offset_v`, so the output never leaves centre +/- max_offset_v.
    pub fn volts_for(&self, v: f64, omega: f64) -> JoystickVolts {
        let m = self.max_offset_v;
        JoystickVolts {
            speed_v: self.centre_v + (v / self.speed_per_v).clamp(-m, m),
            turn_v: self.centre_v + (-omega / self.turn_per_v).clamp(-m, m),
        }
    }

    /// The chair velocity `(v m/s, omega rad/s)` that the chair's controller reads from `volts`,
    /// with the offsets clamped to `max_offset_v`.
    pub fn velocity_for(&self, volts: &JoystickVolts) -> (f64, f64) {
        let m = self.max_offset_v;
        let speed = (volts.speed_v - self.centre_v).clamp(-m, m);
        let turn = (volts.turn_v - self.centre_v).clamp(-m, m);
        (speed * self.speed_per_v, -turn * self.turn_per_v)
    }
}

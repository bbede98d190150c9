//! The wheelchair's own speed controller, as the simulator models it: it reads the joystick
//! volts, ramps the chair velocity within its acceleration limits, and turns it into wheel motor
//! velocities through thesis eq. 2.6.

use crate::backend::joystick::{JoystickCalibration, JoystickVolts};
use crate::kinematics::wheel_rates;
use crate::model::ChairGeometry;

/// Acceleration limits of the chair's controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChairDriveLimits {
    /// Largest linear acceleration (m/s^2). ESTIMATE for an indoor power chair.
    pub max_accel_m_s2: f64,
    /// Largest angular acceleration (rad/s^2). ESTIMATE.
    pub max_alpha_rad_s2: f64,
}

impl Default for ChairDriveLimits {
    fn default() -> Self {
        ChairDriveLimits {
            max_accel_m_s2: 1.0,
            max_alpha_rad_s2: 2.0,
        }
    }
}

/// State of the chair's speed controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairDrive {
    calibration: JoystickCalibration,
    limits: ChairDriveLimits,
    /// The joystick input currently applied.
    input: JoystickVolts,
    /// Current velocity demand (m/s, rad/s).
    v: f64,
    omega: f64,
}

impl ChairDrive {
    /// A chair at rest with the joystick at idle.
    pub fn new(calibration: JoystickCalibration, limits: ChairDriveLimits) -> Self {
        ChairDrive {
            calibration,
            limits,
            input: calibration.idle(),
            v: 0.0,
            omega: 0.0,
        }
    }

    /// Applies new joystick volts (what the LabJack's DACs output).
    pub fn set_input(&mut self, volts: JoystickVolts) {
        self.input = volts;
    }

    /// Advances the controller by `dt` seconds and returns the wheel motor rates
    /// `[left, right]` (rad/s) for the ramped velocity demand (eq. 2.6).
    pub fn step(&mut self, dt: f64, geometry: &ChairGeometry) -> [f64; 2] {
        let (v_target, w_target) = self.calibration.velocity_for(&self.input);
        let dv = self.limits.max_accel_m_s2 * dt;
        let dw = self.limits.max_alpha_rad_s2 * dt;
        self.v += (v_target - self.v).clamp(-dv, dv);
        self.omega += (w_target - self.omega).clamp(-dw, dw);
        wheel_rates(geometry, self.v, self.omega)
    }
}

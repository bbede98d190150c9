//! Pre-programmed position control of the tool (thesis 4.3: delivery by position control),
//! resolved through the weighted least-norm solver with the chair locked.

use nalgebra::{Isometry3, Vector3};

use crate::kinematics::{solve_wln, tool_pose, SrParams, Twist, UserWeights};
use crate::model::{RobotModel, ARM_DOF};

/// Gains and speed limits of the Cartesian move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianGains {
    /// Proportional gain on the position error (1/s).
    pub k_position: f64,
    /// Proportional gain on the orientation error (1/s).
    pub k_rotation: f64,
    /// Largest tool speed (m/s).
    pub max_speed_m_s: f64,
    /// Largest tool turn rate (rad/s).
    pub max_turn_rad_s: f64,
}

impl Default for CartesianGains {
    fn default() -> Self {
        CartesianGains {
            k_position: 1.0,
            k_rotation: 1.0,
            max_speed_m_s: 0.08,
            max_turn_rad_s: 0.25,
        }
    }
}

/// One step of a Cartesian move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianStep {
    /// Arm joint rates (rad/s).
    pub rates: [f64; ARM_DOF],
    /// Remaining position error (m).
    pub position_error_m: f64,
    /// Remaining orientation error (rad).
    pub rotation_error_rad: f64,
}

/// Joint rates that move `tool` toward `target` (both in the arm-base frame); with
/// `keep_orientation` false only the position is servoed.
pub fn move_tool_toward(
    model: &RobotModel,
    q: &[f64; ARM_DOF],
    target: &Isometry3<f64>,
    keep_orientation: bool,
    gains: &CartesianGains,
) -> CartesianStep {
    let tool = tool_pose(&model.arm, q);
    let dp = target.translation.vector - tool.translation.vector;
    let dr = if keep_orientation {
        (target.rotation * tool.rotation.inverse()).scaled_axis()
    } else {
        Vector3::zeros()
    };
    let v = saturate(dp * gains.k_position, gains.max_speed_m_s);
    let w = saturate(dr * gains.k_rotation, gains.max_turn_rad_s);
    let twist = Twist::new(v.x, v.y, v.z, w.x, w.y, w.z);
    let arm_only = UserWeights::arm_only();
    let sol = solve_wln(model, q, &twist, &arm_only, &SrParams::default());
    CartesianStep {
        rates: std::array::from_fn(|i| sol.rates[i]),
        position_error_m: dp.norm(),
        rotation_error_rad: dr.norm(),
    }
}

/// Scales `v` down to length `max` if it is longer.
pub fn saturate(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max {
        v * (max / n)
    } else {
        v
    }
}

//! The operator: where the goal selection comes from and where prompts go.

use crate::backend::{CameraFrame, Command};
use crate::kinematics::{solve_wln, SrParams, Twist, UserWeights};
use crate::model::{RobotModel, ARM_DOF};

/// Why the operator is being asked.
#[derive(Debug, Clone, PartialEq)]
pub enum Prompt {
    /// Click the goal object in this frame.
    SelectGoal,
    /// The task halted; select the goal again (after teleoperating if needed).
    Reselect {
        /// The named cause of the halt.
        reason: String,
    },
}

/// A Cartesian jog request from assisted teleoperation: tool twist in the arm-base frame
/// (m/s, rad/s) and chair velocity (m/s, rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jog {
    /// Tool twist `[vx, vy, vz, wx, wy, wz]` in the arm-base frame.
    pub tool_twist: [f64; 6],
    /// Chair linear velocity (m/s).
    pub chair_v_m_s: f64,
    /// Chair angular velocity (rad/s).
    pub chair_omega_rad_s: f64,
}

/// The person in the loop: a GUI, or a scripted operator in trials.
pub trait Operator {
    /// Returns the pixel `(u, v)` the operator clicks on in `frame`, or `None` to decline.
    fn select(&mut self, prompt: &Prompt, frame: &CameraFrame) -> Option<(f64, f64)>;
    /// Assisted teleoperation when no zone is free: the jog to apply this cycle, `None` when done.
    fn teleoperate(&mut self) -> Option<Jog>;
}

/// The command that carries out a jog: the tool twist resolved by the arm alone (weighted
/// least-norm with the chair locked) plus the chair velocity as given.
pub fn jog_command(model: &RobotModel, q: &[f64; ARM_DOF], jog: &Jog) -> Command {
    let arm_only = UserWeights::arm_only();
    let sol = solve_wln(
        model,
        q,
        &Twist::from(jog.tool_twist),
        &arm_only,
        &SrParams::default(),
    );
    Command {
        arm_rates_rad_s: std::array::from_fn(|i| sol.rates[i]),
        chair_v_m_s: jog.chair_v_m_s,
        chair_omega_rad_s: jog.chair_omega_rad_s,
        ..Command::stop()
    }
}

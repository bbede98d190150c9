//! The operator: where the goal selection comes from and where prompts go.

use crate::backend::CameraFrame;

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

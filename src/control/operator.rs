//! The operator: where the goal selection comes from and where prompts go. Whoever it is (a
//! scripted operator in trials, a person at a terminal or a web console, a recording), it
//! answers the task's prompt in one of the same few ways, teleoperation included.

use crate::backend::{CameraFrame, Command, Observation};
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

/// An operator's answer to a prompt, in the cycle it was asked.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// The goal is at pixel `(u, v)` of the frame shown.
    Select((f64, f64)),
    /// Assisted teleoperation: carry out this jog for one cycle, then ask again (to bring the
    /// goal into view, or to free a blocked chair).
    Jog(Jog),
    /// No answer yet (a person still looking): the robot stays at rest and the prompt stands.
    Wait,
    /// The operator gives up, with why: the session ends.
    GiveUp(String),
}

/// The person in the loop: a GUI or a terminal, or a scripted operator in trials. `P` is what
/// the loop drives (its plant); an operator that needs nothing of it (a person) answers for
/// every `P`, while the trials' scripted operator reads the simulated world's ground truth
/// through it.
pub trait Operator<P: ?Sized = ()> {
    /// Answers `prompt` in the cycle of `obs`, whose camera frame is `frame`.
    fn answer(
        &mut self,
        prompt: &Prompt,
        obs: &Observation,
        frame: &CameraFrame,
        plant: &P,
    ) -> Answer;

    /// Whether the operator holds the robot at rest in the cycle of `obs`, and why: a latched
    /// STOP, or a dead-man let go. While held, the session commands [`Command::stop`] and
    /// neither updates nor asks the task. Asked every cycle, before anything else; a scripted
    /// or terminal operator never holds.
    fn holds(&mut self, obs: &Observation) -> Option<String> {
        let _ = obs;
        None
    }

    /// The task refused the selection just given (no colour to track at that pixel, say):
    /// the prompt stands.
    fn refused(&mut self, reason: &str) {
        let _ = reason;
    }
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

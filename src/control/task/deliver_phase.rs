//! The deliver phase: the held object moves to the pre-programmed delivery pose.

use nalgebra::{Isometry3, Translation3};

use super::lift_phase::LIFT_PROGRESS_M;
use super::machine::TaskMachine;
use super::phase::Phase;
use crate::backend::{Command, Observation};
use crate::control::method::Method;
use crate::model::RobotModel;

/// The delivery counts as reached within this distance (m).
const DELIVERY_TOLERANCE_M: f64 = 0.02;
/// The generalized method: a delivery that has come no nearer by `LIFT_PROGRESS_M` for this
/// long (s) ...
const DELIVERY_STALL_S: f64 = 3.0;
/// ... ends where it is when the tool is within this distance of the pose (m): the arm reaches
/// no nearer from where the chair parked (a joint at its limit), and pressing on, the held
/// object crept out of the paddles over the next 40 s and fell on the seat (the shipped shelf
/// after a wheel slip; a generated scene's user was struck the same way). The object still
/// ends within reach of the user. Further off, the delivery keeps trying.
const DELIVERY_STALL_ACCEPT_M: f64 = 0.08;

impl TaskMachine {
    pub(super) fn deliver(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let Some(lifted) = self.lift_target else {
            return Command::stop();
        };
        let goal_in_arm =
            self.config.delivery_in_chair_m - model.arm_base_in_chair.translation.vector;
        let target = Isometry3::from_parts(Translation3::from(goal_in_arm), lifted.rotation);
        let (command, error) = self.hold_and_move(model, obs, &target);
        if error < self.move_best.0 - LIFT_PROGRESS_M {
            self.move_best = (error, obs.t_s);
        }
        let stalled = self.config.method == Method::Generalized
            && obs.t_s - self.move_best.1 > DELIVERY_STALL_S;
        let stopped_short = stalled && error < DELIVERY_STALL_ACCEPT_M;
        if stopped_short {
            tracing::info!(
                t_s = obs.t_s,
                error_m = error,
                "delivery: the arm reaches no nearer; delivered here"
            );
        }
        if error < DELIVERY_TOLERANCE_M || stopped_short {
            self.enter(obs.t_s, Phase::Done);
        }
        command
    }
}

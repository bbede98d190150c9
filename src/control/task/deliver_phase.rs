//! The deliver phase: the held object moves to the pre-programmed delivery pose.

use nalgebra::{Isometry3, Translation3};

use super::machine::TaskMachine;
use super::phase::Phase;
use crate::backend::{Command, Observation};
use crate::model::RobotModel;

/// The delivery counts as reached within this distance (m).
const DELIVERY_TOLERANCE_M: f64 = 0.02;

impl TaskMachine {
    pub(super) fn deliver(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let Some(lifted) = self.lift_target else {
            return Command::stop();
        };
        let goal_in_arm =
            self.config.delivery_in_chair_m - model.arm_base_in_chair.translation.vector;
        let target = Isometry3::from_parts(Translation3::from(goal_in_arm), lifted.rotation);
        let (command, error) = self.hold_and_move(model, obs, &target);
        if error < DELIVERY_TOLERANCE_M {
            self.enter(obs.t_s, Phase::Done);
        }
        command
    }
}

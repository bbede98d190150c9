//! The close phase: the paddles close on the goal; a grasp that closed on nothing halts.

use nalgebra::{Isometry3, Translation3, Vector3};

use super::lift_phase::{horizontal_approach, LIFT_BACK_M, LIFT_M};
use super::machine::TaskMachine;
use super::phase::{HaltReason, Phase};
use crate::backend::safety::KeepOutConfig;
use crate::backend::{Command, GripperCommand, Observation};
use crate::kinematics::tool_pose;
use crate::model::RobotModel;

/// Close phase: the paddles count as stopped when the opening changes less than this (m) per tick.
const PADDLES_STOPPED_M: f64 = 2e-4;
/// An opening below this after closing means the paddles closed on nothing (m).
const MISSED_GRASP_M: f64 = 0.008;

impl TaskMachine {
    pub(super) fn close(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let opening = obs.gripper_opening_m;
        let stopped = (self.last_opening_m - opening).abs() < PADDLES_STOPPED_M;
        self.last_opening_m = opening;
        if stopped && obs.t_s - self.phase_start_t > 0.3 {
            if opening < MISSED_GRASP_M {
                return self.halt(obs.t_s, HaltReason::MissedGrasp);
            }
            // From here the controller keeps what it holds clear of the user as well, as the
            // keep-out monitor sees it: not the goal it meant to grasp but the envelope of
            // every object the measured opening could hold (`Payload`). Kept clear as a box
            // the goal's size, the held goal met the monitor's envelope short of the user's
            // lap and the monitor stopped the delivery (generated seed 21). The envelope is the
            // default monitor's (`KeepOutConfig::default`).
            if let Some(shapes) = self.keep_clear.as_mut() {
                let envelope = shapes.grip_region().and_then(|grip| {
                    KeepOutConfig::default()
                        .payload(grip, model.gripper.max_opening_m())
                        .at(opening)
                });
                shapes.set_held(envelope);
            }
            let tool = tool_pose(&model.arm, &obs.arm_q_rad);
            self.drawing_back = false;
            self.move_best = (f64::INFINITY, obs.t_s);
            self.lift_target = Some(Isometry3::from_parts(
                Translation3::from(
                    tool.translation.vector + Vector3::z() * LIFT_M
                        - horizontal_approach(&tool) * LIFT_BACK_M,
                ),
                tool.rotation,
            ));
            self.enter(obs.t_s, Phase::Lift);
        }
        Command {
            gripper: GripperCommand::Close,
            ..Command::stop()
        }
    }
}

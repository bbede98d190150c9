//! The lift phase: the held object rises off its support and draws back toward the chair, in
//! two waypoints, before the delivery.

use nalgebra::{Isometry3, Translation3, Vector3};

use super::machine::TaskMachine;
use super::phase::Phase;
use crate::backend::{Command, GripperCommand, Observation};
use crate::control::cartesian::{move_tool_toward, CartesianGains};
use crate::control::elbow::elbow_lift_rates;
use crate::model::RobotModel;

/// Lift height above the grasp (m).
pub(super) const LIFT_M: f64 = 0.10;
/// How far the lift also draws the tool back along the horizontal approach (m): lifting
/// straight up from a grasp near the arm's reach stretched the elbow to its limit and left the
/// tool 5 cm short (kitchen seed 1); drawing back as it rises keeps it within reach.
pub(super) const LIFT_BACK_M: f64 = 0.08;
/// In all (`LIFT_BACK_M` during the lift, the rest after it) the tool draws back this far along
/// its horizontal approach axis before it heads for the delivery pose (m), so the held object
/// clears the table's edge and what stands beside the goal. Going straight from the lift to the
/// delivery pose, the held cereal box swept the bottle beside it off the table when the chair
/// was parked at an angle.
const RETRACT_M: f64 = 0.25;
/// A lift waypoint the tool has come no nearer to by `LIFT_PROGRESS_M` for this long (s) is
/// out of the arm's reach (the goal was grasped with the arm stretched): the lift goes on to
/// the next waypoint, which lies nearer the chair, instead of pressing at the joint limit.
const LIFT_STALL_S: f64 = 2.0;
/// Progress toward a lift waypoint (or the delivery pose) that counts (m).
pub(super) const LIFT_PROGRESS_M: f64 = 0.002;

impl TaskMachine {
    pub(super) fn hold_and_move(
        &mut self,
        model: &RobotModel,
        obs: &Observation,
        target: &Isometry3<f64>,
    ) -> (Command, f64) {
        let step = move_tool_toward(
            model,
            &obs.arm_q_rad,
            target,
            true,
            &CartesianGains::default(),
        );
        tracing::debug!(
            t_s = obs.t_s,
            position_error_m = step.position_error_m,
            rotation_error_rad = step.rotation_error_rad,
            q_deg = ?obs.arm_q_rad.map(|q| (q.to_degrees() * 10.0).round() / 10.0),
            "cartesian move"
        );
        (
            Command {
                arm_rates_rad_s: step.rates,
                gripper: GripperCommand::Close,
                ..Command::stop()
            },
            step.position_error_m,
        )
    }

    pub(super) fn lift(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let Some(target) = self.lift_target else {
            return Command::stop();
        };
        let (mut command, error) = self.hold_and_move(model, obs, &target);
        let elbow = elbow_lift_rates(&model.arm, &obs.arm_q_rad);
        for (rate, up) in command.arm_rates_rad_s.iter_mut().zip(elbow) {
            *rate += up;
        }
        if error < self.move_best.0 - LIFT_PROGRESS_M {
            self.move_best = (error, obs.t_s);
        }
        let stalled = obs.t_s - self.move_best.1 > LIFT_STALL_S;
        if stalled {
            tracing::info!(
                t_s = obs.t_s,
                error_m = error,
                "lift waypoint out of reach: going on"
            );
        }
        if error < 0.01 || stalled {
            self.move_best = (f64::INFINITY, obs.t_s);
            if self.drawing_back {
                self.enter(obs.t_s, Phase::Deliver);
            } else {
                let back = horizontal_approach(&target);
                self.lift_target = Some(Isometry3::from_parts(
                    Translation3::from(
                        target.translation.vector - back * (RETRACT_M - LIFT_BACK_M),
                    ),
                    target.rotation,
                ));
                self.drawing_back = true;
            }
        }
        command
    }
}

/// The tool's approach axis (its z) made horizontal (arm-base frame, unit; zero if vertical).
pub(super) fn horizontal_approach(tool: &Isometry3<f64>) -> Vector3<f64> {
    let a = tool.rotation * Vector3::z();
    Vector3::new(a.x, a.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_default()
}

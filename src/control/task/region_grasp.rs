//! The generalized method's grasp without SIFT: the region servo on the CamShift centroid and
//! the gripper IR.

use super::arm_motion::{arm_only_rates, camera_twist_in_arm_base};
use super::machine::TaskMachine;
use super::phase::{HaltReason, Phase};
use crate::backend::{Command, GripperCommand, Observation};
use crate::control::approach::{camera_in_tool, centroid_row_for_grasp_height, level_correction};
use crate::kinematics::tool_pose;
use crate::model::RobotModel;
use crate::vision::TrackUpdate;

/// Region servo gain on the image error and the IR depth error (1/s).
const REGION_GAIN_PER_S: f64 = 0.6;
/// Region servo speed limit (m/s).
const REGION_MAX_SPEED_M_S: f64 = 0.04;
/// The region servo has arrived when the IR depth is within this of the grasp depth (m) ...
const REGION_DEPTH_TOLERANCE_M: f64 = 0.01;
/// ... and the centroid within this fraction of the image width of its target ...
const REGION_IMAGE_TOLERANCE: f64 = 0.03;
/// ... for this many control cycles in a row.
const REGION_SETTLED_CYCLES: u32 = 5;
/// The region servo halts when the gripper IR has read nothing within its range this long (s),
/// as the SIFT servo does without features (`NO_FEATURES_TIMEOUT_S`).
const REGION_BLIND_S: f64 = 2.0;

impl TaskMachine {
    /// The generalized method's grasp without SIFT: 2-D visual servoing on the CamShift
    /// centroid (the approach's technique, thesis eq. 3.2, continued) to the image point where
    /// the tool is at the grasp height, and the gripper IR's distance to the face servoed to
    /// the grasp depth along the optical axis (the camera and the IR sensor sit at the same depth
    /// on the last link). Enters Close once both have held within tolerance for
    /// `REGION_SETTLED_CYCLES` cycles; halts `TargetLost` when CamShift loses the goal.
    pub(super) fn region_servo(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        if let (Some(frame), Some(tracker)) = (&obs.camera, self.tracker.as_mut()) {
            match tracker.update(frame) {
                TrackUpdate::Tracked(track) => self.centroid_px = Some(track.centroid_px),
                TrackUpdate::Lost(reason) => {
                    return self.halt(
                        obs.t_s,
                        HaltReason::TargetLost(format!("region grasp: {reason:?}")),
                    );
                }
            }
        }
        let hold = Command {
            gripper: GripperCommand::Open,
            ..Command::stop()
        };
        let (Some(c), Some(k), Some(cam)) = (
            self.centroid_px,
            self.frame_intrinsics,
            camera_in_tool(model),
        ) else {
            return hold;
        };
        let volts = self.gripper_volts(obs);
        let Some(d) = self.distance.ir_distance_m(volts) else {
            // Nothing in the IR's range: hold rather than move blind, and halt for a new
            // selection if it stays so (held, the grasp waited out the trial: generated seed 9).
            self.region_settled = 0;
            let since = *self.region_blind_since.get_or_insert(obs.t_s);
            if obs.t_s - since > REGION_BLIND_S {
                return self.halt(obs.t_s, HaltReason::TargetLost(format!(
                        "region grasp: the gripper IR read nothing within its range for {REGION_BLIND_S} s"
                    )));
            }
            return hold;
        };
        self.region_blind_since = None;
        let depth = self.config.grasp_depth_m;
        let v_target =
            centroid_row_for_grasp_height(&k, -cam.translation.y, self.config.goal_height_m, d);
        let (eu, ev) = ((c[0] - k.cx_px) / k.fx_px, (c[1] - v_target) / k.fy_px);
        let limit = |v: f64| v.clamp(-REGION_MAX_SPEED_M_S, REGION_MAX_SPEED_M_S);
        let twist_camera = [
            limit(REGION_GAIN_PER_S * eu * d),
            limit(REGION_GAIN_PER_S * ev * d),
            limit(REGION_GAIN_PER_S * (d - depth)),
            0.0,
            0.0,
            0.0,
        ];
        let within = (d - depth).abs() < REGION_DEPTH_TOLERANCE_M
            && eu.hypot(ev) * k.fx_px < REGION_IMAGE_TOLERANCE * f64::from(k.width_px);
        self.region_settled = if within { self.region_settled + 1 } else { 0 };
        tracing::debug!(
            t_s = obs.t_s,
            ir_m = d,
            depth_m = depth,
            eu,
            ev,
            "region grasp"
        );
        if self.region_settled >= REGION_SETTLED_CYCLES {
            self.enter(obs.t_s, Phase::Close);
            self.last_opening_m = f64::INFINITY;
            return Command {
                gripper: GripperCommand::Close,
                ..Command::stop()
            };
        }
        let tool = tool_pose(&model.arm, &obs.arm_q_rad);
        let mut twist = camera_twist_in_arm_base(&tool, &cam, twist_camera);
        let level = level_correction(&tool.rotation, 1.0);
        for k in 0..3 {
            twist[3 + k] += level[k];
        }
        self.log_twist(obs.t_s, &twist);
        Command {
            arm_rates_rad_s: arm_only_rates(model, &obs.arm_q_rad, &twist),
            gripper: GripperCommand::Open,
            ..Command::stop()
        }
    }
}

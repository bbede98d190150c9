//! The grasp phase (thesis chapter 4): IBVS on the SIFT matches of the goal image, in two
//! stages (the pre-grasp standoff, then the grasp), with the generalized method's fallback to
//! the region servo.

use std::collections::VecDeque;

use super::arm_motion::{arm_only_rates, camera_twist_in_arm_base};
use super::machine::TaskMachine;
use super::phase::{HaltReason, Phase};
use super::sift_cadence::SiftCadence;
use crate::backend::{CameraFrame, Command, GripperCommand, Observation};
use crate::control::approach::camera_in_tool;
use crate::control::elbow::elbow_lift_rates;
use crate::control::method::Method;
use crate::kinematics::{tool_pose, Twist};
use crate::model::{scaled_intrinsics, CameraIntrinsics, RobotModel};
use crate::vision::homography_pose::goal_view_yaw;
use crate::vision::{match_goal_with, IbvsOutput, MatchFilter, PixelRect};

/// Grasp phase: halt after this long without enough SIFT matches (s).
const NO_FEATURES_TIMEOUT_S: f64 = 2.0;
/// Standoff of the first IBVS stage behind the grasp pose (m).
const PRE_GRASP_STANDOFF_M: f64 = 0.08;
/// Dead band of the IBVS turn on the goal view's yaw (rad): the camera turns at the gain times
/// what the median of the last `VIEW_YAW_FRAMES` homography yaws exceeds this by. A face seen
/// head-on gives a yaw with a spread of about 2 deg per frame; turning on every frame's yaw kept
/// the arm turning and IBVS from settling (12 of 30 kitchen grasps timed out, measured with
/// the 4-PGS-iteration solver that was not kept).
const VIEW_YAW_BAND_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// SIFT frames whose homography yaws the median is taken over (1 s at 5 Hz).
const VIEW_YAW_FRAMES: usize = 5;
/// The generalized method's grasp falls back from SIFT to the region servo after this long
/// without enough matches (s); the thesis halts with `NoFeatures` after `NO_FEATURES_TIMEOUT_S`.
const REGION_FALLBACK_S: f64 = 1.0;

impl TaskMachine {
    /// Starts the grasp phase directly, when the goal is already within the arm's reach and in
    /// the camera's view (after teleoperation, or in tests of the grasp alone).
    pub fn begin_grasp(&mut self, t_s: f64) {
        self.ibvs.reset();
        self.view_yaws.clear();
        self.region_grasp = false;
        self.region_settled = 0;
        self.region_blind_since = None;
        self.pre_grasp = true;
        self.last_match_t = t_s;
        self.sift = SiftCadence::starting(t_s);
        self.enter(t_s, Phase::Grasp);
    }

    /// The IBVS feature error norm of the latest matched frame (normalized image units).
    pub fn ibvs_error(&self) -> Option<f64> {
        self.ibvs_error
    }

    /// True while IBVS servos to the pre-grasp standoff, the first of its two stages; false in
    /// the final approach (and before and after the grasp phase, once it has begun).
    pub fn ibvs_at_standoff_stage(&self) -> bool {
        self.pre_grasp
    }

    pub(super) fn grasp(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let fallback = self.config.method == Method::Generalized
            && (self.region_grasp || obs.t_s - self.last_match_t > REGION_FALLBACK_S);
        if fallback {
            if !self.region_grasp {
                tracing::info!(t_s = obs.t_s, "grasp: too few SIFT matches, servoing on the CamShift region and the gripper IR");
                self.region_grasp = true;
            }
            return self.region_servo(model, obs);
        }
        let frame = obs.camera.as_ref().filter(|f| self.sift.take(f.t_s));
        if let Some(frame) = frame {
            let filter = match self.config.method {
                Method::Thesis => MatchFilter::Thesis,
                Method::Generalized => MatchFilter::Ransac,
            };
            let found = match_goal_with(&self.config.goal, frame, self.last_match_region, filter);
            let pairs = found.as_ref().map_or(Vec::new(), |m| m.pairs.clone());
            self.sift_matches = Some((frame.t_s, pairs));
            match found {
                Ok(m) if m.pairs.len() >= 4 => {
                    self.last_match_t = obs.t_s;
                    self.last_match_region = region_around(&m.pairs, frame);
                    self.grasp_twist = self.ibvs_twist(model, obs, frame, &m.pairs, m.homography);
                }
                _ => {
                    // Search the whole frame next time.
                    self.last_match_region = None;
                    self.grasp_twist = None;
                }
            }
        }
        if obs.t_s - self.last_match_t > NO_FEATURES_TIMEOUT_S {
            return self.halt(obs.t_s, HaltReason::NoFeatures);
        }
        if matches!(self.phase, Phase::Close) {
            return self.close(model, obs);
        }
        let Some(twist) = self.grasp_twist else {
            return Command {
                gripper: GripperCommand::Open,
                ..Command::stop()
            };
        };
        self.log_twist(obs.t_s, &twist);
        let rates = arm_only_rates(model, &obs.arm_q_rad, &twist);
        let elbow = elbow_lift_rates(&model.arm, &obs.arm_q_rad);
        Command {
            arm_rates_rad_s: std::array::from_fn(|i| rates[i] + elbow[i]),
            gripper: GripperCommand::Open,
            ..Command::stop()
        }
    }

    /// IBVS (eq. 4.1-4.8) on the matched pairs: the tool twist in the arm-base frame; enters
    /// Close on convergence.
    pub(super) fn ibvs_twist(
        &mut self,
        model: &RobotModel,
        obs: &Observation,
        frame: &CameraFrame,
        pairs: &[([f64; 2], [f64; 2])],
        homography: Option<[[f64; 3]; 3]>,
    ) -> Option<Twist> {
        let native = model.sensors.camera("camera_optical")?.intrinsics;
        let k = scaled_intrinsics(&native, frame.width_px, frame.height_px);
        // First servo to a standoff PRE_GRASP_STANDOFF_M behind the grasp: the goal features
        // shrunk toward the principal point by Z* / (Z* + d) (a fronto-parallel face seen from
        // further back), so the paddles line up before they reach the object. Then the grasp.
        let shrink = if self.pre_grasp {
            self.config.grasp_depth_m / (self.config.grasp_depth_m + PRE_GRASP_STANDOFF_M)
        } else {
            1.0
        };
        let desired: Vec<[f64; 2]> = pairs
            .iter()
            .map(|p| {
                [
                    k.cx_px + (p.0[0] - k.cx_px) * shrink,
                    k.cy_px + (p.0[1] - k.cy_px) * shrink,
                ]
            })
            .collect();
        let current: Vec<[f64; 2]> = pairs.iter().map(|p| p.1).collect();
        let volts = self.gripper_volts(obs);
        let depth = self
            .distance
            .update(volts, None)
            .unwrap_or(self.config.grasp_depth_m)
            .max(self.config.grasp_depth_m * 0.5);
        let (out, yaw) = self.servo(&current, &desired, depth, &k, homography)?;
        self.ibvs_error = Some(out.error_norm);
        tracing::debug!(
            t_s = obs.t_s,
            pairs = pairs.len(),
            yaw_deg = ?yaw.map(f64::to_degrees),
            error = out.error_norm,
            depth_m = depth,
            twist_camera = ?out.twist_camera.map(|v| (v * 1e4).round() / 1e4),
            q_deg = ?obs.arm_q_rad.map(|q| (q.to_degrees() * 10.0).round() / 10.0),
            "IBVS"
        );
        if out.converged && self.pre_grasp {
            tracing::info!(t_s = obs.t_s, "IBVS: at the pre-grasp standoff");
            self.pre_grasp = false;
            self.ibvs.reset();
        } else if out.converged {
            self.enter(obs.t_s, Phase::Close);
            self.last_opening_m = f64::INFINITY;
            return None;
        }
        let camera_in_tool = camera_in_tool(model)?;
        let tool = tool_pose(&model.arm, &obs.arm_q_rad);
        Some(camera_twist_in_arm_base(
            &tool,
            &camera_in_tool,
            out.twist_camera,
        ))
    }

    /// One IBVS cycle of the grasp on the matched points: at the standoff with the yaw back to
    /// the goal view from the homographies (the points' least squares leave it loose: see
    /// `homography_pose`) and the translations servoing the rest, or, without a homography yet,
    /// the thesis's least squares; on the final approach translations only. Returns the cycle's
    /// output and the median yaw (rad).
    pub(super) fn servo(
        &mut self,
        current: &[[f64; 2]],
        desired: &[[f64; 2]],
        depth: f64,
        k: &CameraIntrinsics,
        homography: Option<[[f64; 3]; 3]>,
    ) -> Option<(IbvsOutput, Option<f64>)> {
        if let Some(yaw) = homography.and_then(|h| goal_view_yaw(&h, k)) {
            if self.view_yaws.len() == VIEW_YAW_FRAMES {
                self.view_yaws.pop_front();
            }
            self.view_yaws.push_back(yaw);
        }
        let yaw = median(&self.view_yaws);
        let out = if !self.pre_grasp {
            // The final approach only translates: the yaw was aligned at the standoff (a late
            // turn there, once the homography's yaw sharpened near the face, set the error back
            // from 0.003 to 0.06).
            self.ibvs
                .step_with_rotation(current, desired, depth, k, [0.0; 3])
                .ok()?
        } else if let Some(yaw) = yaw {
            let beyond = yaw.signum() * (yaw.abs() - VIEW_YAW_BAND_RAD).max(0.0);
            let turn = [0.0, self.ibvs.gain_per_s * beyond, 0.0];
            self.ibvs
                .step_with_rotation(current, desired, depth, k, turn)
                .ok()?
        } else {
            self.ibvs.step(current, desired, depth, k).ok()?
        };
        Some((out, yaw))
    }
}

/// The median of `values` (`None` when empty).
fn median(values: &VecDeque<f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The bounding box of the matched frame points, grown by half its size, as the next search
/// region (the thesis searched only where the object was last seen).
fn region_around(pairs: &[([f64; 2], [f64; 2])], frame: &CameraFrame) -> Option<PixelRect> {
    let us = pairs.iter().map(|p| p.1[0]);
    let vs = pairs.iter().map(|p| p.1[1]);
    let (u0, u1) = (
        us.clone().fold(f64::INFINITY, f64::min),
        us.fold(f64::NEG_INFINITY, f64::max),
    );
    let (v0, v1) = (
        vs.clone().fold(f64::INFINITY, f64::min),
        vs.fold(f64::NEG_INFINITY, f64::max),
    );
    let (w, h) = ((u1 - u0).max(20.0), (v1 - v0).max(20.0));
    let rect = PixelRect {
        u_px: (u0 - w / 2.0) as i32,
        v_px: (v0 - h / 2.0) as i32,
        width_px: (w * 2.0) as i32,
        height_px: (h * 2.0) as i32,
    };
    rect.clipped(frame.width_px, frame.height_px)
}

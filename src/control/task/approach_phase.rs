//! The approach phase (thesis chapter 3): the chair and the arm drive toward the goal on its
//! tracked centroid and the distance cues, steered round obstacles by the potential field.

use super::approach_state::{DistanceCues, FieldState};
use super::machine::TaskMachine;
use super::phase::HaltReason;
use crate::backend::{Command, GripperCommand, Observation};
use crate::control::approach::{approach_step, ApproachInput};
use crate::control::distance::distance_from_ellipse;
use crate::control::elbow::elbow_lift_rates;
use crate::control::log::WeightsRow;
use crate::control::method::Method;
use crate::control::potential_field::Steering;
use crate::model::{scaled_intrinsics, RobotModel, ARM_DOF};
use crate::vision::TrackUpdate;

/// The grasp phase begins only with the goal within this fraction of the image width of the
/// centre (the approach keeps turning toward it until then).
const CENTRED_FRACTION: f64 = 0.08;
/// The generalized method halts for a re-selection when the distance estimate has been within
/// `CUES_APART_FACTOR` times the grasp distance this long (s) while the IR and the apparent size
/// disagree: the track has most likely spread onto something else.
const CUES_APART_S: f64 = 4.0;
/// See `CUES_APART_S`.
const CUES_APART_FACTOR: f64 = 1.5;

impl TaskMachine {
    pub(super) fn approach(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        if let Some(frame) = &obs.camera {
            let Some(tracker) = self.tracker.as_mut() else {
                return self.halt(obs.t_s, HaltReason::TargetLost("no tracker".into()));
            };
            match tracker.update(frame) {
                TrackUpdate::Tracked(track) => {
                    self.centroid_px = Some(track.centroid_px);
                    let native = model.sensors.camera("camera_optical").map(|c| c.intrinsics);
                    if let Some(native) = native {
                        let k = scaled_intrinsics(&native, frame.width_px, frame.height_px);
                        let visual = distance_from_ellipse(
                            k.fx_px,
                            k.fy_px,
                            self.config.goal_width_m,
                            self.config.goal_height_m,
                            track.ellipse.size_px,
                            track.centroid_px[1],
                            f64::from(k.height_px),
                        );
                        let volts = self.gripper_volts(obs);
                        tracing::debug!(
                            t_s = obs.t_s,
                            visual_m = ?visual,
                            ir_v = volts,
                            ellipse_px = ?track.ellipse.size_px,
                            centroid_px = ?track.centroid_px,
                            "distance cues"
                        );
                        self.distance.update(volts, visual);
                        self.cues = Some(DistanceCues {
                            t_s: obs.t_s,
                            ir_volts: volts,
                            ir_m: self.distance.ir_distance_m(volts),
                            visual_m: visual,
                        });
                        self.frame_intrinsics = Some(k);
                    }
                }
                TrackUpdate::Lost(reason) => {
                    let halt = match reason {
                        crate::vision::LostReason::ErrantCentroid { jump_px } => {
                            HaltReason::ErrantCentroid(jump_px)
                        }
                        other => HaltReason::TargetLost(format!("{other:?}")),
                    };
                    return self.halt(obs.t_s, halt);
                }
            }
        }
        let (Some(centroid), Some(k)) = (self.centroid_px, self.frame_intrinsics) else {
            return Command::stop();
        };
        // Before any cue arrives the thesis's code assumed 2.5 m.
        let z = self.distance.estimate_m().unwrap_or(2.5);
        let z_initial = *self.initial_distance_m.get_or_insert(z);
        let centred = (centroid[0] - k.cx_px).abs() < CENTRED_FRACTION * f64::from(k.width_px);
        let obstacles = self
            .obstacles
            .points_in_chair(obs.t_s, &self.odometry.pose());
        let input = ApproachInput {
            q: &obs.arm_q_rad,
            centroid_px: centroid,
            intrinsics: &k,
            distance_m: z,
            initial_distance_m: z_initial,
            obstacles_m: &obstacles,
            commit: self.side,
            goal_height_m: self.config.goal_height_m,
            approach_yaw_rad: self
                .approach_yaw_rad
                .map(|yaw| yaw - self.odometry.pose().yaw_rad),
            hold_chair: self.hold_chair,
            arm_finish_allowed: match self.config.method {
                Method::Thesis => true,
                Method::Generalized => self.distance.near(self.config.approach.arm_finish_m),
            },
            hold_grasp_height: self.config.method == Method::Generalized,
        };
        let Some(out) = approach_step(model, &input, &self.config.approach) else {
            return Command::stop();
        };
        self.field_state = Some(FieldState {
            t_s: obs.t_s,
            goal_heading_rad: out.goal_heading_rad,
            field: out.field,
            steering: out.steering,
        });
        tracing::debug!(
            t_s = obs.t_s,
            z_m = z,
            odometry = ?self.odometry.pose(),
            mapped = obstacles.len(),
            goal_heading_rad = out.goal_heading_rad,
            repulsion = ?out.field.repulsion.map(|r| (r * 10.0).round() / 10.0),
            steering = ?out.steering,
            line_offset_m = ?out.line_offset_m,
            arm_finish = out.arm_finish,
            "approach"
        );
        if matches!(out.steering, Steering::Blocked) {
            tracing::trace!(points = ?obstacles, "blocked by");
        }
        self.approach_yaw_rad
            .get_or_insert(self.odometry.pose().yaw_rad + out.goal_heading_rad);
        if self.config.method == Method::Generalized {
            let estimate = self.distance.estimate_m().filter(|_| !self.hold_chair);
            let drift = match estimate {
                Some(z) => {
                    self.heading
                        .update(obs.t_s, self.odometry.pose(), out.goal_heading_rad, z)
                }
                None => {
                    self.heading.clear();
                    None
                }
            };
            if let Some(drift) = drift {
                // The approach line, kept in the odometry frame, may have been placed by a
                // slipping odometry: the next selection lays it again. (The mapped obstacles
                // stay: dropped, the chair drove its base into a support it had mapped.)
                self.approach_yaw_rad = None;
                return self.halt(obs.t_s, HaltReason::HeadingDrift(drift));
            }
        }
        // The grasp takes over at the threshold distance with the goal centred, and, while the
        // arm is lining the tool up on the approach line, only once it is on it.
        let grasp_m = self.config.approach.grasp_distance_m;
        let near = match self.config.method {
            Method::Thesis => z < grasp_m,
            Method::Generalized => self.distance.near(grasp_m),
        };
        if near && centred && out.on_line {
            self.begin_grasp(obs.t_s);
            return Command::stop();
        }
        if self.config.method == Method::Generalized {
            let apart =
                z < CUES_APART_FACTOR * grasp_m && !self.distance.near(CUES_APART_FACTOR * grasp_m);
            let since = if apart {
                *self.cues_apart_since.get_or_insert(obs.t_s)
            } else {
                self.cues_apart_since = None;
                obs.t_s
            };
            if obs.t_s - since > CUES_APART_S {
                return self.halt(obs.t_s, HaltReason::TargetLost(format!(
                        "distance cues disagree near the goal for {CUES_APART_S} s (estimate {z:.2} m)"
                    )));
            }
        }
        self.hold_chair |= out.arm_finish;
        match out.steering {
            Steering::Blocked if !out.arm_finish => {
                return self.halt(obs.t_s, HaltReason::Blocked);
            }
            Steering::Blocked => {}
            Steering::Heading { side, .. } => self.side = side,
        }
        self.weights.push(WeightsRow {
            t_s: obs.t_s,
            wx: out.weights[0],
            wphi: out.weights[1],
            warm: out.weights[2],
        });
        self.log_twist(obs.t_s, &out.twist);
        // The generalized method keeps the elbow up from the start, before the arm reaches
        // over the goal's furniture (arm_link_3 struck table tops during the approach).
        let elbow = match self.config.method {
            Method::Thesis => [0.0; ARM_DOF],
            Method::Generalized => elbow_lift_rates(&model.arm, &obs.arm_q_rad),
        };
        Command {
            arm_rates_rad_s: std::array::from_fn(|i| out.rates[i] + elbow[i]),
            chair_v_m_s: out.rates[7],
            chair_omega_rad_s: out.rates[8],
            gripper: GripperCommand::Open,
            ..Command::stop()
        }
    }
}

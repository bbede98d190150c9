//! The task machine: its state, its construction, and the cycle that runs the current phase
//! (each phase's step lives in its own file beside this one).

use std::collections::VecDeque;

use nalgebra::{Isometry3, Vector3};

use super::approach_state::{DistanceCues, FieldState};
use super::config::TaskConfig;
use super::phase::{HaltReason, Phase, Transition};
use super::sift_cadence::SiftCadence;
use crate::backend::ir_model::IrSensorModel;
use crate::backend::safety::{KeepOutShapes, VolumeKind};
use crate::backend::{Command, GripperCommand, Observation};
use crate::control::distance::DistanceEstimator;
use crate::control::heading_watch::HeadingWatch;
use crate::control::log::{VelocityRow, WeightsRow};
use crate::control::method::Method;
use crate::control::obstacle_map::{MapParams, ObstacleMap};
use crate::control::odometry::Odometry;
use crate::control::potential_field::Side;
use crate::control::self_view::SelfView;
use crate::control::stereo_obstacles::StereoObstacles;
use crate::control::user_clearance::{clearance_rates, ACTIVATION_M, DELIVERY_ACTIVATION_M};
use crate::control::user_damper::damp_toward;
use crate::kinematics::Twist;
use crate::model::{CameraIntrinsics, RobotModel};
use crate::vision::excluded::ExcludedRegions;
use crate::vision::{CamShiftTracker, IbvsController, PixelRect};

/// A platform sensor reports an obstacle above this output (V, about 0.4 m), and clear again
/// only below `CLEAR_V` (the CARRT code's hysteresis). The floor, seen at the end of the
/// Sharp sensor's range (~0.8 m, 0.4 V) as the chair pitches, stays below it.
const OBSTACLE_V: f64 = 0.75;
/// See `OBSTACLE_V` (V, about 0.55 m).
const CLEAR_V: f64 = 0.525;
/// The object stands upright and the approach is level: IBVS servos the translations and the
/// yaw about the camera's vertical (optical y) and holds pitch and roll.
const LEVEL_GRASP_AXES: [bool; 6] = [true, true, true, false, true, false];

/// A platform IR sensor as the controller uses it.
pub(super) struct PlatformSensor {
    /// Index in `Observation::ir_volts`.
    index: usize,
    /// Position in base_link, x and y (m).
    position_m: [f64; 2],
    /// Beam heading in base_link (rad).
    heading_rad: f64,
    /// Its volts -> metres model.
    model: IrSensorModel,
    /// In the obstacle state of the `OBSTACLE_V` / `CLEAR_V` hysteresis.
    obstacle: bool,
}

/// The controller of the whole task. `update` reads no clock and does no I/O.
pub struct TaskMachine {
    pub(super) config: TaskConfig,
    pub(super) phase: Phase,
    pub(super) log: Vec<Transition>,
    pub(super) tracker: Option<CamShiftTracker>,
    pub(super) centroid_px: Option<[f64; 2]>,
    pub(super) frame_intrinsics: Option<CameraIntrinsics>,
    pub(super) distance: DistanceEstimator,
    pub(super) initial_distance_m: Option<f64>,
    pub(super) ibvs: IbvsController,
    pub(super) grasp_twist: Option<Twist>,
    pub(super) last_match_t: f64,
    pub(super) last_match_region: Option<PixelRect>,
    /// Which grasp-phase frames SIFT runs on.
    pub(super) sift: SiftCadence,
    /// The latest SIFT frame's capture time (s, backend clock) and its matched pairs (goal
    /// image px, frame px), for a live view (`view.rs`).
    pub(super) sift_matches: Option<(f64, Vec<crate::vision::MatchedPair>)>,
    pub(super) ibvs_error: Option<f64>,
    /// The goal view's yaw from the latest SIFT frames' homographies (rad), newest last.
    pub(super) view_yaws: VecDeque<f64>,
    /// True while servoing to the pre-grasp standoff, false for the final approach.
    pub(super) pre_grasp: bool,
    /// Index of the gripper IR sensor in `Observation::ir_volts`.
    pub(super) gripper_ir: usize,
    /// The platform IR sensors (those on the chair body), resolved once.
    pub(super) platform: Vec<PlatformSensor>,
    /// The chair's pose from its wheel encoders.
    pub(super) odometry: Odometry,
    /// What the platform sensors have seen, in the odometry frame.
    pub(super) obstacles: ObstacleMap,
    /// The stereo pair's zones as obstacle sensors (`None` when the model has no pair); used
    /// only when observations carry pairs.
    pub(super) stereo: Option<StereoObstacles>,
    /// The side of the goal an obstacle is being passed on.
    pub(super) side: Option<Side>,
    /// The approach line's direction in the odometry frame (rad): the goal's bearing from the
    /// chair on the first approach cycle. Kept across re-selections: the goal image stays the
    /// one enrolled from that direction.
    pub(super) approach_yaw_rad: Option<f64>,
    /// The arm finishes the approach alone (set by the approach, cleared by a selection).
    pub(super) hold_chair: bool,
    /// The goal's heading in the odometry frame through the approach (generalized method).
    pub(super) heading: HeadingWatch,
    pub(super) last_opening_m: f64,
    pub(super) phase_start_t: f64,
    pub(super) lift_target: Option<Isometry3<f64>>,
    /// The lift has reached its first waypoint and `lift_target` is the drawn-back second.
    pub(super) drawing_back: bool,
    /// The nearest the tool has come to the current lift waypoint or the delivery pose (m),
    /// and when (s).
    pub(super) move_best: (f64, f64),
    pub(super) weights: Vec<WeightsRow>,
    pub(super) velocities: Vec<VelocityRow>,
    /// The generalized method's grasp servoes on the CamShift region and the gripper IR since
    /// SIFT found too few matches for `REGION_FALLBACK_S` (see `region_grasp`).
    pub(super) region_grasp: bool,
    /// Region-servo cycles in a row within its tolerances.
    pub(super) region_settled: u32,
    /// Since when (s) the region servo's gripper IR has read nothing within its range.
    pub(super) region_blind_since: Option<f64>,
    /// Since when (s) the distance estimate has been near the grasp distance while the cues
    /// disagree (the generalized method halts after `CUES_APART_S`).
    pub(super) cues_apart_since: Option<f64>,
    /// The open gripper's image regions in the eye-in-hand camera's frames: the generalized
    /// method's tracker ignores them.
    pub(super) self_regions: ExcludedRegions,
    /// The user's and the chair's keep-out volumes the generalized method keeps the arm clear
    /// of by its self-motion (`None` for the thesis's method, or without volumes).
    pub(super) keep_clear: Option<KeepOutShapes>,
    /// What the latest tracked approach frame fed the distance estimate (for the view).
    pub(super) cues: Option<DistanceCues>,
    /// The latest approach cycle's potential field (for the view).
    pub(super) field_state: Option<FieldState>,
}

impl TaskMachine {
    /// A task waiting for the operator's selection; the gripper IR sensor's model feeds the
    /// distance estimate.
    pub fn new(model: &RobotModel, config: TaskConfig) -> Option<TaskMachine> {
        let gripper_ir = model
            .sensors
            .ir
            .iter()
            .position(|s| s.link == "ir_gripper")?;
        let ir = IrSensorModel::new(&model.sensors.ir[gripper_ir].model);
        let distance = DistanceEstimator::new(config.distance_mode, ir);
        let platform = model
            .sensors
            .ir
            .iter()
            .enumerate()
            .filter_map(|(index, spec)| {
                let mount = model.mount(&spec.link)?;
                (mount.body == model.root_link).then(|| {
                    let beam = mount.offset.rotation * Vector3::x();
                    let at = mount.offset.translation.vector;
                    PlatformSensor {
                        index,
                        position_m: [at.x, at.y],
                        heading_rad: beam.y.atan2(beam.x),
                        model: IrSensorModel::new(&spec.model),
                        obstacle: false,
                    }
                })
            })
            .collect();
        let stereo = StereoObstacles::new(model, config.approach.field.footprint);
        let self_regions = model
            .sensors
            .camera("camera_optical")
            .zip(SelfView::new(model))
            .map(|(camera, view)| {
                let k = camera.intrinsics;
                let regions = view.regions(model.gripper.max_opening_m(), &k);
                ExcludedRegions::from_pixels(&regions, k.width_px, k.height_px)
            })
            .unwrap_or_default();
        let keep_clear = match config.method {
            Method::Thesis => None,
            Method::Generalized => KeepOutShapes::new(model).ok(),
        };
        Some(TaskMachine {
            config,
            phase: Phase::AwaitSelection,
            log: Vec::new(),
            tracker: None,
            centroid_px: None,
            frame_intrinsics: None,
            distance,
            initial_distance_m: None,
            approach_yaw_rad: None,
            hold_chair: false,
            heading: HeadingWatch::default(),
            ibvs: IbvsController::default().with_axes(LEVEL_GRASP_AXES),
            grasp_twist: None,
            last_match_t: 0.0,
            last_match_region: None,
            sift: SiftCadence::starting(0.0),
            sift_matches: None,
            ibvs_error: None,
            view_yaws: VecDeque::new(),
            pre_grasp: true,
            gripper_ir,
            platform,
            odometry: Odometry::default(),
            obstacles: ObstacleMap::new(MapParams::default()),
            stereo,
            side: None,
            last_opening_m: f64::INFINITY,
            phase_start_t: 0.0,
            lift_target: None,
            drawing_back: false,
            move_best: (f64::INFINITY, 0.0),
            weights: Vec::new(),
            velocities: Vec::new(),
            cues_apart_since: None,
            region_grasp: false,
            region_settled: 0,
            region_blind_since: None,
            self_regions,
            keep_clear,
            cues: None,
            field_state: None,
        })
    }

    /// The current phase.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// Every phase change so far.
    pub fn log(&self) -> &[Transition] {
        &self.log
    }

    /// The thesis's weights.csv rows (approach phase).
    pub fn weights_log(&self) -> &[WeightsRow] {
        &self.weights
    }

    /// The commanded tool twists (velocities.csv rows).
    pub fn velocities_log(&self) -> &[VelocityRow] {
        &self.velocities
    }

    /// Whether the task will use a camera frame arriving with the next tick, at `next_t_s` (s,
    /// backend clock), for [`Command::camera_wanted`]: every frame while a selection is awaited
    /// (the operator clicks in one) and in the approach (CamShift), the SIFT frames in the grasp,
    /// none from the close on.
    pub fn wants_frame(&self, next_t_s: f64) -> bool {
        match self.phase {
            Phase::AwaitSelection | Phase::Halted(_) | Phase::Approach => true,
            Phase::Grasp => self.region_grasp || self.sift.due(next_t_s),
            Phase::Close | Phase::Lift | Phase::Deliver | Phase::Done => false,
        }
    }

    /// Halts at `t_s` for `reason` (the operator must select again) and returns this cycle's
    /// command: stop.
    pub(super) fn halt(&mut self, t_s: f64, reason: HaltReason) -> Command {
        self.enter(t_s, Phase::Halted(reason));
        Command::stop()
    }

    pub(super) fn enter(&mut self, t_s: f64, to: Phase) {
        let reason = match &to {
            Phase::Halted(reason) => Some(tracing::field::debug(reason)),
            _ => None,
        };
        tracing::info!(
            t_s,
            from = self.phase.name(),
            to = to.name(),
            reason,
            "phase"
        );
        self.phase = to.clone();
        self.phase_start_t = t_s;
        self.log.push(Transition { t_s, to });
    }

    /// One control cycle: the command for the next period.
    pub fn update(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        self.map_platform(model, obs);
        let command = match self.phase.clone() {
            Phase::AwaitSelection | Phase::Halted(_) => Command::stop(),
            Phase::Approach => self.approach(model, obs),
            Phase::Grasp => self.grasp(model, obs),
            Phase::Close => self.close(model, obs),
            Phase::Lift => self.lift(model, obs),
            Phase::Deliver => self.deliver(model, obs),
            Phase::Done => Command {
                gripper: GripperCommand::Close,
                ..Command::stop()
            },
        };
        if matches!(self.phase, Phase::Halted(_)) {
            // Any halt stops the robot in the same cycle; a grasped object stays squeezed.
            return Command::stop();
        }
        let mut command = command;
        let activation = match self.phase {
            Phase::Approach | Phase::Grasp => Some(ACTIVATION_M),
            Phase::Lift | Phase::Deliver => Some(DELIVERY_ACTIVATION_M),
            _ => None,
        };
        if let Some((shapes, activation)) = self.keep_clear.as_ref().zip(activation) {
            let away = clearance_rates(
                shapes,
                &model.arm,
                &obs.arm_q_rad,
                obs.gripper_opening_m,
                activation,
            );
            for (rate, a) in command.arm_rates_rad_s.iter_mut().zip(away) {
                *rate += a;
            }
        }
        // The thesis's method is not damped in the delivery: its target lies near the torso,
        // and damped there the delivery stalled for 55 s while the held cereal box, longer
        // than the box the controller models, crept into the user (shipped kitchen, 1 of 30).
        // The generalized delivery is, since a stall near the pose ends it there
        // (`deliver_phase`): undamped, the elbow closed on the lap as the held object came
        // back toward the chair, and the keep-out monitor stopped the arm (generated seed 6).
        let damped = matches!(self.phase, Phase::Approach | Phase::Grasp | Phase::Lift)
            || (self.phase == Phase::Deliver && self.config.method == Method::Generalized);
        if damped {
            if let Some(shapes) = self.keep_clear.as_ref() {
                command.arm_rates_rad_s = damp_toward(
                    shapes,
                    &[VolumeKind::User, VolumeKind::Chair],
                    &obs.arm_q_rad,
                    obs.gripper_opening_m,
                    &command.arm_rates_rad_s,
                );
            }
        }
        command
    }

    /// The gripper IR sensor's output (V), 0 when the observation lacks it.
    pub(super) fn gripper_volts(&self, obs: &Observation) -> f64 {
        obs.ir_volts.get(self.gripper_ir).copied().unwrap_or(0.0)
    }

    /// Dead-reckons the chair and maps the platform readings of sensors in the obstacle state
    /// (`OBSTACLE_V`, `CLEAR_V`), and the stereo zones' points when a pair arrived. A Sharp
    /// sensor that comes closer than ~7 cm folds back (at contact it reads like empty space);
    /// the points it mapped on the way in stay, so the obstacle is still known.
    pub(super) fn map_platform(&mut self, model: &RobotModel, obs: &Observation) {
        let pose = self.odometry.update(&model.chair, obs.wheel_angles_rad);
        for sensor in &mut self.platform {
            let Some(volts) = obs.ir_volts.get(sensor.index).copied() else {
                continue;
            };
            if volts > OBSTACLE_V {
                sensor.obstacle = true;
            } else if volts < CLEAR_V {
                sensor.obstacle = false;
            }
            let distance = sensor
                .obstacle
                .then(|| sensor.model.distance_m(volts))
                .flatten();
            if let Some(d) = distance {
                self.obstacles
                    .add(obs.t_s, &pose, sensor.position_m, sensor.heading_rad, d);
            }
        }
        let (Some(stereo), Some(pair)) = (&self.stereo, &obs.stereo) else {
            return;
        };
        match stereo.points(model, &obs.arm_q_rad, pair) {
            Ok(points) => {
                tracing::debug!(t_s = obs.t_s, ?points, "stereo obstacle points");
                for p in points {
                    self.obstacles.add_point(obs.t_s, &pose, p);
                }
            }
            // The platform IR sensors still watch; the next pair may match.
            Err(e) => tracing::warn!(t_s = obs.t_s, error = %e, "stereo zones skipped"),
        }
    }

    pub(super) fn log_twist(&mut self, t_s: f64, twist: &Twist) {
        self.velocities.push(VelocityRow {
            t_s,
            twist: std::array::from_fn(|i| twist[i]),
        });
    }
}

//! The task machine of the autonomous "go to and pick up" task (thesis 3.5 and 4.3):
//! `AwaitSelection -> Approach -> Grasp -> Close -> Lift -> Deliver -> Done`, with `Halted`
//! stopping the robot and asking the operator to select the goal again.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, Vector3};

use super::approach::{
    approach_step, camera_in_tool, centroid_row_for_grasp_height, level_correction, ApproachInput,
    ApproachParams,
};
use super::cartesian::{move_tool_toward, CartesianGains};
use super::distance::{distance_from_ellipse, DistanceEstimator, DistanceMode};
use super::elbow::elbow_lift_rates;
use super::log::{VelocityRow, WeightsRow};
use super::method::Method;
use super::obstacle_map::{MapParams, ObstacleMap};
use super::odometry::Odometry;
use super::operator::Prompt;
use super::potential_field::{Side, Steering};
use super::self_view::SelfView;
use super::stereo_obstacles::StereoObstacles;
use super::user_clearance::{clearance_rates, ACTIVATION_M, DELIVERY_ACTIVATION_M};
use crate::backend::ir_model::IrSensorModel;
use crate::backend::safety::KeepOutShapes;
use crate::backend::{CameraFrame, Command, GripperCommand, Observation};
use crate::kinematics::{solve_wln, tool_pose, SrParams, Twist, UserWeights};
use crate::model::{scaled_intrinsics, CameraIntrinsics, RobotModel, ARM_DOF};
use crate::vision::excluded::ExcludedRegions;
use crate::vision::homography_pose::goal_view_yaw;
use crate::vision::{
    camera_twist_to_tool, match_goal, CamShiftTracker, ColourModel, GoalImage, IbvsController,
    IbvsOutput, PixelRect, TrackUpdate,
};

mod view;

/// Why the task halted.
#[derive(Debug, Clone, PartialEq)]
pub enum HaltReason {
    /// CamShift lost the goal (window collapsed, no mass, bad frame).
    TargetLost(String),
    /// The centroid jumped more than 20 px between frames (the thesis's errant-centroid check).
    ErrantCentroid(f64),
    /// SIFT found too few features for too long in the grasp phase.
    NoFeatures,
    /// Every potential-field zone is blocked: teleoperate, then re-select.
    Blocked,
    /// The paddles closed on nothing.
    MissedGrasp,
    /// A device failed or the control loop missed its deadline; the backend stopped the robot.
    DeviceFault(String),
}

/// The task's phase.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Waiting for the operator to click the goal.
    AwaitSelection,
    /// Driving toward the goal on the tracked centroid (chapter 3).
    Approach,
    /// IBVS with SIFT features (chapter 4).
    Grasp,
    /// Closing the paddles.
    Close,
    /// Lifting the object off its support.
    Lift,
    /// Moving to the pre-programmed delivery pose.
    Deliver,
    /// Finished: the object is at the delivery pose.
    Done,
    /// Stopped; the operator must select again.
    Halted(HaltReason),
}

impl Phase {
    /// A short name for logs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::AwaitSelection => "await_selection",
            Phase::Approach => "approach",
            Phase::Grasp => "grasp",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Deliver => "deliver",
            Phase::Done => "done",
            Phase::Halted(_) => "halted",
        }
    }
}

/// A phase change, with its time.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Time (s, backend clock).
    pub t_s: f64,
    /// The new phase.
    pub to: Phase,
}

/// What the task needs to know about the goal and the delivery.
#[derive(Debug, Clone)]
pub struct TaskConfig {
    /// The enrolled goal image (rendered or photographed at the grasp pose).
    pub goal: GoalImage,
    /// Width of the goal object as the camera sees it (m), for the apparent-size distance cue.
    pub goal_width_m: f64,
    /// Height of the goal object (m), the second apparent-size cue (it stands upright).
    pub goal_height_m: f64,
    /// Camera-to-goal-face distance at the grasp pose (m): the depth of the goal image.
    pub grasp_depth_m: f64,
    /// Where the tool delivers the object, in base_link (m).
    pub delivery_in_chair_m: Vector3<f64>,
    /// How the distance is estimated.
    pub distance_mode: DistanceMode,
    /// Approach tuning.
    pub approach: ApproachParams,
    /// The thesis's method or the generalized one.
    pub method: Method,
}

/// Lift height above the grasp (m).
const LIFT_M: f64 = 0.10;
/// How far the lift also draws the tool back along the horizontal approach (m): lifting
/// straight up from a grasp near the arm's reach stretched the elbow to its limit and left the
/// tool 5 cm short (kitchen seed 1); drawing back as it rises keeps it within reach.
const LIFT_BACK_M: f64 = 0.08;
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
/// Progress toward a lift waypoint that counts (m).
const LIFT_PROGRESS_M: f64 = 0.002;
/// The delivery counts as reached within this distance (m).
const DELIVERY_TOLERANCE_M: f64 = 0.02;
/// Grasp phase: halt after this long without enough SIFT matches (s).
const NO_FEATURES_TIMEOUT_S: f64 = 2.0;
/// Close phase: the paddles count as stopped when the opening changes less than this (m) per tick.
const PADDLES_STOPPED_M: f64 = 2e-4;
/// An opening below this after closing means the paddles closed on nothing (m).
const MISSED_GRASP_M: f64 = 0.008;
/// A platform sensor reports an obstacle above this output (V, about 0.4 m), and clear again
/// only below `CLEAR_V` (the CARRT code's hysteresis). The floor, seen at the end of the
/// Sharp sensor's range (~0.8 m, 0.4 V) as the chair pitches, stays below it.
const OBSTACLE_V: f64 = 0.75;
/// See `OBSTACLE_V` (V, about 0.55 m).
const CLEAR_V: f64 = 0.525;
/// Standoff of the first IBVS stage behind the grasp pose (m).
const PRE_GRASP_STANDOFF_M: f64 = 0.08;
/// The object stands upright and the approach is level: IBVS servos the translations and the
/// yaw about the camera's vertical (optical y) and holds pitch and roll.
const LEVEL_GRASP_AXES: [bool; 6] = [true, true, true, false, true, false];
/// Dead band of the IBVS turn on the goal view's yaw (rad): the camera turns at the gain times
/// what the median of the last `VIEW_YAW_FRAMES` homography yaws exceeds this by. A face seen
/// head-on gives a yaw with a spread of about 2 deg per frame; turning on every frame's yaw kept
/// the arm turning and IBVS from settling (12 of 30 kitchen grasps timed out, measured with
/// the 4-PGS-iteration solver that was not kept).
const VIEW_YAW_BAND_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// SIFT frames whose homography yaws the median is taken over (1 s at 5 Hz).
const VIEW_YAW_FRAMES: usize = 5;
/// The grasp phase begins only with the goal within this fraction of the image width of the
/// centre (the approach keeps turning toward it until then).
const CENTRED_FRACTION: f64 = 0.08;
/// SIFT runs on one camera frame per this period in the grasp phase (s): 5 Hz, every third
/// frame of the 15 Hz camera (the thesis found SIFT slow, and the IBVS twist is held in between).
const SIFT_PERIOD_S: f64 = 0.2;
/// A frame stamped this much before the next SIFT time still counts as on time (s): less than
/// the 50 ms between two control ticks, more than the rounding of a clock summed from steps.
const SIFT_EARLY_S: f64 = 0.01;
/// Half-size of the CamShift selection window (px, at the frame's resolution): 11 x 11 px at
/// 320 x 240 (the thesis's Appendix A selects 5 x 5). The hue histogram must come from the goal
/// alone: with a 25 x 25 window, a goal 2.3 m away (8 px wide) shared it with the wooden table
/// under it, and CamShift grew onto the table (its ellipse 100 x 250 px, the apparent-size
/// cue 0.23 m, the grasp begun at once) in 3 of 8 trials of the obstacle scene.
const SELECT_HALF_PX: u32 = 5;
/// The generalized method halts for a re-selection when the distance estimate has been within
/// `CUES_APART_FACTOR` times the grasp distance this long (s) while the IR and the apparent size
/// disagree: the track has most likely spread onto something else.
const CUES_APART_S: f64 = 4.0;
/// See `CUES_APART_S`.
const CUES_APART_FACTOR: f64 = 1.5;
/// The generalized method's grasp falls back from SIFT to the region servo after this long
/// without enough matches (s); the thesis halts with `NoFeatures` after `NO_FEATURES_TIMEOUT_S`.
const REGION_FALLBACK_S: f64 = 1.0;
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

/// Which frames the grasp phase runs SIFT on: the first one of the phase, then the first one
/// stamped `SIFT_PERIOD_S` or more after the previous SIFT frame (less `SIFT_EARLY_S`). With the
/// 15 Hz camera on the 20 Hz control ticks that is every third frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SiftCadence {
    /// SIFT runs on the first frame stamped at or after this (s), less `SIFT_EARLY_S`.
    next_t_s: f64,
}

impl SiftCadence {
    /// A cadence whose first SIFT frame is the first one at or after `t_s` (s).
    fn starting(t_s: f64) -> SiftCadence {
        SiftCadence { next_t_s: t_s }
    }

    /// Whether a frame stamped `t_s` (s) would be a SIFT frame.
    fn due(&self, t_s: f64) -> bool {
        t_s + SIFT_EARLY_S >= self.next_t_s
    }

    /// Whether the frame stamped `t_s` (s) is a SIFT frame; if it is, the next is due a period
    /// after it.
    fn take(&mut self, t_s: f64) -> bool {
        let due = self.due(t_s);
        if due {
            self.next_t_s = t_s + SIFT_PERIOD_S;
        }
        due
    }
}

/// A platform IR sensor as the controller uses it.
struct PlatformSensor {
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
    config: TaskConfig,
    phase: Phase,
    log: Vec<Transition>,
    tracker: Option<CamShiftTracker>,
    centroid_px: Option<[f64; 2]>,
    frame_intrinsics: Option<CameraIntrinsics>,
    distance: DistanceEstimator,
    initial_distance_m: Option<f64>,
    ibvs: IbvsController,
    grasp_twist: Option<Twist>,
    last_match_t: f64,
    last_match_region: Option<PixelRect>,
    /// Which grasp-phase frames SIFT runs on.
    sift: SiftCadence,
    /// The latest SIFT frame's capture time (s, backend clock) and its matched pairs (goal
    /// image px, frame px), for a live view (`view.rs`).
    sift_matches: Option<(f64, Vec<crate::vision::MatchedPair>)>,
    ibvs_error: Option<f64>,
    /// The goal view's yaw from the latest SIFT frames' homographies (rad), newest last.
    view_yaws: VecDeque<f64>,
    /// True while servoing to the pre-grasp standoff, false for the final approach.
    pre_grasp: bool,
    /// Index of the gripper IR sensor in `Observation::ir_volts`.
    gripper_ir: usize,
    /// The platform IR sensors (those on the chair body), resolved once.
    platform: Vec<PlatformSensor>,
    /// The chair's pose from its wheel encoders.
    odometry: Odometry,
    /// What the platform sensors have seen, in the odometry frame.
    obstacles: ObstacleMap,
    /// The stereo pair's zones as obstacle sensors (`None` when the model has no pair); used
    /// only when observations carry pairs.
    stereo: Option<StereoObstacles>,
    /// The side of the goal an obstacle is being passed on.
    side: Option<Side>,
    /// The approach line's direction in the odometry frame (rad): the goal's bearing from the
    /// chair on the first approach cycle. Kept across re-selections: the goal image stays the
    /// one enrolled from that direction.
    approach_yaw_rad: Option<f64>,
    /// The arm finishes the approach alone (set by the approach, cleared by a selection).
    hold_chair: bool,
    last_opening_m: f64,
    phase_start_t: f64,
    lift_target: Option<Isometry3<f64>>,
    /// The lift has reached its first waypoint and `lift_target` is the drawn-back second.
    drawing_back: bool,
    /// The nearest the tool has come to the current lift waypoint (m) and when (s).
    lift_best: (f64, f64),
    weights: Vec<WeightsRow>,
    velocities: Vec<VelocityRow>,
    /// The generalized method's grasp servoes on the CamShift region and the gripper IR since
    /// SIFT found too few matches for `REGION_FALLBACK_S` (see `region_grasp`).
    region_grasp: bool,
    /// Region-servo cycles in a row within its tolerances.
    region_settled: u32,
    /// Since when (s) the distance estimate has been near the grasp distance while the cues
    /// disagree (the generalized method halts after `CUES_APART_S`).
    cues_apart_since: Option<f64>,
    /// The open gripper's image regions in the eye-in-hand camera's frames: the generalized
    /// method's tracker ignores them.
    self_regions: ExcludedRegions,
    /// The user's and the chair's keep-out volumes the generalized method keeps the arm clear
    /// of by its self-motion (`None` for the thesis's method, or without volumes).
    keep_clear: Option<KeepOutShapes>,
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
            lift_best: (f64::INFINITY, 0.0),
            weights: Vec::new(),
            velocities: Vec::new(),
            cues_apart_since: None,
            region_grasp: false,
            region_settled: 0,
            self_regions,
            keep_clear,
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

    /// What to ask the operator while a selection is awaited: select the goal, or select it
    /// again after a halt, with the halt's named cause.
    pub fn prompt(&self) -> Prompt {
        match &self.phase {
            Phase::Halted(h) => Prompt::Reselect {
                reason: format!("{h:?}"),
            },
            _ => Prompt::SelectGoal,
        }
    }

    /// True while the operator's selection is awaited.
    pub fn wants_selection(&self) -> bool {
        matches!(self.phase, Phase::AwaitSelection | Phase::Halted(_))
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

    fn enter(&mut self, t_s: f64, to: Phase) {
        tracing::info!(t_s, from = self.phase.name(), to = to.name(), "phase");
        self.phase = to.clone();
        self.phase_start_t = t_s;
        self.log.push(Transition { t_s, to });
    }

    /// A backend fault at `t_s` (the backend has already stopped the robot): halt with the
    /// named cause, so the operator is asked again once the devices are reconnected.
    pub fn fault(&mut self, t_s: f64, cause: String) {
        self.enter(t_s, Phase::Halted(HaltReason::DeviceFault(cause)));
    }

    /// The operator clicked `(u, v)` in `frame`: start tracking and approach.
    pub fn select(&mut self, frame: &CameraFrame, click: (f64, f64)) -> Result<(), String> {
        let colour = match self.config.method {
            Method::Thesis => ColourModel::Hue,
            Method::Generalized => ColourModel::HueSaturationBackground,
        };
        let excluded = match self.config.method {
            Method::Generalized => self.self_regions.clone(),
            Method::Thesis => ExcludedRegions::default(),
        };
        let tracker = CamShiftTracker::select_excluding(
            frame,
            click.0,
            click.1,
            SELECT_HALF_PX,
            colour,
            excluded,
        )
        .map_err(|e| e.to_string())?;
        self.cues_apart_since = None;
        self.tracker = Some(tracker);
        self.centroid_px = Some([click.0, click.1]);
        self.distance.reset();
        self.initial_distance_m = None;
        self.hold_chair = false;
        self.ibvs.reset();
        self.enter(frame.t_s, Phase::Approach);
        Ok(())
    }

    /// Starts the grasp phase directly, when the goal is already within the arm's reach and in
    /// the camera's view (after teleoperation, or in tests of the grasp alone).
    pub fn begin_grasp(&mut self, t_s: f64) {
        self.ibvs.reset();
        self.view_yaws.clear();
        self.region_grasp = false;
        self.region_settled = 0;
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
        command
    }

    /// The gripper IR sensor's output (V), 0 when the observation lacks it.
    fn gripper_volts(&self, obs: &Observation) -> f64 {
        obs.ir_volts.get(self.gripper_ir).copied().unwrap_or(0.0)
    }

    /// Dead-reckons the chair and maps the platform readings of sensors in the obstacle state
    /// (`OBSTACLE_V`, `CLEAR_V`), and the stereo zones' points when a pair arrived. A Sharp
    /// sensor that comes closer than ~7 cm folds back (at contact it reads like empty space);
    /// the points it mapped on the way in stay, so the obstacle is still known.
    fn map_platform(&mut self, model: &RobotModel, obs: &Observation) {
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

    fn approach(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        if let Some(frame) = &obs.camera {
            let Some(tracker) = self.tracker.as_mut() else {
                self.enter(
                    obs.t_s,
                    Phase::Halted(HaltReason::TargetLost("no tracker".into())),
                );
                return Command::stop();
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
                    self.enter(obs.t_s, Phase::Halted(halt));
                    return Command::stop();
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
        };
        let Some(out) = approach_step(model, &input, &self.config.approach) else {
            return Command::stop();
        };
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
                self.enter(
                    obs.t_s,
                    Phase::Halted(HaltReason::TargetLost(format!(
                        "distance cues disagree near the goal for {CUES_APART_S} s (estimate {z:.2} m)"
                    ))),
                );
                return Command::stop();
            }
        }
        self.hold_chair |= out.arm_finish;
        match out.steering {
            Steering::Blocked if !out.arm_finish => {
                self.enter(obs.t_s, Phase::Halted(HaltReason::Blocked));
                return Command::stop();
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
        Command {
            arm_rates_rad_s: std::array::from_fn(|i| out.rates[i]),
            chair_v_m_s: out.rates[7],
            chair_omega_rad_s: out.rates[8],
            gripper: GripperCommand::Open,
            ..Command::stop()
        }
    }

    fn log_twist(&mut self, t_s: f64, twist: &Twist) {
        self.velocities.push(VelocityRow {
            t_s,
            twist: std::array::from_fn(|i| twist[i]),
        });
    }

    fn grasp(&mut self, model: &RobotModel, obs: &Observation) -> Command {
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
            let found = match_goal(&self.config.goal, frame, self.last_match_region);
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
            self.enter(obs.t_s, Phase::Halted(HaltReason::NoFeatures));
            return Command::stop();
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

    /// The generalized method's grasp without SIFT: 2-D visual servoing on the CamShift
    /// centroid (the approach's technique, thesis eq. 3.2, continued) to the image point where
    /// the tool is at the grasp height, and the gripper IR's distance to the face servoed to
    /// the grasp depth along the optical axis (the camera and the IR sensor sit at the same depth
    /// on the last link). Enters Close once both have held within tolerance for
    /// `REGION_SETTLED_CYCLES` cycles; halts `TargetLost` when CamShift loses the goal.
    fn region_servo(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        if let (Some(frame), Some(tracker)) = (&obs.camera, self.tracker.as_mut()) {
            match tracker.update(frame) {
                TrackUpdate::Tracked(track) => self.centroid_px = Some(track.centroid_px),
                TrackUpdate::Lost(reason) => {
                    self.enter(
                        obs.t_s,
                        Phase::Halted(HaltReason::TargetLost(format!("region grasp: {reason:?}"))),
                    );
                    return Command::stop();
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
            // Nothing in the IR's range: hold rather than move blind.
            self.region_settled = 0;
            return hold;
        };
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

    /// IBVS (eq. 4.1-4.8) on the matched pairs: the tool twist in the arm-base frame; enters
    /// Close on convergence.
    fn ibvs_twist(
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
    fn servo(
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

    fn close(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let opening = obs.gripper_opening_m;
        let stopped = (self.last_opening_m - opening).abs() < PADDLES_STOPPED_M;
        self.last_opening_m = opening;
        if stopped && obs.t_s - self.phase_start_t > 0.3 {
            if opening < MISSED_GRASP_M {
                self.enter(obs.t_s, Phase::Halted(HaltReason::MissedGrasp));
                return Command::stop();
            }
            let tool = tool_pose(&model.arm, &obs.arm_q_rad);
            self.drawing_back = false;
            self.lift_best = (f64::INFINITY, obs.t_s);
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

    fn hold_and_move(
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

    fn lift(&mut self, model: &RobotModel, obs: &Observation) -> Command {
        let Some(target) = self.lift_target else {
            return Command::stop();
        };
        let (mut command, error) = self.hold_and_move(model, obs, &target);
        let elbow = elbow_lift_rates(&model.arm, &obs.arm_q_rad);
        for (rate, up) in command.arm_rates_rad_s.iter_mut().zip(elbow) {
            *rate += up;
        }
        if error < self.lift_best.0 - LIFT_PROGRESS_M {
            self.lift_best = (error, obs.t_s);
        }
        let stalled = obs.t_s - self.lift_best.1 > LIFT_STALL_S;
        if stalled {
            tracing::info!(
                t_s = obs.t_s,
                error_m = error,
                "lift waypoint out of reach: going on"
            );
        }
        if error < 0.01 || stalled {
            self.lift_best = (f64::INFINITY, obs.t_s);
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

    fn deliver(&mut self, model: &RobotModel, obs: &Observation) -> Command {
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

/// A camera twist (optical frame: m/s, rad/s) as the tool twist in the arm-base frame, the tool
/// at `tool` (arm-base frame) and the camera at `camera_in_tool`.
fn camera_twist_in_arm_base(
    tool: &Isometry3<f64>,
    camera_in_tool: &Isometry3<f64>,
    twist_camera: [f64; 6],
) -> Twist {
    let t = camera_twist_to_tool(twist_camera, camera_in_tool);
    let v = tool.rotation * Vector3::new(t[0], t[1], t[2]);
    let w = tool.rotation * Vector3::new(t[3], t[4], t[5]);
    Twist::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The arm's joint rates (rad/s) for the tool twist `twist` (arm-base frame) with the chair
/// locked: the WLN (eq. 2.13) with arm-only weights.
fn arm_only_rates(model: &RobotModel, q: &[f64; ARM_DOF], twist: &Twist) -> [f64; ARM_DOF] {
    let sol = solve_wln(
        model,
        q,
        twist,
        &UserWeights::arm_only(),
        &SrParams::default(),
    );
    std::array::from_fn(|i| sol.rates[i])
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

/// The tool's approach axis (its z) made horizontal (arm-base frame, unit; zero if vertical).
fn horizontal_approach(tool: &Isometry3<f64>) -> Vector3<f64> {
    let a = tool.rotation * Vector3::z();
    Vector3::new(a.x, a.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_default()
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

#[cfg(test)]
mod tests {
    use super::SiftCadence;

    /// Control ticks of 12 physics steps of 1/240 s, stamped as `SimWorld::time_s` stamps them.
    fn tick_t(k: u32) -> f64 {
        f64::from(k * 12) * (1.0 / 240.0)
    }

    /// The ticks at which the simulated 15 Hz camera has a frame due (`SimCamera`'s clock).
    fn frame_ticks(ticks: u32) -> Vec<u32> {
        let (mut next, period) = (0.0, 1.0 / 15.0);
        (0..ticks)
            .filter(|&k| {
                let due = tick_t(k) + 1e-9 >= next;
                if due {
                    next += period;
                }
                due
            })
            .collect()
    }

    /// The SIFT frames of a grasp entered at tick `start` by the old rule: every third frame of
    /// the phase, the first included.
    fn every_third(start: u32, ticks: u32) -> Vec<u32> {
        let grasp: Vec<u32> = frame_ticks(ticks)
            .into_iter()
            .filter(|&k| k > start)
            .collect();
        grasp.into_iter().step_by(3).collect()
    }

    #[test]
    fn sift_runs_on_the_frames_of_the_every_third_frame_rule_with_every_frame_rendered() {
        for start in 0..12 {
            let mut cadence = SiftCadence::starting(tick_t(start));
            let sift: Vec<u32> = frame_ticks(2000)
                .into_iter()
                .filter(|&k| k > start && cadence.take(tick_t(k)))
                .collect();
            assert_eq!(sift, every_third(start, 2000), "grasp from tick {start}");
        }
    }

    #[test]
    fn wanting_frames_only_when_the_next_tick_reaches_the_sift_time_keeps_the_sift_frames() {
        for start in 0..12 {
            let mut cadence = SiftCadence::starting(tick_t(start));
            let due = frame_ticks(2000);
            let (mut delivered, mut sift) = (Vec::new(), Vec::new());
            for k in start + 1..2000 {
                // The command written at tick k - 1 decides whether tick k's frame is rendered.
                let wanted = cadence.due(tick_t(k));
                if !(wanted && due.contains(&k)) {
                    continue;
                }
                delivered.push(k);
                if cadence.take(tick_t(k)) {
                    sift.push(k);
                }
            }
            assert_eq!(sift, every_third(start, 2000), "grasp from tick {start}");
            assert_eq!(sift, delivered, "a frame rendered for nothing");
        }
    }
}

//! One automated go-to-and-pick-up trial in the simulator: the read -> update -> write loop at
//! the control period with the Limiter and the keep-out monitor always on, the scripted
//! operator, and the judging of the outcome from ground truth.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};

use super::grasp_plan::{grasp_plan, GraspPlanError};
use super::operator::{project, ScriptedOperator};
use super::report::{FailureCause, PhaseTime, TrajectoryRow, TrialReport, VelocityRow, WeightsRow};
use crate::backend::safety::{KeepOut, KeepOutConfig, SafetyStop, VolumeKind};
use crate::backend::sim::scene::{GraspableObject, Scenario};
use crate::backend::sim::{CameraConfig, CameraRig, SimBackend, SimWorld, CONTROL_PERIOD_S};
use crate::backend::{Backend, BackendError, CameraFrame, Command, Limiter, LimiterConfig};
use crate::control::approach::ApproachParams;
use crate::control::distance::DistanceMode;
use crate::control::operator::{jog_command, Operator};
use crate::control::task::{scaled_intrinsics, HaltReason, Phase, TaskConfig, TaskMachine};
use crate::model::RobotModel;
use crate::vision::GoalImage;

/// Options of one trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialOptions {
    /// Seed of this trial: the scenario is randomized within its ranges from it.
    pub seed: u64,
    /// How the controller estimates the distance to the goal.
    pub distance_mode: DistanceMode,
    /// Simulated camera resolution and rate.
    pub camera: CameraConfig,
    /// The Bumblebee2 stereo pair's resolution and rate when it is fitted (its disparity zones
    /// then feed the potential field beside the platform IR sensors), `None` without it.
    pub stereo: Option<CameraConfig>,
    /// Give up after this much simulated time (s).
    pub max_time_s: f64,
    /// Selections the operator makes at most (the first plus re-selections after halts).
    pub max_selections: u32,
}

impl TrialOptions {
    /// The trial definition of the controller issue: 300 s, the first selection plus 3 re-selections.
    pub fn standard(seed: u64, camera: CameraConfig) -> Self {
        TrialOptions {
            seed,
            distance_mode: DistanceMode::Fused,
            camera,
            stereo: None,
            max_time_s: 300.0,
            max_selections: 4,
        }
    }
}

/// A trial's report and logs.
#[derive(Debug, Clone)]
pub struct TrialOutcome {
    /// The judged outcome.
    pub report: TrialReport,
    /// weights.csv rows.
    pub weights: Vec<WeightsRow>,
    /// velocities.csv rows.
    pub velocities: Vec<VelocityRow>,
    /// trajectory.csv rows: the ground-truth path, one row per control cycle.
    pub trajectory: Vec<TrajectoryRow>,
    /// The enrolled goal image, then the camera frame at each phase change, named by phase.
    pub frames: Vec<(String, CameraFrame)>,
}

/// Why a trial could not even be run.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The simulator or camera failed to start.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The goal cannot be grasped as placed.
    #[error(transparent)]
    Plan(#[from] GraspPlanError),
    /// The goal image did not enroll.
    #[error("enrolling the goal image failed: {0}")]
    Enroll(String),
    /// The scenario has no goal object.
    #[error("the scenario's goal object is missing")]
    NoGoal,
}

/// The links that may touch the goal object: the paddles and the gripper body on the last link.
const GRIPPER_LINKS: [&str; 3] = ["gripper_left_paddle", "gripper_right_paddle", "arm_link_7"];
/// How long the scripted operator may teleoperate in all to bring the goal into view (s).
const MAX_TELEOP_S: f64 = 30.0;
/// How long the object must stay held at the delivery pose before the trial counts (s).
const HOLD_AFTER_DONE_S: f64 = 1.0;
/// The object must end within this distance of the delivery pose (m).
const DELIVERY_RADIUS_M: f64 = 0.15;
/// The object's bottom must end at least this far above the floor (m): held, not dropped.
const LIFTED_M: f64 = 0.05;
/// The object must end at least this far (horizontally) from where it stood (m): carried.
const CARRIED_M: f64 = 0.3;

fn cause_of(halt: &HaltReason) -> FailureCause {
    match halt {
        HaltReason::TargetLost(_) | HaltReason::ErrantCentroid(_) => FailureCause::TargetLost,
        HaltReason::NoFeatures => FailureCause::NoFeatures,
        HaltReason::Blocked => FailureCause::Blocked,
        HaltReason::MissedGrasp => FailureCause::Dropped,
        HaltReason::DeviceFault(_) => FailureCause::Fault,
    }
}

/// The failure a backend error ends a trial with: a keep-out stop, or a fault.
fn cause_of_error(e: &BackendError) -> FailureCause {
    match e {
        BackendError::Safety(SafetyStop::KeepOut { .. }) => FailureCause::KeepOut,
        _ => FailureCause::Fault,
    }
}

/// What a trial drives and judges: the robot behind the `Limiter`, and the simulated world
/// behind it for ground truth (the controller never sees it).
pub trait TrialPlant {
    /// The backend the controller drives.
    type Robot: Backend;
    /// The robot, always behind the Limiter.
    fn robot(&mut self) -> &mut Limiter<Self::Robot>;
    /// Reads the simulated world.
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R;
    /// The newest camera frame due up to the robot's latest observation that it skipped because
    /// the commands wanted none, when stamped at or after `since_t_s` (s), rendered now for the
    /// report. `None` from a robot that delivers every frame (the hardware streams).
    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        let _ = since_t_s;
        None
    }
}

/// The simulator as a trial plant, behind the keep-out monitor and the Limiter.
struct SimPlant {
    robot: Limiter<KeepOut<SimBackend>>,
}

impl TrialPlant for SimPlant {
    type Robot = KeepOut<SimBackend>;

    fn robot(&mut self) -> &mut Limiter<KeepOut<SimBackend>> {
        &mut self.robot
    }

    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R {
        f(self.robot.inner().inner().world())
    }

    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        self.robot
            .inner_mut()
            .inner_mut()
            .render_skipped(since_t_s)
            .unwrap_or_else(|e| {
                tracing::warn!(error = %e, "a skipped frame for the report did not render");
                None
            })
    }
}

/// Everything a trial needs before its loop starts.
pub struct TrialSetup {
    /// The randomized scenario.
    pub scenario: Scenario,
    /// The goal object.
    pub goal: GraspableObject,
    /// Where the goal stood at the start (world frame).
    pub goal_start: Isometry3<f64>,
    /// The controller, with its enrolled goal image.
    pub task: TaskMachine,
    /// The enrolled goal image, named "goal".
    pub frames: Vec<(String, CameraFrame)>,
}

/// Plans the grasp of the goal from ground truth, enrolls its goal image with `render` (an
/// optical-frame pose in the world -> a frame) and builds the controller.
pub fn prepare(
    model: &RobotModel,
    scenario: Scenario,
    goal_start: Isometry3<f64>,
    distance_mode: DistanceMode,
    render: impl FnOnce(&Isometry3<f64>) -> Result<CameraFrame, BackendError>,
) -> Result<TrialSetup, TrialError> {
    let goal = scenario.goal().ok_or(TrialError::NoGoal)?.clone();
    let start = [scenario.start.x_m, scenario.start.y_m];
    let plan = grasp_plan(model, &goal, &goal_start, start)?;
    let goal_frame = render(&plan.camera_in_world)?;
    let frames = vec![("goal".to_string(), goal_frame.clone())];
    let goal_image =
        GoalImage::from_frame(&goal_frame).map_err(|e| TrialError::Enroll(e.to_string()))?;
    let config = TaskConfig {
        goal: goal_image,
        goal_width_m: plan.width_m,
        goal_height_m: goal.height_m(),
        grasp_depth_m: plan.face_depth_m,
        delivery_in_chair_m: Vector3::from(scenario.delivery.position_m),
        distance_mode,
        approach: ApproachParams::default(),
    };
    let task = TaskMachine::new(model, config)
        .ok_or_else(|| TrialError::Enroll("no gripper IR".into()))?;
    Ok(TrialSetup {
        scenario,
        goal,
        goal_start,
        task,
        frames,
    })
}

/// Runs one trial of `base` (randomized by `opts.seed`); textures resolve against `base_dir`.
pub fn run_trial(
    model: &RobotModel,
    base: &Scenario,
    base_dir: &Path,
    opts: &TrialOptions,
) -> Result<TrialOutcome, TrialError> {
    run_trial_on(model, base, base_dir, opts, &mut None)
}

/// [`run_trial`], rendering with the camera rig in `rig` (which must have been built from
/// `base`), or with a new one when it is empty; the rig is left in `rig` for the next trial of
/// `base`, unless the trial failed before its loop.
pub fn run_trial_on(
    model: &RobotModel,
    base: &Scenario,
    base_dir: &Path,
    opts: &TrialOptions,
    rig: &mut Option<CameraRig>,
) -> Result<TrialOutcome, TrialError> {
    let scenario = base.randomized(opts.seed);
    let goal = scenario.goal().ok_or(TrialError::NoGoal)?.clone();
    tracing::debug!(
        start = ?scenario.start,
        goal = %goal.id,
        position_m = ?goal.position_m,
        yaw_rad = goal.yaw_rad,
        "randomized trial"
    );
    let camera_rig = match rig.take() {
        Some(r) => r,
        None => CameraRig::new(model, base, base_dir)?,
    };
    let mut sim = SimBackend::with_rig(
        model.clone(),
        &scenario,
        camera_rig,
        opts.camera,
        opts.stereo,
    )?;
    let goal_start = sim
        .world()
        .object_pose(&goal.id)
        .ok_or(TrialError::NoGoal)?;
    let setup = prepare(model, scenario, goal_start, opts.distance_mode, |pose| {
        sim.render_at(pose).unwrap_or_else(|| {
            Err(BackendError::Device {
                device: "camera".into(),
                message: "no camera".into(),
            })
        })
    })?;
    let keep_out = KeepOut::new(sim, KeepOutConfig::default()).map_err(BackendError::from)?;
    let mut plant = SimPlant {
        robot: Limiter::new(keep_out, LimiterConfig::default()),
    };
    let outcome = drive(model, &mut plant, setup, opts);
    tracing::info!(
        frames = plant.robot.inner().inner().frames_rendered(),
        "camera frames rendered"
    );
    if let Some((t_s, c)) = plant.robot.inner().closest(VolumeKind::User) {
        tracing::info!(t_s, link = %c.link, volume = %c.volume, distance_m = c.distance_m,
            "closest arm-user approach");
    }
    *rig = plant.robot.into_inner().into_inner().into_rig();
    Ok(outcome)
}

/// Runs the read -> update -> write loop of a prepared trial on `plant` and judges the outcome.
pub fn drive<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
) -> TrialOutcome {
    drive_observed(model, plant, setup, opts, |_, _, _| {})
}

/// `drive`, calling `observe(plant, phase, t_s)` after every cycle's write (for tests that
/// inject faults at a given phase).
pub fn drive_observed<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
    mut observe: impl FnMut(&mut P, &Phase, f64),
) -> TrialOutcome {
    let TrialSetup {
        scenario,
        goal,
        goal_start,
        mut task,
        mut frames,
    } = setup;
    let native = model.sensors.camera("camera_optical").map(|c| c.intrinsics);
    let mut operator = ScriptedOperator::default();
    let mut first_selection_t = None;
    let mut done_t = None;
    let mut failure: Option<(FailureCause, String)> = None;
    let mut t = 0.0;
    let mut teleop_s = 0.0;
    let mut last_frame: Option<CameraFrame> = None;
    let mut trajectory = Vec::new();
    loop {
        let obs = match plant.robot().read() {
            Ok(o) => o,
            Err(e) => {
                task.fault(t, e.to_string());
                failure = Some((cause_of_error(&e), e.to_string()));
                break;
            }
        };
        t = obs.t_s;
        if let Some(f) = &obs.camera {
            last_frame = Some(f.clone());
        }
        if t > opts.max_time_s {
            failure = Some((
                FailureCause::Timeout,
                format!("phase {} at {t:.1} s", task.phase().name()),
            ));
            break;
        }
        let mut command = Command::stop();
        if task.wants_selection() {
            if let Some(frame) = &obs.camera {
                if operator.selections >= opts.max_selections {
                    let (cause, detail) = match task.phase() {
                        Phase::Halted(h) => (cause_of(h), format!("{h:?}")),
                        _ => (FailureCause::TargetLost, "goal never in view".into()),
                    };
                    failure = Some((cause, detail));
                    break;
                }
                let (camera, center) = plant.with_world(|world| {
                    (
                        world.frame_pose(model, "camera_optical"),
                        world
                            .object_pose(&goal.id)
                            .map(|p| Point3::from(p.translation.vector)),
                    )
                });
                let k = native.map(|n| scaled_intrinsics(&n, frame.width_px, frame.height_px));
                let click = camera
                    .zip(center)
                    .zip(k)
                    .and_then(|((c, p), k)| project(&c, &k, &p));
                if click.is_none() {
                    // Out of view: the operator turns the chair toward it first.
                    if let Some((cam, p)) = camera.zip(center) {
                        if teleop_s < MAX_TELEOP_S {
                            let d = p - Point3::from(cam.translation.vector);
                            let axis = cam.rotation * Vector3::z();
                            let bearing = d.y.atan2(d.x) - axis.y.atan2(axis.x);
                            operator.look_toward(bearing.sin().atan2(bearing.cos()));
                            if let Some(jog) = operator.teleoperate() {
                                teleop_s += CONTROL_PERIOD_S;
                                if let Err(e) =
                                    plant
                                        .robot()
                                        .write(&jog_command(model, &obs.arm_q_rad, &jog))
                                {
                                    task.fault(t, e.to_string());
                                    failure = Some((cause_of_error(&e), e.to_string()));
                                    break;
                                }
                                continue;
                            }
                        }
                    }
                }
                operator.aim(click);
                let prompt = task.prompt();
                match operator.select(&prompt, frame) {
                    Some(click) => {
                        if task.select(frame, click).is_ok() {
                            first_selection_t.get_or_insert(t);
                        }
                    }
                    None => {
                        failure = Some((
                            FailureCause::TargetLost,
                            "goal out of the camera's view".into(),
                        ));
                        break;
                    }
                }
            }
        } else {
            let before = task.log().len();
            command = task.update(model, &obs);
            if task.log().len() != before {
                // The frame of this tick, rendered now if the camera skipped it.
                let frame = obs.camera.clone().or_else(|| plant.skipped_frame(t));
                if let Some(frame) = frame {
                    let n = frames.len();
                    frames.push((format!("{n:02}_{}", task.phase().name()), frame));
                }
            }
        }
        command.camera_wanted = task.wants_frame(t + CONTROL_PERIOD_S);
        if let Err(e) = plant.robot().write(&command) {
            task.fault(t, e.to_string());
            failure = Some((cause_of_error(&e), format!("{e} at {t:.2} s")));
            break;
        }
        observe(plant, task.phase(), t);
        trajectory.push(plant.with_world(|world| {
            TrajectoryRow {
                t_s: t,
                chair: world.chair_pose(),
                tool_m: world
                    .frame_pose(model, "tool")
                    .map_or([f64::NAN; 3], |p| p.translation.vector.into()),
                goal_m: world
                    .object_pose(&goal.id)
                    .map_or([f64::NAN; 3], |p| p.translation.vector.into()),
            }
        }));
        if let Some((link, what)) = plant.with_world(|world| {
            world
                .robot_contacts()
                .into_iter()
                .find(|(link, what)| !(what == &goal.id && GRIPPER_LINKS.contains(&link.as_str())))
                .or_else(|| world.arm_user_contacts().into_iter().next())
        }) {
            failure = Some((
                FailureCause::Collision,
                format!("{link} hit {what} at {t:.2} s"),
            ));
            break;
        }
        if *task.phase() == Phase::Done {
            let since = *done_t.get_or_insert(t);
            if t - since >= HOLD_AFTER_DONE_S {
                break;
            }
        }
    }
    // The newest frame up to the last observation: one the camera skipped is newer than all
    // it delivered.
    let since = last_frame.as_ref().map_or(0.0, |f| f.t_s);
    if let Some(f) = plant.skipped_frame(since).or(last_frame) {
        frames.push((format!("{:02}_final", frames.len()), f));
    }
    let (object, chair_pose) = plant.with_world(|world| {
        (
            world
                .object_pose(&goal.id)
                .unwrap_or_else(Isometry3::identity),
            world.chair_pose(),
        )
    });
    let success = failure.is_none() && {
        let [x, y, yaw] = chair_pose;
        let chair = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * yaw);
        let delivery = chair
            * Point3::from(
                Vector3::from(scenario.delivery.position_m)
                    + Vector3::z() * model.chair.wheel_radius_m,
            );
        let off = (Point3::from(object.translation.vector) - delivery).norm();
        // Held, not lying somewhere: its centre well above the floor, and carried away from
        // where it stood.
        let above_floor = object.translation.z - goal.height_m() / 2.0;
        let carried = (object.translation.vector - goal_start.translation.vector)
            .xy()
            .norm();
        if off > DELIVERY_RADIUS_M {
            failure = Some((
                FailureCause::NotDelivered,
                format!("object {off:.3} m from the delivery pose"),
            ));
        } else if above_floor < LIFTED_M || carried < CARRIED_M {
            failure = Some((
                FailureCause::Dropped,
                format!("object {above_floor:.3} m above the floor, {carried:.3} m from its start"),
            ));
        }
        failure.is_none()
    };
    let (cause, detail) = match failure {
        Some((c, d)) => (Some(c), d),
        None => (None, String::new()),
    };
    let report = TrialReport {
        scene: scenario.name.clone(),
        seed: opts.seed,
        success,
        cause,
        detail,
        phases: task
            .log()
            .iter()
            .map(|tr| PhaseTime {
                phase: tr.to.name().to_string(),
                t_s: tr.t_s,
            })
            .collect(),
        duration_s: t,
        task_time_s: done_t.zip(first_selection_t).map(|(d, s)| d - s),
        selections: operator.selections,
    };
    TrialOutcome {
        report,
        weights: task.weights_log().to_vec(),
        velocities: task.velocities_log().to_vec(),
        trajectory,
        frames,
    }
}

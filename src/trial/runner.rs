//! One automated go-to-and-pick-up trial in the simulator (or through the hardware path against
//! the emulators, `hil.rs`): the control loop of [`Session`] with the Limiter always on, the
//! scripted operator, the trial's observers (frames, trajectory) and its ground-truth judge.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};

use super::deterministic;
use super::grasp_plan::{grasp_plan, GraspPlanError};
use super::ground_truth::GroundTruth;
use super::judge::{judge_delivery, GroundTruthJudge};
use super::operator::ScriptedOperator;
use super::plant::{PhaseClock, TrialPlant};
use super::recorders::{AfterWrite, PhaseFrames, Trajectory};
use super::report::{FailureCause, PhaseTime, TrajectoryRow, TrialReport};
use crate::backend::safety::{
    guarded_with, KeepOut, KeepOutConfig, SafetyStop, SensorWatchConfig, VolumeKind,
};
use crate::backend::sim::scene::{GraspableObject, Scenario};
use crate::backend::sim::{
    CameraConfig, CameraRig, FaultySim, SimBackend, SimWorld, CONTROL_PERIOD_S,
};
use crate::backend::{BackendError, CameraFrame, Limiter};
use crate::control::approach::ApproachParams;
use crate::control::distance::DistanceMode;
use crate::control::log::{VelocityRow, WeightsRow};
use crate::control::method::Method;
use crate::control::operator::Operator;
use crate::control::session::{End, Observer, Plant, Session};
use crate::control::task::{HaltReason, Phase, TaskConfig, TaskMachine};
use crate::model::RobotModel;
use crate::record::{
    ControllerSetup, Fingerprinter, RecordError, RecordStats, Recorder, RunInfo, Sinks, TickHashes,
};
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
    /// The controller's method.
    pub method: Method,
    /// Keep the fingerprint's running hashes every this many ticks (`fingerprint.jsonl`, for
    /// finding the tick at which two runs part), when given.
    pub fingerprint_every: Option<u64>,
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
            method: Method::Generalized,
            fingerprint_every: None,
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
    /// The run's recording, when one was asked for: what it holds, or why it did not finish.
    pub recording: Option<Result<RecordStats, String>>,
    /// The fingerprint's running hashes every `fingerprint_every` ticks (`fingerprint.jsonl`);
    /// empty without it.
    pub fingerprint_ticks: Vec<TickHashes>,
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
    /// The recording could not be started.
    #[error(transparent)]
    Record(#[from] RecordError),
}

fn cause_of(halt: &HaltReason) -> FailureCause {
    match halt {
        HaltReason::TargetLost(_) | HaltReason::ErrantCentroid(_) => FailureCause::TargetLost,
        HaltReason::NoFeatures => FailureCause::NoFeatures,
        HaltReason::Blocked => FailureCause::Blocked,
        HaltReason::MissedGrasp => FailureCause::Dropped,
        HaltReason::DeviceFault(_) | HaltReason::HeadingDrift(_) => FailureCause::Fault,
    }
}

/// The failure a backend error ends a trial with: a keep-out stop, or a fault.
fn cause_of_error(e: &BackendError) -> FailureCause {
    match e {
        BackendError::Safety(SafetyStop::KeepOut { .. }) => FailureCause::KeepOut,
        _ => FailureCause::Fault,
    }
}

/// The simulator as a trial plant, its scenario's faults injected, behind the keep-out
/// monitor and the Limiter.
pub struct SimPlant {
    robot: Limiter<KeepOut<FaultySim>>,
}

impl SimPlant {
    /// The simulator, for what it rendered, how near the arm came to the user and which
    /// faults were injected.
    pub fn sim(&self) -> &KeepOut<FaultySim> {
        self.robot.inner()
    }

    /// The camera rig, for the next trial of the same scenario file.
    pub fn into_rig(self) -> Option<CameraRig> {
        self.robot.into_inner().into_inner().into_rig()
    }
}

impl Plant for SimPlant {
    type Robot = KeepOut<FaultySim>;

    fn robot(&mut self) -> &mut Limiter<KeepOut<FaultySim>> {
        &mut self.robot
    }
}

impl TrialPlant for SimPlant {
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R {
        f(self.robot.inner().inner().world())
    }

    fn phase_entered(&mut self, phase: &str, t_s: f64) {
        self.robot.inner_mut().inner_mut().phase_entered(phase, t_s);
    }

    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        self.robot
            .inner_mut()
            .inner_mut()
            .sim_mut()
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
    /// The controller's configuration (what a recording keeps of it).
    pub config: TaskConfig,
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
    method: Method,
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
        method,
    };
    let task = TaskMachine::new(model, config.clone())
        .ok_or_else(|| TrialError::Enroll("no gripper IR".into()))?;
    Ok(TrialSetup {
        scenario,
        goal,
        goal_start,
        task,
        config,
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
    run_trial_recorded(model, base, base_dir, opts, rig, None)
}

/// Where a trial's recording goes (a file, a live view, or both), and the run it is of (the
/// runner fills in the seed and the scenario's name).
#[derive(Clone, Copy)]
pub struct RecordTo<'a> {
    /// The MCAP file and the live view.
    pub sinks: Sinks<'a>,
    /// The run.
    pub info: &'a RunInfo,
}

impl<'a> RecordTo<'a> {
    /// The run recorded to the MCAP file `path` only.
    pub fn file(path: &'a Path, info: &'a RunInfo) -> RecordTo<'a> {
        RecordTo {
            sinks: Sinks {
                file: Some(path),
                live: None,
            },
            info,
        }
    }
}

/// [`run_trial_on`], recorded to `record` when given.
pub fn run_trial_recorded(
    model: &RobotModel,
    base: &Scenario,
    base_dir: &Path,
    opts: &TrialOptions,
    rig: &mut Option<CameraRig>,
    record: Option<RecordTo<'_>>,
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
    let (mut plant, setup) = start_sim(model, scenario, camera_rig, opts)?;
    let outcome = drive_recorded(model, &mut plant, setup, opts, record);
    tracing::info!(
        frames = plant.sim().inner().sim().frames_rendered(),
        "camera frames rendered"
    );
    if let Some((t_s, c)) = plant.sim().closest(VolumeKind::User) {
        tracing::info!(t_s, link = %c.link, volume = %c.volume, distance_m = c.distance_m,
            "closest arm-user approach");
    }
    let outcome = outcome?;
    *rig = plant.into_rig();
    Ok(outcome)
}

/// The simulator of `scenario` (already randomized) rendering with `rig` (built from it or
/// from the scenario it was randomized from) at `opts`' cameras, behind the keep-out monitor
/// and the Limiter, and the trial prepared on it: the grasp planned from ground truth and the
/// goal image enrolled.
pub fn start_sim(
    model: &RobotModel,
    scenario: Scenario,
    rig: CameraRig,
    opts: &TrialOptions,
) -> Result<(SimPlant, TrialSetup), TrialError> {
    let goal = scenario.goal().ok_or(TrialError::NoGoal)?.clone();
    let mut sim = SimBackend::with_rig(model.clone(), &scenario, rig, opts.camera, opts.stereo)?;
    let goal_start = sim
        .world()
        .object_pose(&goal.id)
        .ok_or(TrialError::NoGoal)?;
    let setup = prepare(
        model,
        scenario,
        goal_start,
        opts.distance_mode,
        opts.method,
        |pose| {
            sim.render_at(pose).unwrap_or_else(|| {
                Err(BackendError::Device {
                    device: "camera".into(),
                    message: "no camera".into(),
                })
            })
        },
    )?;
    let faulty = FaultySim::new(sim, &setup.scenario.faults.inject, CONTROL_PERIOD_S)?;
    let plant = SimPlant {
        robot: guarded_with(faulty, sim_keep_out(&setup.scenario, CONTROL_PERIOD_S))?,
    };
    Ok((plant, setup))
}

/// The keep-out monitor's settings for a simulated `scenario` (directly or behind emulated
/// devices) at `control_period_s` (s): the defaults, without the stuck-IR check when the scenario's IR sensors have no noise
/// (their output beyond reach is then one constant, as no real sensor's is).
pub fn sim_keep_out(scenario: &Scenario, control_period_s: f64) -> KeepOutConfig {
    KeepOutConfig {
        control_period_s,
        sensors: SensorWatchConfig {
            ir_stuck_s: if scenario.noise.ir_sigma_v > 0.0 {
                SensorWatchConfig::default().ir_stuck_s
            } else {
                0.0
            },
        },
        ..KeepOutConfig::default()
    }
}

/// Runs a prepared trial on `plant` through the control loop and judges the outcome.
pub fn drive<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
) -> TrialOutcome {
    drive_with(model, plant, setup, opts, &mut [])
}

/// [`drive`], recorded to `record` when given (with the ground truth on `/ground_truth`); an
/// error when the recording cannot be started (before the robot moves).
pub fn drive_recorded<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
    record: Option<RecordTo<'_>>,
) -> Result<TrialOutcome, TrialError> {
    let recorder = match record {
        Some(r) => {
            let mut info = r.info.clone();
            info.seed = Some(opts.seed);
            info.scene_name = setup.scenario.name.clone();
            let (_, goal_frame) = setup.frames.first().ok_or(TrialError::NoGoal)?;
            let period_s = plant.robot().config().control_period_s;
            let controller = ControllerSetup::new(&setup.config, goal_frame, period_s);
            Some(Recorder::create(r.sinks, model, &info, &controller)?)
        }
        None => None,
    };
    Ok(drive_inner(model, plant, setup, opts, &mut [], recorder))
}

/// `drive`, calling `observe(plant, phase, t_s)` after every cycle's write (for tests that
/// inject faults at a given phase).
pub fn drive_observed<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
    observe: impl FnMut(&mut P, &Phase, f64),
) -> TrialOutcome {
    drive_with(model, plant, setup, opts, &mut [&mut AfterWrite(observe)])
}

/// `drive`, with `extra` observers of the loop after the trial's own (frames, trajectory).
pub fn drive_with<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
    extra: &mut [&mut dyn Observer<P>],
) -> TrialOutcome {
    drive_inner(model, plant, setup, opts, extra, None)
}

/// The trial's loop, observed by `extra` and recorded by `recorder` when given.
fn drive_inner<P: TrialPlant>(
    model: &RobotModel,
    plant: &mut P,
    setup: TrialSetup,
    opts: &TrialOptions,
    extra: &mut [&mut dyn Observer<P>],
    mut recorder: Option<Recorder<'_>>,
) -> TrialOutcome {
    let TrialSetup {
        scenario,
        goal,
        goal_start,
        task,
        frames,
        ..
    } = setup;
    let period_s = plant.robot().config().control_period_s;
    let mut ground_truth = recorder
        .as_ref()
        .map(|r| GroundTruth::new(r.context(), &scenario, model.chair.wheel_radius_m));
    let mut operator = ScriptedOperator::new(
        model,
        &goal.id,
        goal.height_m(),
        opts.max_selections,
        period_s,
    );
    // The frames start with the enrolled goal image.
    let goal_image = frames.first().map(|(_, f)| f);
    let mut fingerprinter = Fingerprinter::new(opts.fingerprint_every, goal_image);
    let mut frames = PhaseFrames::new(frames);
    let mut trajectory = Trajectory::new(model, &goal.id);
    let mut judge = GroundTruthJudge::new(&goal.id, opts.max_time_s);
    let mut session = Session::new(model, task, period_s);
    let end = {
        // With a recording, every answer of the operator is recorded too.
        let mut recorded;
        let op: &mut dyn Operator<P> = match &recorder {
            Some(r) => {
                recorded = r.operator(&mut operator);
                &mut recorded
            }
            None => &mut operator,
        };
        // The fingerprint first: it sees the cycle before anything else could.
        let mut clock = PhaseClock;
        let mut observers: Vec<&mut dyn Observer<P>> =
            vec![&mut fingerprinter, &mut clock, &mut frames];
        for o in extra.iter_mut() {
            observers.push(&mut **o);
        }
        observers.push(&mut trajectory);
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        if let Some(g) = ground_truth.as_mut() {
            observers.push(g);
        }
        session.run(plant, op, &mut observers, &mut judge)
    };
    let end_text = match &end {
        End::Fault(e) => format!("fault: {e}"),
        End::GaveUp(reason) => format!("the operator gave up: {reason}"),
        End::Judged(v) => format!("judged: {v:?}"),
    };
    let t = session.t_s();
    let task = session.into_task();
    let failure = match end {
        End::Fault(e) => Some((cause_of_error(&e), format!("{e} at {t:.2} s"))),
        // Out of selections: the last halt's cause; else the goal was out of view.
        End::GaveUp(reason) => Some(match task.phase() {
            _ if !operator.out_of_selections() => (FailureCause::TargetLost, reason),
            Phase::Halted(h) => (cause_of(h), format!("{h:?}")),
            _ => (FailureCause::TargetLost, "goal never in view".into()),
        }),
        End::Judged(verdict) => verdict.failure(),
    };
    let frames = frames.finish(plant);
    let (fingerprint, fingerprint_ticks) = fingerprinter.finish(deterministic::is_active());
    let failure = failure.or_else(|| {
        judge_delivery(
            model,
            plant,
            &goal.id,
            goal.height_m(),
            &goal_start,
            scenario.delivery.position_m,
        )
    });
    let (cause, detail) = match failure {
        Some((c, d)) => (Some(c), d),
        None => (None, String::new()),
    };
    let report = TrialReport {
        scene: scenario.name.clone(),
        seed: opts.seed,
        success: cause.is_none(),
        cause,
        detail,
        phases: task
            .log()
            .iter()
            .map(|tr| PhaseTime {
                phase: tr.to.name().to_string(),
                t_s: tr.t_s,
                reason: match &tr.to {
                    Phase::Halted(h) => Some(format!("{h:?}")),
                    _ => None,
                },
            })
            .collect(),
        duration_s: t,
        task_time_s: judge.task_time_s(),
        selections: operator.selections,
        fingerprint: Some(fingerprint),
    };
    let recording = recorder.and_then(|r| {
        let outcome = match &report.cause {
            None => format!("{end_text}; success"),
            Some(c) => format!("{end_text}; failed: {c:?}: {}", report.detail),
        };
        r.finish(&outcome).map_err(|e| e.to_string()).transpose()
    });
    TrialOutcome {
        report,
        weights: task.weights_log().to_vec(),
        velocities: task.velocities_log().to_vec(),
        trajectory: trajectory.rows,
        frames,
        recording,
        fingerprint_ticks,
    }
}

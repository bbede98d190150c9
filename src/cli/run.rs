//! `wmra run --backend hw`: the interactive go-to-and-pick-up task on the hardware backend,
//! with the operator at the terminal. With `--scene` (or an `[emulator]` section in the
//! configuration) the devices are the in-process emulators of that scene.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use nalgebra::Vector3;

use super::console_operator::ConsoleOperator;
use super::live::LiveArgs;
use super::{CliError, ModelArgs};
use crate::backend::hw::{HardwareBackend, HwConfig};
use crate::backend::safety::guarded;
use crate::backend::sim::scene::Scenario;
use crate::backend::{CameraFrame, Observation};
use crate::control::approach::ApproachParams;
use crate::control::distance::DistanceMode;
use crate::control::operator::Operator;
use crate::control::session::{Cycle, End, Judge, Observer, Session};
use crate::control::task::{Phase, TaskConfig, TaskMachine};
use crate::emulate::rig::Rig;
use crate::model::RobotModel;
use crate::record::{ControllerSetup, Recorder, RunFile, RunKind, Sinks};
use crate::trial::hil::loopback_addrs;
use crate::trial::runner::prepare;
use crate::vision::GoalImage;

/// Arguments of `wmra run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Backend: only `hw` (the simulator's trials are `wmra trial`).
    #[arg(long, default_value = "hw", value_parser = ["hw"])]
    pub backend: String,
    /// Hardware configuration.
    #[arg(long)]
    pub config: PathBuf,
    /// Run against emulated devices in this scene (its goal object is enrolled at its grasp
    /// pose, as a trial does).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The goal's enrolled image (PNG), on real hardware.
    #[arg(long)]
    pub goal: Option<PathBuf>,
    /// Width of the goal object as the camera sees it (m), on real hardware.
    #[arg(long)]
    pub goal_width_m: Option<f64>,
    /// Height of the goal object (m), on real hardware.
    #[arg(long)]
    pub goal_height_m: Option<f64>,
    /// Camera-to-goal-face distance at which the goal image was taken (m), on real hardware.
    #[arg(long)]
    pub grasp_depth_m: Option<f64>,
    /// Delivery point of the tool in base_link, `x,y,z` (m).
    #[arg(long, default_value = "0.55,0.15,0.7")]
    pub delivery_m: String,
    /// Where each prompt writes the camera frame to click on.
    #[arg(long, default_value = "select.png")]
    pub frame_out: PathBuf,
    /// Where the run is recorded (see `wmra replay`).
    #[arg(long, default_value = "run.mcap")]
    pub recording: PathBuf,
    /// Do not record the run.
    #[arg(long)]
    pub no_record: bool,
    /// The live view.
    #[command(flatten)]
    pub live: LiveArgs,
    /// Also save the LabJack failsafe script to the device's flash as its power-up script
    /// (LUA_SAVE_TO_FLASH, LUA_RUN_DEFAULT = 1).
    #[arg(long)]
    pub install_failsafe: bool,
}

fn usage(flag: &str, problem: impl std::fmt::Display) -> CliError {
    CliError::Usage {
        flag: flag.into(),
        problem: problem.to_string(),
    }
}

fn parse_delivery(text: &str) -> Result<Vector3<f64>, CliError> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| usage("--delivery-m", format!("{text:?}: {e}")))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(usage(
            "--delivery-m",
            format!("{text:?} is not x,y,z in metres"),
        )),
    }
}

/// The controller for real hardware, from the enrolled goal image on disk, with its
/// configuration and the goal frame (for the recording).
fn hardware_task(
    model: &RobotModel,
    args: &RunArgs,
) -> Result<(TaskMachine, TaskConfig, CameraFrame), CliError> {
    let path = args
        .goal
        .as_ref()
        .ok_or_else(|| usage("--goal", "required on real hardware (enroll it first)"))?;
    let img = image::open(path)
        .map_err(|e| usage("--goal", format!("{}: {e}", path.display())))?
        .to_rgb8();
    let frame = CameraFrame {
        t_s: 0.0,
        width_px: img.width(),
        height_px: img.height(),
        rgb: img.into_raw(),
    };
    let goal = GoalImage::from_frame(&frame)
        .map_err(|e| usage("--goal", format!("{}: {e}", path.display())))?;
    let positive = |flag: &str, v: Option<f64>| match v {
        Some(v) if v.is_finite() && v > 0.0 => Ok(v),
        Some(v) => Err(usage(flag, format!("{v} is not a positive length"))),
        None => Err(usage(flag, "required on real hardware")),
    };
    let config = TaskConfig {
        goal,
        goal_width_m: positive("--goal-width-m", args.goal_width_m)?,
        goal_height_m: positive("--goal-height-m", args.goal_height_m)?,
        grasp_depth_m: positive("--grasp-depth-m", args.grasp_depth_m)?,
        delivery_in_chair_m: parse_delivery(&args.delivery_m)?,
        distance_mode: DistanceMode::Fused,
        approach: ApproachParams::default(),
        method: crate::control::method::Method::default(),
    };
    let task = TaskMachine::new(model, config.clone())
        .ok_or_else(|| usage("--sensors", "no gripper IR sensor"))?;
    Ok((task, config, frame))
}

/// Why a console session stopped.
enum Stopped {
    /// The task is done at this time (s).
    Done(f64),
    /// Ctrl-C.
    Interrupted,
}

/// A console session ends when the task is done or at Ctrl-C.
struct UntilDone {
    interrupted: Arc<AtomicBool>,
}

impl<P: ?Sized> Judge<P> for UntilDone {
    type Verdict = Stopped;

    fn observed(&mut self, _obs: &Observation, _task: &TaskMachine) -> Option<Stopped> {
        self.interrupted
            .load(Ordering::SeqCst)
            .then_some(Stopped::Interrupted)
    }

    fn written(&mut self, cycle: &Cycle<'_>, _plant: &P) -> Option<Stopped> {
        if *cycle.task.phase() == Phase::Done {
            Some(Stopped::Done(cycle.obs.t_s))
        } else {
            self.interrupted
                .load(Ordering::SeqCst)
                .then_some(Stopped::Interrupted)
        }
    }
}

/// Runs the task until it is done, Ctrl-C, or a fault (which needs an explicit restart).
pub fn run(model: RobotModel, model_args: &ModelArgs, args: &RunArgs) -> Result<(), CliError> {
    let hw = HwConfig::load(&args.config, &model).map_err(|e| usage("--config", e))?;
    let config_dir = args.config.parent().map(PathBuf::from).unwrap_or_default();
    let scene = args
        .scene
        .clone()
        .or_else(|| hw.emulator.as_ref().map(|e| config_dir.join(&e.scene)));
    let mut info = model_args.run_info(RunKind::Hardware)?;
    info.hw_config = Some(
        RunFile::read(&args.config)
            .map_err(|e| usage("--config", format!("{}: {e}", args.config.display())))?,
    );
    info.scene = scene.clone();
    let (rig, hw, task, config, goal) = match scene {
        Some(path) => {
            let scenario = Scenario::load(&path)?;
            let dir = path.parent().map(PathBuf::from).unwrap_or_default();
            let rig = Rig::start(model.clone(), &scenario, &dir, &hw, loopback_addrs())
                .map_err(|e| usage("--scene", e))?;
            let goal = scenario
                .goal()
                .ok_or_else(|| usage("--scene", "the scenario has no goal object"))?;
            let start = rig
                .with_world(|w, _| w.object_pose(&goal.id))
                .ok_or_else(|| usage("--scene", "the goal object is not in the world"))?;
            let setup = prepare(
                &model,
                scenario,
                start,
                DistanceMode::Fused,
                crate::control::method::Method::default(),
                |pose| rig.render_at(pose),
            )
            .map_err(|e| usage("--scene", e))?;
            let hw = rig.config_for(&hw);
            info.scene_name = setup.scenario.name.clone();
            let goal = setup.frames[0].1.clone();
            (Some(rig), hw, setup.task, setup.config, goal)
        }
        None => {
            let (task, config, goal) = hardware_task(&model, args)?;
            (None, hw, task, config, goal)
        }
    };
    let live = args.live.start()?;
    let sinks = Sinks {
        file: (!args.no_record).then_some(args.recording.as_path()),
        live: live.as_ref(),
    };
    let mut recorder = if sinks.is_empty() {
        None
    } else {
        let setup = ControllerSetup::new(&config, &goal, hw.control.period_s);
        Some(Recorder::create(sinks, &model, &info, &setup)?)
    };
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .map_err(|e| usage("Ctrl-C", e))?;
    }
    let backend = HardwareBackend::connect_with(model.clone(), hw.clone(), args.install_failsafe)?;
    let mut robot = guarded(backend, hw.control.period_s)?;
    let mut operator = ConsoleOperator::new(args.frame_out.clone());
    let mut session = Session::new(&model, task, hw.control.period_s);
    let mut judge = UntilDone { interrupted };
    eprintln!("running; Ctrl-C stops the robot and exits");
    let end = {
        let mut recorded;
        let op: &mut dyn Operator<_> = match &recorder {
            Some(r) => {
                recorded = r.operator(&mut operator);
                &mut recorded
            }
            None => &mut operator,
        };
        let mut observers: Vec<&mut dyn Observer<_>> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        session.run(&mut robot, op, &mut observers, &mut judge)
    };
    drop(robot);
    drop(rig);
    if let Some(r) = recorder.take() {
        let outcome = match &end {
            End::Fault(e) => format!("fault: {e}"),
            End::GaveUp(reason) => format!("the operator gave up: {reason}"),
            End::Judged(Stopped::Done(t)) => format!("done at {t} s"),
            End::Judged(Stopped::Interrupted) => "interrupted (Ctrl-C)".to_string(),
        };
        match r.finish(&outcome) {
            Ok(None) => {}
            Ok(Some(s)) => eprintln!(
                "recording: {} ({} ticks, {:.1} MB)",
                s.path.display(),
                s.ticks,
                s.bytes as f64 / 1e6
            ),
            Err(e) => eprintln!("warning: the recording did not finish: {e}"),
        }
    }
    match end {
        End::Fault(e) => Err(e.into()),
        End::GaveUp(reason) => {
            eprintln!("the operator gave up: {reason}");
            Ok(())
        }
        End::Judged(Stopped::Done(t)) => {
            eprintln!("done at {t:.1} s: the object is at the delivery pose");
            Ok(())
        }
        End::Judged(Stopped::Interrupted) => Ok(()),
    }
}

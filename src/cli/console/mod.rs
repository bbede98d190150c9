//! `wmra console`: the operator's web console (the thesis's GUI as a page). It serves one page
//! and runs the identical controller behind it through the one [`Session`]: the person at the
//! page is the session's [`Operator`](crate::control::operator::Operator) ([`WebOperator`])
//! and its live view an [`Observer`] ([`LiveView`]). In the simulator the simulated time
//! follows the wall clock at `--speed` ([`Pacer`]); through the hardware path the backend keeps
//! its own real-time period. Every run is recorded ([`Recorder`], to `<out>/run.mcap`) as
//! `wmra trial` and `wmra run` record theirs. See docs/console.md.

mod control;
mod hub;
mod operator;
mod protocol;
mod server;
mod view;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use rand::Rng;

use super::live::LiveArgs;
use super::trial::{recording_line, trial_options};
use super::{CliError, ModelArgs};
use crate::backend::hw::HwConfig;
use crate::backend::sim::scene::Scenario;
use crate::backend::sim::CameraRig;
use crate::backend::Observation;
use crate::control::operator::Operator;
use crate::control::session::{Cycle, End, Judge, Observer, Session};
use crate::control::task::TaskMachine;
use crate::model::RobotModel;
use crate::record::{ControllerSetup, LiveServer, Recorder, RunFile, RunInfo, RunKind, Sinks};
use crate::trial::ground_truth::GroundTruth;
use crate::trial::hil::start_hil;
use crate::trial::judge::{judge_delivery, GroundTruthJudge, Verdict};
use crate::trial::plant::TrialPlant;
use crate::trial::runner::{start_sim, TrialError, TrialOptions, TrialSetup};
use hub::Hub;
use operator::WebOperator;
use protocol::{FrameHeader, ServerMessage};
use view::{jpeg, LiveView, Pacer};

/// Arguments of `wmra console`.
#[derive(Debug, clap::Args)]
pub struct ConsoleArgs {
    /// Backend: `sim` (the simulator, paced by the wall clock at `--speed`) or `hw` (the
    /// hardware backend against the devices of `--config`, which must have an `[emulator]`
    /// scene: the emulators are started in-process).
    #[arg(long, default_value = "sim", value_parser = ["sim", "hw"])]
    pub backend: String,
    /// Scenario file (simulator).
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Simulated seconds per wall second (simulator only; 1 is real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Hardware configuration for `--backend hw`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed the scenario is randomized with [default: the scenario's seed; 1 through the
    /// hardware path, as `wmra trial --backend hw`].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Address to serve the page on; port 0 picks a free one (the address is printed). Any
    /// address but loopback needs a token.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// The token every request must carry (`?token=`); on a non-loopback bind one is made up
    /// and printed when not given.
    #[arg(long)]
    pub token: Option<String>,
    /// Distance estimate: `fused` or `ir-only` (see `wmra trial --distance`).
    #[arg(long, default_value = "fused", value_parser = ["fused", "ir-only"])]
    pub distance: String,
    /// Controller: `generalized` or `thesis` (see `wmra trial --method`).
    #[arg(long, default_value = "generalized", value_parser = ["generalized", "thesis"])]
    pub method: String,
    /// Where each run is recorded: `<out>/run.mcap`, and the runs started again from the page
    /// `<out>/run_2.mcap`, `<out>/run_3.mcap`, ... (see `wmra replay`).
    #[arg(long, default_value = "console-out")]
    pub out: PathBuf,
    /// Do not record the runs to `<out>/run.mcap`.
    #[arg(long)]
    pub no_record: bool,
    /// The live view in the Foxglove app, beside the page.
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Where every run's topics go (the MCAP files in the output folder, the Foxglove live view,
/// or both), and the runs' description.
struct Record<'a> {
    /// The output folder, when the runs are recorded to files.
    out: Option<&'a Path>,
    /// The live view's server, when asked for.
    server: Option<&'a LiveServer>,
    info: &'a RunInfo,
}

impl Record<'_> {
    /// The file of the console's `run`-th run (from 1), when recording to files.
    fn file(&self, run: usize) -> Option<PathBuf> {
        let name = match run {
            0 | 1 => "run.mcap".to_string(),
            n => format!("run_{n}.mcap"),
        };
        self.out.map(|dir| dir.join(name))
    }
}

fn usage(flag: &str, problem: impl std::fmt::Display) -> CliError {
    CliError::Usage {
        flag: flag.into(),
        problem: problem.to_string(),
    }
}

/// The token the server requires: the one given, or on a non-loopback bind a new random one.
fn token_for(bind: &SocketAddr, given: Option<&str>) -> Result<Option<String>, CliError> {
    match given {
        Some("") => Err(usage("--token", "an empty token protects nothing")),
        Some(t) => Ok(Some(t.to_string())),
        None if bind.ip().is_loopback() => Ok(None),
        None => {
            let mut rng = rand::rng();
            Ok(Some(
                (0..16)
                    .map(|_| format!("{:02x}", rng.random::<u8>()))
                    .collect(),
            ))
        }
    }
}

/// Why a run of the console ended.
enum Ended {
    /// The trial's judge (the task done and held, or a collision in ground truth).
    Trial(Verdict),
    /// The person asked for a new run.
    Restart,
    /// Ctrl-C.
    Interrupted,
}

/// A console run ends as a trial does (from ground truth, with no time limit), or when the
/// person starts again, or at Ctrl-C.
struct ConsoleJudge<'h> {
    trial: GroundTruthJudge,
    hub: &'h Hub,
    interrupted: Arc<AtomicBool>,
}

impl<P: TrialPlant> Judge<P> for ConsoleJudge<'_> {
    type Verdict = Ended;

    fn observed(&mut self, obs: &Observation, task: &TaskMachine) -> Option<Ended> {
        if self.interrupted.load(Ordering::SeqCst) {
            return Some(Ended::Interrupted);
        }
        if self.hub.control().restart_asked() {
            return Some(Ended::Restart);
        }
        <GroundTruthJudge as Judge<P>>::observed(&mut self.trial, obs, task).map(Ended::Trial)
    }

    fn written(&mut self, cycle: &Cycle<'_>, plant: &P) -> Option<Ended> {
        self.trial.written(cycle, plant).map(Ended::Trial)
    }
}

/// One run (the `run`-th, from 1) of the task on `plant`, with the page as the operator,
/// until it is judged, the person starts again, or Ctrl-C: whether it succeeded and how it
/// ended, in words. An error when its recording cannot be started (before the robot moves).
#[allow(clippy::too_many_arguments)]
fn run_once<P: TrialPlant>(
    model: &RobotModel,
    hub: &Arc<Hub>,
    plant: &mut P,
    setup: TrialSetup,
    speed: Option<f64>,
    interrupted: &Arc<AtomicBool>,
    record: Option<&Record<'_>>,
    run: usize,
) -> Result<(bool, String), CliError> {
    if let Some((_, goal)) = setup.frames.first() {
        match jpeg(goal) {
            Ok(bytes) => hub.set_goal(
                &FrameHeader {
                    kind: "goal",
                    t_s: goal.t_s,
                    width_px: goal.width_px,
                    height_px: goal.height_px,
                    ellipse: None,
                    matches: None,
                },
                bytes,
            ),
            Err(e) => tracing::warn!(error = %e, "console: the goal image did not encode"),
        }
    }
    let period_s = plant.robot().config().control_period_s;
    let file = record.and_then(|r| r.file(run));
    let mut recorder = match record {
        Some(r) => {
            let (_, goal) = setup
                .frames
                .first()
                .ok_or_else(|| usage("--scene", "no goal image was enrolled"))?;
            let controller = ControllerSetup::new(&setup.config, goal, period_s);
            let mut info = r.info.clone();
            info.scene_name = setup.scenario.name.clone();
            let sinks = Sinks {
                file: file.as_deref(),
                live: r.server,
            };
            Some(Recorder::create(sinks, model, &info, &controller)?)
        }
        None => None,
    };
    let TrialSetup {
        scenario,
        goal,
        goal_start,
        task,
        ..
    } = setup;
    let mut ground_truth = recorder
        .as_ref()
        .map(|r| GroundTruth::new(r.context(), &scenario, model.chair.wheel_radius_m));
    let mut session = Session::new(model, task, period_s);
    hub.set_journal(recorder.as_ref().map(Recorder::notes));
    let mut operator = WebOperator::new(hub);
    let mut live = LiveView::new(hub, model);
    let mut pacer = speed.map(|s| Pacer::new(s, period_s));
    let mut judge = ConsoleJudge {
        trial: GroundTruthJudge::new(&goal.id, f64::INFINITY),
        hub,
        interrupted: interrupted.clone(),
    };
    hub.set_status(None);
    let end = {
        let mut recorded;
        let op: &mut dyn Operator<P> = match &recorder {
            Some(r) => {
                recorded = r.operator(&mut operator);
                &mut recorded
            }
            None => &mut operator,
        };
        let mut observers: Vec<&mut dyn Observer<P>> = vec![&mut live];
        if let Some(p) = pacer.as_mut() {
            observers.push(p);
        }
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        if let Some(g) = ground_truth.as_mut() {
            observers.push(g);
        }
        session.run(plant, op, &mut observers, &mut judge)
    };
    hub.set_journal(None);
    let t = session.t_s();
    let outcome = match end {
        End::Fault(e) => (false, format!("fault at {t:.1} s: {e}")),
        End::GaveUp(reason) => (false, format!("the operator gave up: {reason}")),
        End::Judged(Ended::Restart) => (false, format!("started again at {t:.1} s")),
        End::Judged(Ended::Interrupted) => (false, format!("interrupted at {t:.1} s")),
        End::Judged(Ended::Trial(verdict)) => {
            let failure = verdict.failure().or_else(|| {
                judge_delivery(
                    model,
                    plant,
                    &goal.id,
                    goal.height_m(),
                    &goal_start,
                    scenario.delivery.position_m,
                )
            });
            match failure {
                None => (
                    true,
                    format!("SUCCESS at {t:.1} s: the object is held at the delivery pose"),
                ),
                Some((cause, detail)) => (false, format!("FAILED ({cause:?}): {detail}")),
            }
        }
    };
    if let Some(r) = recorder {
        // Without a file (a live view only) there is nothing to report; the end goes to /log.
        let finished = r.finish(&outcome.1).transpose();
        if let Some(line) = recording_line(&finished.map(|f| f.map_err(|e| e.to_string()))) {
            eprintln!("console: {line}");
        }
    }
    Ok(outcome)
}

/// Runs the task again and again, as the person asks, on plants made by `start` (given the
/// previous one, to reuse what it can), until Ctrl-C.
fn serve_runs<P: TrialPlant>(
    model: &RobotModel,
    hub: &Arc<Hub>,
    speed: Option<f64>,
    interrupted: &Arc<AtomicBool>,
    record: Option<&Record<'_>>,
    mut start: impl FnMut(Option<P>) -> Result<(P, TrialSetup), TrialError>,
) -> Result<(), CliError> {
    let mut previous = None;
    let mut run = 0;
    loop {
        run += 1;
        hub.set_status(Some(&ServerMessage::Starting));
        let (mut plant, setup) = start(previous.take()).map_err(|e| usage("--scene", e))?;
        let (success, text) = run_once(
            model,
            hub,
            &mut plant,
            setup,
            speed,
            interrupted,
            record,
            run,
        )?;
        eprintln!("console: {text}");
        hub.set_status(Some(&ServerMessage::Outcome { success, text }));
        previous = Some(plant);
        loop {
            if interrupted.load(Ordering::SeqCst) {
                return Ok(());
            }
            if hub.control().take_restart() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The simulated runs: the scenario randomized by the seed, the camera rig kept from run to run.
fn sim_runs(
    model: &RobotModel,
    hub: &Arc<Hub>,
    scene: &Path,
    opts: &TrialOptions,
    speed: f64,
    interrupted: &Arc<AtomicBool>,
    record: Option<&Record<'_>>,
) -> Result<(), CliError> {
    let base = Scenario::load(scene)?;
    let base_dir = scene.parent().map(PathBuf::from).unwrap_or_default();
    serve_runs(model, hub, Some(speed), interrupted, record, |previous| {
        let rig = match previous.and_then(|p: crate::trial::runner::SimPlant| p.into_rig()) {
            Some(rig) => rig,
            None => CameraRig::new(model, &base, &base_dir)?,
        };
        start_sim(model, base.randomized(opts.seed), rig, opts)
    })
}

/// Serves the console until Ctrl-C (or SIGTERM, SIGHUP), recording every run.
pub fn run(model: RobotModel, model_args: &ModelArgs, args: &ConsoleArgs) -> Result<(), CliError> {
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 100.0) {
        return Err(usage(
            "--speed",
            format!("{} is not a speed in (0, 100]", args.speed),
        ));
    }
    let token = token_for(&args.bind, args.token.as_deref())?;
    let (hub, opts, hw) = if args.backend == "hw" {
        if args.speed != 1.0 {
            return Err(usage(
                "--speed",
                "the hardware path runs in real time (its backend keeps the control period)",
            ));
        }
        let path = args
            .config
            .as_ref()
            .ok_or_else(|| usage("--config", "--backend hw needs a hardware configuration"))?;
        let hw = HwConfig::load(path, &model).map_err(|e| usage("--config", e))?;
        if hw.emulator.is_none() {
            return Err(usage(
                "--config",
                format!(
                    "{} has no [emulator] scene; on the chair itself use `wmra run`",
                    path.display()
                ),
            ));
        }
        let opts = trial_options(
            &model,
            args.seed.unwrap_or(1),
            &args.distance,
            false,
            &args.method,
        )?;
        let run = format!(
            "hardware path against the emulators of {}, seed {}",
            path.display(),
            opts.seed
        );
        let dir = path.parent().map(PathBuf::from).unwrap_or_default();
        (Hub::new(run, None), opts, Some((hw, dir)))
    } else {
        let scenario = Scenario::load(&args.scene)?;
        let opts = trial_options(
            &model,
            args.seed.unwrap_or(scenario.seed),
            &args.distance,
            false,
            &args.method,
        )?;
        let run = format!(
            "simulator: {} ({}), seed {}",
            scenario.name,
            args.scene.display(),
            opts.seed
        );
        (Hub::new(run, Some(args.speed)), opts, None)
    };
    let hub = Arc::new(hub);
    let info = if args.no_record && args.live.foxglove.is_none() {
        None
    } else {
        let kind = if hw.is_some() {
            RunKind::Hil
        } else {
            RunKind::Sim
        };
        let mut info = model_args.run_info(kind)?;
        info.seed = Some(opts.seed);
        match (&hw, &args.config) {
            (Some((hw, dir)), Some(path)) => {
                info.scene = hw.emulator.as_ref().map(|e| dir.join(&e.scene));
                info.hw_config = Some(
                    RunFile::read(path)
                        .map_err(|e| usage("--config", format!("{}: {e}", path.display())))?,
                );
            }
            _ => info.scene = Some(args.scene.clone()),
        }
        Some(info)
    };
    if !args.no_record {
        std::fs::create_dir_all(&args.out)
            .map_err(|e| usage("--out", format!("{}: {e}", args.out.display())))?;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("console-web")
        .enable_all()
        .build()
        .map_err(|e| usage("--bind", format!("could not start the web server: {e}")))?;
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(args.bind))
        .map_err(|e| usage("--bind", format!("{}: {e}", args.bind)))?;
    let addr = listener
        .local_addr()
        .map_err(|e| usage("--bind", format!("{}: {e}", args.bind)))?;
    let app = server::router(hub.clone(), token.clone());
    runtime.spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::error!(error = %e, "console: the web server stopped");
        }
    });
    // Before the address is printed: whoever reads it may stop the console at once.
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .map_err(|e| usage("Ctrl-C", e))?;
    }
    let shown = if addr.ip().is_unspecified() {
        "HOST".to_string()
    } else {
        addr.ip().to_string()
    };
    let query = token.map_or(String::new(), |t| format!("?token={t}"));
    println!("console: http://{shown}:{}/{query}", addr.port());
    eprintln!("{}; Ctrl-C stops the robot and exits", hub.run);
    let server = args.live.start()?;
    let record = info.as_ref().map(|info| Record {
        out: (!args.no_record).then_some(args.out.as_path()),
        server: server.as_ref(),
        info,
    });
    let result = match hw {
        Some((hw, dir)) => serve_runs(
            &model,
            &hub,
            None,
            &interrupted,
            record.as_ref(),
            |previous| {
                drop(previous);
                start_hil(&model, &hw, &dir, &opts)
            },
        ),
        None => sim_runs(
            &model,
            &hub,
            &args.scene,
            &opts,
            args.speed,
            &interrupted,
            record.as_ref(),
        ),
    };
    runtime.shutdown_timeout(Duration::from_millis(500));
    result
}

//! The `wmra` command line.

mod check;
mod console;
mod console_operator;
mod deterministic;
mod diff_runs;
mod hw;
mod kinematics;
mod list;
mod live;
mod merge;
mod render;
mod replay;
mod run;
mod scenes;
mod sim;
mod trial;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::model::{default_sensors_path, default_urdf_path, ModelError, RobotModel};

/// The bundled kitchen scene, the default `--scene` (a data path: see [`crate::model::data`]).
pub const DEFAULT_SCENE: &str = "scenes/kitchen.toml";

/// Errors the command line reports before exiting with status 1.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The robot description did not load.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A scenario file did not load.
    #[error(transparent)]
    Scenario(#[from] crate::backend::sim::scene::ScenarioError),
    /// The backend faulted (the robot was stopped).
    #[error(transparent)]
    Backend(#[from] crate::backend::BackendError),
    /// A recording could not be written or read.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A replay's commands differ from the recorded ones.
    #[error("{0}")]
    Replay(String),
    /// Two runs' fingerprints differ (where, in words).
    #[error("{0}")]
    Diverged(String),
    /// A command-line value was malformed.
    #[error("{flag}: {problem}")]
    Usage {
        /// The flag at fault, e.g. `--joints-deg`.
        flag: String,
        /// What is wrong, with the value.
        problem: String,
    },
}

/// Digital twin of the USF 9-DoF wheelchair-mounted robotic arm.
#[derive(Debug, Parser)]
#[command(
    name = "wmra",
    version,
    about,
    after_help = "Data files (--urdf, --sensors, --scene, --config, --distribution and what they \
                  name) are read as given, else under $WMRA_DATA, else from the copies of urdf/ \
                  and scenes/ built into wmra."
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// Where the robot description comes from.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// URDF of the robot [default: urdf/wmra.urdf, the bundled one].
    #[arg(long, global = true)]
    pub urdf: Option<PathBuf>,
    /// Sensor parameters [default: sensors.toml beside the URDF].
    #[arg(long, global = true)]
    pub sensors: Option<PathBuf>,
}

impl ModelArgs {
    /// Loads and validates the robot model these arguments name.
    pub fn load(&self) -> Result<RobotModel, ModelError> {
        let (urdf, sensors) = self.paths();
        RobotModel::load(&urdf, &sensors)
    }

    /// The URDF and sensors.toml these arguments name.
    pub fn paths(&self) -> (PathBuf, PathBuf) {
        let urdf = self.urdf.clone().unwrap_or_else(default_urdf_path);
        let sensors = self
            .sensors
            .clone()
            .unwrap_or_else(|| default_sensors_path(&urdf));
        (urdf, sensors)
    }

    /// A recording's description of a run of `kind` with this model's files.
    pub fn run_info(
        &self,
        kind: crate::record::RunKind,
    ) -> Result<crate::record::RunInfo, CliError> {
        let (urdf, sensors) = self.paths();
        crate::record::RunInfo::new(kind, &urdf, &sensors).map_err(|e| CliError::Usage {
            flag: "--urdf".into(),
            problem: format!("{} or {}: {e}", urdf.display(), sensors.display()),
        })
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate the URDF and sensors.toml and print the joints and sensors.
    Check {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Forward kinematics, Jacobian and weighted least-norm solutions of the arm and chair.
    Kinematics {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// What to compute.
        #[command(subcommand)]
        query: kinematics::Query,
    },
    /// Drive the simulator open-loop for a while and print the final observation.
    Sim {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// What to run.
        #[command(flatten)]
        args: sim::SimArgs,
    },
    /// Run one automated go-to-and-pick-up trial in the simulator.
    Trial {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// The trial.
        #[command(flatten)]
        args: trial::TrialArgs,
    },
    /// Render a camera (eye-in-hand, stereo left or right) at the scenario's start (colour,
    /// optionally depth).
    Render {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// What to render.
        #[command(flatten)]
        args: render::RenderArgs,
    },
    /// Render an object's goal image from its grasp pose.
    Enroll {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// What to enroll.
        #[command(flatten)]
        args: render::EnrollArgs,
    },
    /// The hardware backend's devices.
    Hw {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// What to do.
        #[command(subcommand)]
        command: hw::HwCommand,
    },
    /// Run the simulator in real time behind emulators of the LabJack, the Galil and the camera.
    Emulate {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// The emulators.
        #[command(flatten)]
        args: hw::EmulateArgs,
    },
    /// Run the interactive go-to-and-pick-up task on the hardware backend (or its emulators).
    Run {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// The run.
        #[command(flatten)]
        args: run::RunArgs,
    },
    /// Serve the operator's web console (live video, goal selection, STOP, jog pad, plots)
    /// and run the task behind it, in the simulator or through the hardware path.
    Console {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// The console.
        #[command(flatten)]
        args: console::ConsoleArgs,
    },
    /// Generated scenes: scenario files drawn from a declared distribution.
    Scenes {
        /// What to do.
        #[command(subcommand)]
        command: scenes::ScenesCommand,
    },
    /// Replay a recording (run.mcap) through the identical controller and compare its commands
    /// with the recorded ones; exit 1 when any differs.
    Replay {
        /// Robot description [default: the one stored in the recording].
        #[command(flatten)]
        model: ModelArgs,
        /// The replay.
        #[command(flatten)]
        args: replay::ReplayArgs,
    },
    /// Compare two trials' fingerprints (their output folders or report.json files) and name
    /// the first tick and stream at which they differ; exit 1 when they differ.
    DiffRuns {
        /// The runs.
        #[command(flatten)]
        args: diff_runs::DiffRunsArgs,
    },
    /// Run a batch of trials in parallel (or one shard of it) and summarize them beside the
    /// thesis's results; `wmra trials merge` summarizes a batch run as shards.
    #[command(args_conflicts_with_subcommands = true)]
    Trials {
        /// Robot description.
        #[command(flatten)]
        model: ModelArgs,
        /// The batch.
        #[command(flatten)]
        args: trial::TrialsArgs,
        /// Merge shards instead of running a batch.
        #[command(subcommand)]
        command: Option<merge::TrialsCommand>,
    },
}

/// Runs a parsed command line, writing its output to stdout.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Check { model } => check::run(&model.load()?, &model.paths()),
        Command::Kinematics { model, query } => kinematics::run(&model.load()?, &query),
        Command::Sim { model, args } => sim::run(model.load()?, &args),
        Command::Trial { model, args } => {
            if args.deterministic {
                deterministic::enter()?;
            }
            trial::run(model.load()?, &model, &args)
        }
        Command::Trials {
            command: Some(command),
            ..
        } => merge::run(&command),
        Command::Trials { model, args, .. } => {
            if args.deterministic {
                deterministic::enter()?;
            }
            trial::run_batch_cli(&model, model.load()?, &args)
        }
        Command::Replay { model, args } => replay::run(&model, &args),
        Command::DiffRuns { args } => diff_runs::run(&args),
        Command::Render { model, args } => render::render(model.load()?, &args),
        Command::Enroll { model, args } => render::enroll(model.load()?, &args),
        Command::Hw { model, command } => hw::check(model.load()?, &command),
        Command::Emulate { model, args } => hw::emulate(model.load()?, &args),
        Command::Run { model, args } => run::run(model.load()?, &model, &args),
        Command::Console { model, args } => console::run(model.load()?, &model, &args),
        Command::Scenes { command } => scenes::run(&command),
    }
}

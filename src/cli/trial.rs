//! `wmra trial`: one automated go-to-and-pick-up trial in the simulator.

use std::path::{Path, PathBuf};

use super::live::LiveArgs;
use super::{CliError, ModelArgs};
use crate::backend::hw::HwConfig;
use crate::backend::sim::scene::Scenario;
use crate::backend::sim::CameraConfig;
use crate::control::distance::DistanceMode;
use crate::control::method::Method;
use crate::model::RobotModel;
use crate::record::{RecordStats, RunFile, RunKind, Sinks};
use crate::trial::batch::{run_batch_trials, run_scenes_recorded, BatchSpec, RecordBatch};
use crate::trial::classes::SceneClasses;
use crate::trial::fingerprints::{write_ticks, TICKS_FILE};
use crate::trial::hil::run_hil_trial_recorded;
use crate::trial::manifest::{
    sha256_file, trial_dir_name, BatchIdentity, BatchSource, Build, Inputs, ShardManifest,
    TrialEntry, FORMAT,
};
use crate::trial::plots::PlotError;
use crate::trial::report::{summarize, table, wall_line, write_trial};
use crate::trial::runner::{run_trial_recorded, RecordTo, TrialOptions};
use crate::trial::shard::Shard;
use crate::trial::summary::write_summary;

/// Arguments of `wmra trial`.
#[derive(Debug, clap::Args)]
pub struct TrialArgs {
    /// Scenario file.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Trial seed (the scenario is randomized within its ranges from it) [default: the scenario's seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where to write report.json, weights.csv and velocities.csv.
    #[arg(long, default_value = "trial-out")]
    pub out: PathBuf,
    /// Distance estimate: `fused` (IR + apparent size) or `ir-only` (the thesis's Z = 0.5/V).
    #[arg(long, default_value = "fused", value_parser = ["fused", "ir-only"])]
    pub distance: String,
    /// Fit the Bumblebee2 stereo pair (324x244 at its native rate): its disparity zones feed the
    /// potential field beside the platform IR sensors.
    #[arg(long)]
    pub stereo: bool,
    /// Controller: `generalized` (the departures for generated rooms in docs/controller.md) or
    /// `thesis` (Pence 2011 as written, with the shipped-scene departures).
    #[arg(long, default_value = "generalized", value_parser = ["generalized", "thesis"])]
    pub method: String,
    /// Backend: `sim` (the simulator, as fast as it runs) or `hw` (the hardware backend, in real
    /// time, against the devices of `--config`; with an `[emulator]` section, against
    /// emulators started in-process).
    #[arg(long, default_value = "sim", value_parser = ["sim", "hw"])]
    pub backend: String,
    /// Hardware configuration for `--backend hw`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Do not record the trial to `<out>/run.mcap` (see `wmra replay`).
    #[arg(long)]
    pub no_record: bool,
    /// The live view.
    #[command(flatten)]
    pub live: LiveArgs,
    /// Also write the fingerprint's running hashes every N ticks to `<out>/fingerprint.jsonl`,
    /// for `wmra diff-runs` to name the tick at which two runs part (docs/determinism.md).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub fingerprint_every: Option<u64>,
    /// End the trial (failed: timeout) after this much simulated time (s).
    #[arg(long, value_name = "S", default_value_t = 300.0)]
    pub max_time: f64,
    /// Run in the deterministic mode: the same trial on every x86-64 CPU with SSE4.1, at some
    /// cost in speed (docs/determinism.md).
    #[arg(long)]
    pub deterministic: bool,
}

/// The standard trial options with the thesis's camera, the chosen distance estimate and,
/// with `stereo`, the Bumblebee2 at half its native size.
pub(super) fn trial_options(
    model: &RobotModel,
    seed: u64,
    distance: &str,
    stereo: bool,
    method: &str,
) -> Result<TrialOptions, CliError> {
    let camera = model
        .sensors
        .camera("camera_optical")
        .map(|c| CameraConfig::thesis(&c.intrinsics))
        .ok_or_else(|| CliError::Usage {
            flag: "--sensors".into(),
            problem: "no camera on camera_optical".into(),
        })?;
    let mut opts = TrialOptions::standard(seed, camera);
    if distance == "ir-only" {
        opts.distance_mode = DistanceMode::IrOnly;
    }
    opts.method = match method {
        "generalized" => Method::Generalized,
        _ => Method::Thesis,
    };
    if stereo {
        let left = model
            .sensors
            .camera("stereo_left_optical")
            .ok_or_else(|| CliError::Usage {
                flag: "--stereo".into(),
                problem: "no camera on stereo_left_optical".into(),
            })?;
        let native = CameraConfig::native(&left.intrinsics);
        opts.stereo = Some(CameraConfig {
            width_px: native.width_px / 2,
            height_px: native.height_px / 2,
            ..native
        });
    }
    Ok(opts)
}

/// Prints each plot that was not written as a warning (the trial's data files were).
fn warn_plots(errors: &[PlotError]) {
    for e in errors {
        eprintln!("warning: plot not written: {e}");
    }
}

/// The line a finished recording prints, or its error as a warning.
pub fn recording_line(recording: &Option<Result<RecordStats, String>>) -> Option<String> {
    match recording {
        Some(Ok(r)) => Some(format!(
            "recording: {} ({} ticks, {} images, {:.1} MB)",
            r.path.display(),
            r.ticks,
            r.images,
            r.bytes as f64 / 1e6
        )),
        Some(Err(e)) => Some(format!("warning: the recording did not finish: {e}")),
        None => None,
    }
}

/// Runs the trial and prints its outcome.
pub fn run(model: RobotModel, model_args: &ModelArgs, args: &TrialArgs) -> Result<(), CliError> {
    let record_path = args.out.join("run.mcap");
    if !(args.max_time.is_finite() && args.max_time > 0.0) {
        return Err(CliError::Usage {
            flag: "--max-time".into(),
            problem: format!("{} is not a positive number of seconds", args.max_time),
        });
    }
    let limits = |mut opts: TrialOptions| {
        opts.max_time_s = args.max_time;
        opts.fingerprint_every = args.fingerprint_every;
        opts
    };
    let live = args.live.start()?;
    let sinks = Sinks {
        file: (!args.no_record).then_some(record_path.as_path()),
        live: live.as_ref(),
    };
    let outcome = if args.backend == "hw" {
        let path = args.config.as_ref().ok_or_else(|| CliError::Usage {
            flag: "--config".into(),
            problem: "--backend hw needs a hardware configuration".into(),
        })?;
        let hw = HwConfig::load(path, &model).map_err(|e| CliError::Usage {
            flag: "--config".into(),
            problem: e.to_string(),
        })?;
        let config_dir = path.parent().map(PathBuf::from).unwrap_or_default();
        let opts = trial_options(
            &model,
            args.seed.unwrap_or(1),
            &args.distance,
            args.stereo,
            &args.method,
        )
        .map(limits)?;
        let mut info = model_args.run_info(RunKind::Hil)?;
        info.hw_config = Some(RunFile::read(path).map_err(|e| CliError::Usage {
            flag: "--config".into(),
            problem: format!("{}: {e}", path.display()),
        })?);
        info.scene = hw.emulator.as_ref().map(|e| config_dir.join(&e.scene));
        let record = (!sinks.is_empty()).then_some(RecordTo { sinks, info: &info });
        run_hil_trial_recorded(&model, &hw, &config_dir, &opts, record).map_err(|e| {
            CliError::Usage {
                flag: "--config".into(),
                problem: e.to_string(),
            }
        })?
    } else {
        let scenario = Scenario::load(&args.scene)?;
        let base_dir = args.scene.parent().map(PathBuf::from).unwrap_or_default();
        let opts = trial_options(
            &model,
            args.seed.unwrap_or(scenario.seed),
            &args.distance,
            args.stereo,
            &args.method,
        )
        .map(limits)?;
        let mut info = model_args.run_info(RunKind::Sim)?;
        info.scene = Some(args.scene.clone());
        let record = (!sinks.is_empty()).then_some(RecordTo { sinks, info: &info });
        run_trial_recorded(&model, &scenario, &base_dir, &opts, &mut None, record).map_err(|e| {
            CliError::Usage {
                flag: "--scene".into(),
                problem: e.to_string(),
            }
        })?
    };
    let out_error = |e: std::io::Error| CliError::Usage {
        flag: "--out".into(),
        problem: format!("{}: {e}", args.out.display()),
    };
    let plot_errors = write_trial(
        &args.out,
        &outcome.report,
        &outcome.weights,
        &outcome.velocities,
        &outcome.trajectory,
        &outcome.frames,
    )
    .map_err(out_error)?;
    if args.fingerprint_every.is_some() {
        write_ticks(&args.out, &outcome.fingerprint_ticks).map_err(out_error)?;
    }
    warn_plots(&plot_errors);
    let r = &outcome.report;
    println!(
        "{}: seed {} {} in {:.1} s simulated (task time {}), {} selection(s)",
        r.scene,
        r.seed,
        if r.success { "SUCCESS" } else { "FAILED" },
        r.duration_s,
        r.task_time_s
            .map_or("-".to_string(), |t| format!("{t:.1} s")),
        r.selections
    );
    if let Some(c) = &r.cause {
        println!("cause: {c:?}: {}", r.detail);
    }
    for p in &r.phases {
        match &p.reason {
            Some(why) => println!("  {:>7.2} s  {} ({why})", p.t_s, p.phase),
            None => println!("  {:>7.2} s  {}", p.t_s, p.phase),
        }
    }
    println!("report: {}", args.out.join("report.json").display());
    if args.fingerprint_every.is_some() {
        println!(
            "fingerprint ticks: {} ({} rows)",
            args.out.join(TICKS_FILE).display(),
            outcome.fingerprint_ticks.len()
        );
    }
    if let Some(line) = recording_line(&outcome.recording) {
        println!("{line}");
    }
    Ok(())
}

/// Arguments of `wmra trials`.
#[derive(Debug, clap::Args)]
pub struct TrialsArgs {
    /// Scenario file.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Number of trials.
    #[arg(long, default_value_t = 30)]
    pub n: usize,
    /// Batch seed; each trial's seed is derived from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trials run in parallel.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Output folder: one sub-folder per trial, summary.json and summary.txt.
    #[arg(long, default_value = "trials-out")]
    pub out: PathBuf,
    /// Distance estimate: `fused` or `ir-only`.
    #[arg(long, default_value = "fused", value_parser = ["fused", "ir-only"])]
    pub distance: String,
    /// Fit the Bumblebee2 stereo pair (see `wmra trial --stereo`).
    #[arg(long)]
    pub stereo: bool,
    /// Controller: `generalized` or `thesis` (see `wmra trial --method`).
    #[arg(long, default_value = "generalized", value_parser = ["generalized", "thesis"])]
    pub method: String,
    /// Run N generated scenes instead of `--scene` (seeds `--seed`..`--seed` + N - 1, one
    /// trial each; see `wmra scenes generate`).
    #[arg(long, value_name = "N")]
    pub generated: Option<u64>,
    /// The distribution of `--generated` scenes.
    #[arg(long, default_value = super::scenes::DEFAULT_DISTRIBUTION)]
    pub distribution: PathBuf,
    /// Run only shard K of N: the trials whose index i has i mod N == K, with the seeds they
    /// have in the whole batch; writes them and `shard-K-of-N.json` (no summary) into `--out`,
    /// for `wmra trials merge` (see docs/batches.md).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Do not record each trial to `<out>/trial_NNN/run.mcap`.
    #[arg(long)]
    pub no_record: bool,
    /// Run in the deterministic mode (see `wmra trial --deterministic`).
    #[arg(long)]
    pub deterministic: bool,
    /// `all`: run the shipped scenes (kitchen, shelf, obstacle) under each kind of injected
    /// fault, `--n` trials per fault and scene (`--scene` and `--generated` are not used),
    /// and print the table fault x scene -> outcome (also in `<out>/summary.txt` and
    /// `summary.json`; see docs/scenes.md, "Faults").
    #[arg(long, value_parser = ["all"])]
    pub faults: Option<String>,
}

/// The scenes `--faults all` runs.
const FAULT_SCENES: [&str; 3] = [
    "scenes/kitchen.toml",
    "scenes/shelf.toml",
    "scenes/obstacle.toml",
];

/// `wmra trials --faults all`: every shipped scene under every fault preset, `--n` trials
/// each, on `--jobs` threads; prints the table and writes it to the batch's summary.
fn run_fault_matrix(model: &RobotModel, args: &TrialsArgs) -> Result<(), CliError> {
    use crate::trial::batch::{run_parallel, trial_seed};
    use crate::trial::faults::{fault_presets, fault_table, run_fault_trial, FaultCell};
    let template = trial_options(model, args.seed, &args.distance, args.stereo, &args.method)?;
    let mut runs = Vec::new();
    for path in FAULT_SCENES {
        let path = PathBuf::from(path);
        let base = Scenario::load(&path)?;
        let base_dir = path.parent().map(PathBuf::from).unwrap_or_default();
        for fault in fault_presets(&base) {
            for i in 0..args.n as u64 {
                runs.push((
                    path.clone(),
                    base.clone(),
                    base_dir.clone(),
                    fault.clone(),
                    i,
                ));
            }
        }
    }
    let progress = |k: usize, n: usize, r: &Result<FaultCell, CliError>| match r {
        Ok(cell) => eprintln!(
            "[{k}/{n}] {} on {}: {}{}",
            cell.fault,
            cell.scene,
            cell.outcome(),
            if cell.safe() { ", safe" } else { ", NOT SAFE" }
        ),
        Err(e) => eprintln!("[{k}/{n}] error: {e}"),
    };
    let results = run_parallel(runs.len(), args.jobs, &progress, |j, _| {
        let (path, base, base_dir, fault, i) = &runs[j];
        let opts = TrialOptions {
            seed: trial_seed(args.seed, *i),
            ..template
        };
        run_fault_trial(model, base, base_dir, &opts, fault).map_err(|e| CliError::Usage {
            flag: "--faults".into(),
            problem: format!("{} with {}: {e}", path.display(), fault.fault.kind()),
        })
    });
    let cells = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let io = |e: std::io::Error| CliError::Usage {
        flag: "--out".into(),
        problem: format!("{}: {e}", args.out.display()),
    };
    let text = fault_table(&cells);
    std::fs::create_dir_all(&args.out).map_err(io)?;
    let json = serde_json::to_string_pretty(&cells).map_err(|e| io(std::io::Error::other(e)))?;
    std::fs::write(args.out.join("summary.json"), json).map_err(io)?;
    std::fs::write(args.out.join("summary.txt"), &text).map_err(io)?;
    print!("{text}");
    Ok(())
}

/// Prints one finished trial of a batch.
fn progress_line(k: usize, n: usize, r: &crate::trial::batch::TrialResult) {
    match r {
        Ok(o) => eprintln!(
            "[{k}/{n}] seed {} {} {:.1} s simulated{}",
            o.report.seed,
            if o.report.success {
                "SUCCESS"
            } else {
                "FAILED "
            },
            o.report.duration_s,
            o.report
                .cause
                .as_ref()
                .map_or(String::new(), |c| format!(" ({c:?}: {})", o.report.detail))
        ),
        Err(e) => eprintln!("[{k}/{n}] error: {e}"),
    }
}

/// What a batch runs on: one scenario, or generated scenes (those of the shard).
enum BatchScenes {
    /// One scenario, randomized per trial.
    Scene(Box<Scenario>, PathBuf),
    /// The shard's generated scenes, in index order, and where their labels resolve.
    Generated(Vec<Scenario>, PathBuf),
}

/// Runs a batch (or the shard `--shard K/N` of it) and prints the table beside the thesis's
/// numbers. A whole batch writes `summary.json` and `summary.txt`; a shard writes its manifest
/// instead, for `wmra trials merge`.
pub fn run_batch_cli(
    model_args: &ModelArgs,
    model: RobotModel,
    args: &TrialsArgs,
) -> Result<(), CliError> {
    if args.faults.is_some() {
        return run_fault_matrix(&model, args);
    }
    let template = trial_options(&model, args.seed, &args.distance, args.stereo, &args.method)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let total = args.generated.unwrap_or(args.n as u64);
    let indices: Vec<u64> = shard.indices(total).collect();
    let mut info = model_args.run_info(RunKind::Sim)?;
    let started = std::time::Instant::now();
    let (name, scenes) = match args.generated {
        Some(n) => {
            let (scenes, base_dir) =
                super::scenes::generated(&args.distribution, args.seed, &indices)?;
            info.scene = Some(args.distribution.clone());
            let name = format!(
                "generated {}..{}",
                args.seed,
                args.seed + n.saturating_sub(1)
            );
            (name, BatchScenes::Generated(scenes, base_dir))
        }
        None => {
            let scenario = Scenario::load(&args.scene)?;
            let base_dir = args.scene.parent().map(PathBuf::from).unwrap_or_default();
            info.scene = Some(args.scene.clone());
            (
                scenario.name.clone(),
                BatchScenes::Scene(Box::new(scenario), base_dir),
            )
        }
    };
    let record = (!args.no_record).then_some(RecordBatch {
        dir: &args.out,
        info: &info,
    });
    let outcomes = match &scenes {
        BatchScenes::Generated(scenes, base_dir) => run_scenes_recorded(
            &model,
            scenes,
            &indices,
            base_dir,
            template,
            args.jobs,
            record,
            &progress_line,
        ),
        BatchScenes::Scene(scenario, base_dir) => {
            let spec = BatchSpec {
                scenario,
                base_dir,
                template,
                seed: args.seed,
                n: args.n,
                jobs: args.jobs,
            };
            run_batch_trials(&model, &spec, &indices, record, &progress_line)
        }
    };
    let n = outcomes.len();
    let wall = started.elapsed().as_secs_f64();
    let mut reports = Vec::new();
    let (mut recorded, mut recorded_bytes) = (0, 0);
    for (&i, o) in indices.iter().zip(outcomes) {
        let o = o.map_err(|e| CliError::Usage {
            flag: match scenes {
                BatchScenes::Generated(..) => "--generated",
                BatchScenes::Scene(..) => "--scene",
            }
            .into(),
            problem: e.to_string(),
        })?;
        let dir = args.out.join(trial_dir_name(i));
        let plot_errors = write_trial(
            &dir,
            &o.report,
            &o.weights,
            &o.velocities,
            &o.trajectory,
            &o.frames,
        )
        .map_err(|e| CliError::Usage {
            flag: "--out".into(),
            problem: format!("{}: {e}", dir.display()),
        })?;
        warn_plots(&plot_errors);
        match &o.recording {
            Some(Ok(r)) => {
                recorded += 1;
                recorded_bytes += r.bytes;
            }
            Some(Err(_)) => eprintln!(
                "trial {i}: {}",
                recording_line(&o.recording).unwrap_or_default()
            ),
            None => {}
        }
        reports.push(o.report);
    }
    let io = |e: std::io::Error| CliError::Usage {
        flag: "--out".into(),
        problem: format!("{}: {e}", args.out.display()),
    };
    let classes: Option<Vec<SceneClasses>> = match &scenes {
        BatchScenes::Generated(scenes, _) => Some(scenes.iter().map(SceneClasses::of).collect()),
        BatchScenes::Scene(..) => None,
    };
    // Wall time per trial with `jobs` in parallel: total wall time x jobs / n.
    let per_trial = wall * args.jobs.max(1) as f64 / n.max(1) as f64;
    match args.shard {
        None => {
            let text = write_summary(&args.out, &name, &reports, classes.as_deref()).map_err(io)?;
            print!("{text}{}", wall_line(per_trial));
        }
        Some(shard) => {
            let manifest =
                shard_manifest(model_args, args, shard, name, &indices, &reports, classes)?;
            std::fs::create_dir_all(&args.out).map_err(io)?;
            let path = manifest.save(&args.out).map_err(io)?;
            let summary = summarize(&format!("{} shard {shard}", manifest.batch.name), &reports);
            print!("{}{}", table(&summary), wall_line(per_trial));
            println!("shard manifest: {}", path.display());
        }
    }
    if recorded > 0 {
        println!(
            "recordings: {recorded} in {}/trial_NNN/run.mcap, {:.1} MB in all ({:.1} MB a trial)",
            args.out.display(),
            recorded_bytes as f64 / 1e6,
            recorded_bytes as f64 / 1e6 / recorded as f64
        );
    }
    Ok(())
}

/// The manifest of shard `shard` of the batch `args` describes, which ran the trials
/// `indices` (in that order) and got `reports`.
fn shard_manifest(
    model_args: &super::ModelArgs,
    args: &TrialsArgs,
    shard: Shard,
    name: String,
    indices: &[u64],
    reports: &[crate::trial::report::TrialReport],
    classes: Option<Vec<SceneClasses>>,
) -> Result<ShardManifest, CliError> {
    let digest = |flag: &str, path: &Path| {
        sha256_file(path).map_err(|e| CliError::Usage {
            flag: flag.into(),
            problem: format!("{}: {e}", path.display()),
        })
    };
    let (urdf, sensors) = model_args.paths();
    let (source, source_kind) = match args.generated {
        Some(_) => (
            &args.distribution,
            BatchSource::Generated {
                distribution_sha256: digest("--distribution", &args.distribution)?,
            },
        ),
        None => (
            &args.scene,
            BatchSource::Scene {
                sha256: digest("--scene", &args.scene)?,
            },
        ),
    };
    let mut classes = classes.map(Vec::into_iter);
    let trials = indices
        .iter()
        .zip(reports)
        .map(|(&index, r)| TrialEntry {
            index,
            seed: r.seed,
            dir: trial_dir_name(index),
            scene: classes.as_mut().and_then(Iterator::next),
        })
        .collect();
    Ok(ShardManifest {
        format: FORMAT.to_string(),
        batch: BatchIdentity {
            name,
            seed: args.seed,
            n: args.generated.unwrap_or(args.n as u64),
            source: source_kind,
            distance: args.distance.clone(),
            method: args.method.clone(),
            stereo: args.stereo,
            deterministic: args.deterministic,
            urdf_sha256: digest("--urdf", &urdf)?,
            sensors_sha256: digest("--sensors", &sensors)?,
        },
        inputs: Inputs {
            source: source.display().to_string(),
            urdf: urdf.display().to_string(),
            sensors: sensors.display().to_string(),
        },
        build: Build::this_binary(),
        shard,
        trials,
    })
}

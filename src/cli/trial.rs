//! `wmra trial`: one automated go-to-and-pick-up trial in the simulator.

use std::path::PathBuf;

use super::CliError;
use crate::backend::sim::scene::Scenario;
use crate::backend::sim::CameraConfig;
use crate::control::distance::DistanceMode;
use crate::model::RobotModel;
use crate::trial::report::write_trial;
use crate::trial::runner::{run_trial, TrialOptions};

/// Arguments of `wmra trial`.
#[derive(Debug, clap::Args)]
pub struct TrialArgs {
    /// Scenario file.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/kitchen.toml"))]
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
}

/// Runs the trial and prints its outcome.
pub fn run(model: RobotModel, args: &TrialArgs) -> Result<(), CliError> {
    let scenario = Scenario::load(&args.scene)?;
    let base_dir = args.scene.parent().map(PathBuf::from).unwrap_or_default();
    let camera = model
        .sensors
        .camera("camera_optical")
        .map(|c| CameraConfig::thesis(&c.intrinsics))
        .ok_or_else(|| CliError::Usage {
            flag: "--sensors".into(),
            problem: "no camera on camera_optical".into(),
        })?;
    let mut opts = TrialOptions::standard(args.seed.unwrap_or(scenario.seed), camera);
    if args.distance == "ir-only" {
        opts.distance_mode = DistanceMode::IrOnly;
    }
    let outcome = run_trial(&model, &scenario, &base_dir, &opts).map_err(|e| CliError::Usage {
        flag: "--scene".into(),
        problem: e.to_string(),
    })?;
    write_trial(
        &args.out,
        &outcome.report,
        &outcome.weights,
        &outcome.velocities,
        &outcome.frames,
    )
    .map_err(|e| CliError::Usage {
        flag: "--out".into(),
        problem: format!("{}: {e}", args.out.display()),
    })?;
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
        println!("  {:>7.2} s  {}", p.t_s, p.phase);
    }
    println!("report: {}", args.out.join("report.json").display());
    Ok(())
}

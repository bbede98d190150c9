//! `wmra diff-runs A B`: the first tick and stream at which two trials' fingerprints differ.

use std::path::PathBuf;

use super::CliError;
use crate::record::first_divergence;
use crate::trial::fingerprints::{load, TrialPrint};

/// Arguments of `wmra diff-runs`.
#[derive(Debug, clap::Args)]
pub struct DiffRunsArgs {
    /// Run A: a trial's output folder or its report.json (with fingerprint.jsonl beside it,
    /// from `wmra trial --fingerprint-every N`, the tick is pinned down).
    pub a: PathBuf,
    /// Run B, as run A.
    pub b: PathBuf,
}

/// Compares the runs and prints where they part; an error (exit 1) when they differ.
pub fn run(args: &DiffRunsArgs) -> Result<(), CliError> {
    let read = |flag: &str, path: &PathBuf| {
        load(path).map_err(|e| CliError::Usage {
            flag: flag.into(),
            problem: e.to_string(),
        })
    };
    let (a, b) = (read("A", &args.a)?, read("B", &args.b)?);
    let print = |t: &TrialPrint| {
        format!(
            "{}: {} ticks, {} phases{}",
            t.report.display(),
            t.fingerprint.ticks,
            t.fingerprint.phases.len(),
            if t.rows.is_empty() {
                String::new()
            } else {
                format!(", {} tick rows", t.rows.len())
            }
        )
    };
    println!("A: {}", print(&a));
    println!("B: {}", print(&b));
    match first_divergence(a.run(), b.run()) {
        None => {
            println!("identical");
            Ok(())
        }
        Some(d) => Err(CliError::Diverged(format!("the runs differ: {d}"))),
    }
}

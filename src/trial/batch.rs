//! A batch of trials, run in parallel, with per-trial seeds derived from the batch seed.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use super::runner::{run_trial_on, TrialError, TrialOptions, TrialOutcome};
use crate::backend::sim::scene::Scenario;
use crate::model::RobotModel;

/// The seed of trial `index` of a batch seeded with `batch_seed` (SplitMix64, so neighbouring
/// batch seeds give unrelated trials).
pub fn trial_seed(batch_seed: u64, index: u64) -> u64 {
    let mut z = batch_seed.wrapping_add(index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One trial's result.
pub type TrialResult = Result<TrialOutcome, TrialError>;

/// What a batch runs.
#[derive(Debug, Clone, Copy)]
pub struct BatchSpec<'a> {
    /// The scenario (each trial randomizes it with its own seed).
    pub scenario: &'a Scenario,
    /// Where its textures resolve.
    pub base_dir: &'a Path,
    /// Options shared by every trial (the seed is replaced per trial).
    pub template: TrialOptions,
    /// The batch seed.
    pub seed: u64,
    /// Number of trials.
    pub n: usize,
    /// Trials run in parallel.
    pub jobs: usize,
}

/// Runs the batch; `progress` is called as each trial finishes with (finished so far, n, its
/// result). The results come back in trial order.
pub fn run_batch(
    model: &RobotModel,
    spec: &BatchSpec,
    progress: &(dyn Fn(usize, usize, &TrialResult) + Sync),
) -> Vec<TrialResult> {
    let BatchSpec {
        scenario,
        base_dir,
        template,
        seed: batch_seed,
        n,
        jobs,
    } = *spec;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            scope.spawn(|| {
                // Each worker renders all its trials with one rig (see `CameraRig`).
                let mut rig = None;
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= n {
                        break;
                    }
                    let opts = TrialOptions {
                        seed: trial_seed(batch_seed, i as u64),
                        ..template
                    };
                    let outcome = run_trial_on(model, scenario, base_dir, &opts, &mut rig);
                    let finished = done.fetch_add(1, Ordering::SeqCst) + 1;
                    progress(finished, n, &outcome);
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(outcome);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

//! Cost of `wmra trials merge` on 1,000 trials' results in 10 shards (target: under 1 s):
//! listing and checking the manifests, reading the 1,000 `report.json` files and writing
//! `summary.json` and `summary.txt` with the class table of generated scenes. The results are
//! synthetic (written once by the bench): the merge's cost does not depend on what the trials
//! did.

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use wmra::trial::classes::SceneClasses;
use wmra::trial::manifest::{
    trial_dir_name, BatchIdentity, BatchSource, Build, Inputs, ShardManifest, TrialEntry, FORMAT,
};
use wmra::trial::merge::{find_manifests, merge};
use wmra::trial::report::{FailureCause, PhaseTime, TrialReport};
use wmra::trial::shard::Shard;
use wmra::trial::summary::write_summary;

const TRIALS: u64 = 1_000;
const SHARDS: u64 = 10;
const SEED: u64 = 1_000_000;

/// A trial's report: every fourth fails with one of three causes.
fn report(i: u64) -> TrialReport {
    let seed = SEED + i;
    let t = 30.0 + (i % 17) as f64 * 1.35;
    let phases = ["approach", "grasp", "close", "lift", "deliver", "done"];
    let failed = i % 4 == 3;
    let cause = [
        FailureCause::TargetLost,
        FailureCause::Collision,
        FailureCause::KeepOut,
    ][(i % 3) as usize]
        .clone();
    TrialReport {
        scene: format!("generated-{seed}"),
        seed,
        success: !failed,
        cause: failed.then_some(cause),
        detail: if failed {
            format!("synthetic failure of trial {i} at {t:.2} s")
        } else {
            String::new()
        },
        phases: phases
            .iter()
            .enumerate()
            .map(|(k, p)| PhaseTime {
                phase: p.to_string(),
                t_s: t * k as f64 / 5.0,
                reason: None,
            })
            .collect(),
        duration_s: t + 1.0,
        task_time_s: (!failed).then_some(t),
        selections: 1,
        fingerprint: None,
    }
}

/// The classes of trial `i`'s scene.
fn classes(i: u64) -> SceneClasses {
    let pick = |values: &[&str], k: u64| values[(k % values.len() as u64) as usize].to_string();
    SceneClasses {
        scene: format!("generated-{}", SEED + i),
        classes: [
            pick(&["pattern", "photo", "text"], i),
            pick(&["table", "shelf", "counter"], i / 3),
            pick(&["0.45-0.6 m", "0.6-0.8 m", "0.8-1.0 m"], i / 7),
            pick(&["0", "1-2", "3-6"], i / 2),
            pick(&["0", "1", "2"], i / 5),
            pick(&["< 0.01", "0.01-0.02", ">= 0.02"], i / 11),
            pick(&["< 20 deg", "20-30 deg", ">= 30 deg"], i / 13),
        ],
    }
}

/// Writes the 1,000 trials and the 10 manifests into `dir`.
fn write_batch(dir: &Path) {
    let batch = BatchIdentity {
        name: format!("generated {SEED}..{}", SEED + TRIALS - 1),
        seed: SEED,
        n: TRIALS,
        source: BatchSource::Generated {
            distribution_sha256: "0".repeat(64),
        },
        distance: "fused".into(),
        method: "generalized".into(),
        stereo: false,
        deterministic: false,
        urdf_sha256: "1".repeat(64),
        sensors_sha256: "2".repeat(64),
    };
    for k in 0..SHARDS {
        let shard = Shard::new(k, SHARDS).expect("valid shard");
        let trials = shard
            .indices(TRIALS)
            .map(|i| {
                let d = dir.join(trial_dir_name(i));
                std::fs::create_dir_all(&d).expect("trial folder");
                let json = serde_json::to_string_pretty(&report(i)).expect("report serializes");
                std::fs::write(d.join("report.json"), json).expect("report written");
                TrialEntry {
                    index: i,
                    seed: SEED + i,
                    dir: trial_dir_name(i),
                    scene: Some(classes(i)),
                }
            })
            .collect();
        ShardManifest {
            format: FORMAT.into(),
            batch: batch.clone(),
            inputs: Inputs {
                source: "scenes/distribution.toml".into(),
                urdf: "urdf/wmra.urdf".into(),
                sensors: "urdf/sensors.toml".into(),
            },
            build: Build::this_binary(),
            shard,
            trials,
        }
        .save(dir)
        .expect("manifest written");
    }
}

fn merge_bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("wmra-bench-merge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_batch(&dir);
    let dirs: Vec<PathBuf> = vec![dir.clone()];
    let mut group = c.benchmark_group("merge");
    group.sample_size(10);
    group.bench_function("merge_1000_trials_10_shards", |b| {
        b.iter(|| {
            let manifests = find_manifests(&dirs).expect("manifests found");
            let batch = merge(&manifests).expect("shards merge");
            assert_eq!(batch.reports.len(), TRIALS as usize);
            write_summary(&dir, &batch.name, &batch.reports, batch.scenes.as_deref())
                .expect("summary written")
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, merge_bench);
criterion_main!(benches);

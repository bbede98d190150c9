//! Whole go-to-and-pick-up trials in the simulator, judged from ground truth.

use std::path::Path;

use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::CameraConfig;
use wmra::model::RobotModel;
use wmra::trial::batch::{run_batch, BatchSpec};
use wmra::trial::runner::{run_trial, TrialOptions};

fn scene(name: &str) -> (Scenario, std::path::PathBuf) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    (Scenario::load(&dir.join(name)).unwrap(), dir)
}

fn options(seed: u64, m: &RobotModel) -> TrialOptions {
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    TrialOptions::standard(seed, CameraConfig::thesis(&k))
}

#[test]
fn a_trial_on_the_default_scene_succeeds_and_the_same_seed_gives_the_same_report() {
    let m = RobotModel::load_default().unwrap();
    let (s, dir) = scene("kitchen.toml");
    let a = run_trial(&m, &s, &dir, &options(s.seed, &m)).unwrap();
    assert!(
        a.report.success,
        "{:?}: {}",
        a.report.cause, a.report.detail
    );
    let phases: Vec<&str> = a.report.phases.iter().map(|p| p.phase.as_str()).collect();
    assert_eq!(phases.first(), Some(&"approach"));
    assert!(
        phases.ends_with(&["grasp", "close", "lift", "deliver", "done"]),
        "{phases:?}"
    );
    let t = a.report.task_time_s.unwrap();
    assert!(t < 136.0, "task time {t} s, the thesis's mean was 136 s");
    assert!(!a.weights.is_empty() && !a.velocities.is_empty());
    let b = run_trial(&m, &s, &dir, &options(s.seed, &m)).unwrap();
    assert_eq!(a.report, b.report);
}

#[test]
fn a_reduced_batch_on_the_kitchen_scene_mostly_succeeds() {
    let m = RobotModel::load_default().unwrap();
    let (s, dir) = scene("kitchen.toml");
    let spec = BatchSpec {
        scenario: &s,
        base_dir: &dir,
        template: options(0, &m),
        seed: 1,
        n: 4,
        jobs: 2,
    };
    let results = run_batch(&m, &spec, &|_, _, _| {});
    let reports: Vec<_> = results.into_iter().map(|r| r.unwrap().report).collect();
    let ok = reports.iter().filter(|r| r.success).count();
    let causes: Vec<_> = reports.iter().map(|r| (&r.cause, &r.detail)).collect();
    assert!(ok >= 3, "{ok}/4 succeeded: {causes:?}");
}

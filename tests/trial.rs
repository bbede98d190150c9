//! Whole go-to-and-pick-up trials in the simulator, judged from ground truth.

use std::path::Path;

use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::CameraConfig;
use wmra::model::RobotModel;
use wmra::trial::batch::{run_batch, BatchSpec};
use wmra::trial::plots::{
    register_font_file, PlotError, PLOT_WIDTH_PX, VELOCITIES_HEIGHT_PX, WEIGHTS_HEIGHT_PX,
};
use wmra::trial::report::write_trial;
use wmra::trial::runner::{run_trial_on, TrialOptions};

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
    // The second run renders with the camera rig the first left behind, as a batch's worker
    // does: the same seed must still give the same trial.
    let mut rig = None;
    let a = run_trial_on(&m, &s, &dir, &options(s.seed, &m), &mut rig).unwrap();
    assert!(rig.is_some(), "the trial hands its camera rig back");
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
    let b = run_trial_on(&m, &s, &dir, &options(s.seed, &m), &mut rig).unwrap();
    assert_eq!(a.report, b.report);
    assert_eq!(a.velocities, b.velocities);

    let out = std::env::temp_dir().join(format!("wmra-trial-plots-{}", std::process::id()));
    let plot_errors = write_trial(
        &out,
        &a.report,
        &a.weights,
        &a.velocities,
        &a.trajectory,
        &a.frames,
    )
    .unwrap();
    assert!(plot_errors.is_empty(), "{plot_errors:?}");
    for (file, height) in [
        ("weights.png", WEIGHTS_HEIGHT_PX),
        ("velocities.png", VELOCITIES_HEIGHT_PX),
    ] {
        let png = image::open(out.join(file)).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (PLOT_WIDTH_PX, height), "{file}");
        // The plot area (inside the axis labels and the captions) holds drawn lines: count the
        // pixels that are neither white background nor grey mesh.
        let coloured = png
            .enumerate_pixels()
            .filter(|(x, y, _)| *x > 90 && *x < PLOT_WIDTH_PX - 20 && *y > 50 && *y < height - 50)
            .filter(|(_, _, p)| {
                let [r, g, b] = p.0;
                r.max(g).max(b) - r.min(g).min(b) > 60
            })
            .count();
        assert!(coloured > 2000, "{file}: only {coloured} coloured pixels");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_missing_plot_font_is_an_error_naming_its_path() {
    let path = Path::new("/nonexistent/wmra/NoSuchFont.ttf");
    let e = register_font_file(path).unwrap_err();
    assert!(matches!(e, PlotError::FontMissing { .. }), "{e:?}");
    assert!(
        e.to_string().contains("/nonexistent/wmra/NoSuchFont.ttf"),
        "{e}"
    );
}

/// Runs `n` trials of `name` (batch seed 1, 2 jobs): how many succeeded, and every outcome.
fn batch(name: &str, n: usize) -> (usize, Vec<String>) {
    let m = RobotModel::load_default().unwrap();
    let (s, dir) = scene(name);
    let spec = BatchSpec {
        scenario: &s,
        base_dir: &dir,
        template: options(0, &m),
        seed: 1,
        n,
        jobs: 2,
    };
    let reports: Vec<_> = run_batch(&m, &spec, &|_, _, _| {})
        .into_iter()
        .map(|r| r.unwrap().report)
        .collect();
    let ok = reports.iter().filter(|r| r.success).count();
    let outcomes = reports
        .iter()
        .map(|r| format!("seed {}: {:?} {}", r.seed, r.cause, r.detail))
        .collect();
    (ok, outcomes)
}

/// The controller issue's reduced CI batch on the kitchen: 6 trials. The simulated trials are
/// deterministic, so the count is exact: a change of the controller that changes it must
/// change this number knowingly.
#[test]
fn a_reduced_batch_of_six_kitchen_trials_passes_all_six() {
    let (ok, outcomes) = batch("kitchen.toml", 6);
    assert_eq!(ok, 6, "{ok}/6 succeeded: {outcomes:?}");
}

/// The same on the obstacle scene, exactly: 5 of 6. Since the generalized grasp filters its
/// SIFT matches by RANSAC over all of them (`vision::MatchFilter::Ransac`), seed
/// 14072917602864530048 ends with the forearm on the table top at 35.65 s, as seed
/// 11904322950028659555 of the 30 did before; of the 30, seed 9648886400068060533 (the cup) now
/// succeeds, so the scene stays at 28/30.
#[test]
fn a_reduced_batch_of_six_obstacle_trials_passes_five() {
    let (ok, outcomes) = batch("obstacle.toml", 6);
    assert_eq!(ok, 5, "{ok}/6 succeeded: {outcomes:?}");
}

/// Fixed bug: on the shelf the approach held the goal near the image centre, which put the
/// paddles (below the camera) at the height of the goal's support board, and every trial
/// drove a paddle into it. The approach now holds the paddles at the grasp height.
#[test]
fn shelf_trials_keep_the_paddles_off_the_support_board() {
    let (ok, outcomes) = batch("shelf.toml", 4);
    assert_eq!(ok, 4, "{outcomes:?}");
}

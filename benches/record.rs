//! What recording costs and how fast a replay runs (docs/recording.md): the default kitchen
//! trial run without and with its recording, alternately (the same camera rig for all, so
//! both pay the same rendering), then its recording read back and replayed through the
//! identical controller. Prints the wall times, the overhead and the file's size; for the
//! one-core figure run it as `taskset -c 0 cargo bench --bench record`.

use std::path::Path;
use std::time::Instant;

use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::CameraConfig;
use wmra::model::RobotModel;
use wmra::record::{replay, Recording, RunInfo, RunKind};
use wmra::trial::runner::{run_trial_recorded, RecordTo, TrialOptions};

/// Trials of each kind (the median is printed).
const ROUNDS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene_path = root.join("scenes/kitchen.toml");
    let model = RobotModel::load_default().expect("model loads");
    let scenario = Scenario::load(&scene_path).expect("kitchen loads");
    let camera = model
        .sensors
        .camera("camera_optical")
        .map(|c| CameraConfig::thesis(&c.intrinsics))
        .expect("eye camera");
    let opts = TrialOptions::standard(scenario.seed, camera);
    let mut info = RunInfo::bundled(RunKind::Sim).expect("model files");
    info.scene = Some(scene_path.clone());
    let dir = std::env::temp_dir().join(format!("wmra-bench-record-{}", std::process::id()));
    let path = dir.join("run.mcap");
    let mut rig = None;
    let mut trial = |record: bool| {
        let to = record.then_some(RecordTo::file(&path, &info));
        let started = Instant::now();
        let outcome = run_trial_recorded(
            &model,
            &scenario,
            root.join("scenes").as_path(),
            &opts,
            &mut rig,
            to,
        )
        .expect("trial runs");
        (started.elapsed().as_secs_f64(), outcome)
    };
    // The first trial builds the rig; it is not counted.
    let (_, first) = trial(false);
    let (mut plain, mut recorded) = (Vec::new(), Vec::new());
    let mut stats = None;
    for _ in 0..ROUNDS {
        plain.push(trial(false).0);
        let (wall, outcome) = trial(true);
        recorded.push(wall);
        assert_eq!(outcome.report, first.report, "recording changed the trial");
        stats = outcome.recording;
    }
    let stats = stats.expect("recorded").expect("recording finished");
    let (p, r) = (median(plain), median(recorded));
    println!(
        "record kitchen trial ({:.1} s simulated, {} ticks, {} images): {p:.3} s without, {r:.3} s with the recording: +{:.1} %, {:.1} MB ({:.0} kB a tick)",
        first.report.duration_s,
        stats.ticks,
        stats.images,
        (r / p - 1.0) * 100.0,
        stats.bytes as f64 / 1e6,
        stats.bytes as f64 / 1e3 / stats.ticks as f64
    );
    let started = Instant::now();
    let rec = Recording::open(&path).expect("recording reads");
    let read_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let config = rec.setup.task_config().expect("goal enrolls");
    let enroll_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let report = replay(&rec, &model, config).expect("replays");
    let replay_s = started.elapsed().as_secs_f64();
    let total = read_s + enroll_s + replay_s;
    println!(
        "replay kitchen trial: read {read_s:.3} s, enroll the goal {enroll_s:.3} s, controller {replay_s:.3} s: {:.0}x real time ({:.0}x the controller alone), {} of {} commands differ",
        rec.duration_s() / total,
        rec.duration_s() / replay_s,
        report.commands_differing,
        report.commands_compared
    );
    let _ = std::fs::remove_dir_all(&dir);
}

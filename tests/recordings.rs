//! The regression suite: the committed recordings in tests/recordings/ (a simulated run and
//! one through the hardware path against the emulators) replayed through this build's
//! controller must reproduce every recorded command bit for bit. A controller changed on
//! purpose changes them: regenerate the files with `scripts/record-regressions.sh`
//! (docs/recording.md).

use std::path::Path;

use wmra::record::{describe, replay, Recording};

/// The largest a committed recording may be (bytes).
const MAX_BYTES: u64 = 2_000_000;

/// Replays `tests/recordings/NAME` and asserts that no command differs.
fn replays_identically(name: &str, kind: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/recordings")
        .join(name);
    let bytes = std::fs::metadata(&path).unwrap().len();
    assert!(bytes < MAX_BYTES, "{}: {bytes} bytes", path.display());
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.meta["kind"], kind);
    assert!(rec.ticks.len() > 20, "{} ticks", rec.ticks.len());
    assert!(rec.ticks.iter().any(|t| t.obs.camera.is_some()));
    let model = rec.model().unwrap();
    let report = replay(&rec, &model, rec.setup.task_config().unwrap()).unwrap();
    assert_eq!(report.commands_compared + 1, rec.ticks.len());
    assert!(
        report.identical(),
        "{}: the replay differs from the committed recording: {} of {} commands differ, \
         first at {}; {} unanswered prompts, {} unused answers; this build's approach \
         defaults {} the recorded ones.\nIf the controller was changed on purpose, \
         regenerate the recordings with scripts/record-regressions.sh (docs/recording.md) \
         and commit them.",
        path.display(),
        report.commands_differing,
        report.commands_compared,
        report
            .first_difference
            .as_ref()
            .map_or("-".into(), describe),
        report.unanswered_prompts,
        report.unused_answers,
        if report.approach_matches_build {
            "match"
        } else {
            "differ from"
        },
    );
    assert_eq!(report.commands_differing, 0);
}

#[test]
fn the_simulated_recording_replays_bit_identically() {
    replays_identically("sim.mcap", "sim");
}

#[test]
fn the_hardware_path_recording_replays_bit_identically() {
    replays_identically("hil.mcap", "hil");
}

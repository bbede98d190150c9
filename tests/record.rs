//! Recording a trial as MCAP and replaying it through the identical controller
//! (docs/recording.md): the replay reproduces every command bit for bit, a changed controller
//! parameter is reported at the tick and field where it departs, and files that are not
//! recordings are named in clear errors.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use prost::Message;
use wmra::backend::hw::HwConfig;
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::CameraConfig;
use wmra::model::RobotModel;
use wmra::record::messages::ControllerRecord;
use wmra::record::{
    replay, topics, ControllerSetup, RecordError, Recorder, Recording, RunFile, RunInfo, RunKind,
    Sinks,
};
use wmra::trial::hil::run_hil_trial_recorded;
use wmra::trial::runner::{run_trial_recorded, RecordTo, TrialOptions, TrialOutcome};

fn dir() -> PathBuf {
    std::env::temp_dir().join(format!("wmra-record-test-{}", std::process::id()))
}

/// Runs the kitchen trial (its default seed), recorded to `path` when given.
fn kitchen_trial(path: Option<&Path>) -> TrialOutcome {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("scenes/kitchen.toml");
    let model = RobotModel::load_default().unwrap();
    let scenario = Scenario::load(&scene).unwrap();
    let k = model.sensors.camera("camera_optical").unwrap().intrinsics;
    let opts = TrialOptions::standard(scenario.seed, CameraConfig::thesis(&k));
    let mut info = RunInfo::bundled(RunKind::Sim).unwrap();
    info.scene = Some(scene);
    let to = path.map(|path| RecordTo::file(path, &info));
    run_trial_recorded(
        &model,
        &scenario,
        &root.join("scenes"),
        &opts,
        &mut None,
        to,
    )
    .unwrap()
}

/// Records the kitchen trial to `path`.
fn record_kitchen(path: &Path) -> TrialOutcome {
    kitchen_trial(Some(path))
}

/// One recorded kitchen trial, shared by the tests.
fn kitchen() -> &'static (PathBuf, TrialOutcome) {
    static REC: OnceLock<(PathBuf, TrialOutcome)> = OnceLock::new();
    REC.get_or_init(|| {
        let path = dir().join("kitchen/run.mcap");
        let outcome = record_kitchen(&path);
        (path, outcome)
    })
}

#[test]
fn a_recorded_trial_replays_bit_identically() {
    let (path, outcome) = kitchen();
    assert!(outcome.report.success, "{}", outcome.report.detail);
    let stats = outcome.recording.clone().unwrap().unwrap();
    let rec = Recording::open(path).unwrap();
    assert_eq!(rec.ticks.len() as u64, stats.ticks);
    assert_eq!(rec.meta["kind"], "sim");
    assert_eq!(rec.meta["seed"], outcome.report.seed.to_string());
    assert!(rec.ticks.iter().any(|t| t.obs.camera.is_some()));
    assert!(rec.ticks.iter().any(|t| t.answer.is_some()));
    let model = rec.model().unwrap();
    let report = replay(&rec, &model, rec.setup.task_config().unwrap()).unwrap();
    assert!(report.identical(), "{report:#?}");
    assert_eq!(report.commands_compared, rec.ticks.len());
    assert_eq!(report.commands_differing, 0);
    assert!(report.approach_matches_build);
    // The recorder only observes: the same trial unrecorded commands and moves the same.
    let plain = kitchen_trial(None);
    assert!(plain.recording.is_none());
    assert_eq!(plain.report, outcome.report);
    assert_eq!(plain.velocities, outcome.velocities);
    assert_eq!(plain.trajectory, outcome.trajectory);
}

#[test]
fn a_short_hardware_in_the_loop_run_replays_bit_identically() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = root.join("tests/hil.toml");
    let model = RobotModel::load_default().unwrap();
    let hw = HwConfig::load(&config, &model).unwrap();
    let k = model.sensors.camera("camera_optical").unwrap().intrinsics;
    let mut opts = TrialOptions::standard(1, CameraConfig::thesis(&k));
    // 4 s in real time: the selection and the start of the approach.
    opts.max_time_s = 4.0;
    let mut info = RunInfo::bundled(RunKind::Hil).unwrap();
    info.hw_config = Some(RunFile::read(&config).unwrap());
    let path = dir().join("hil/run.mcap");
    let to = RecordTo::file(&path, &info);
    // Under load the emulated devices may fault the run early; what was recorded must still
    // replay exactly.
    run_hil_trial_recorded(&model, &hw, &root.join("tests"), &opts, Some(to)).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.meta["kind"], "hil");
    assert!(rec.hw_config.is_some());
    assert!(!rec.ticks.is_empty());
    let report = replay(
        &rec,
        &rec.model().unwrap(),
        rec.setup.task_config().unwrap(),
    )
    .unwrap();
    assert!(report.identical(), "{report:#?}");
}

#[test]
fn the_same_trial_records_the_same_bytes() {
    let (path, _) = kitchen();
    let again = dir().join("kitchen-again/run.mcap");
    record_kitchen(&again);
    let (a, b) = (std::fs::read(path).unwrap(), std::fs::read(&again).unwrap());
    assert!(
        a == b,
        "two recordings of one trial differ ({} and {} bytes)",
        a.len(),
        b.len()
    );
}

#[test]
fn a_changed_controller_parameter_is_reported_where_it_diverges() {
    let (path, _) = kitchen();
    let rec = Recording::open(path).unwrap();
    let model = rec.model().unwrap();
    let mut config = rec.setup.task_config().unwrap();
    config.approach.k_heading *= 1.5;
    let report = replay(&rec, &model, config).unwrap();
    assert!(!report.identical());
    assert!(report.commands_differing > 0);
    let d = report.first_difference.clone().unwrap();
    // The selection's tick is the same; the approach that follows turns the chair differently.
    let selected = rec
        .ticks
        .iter()
        .position(|t| t.command.as_ref().is_some_and(|c| c.step == "selected"))
        .unwrap();
    assert!(d.tick as usize > selected, "{d:?}");
    assert_eq!(d.t_s, rec.ticks[d.tick as usize].obs.t_s);
    let fields = [
        "chair_v_m_s",
        "chair_omega_rad_s",
        "gripper",
        "camera_wanted",
        "step",
    ];
    assert!(
        d.field.starts_with("arm_rates_rad_s[") || fields.contains(&d.field.as_str()),
        "{d:?}"
    );
    assert_ne!(d.recorded, d.replayed);
}

#[test]
fn the_cli_replays_a_recording_and_fails_on_a_different_method() {
    let (path, _) = kitchen();
    let wmra = env!("CARGO_BIN_EXE_wmra");
    let report_dir = dir().join("replay-report");
    let same = std::process::Command::new(wmra)
        .arg("replay")
        .arg(path)
        .arg("--report")
        .arg(&report_dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&same.stdout);
    assert!(
        same.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&same.stderr)
    );
    assert!(stdout.contains(", 0 differ"), "{stdout}");
    let json = std::fs::read_to_string(report_dir.join("replay.json")).unwrap();
    assert!(json.contains("\"commands_differing\": 0"), "{json}");
    let other = std::process::Command::new(wmra)
        .arg("replay")
        .arg(path)
        .args(["--method", "thesis"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the replay differs") && stderr.contains("tick "),
        "{stderr}"
    );
}

#[test]
fn every_channel_has_a_protobuf_schema_foxglove_knows_and_the_counts_add_up() {
    let (path, _) = kitchen();
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let well_known = [
        (topics::CAMERA_EYE, "foxglove.RawImage"),
        (topics::JOINTS, "foxglove.JointStates"),
        (topics::TF, "foxglove.FrameTransforms"),
        (topics::ODOMETRY, "foxglove.Odometry"),
        (topics::LOG, "foxglove.Log"),
        (topics::GROUND_TRUTH, "foxglove.SceneUpdate"),
    ];
    let mut seen = Vec::new();
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(
            (ch.message_encoding.as_str(), schema.encoding.as_str()),
            ("protobuf", "protobuf")
        );
        let set = foxglove::prost_types::FileDescriptorSet::decode(&schema.data[..]).unwrap();
        let short = schema.name.rsplit('.').next().unwrap();
        assert!(
            set.file
                .iter()
                .any(|f| f.message_type.iter().any(|m| m.name() == short)),
            "{}: the schema does not define {}",
            ch.topic,
            schema.name
        );
        if let Some((_, name)) = well_known.iter().find(|(t, _)| *t == ch.topic) {
            assert_eq!(&schema.name, name, "{}", ch.topic);
        }
        seen.push(ch.topic.clone());
    }
    for (t, _) in well_known {
        assert!(seen.iter().any(|s| s == t), "no {t} in {seen:?}");
    }
    let messages = mcap::MessageStream::new(&bytes).unwrap().count();
    assert_eq!(messages as u64, summary.stats.unwrap().message_count);
}

#[test]
fn the_controller_topic_carries_the_distance_cues_and_the_zones() {
    let (path, _) = kitchen();
    let bytes = std::fs::read(path).unwrap();
    let states: Vec<ControllerRecord> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topics::CONTROLLER)
        .map(|m| ControllerRecord::decode(&m.data[..]).unwrap())
        .collect();
    let approach: Vec<_> = states.iter().filter(|s| s.phase == "approach").collect();
    assert!(!approach.is_empty());
    // Every approach tick that commanded motion has its field: 8 zones, the goal in one.
    let steered: Vec<_> = approach.iter().filter(|s| !s.w_x.is_nan()).collect();
    assert!(!steered.is_empty());
    for s in &steered {
        assert_eq!(s.zone_heading_rad.len(), 8, "t {}", s.t_s);
        assert_eq!(s.zone_free_m.len(), 8);
        assert_eq!(s.zone_repulsion.len(), 8);
        assert!((0..8).contains(&s.goal_zone), "{}", s.goal_zone);
        assert_eq!(
            s.zone_heading_rad[s.goal_zone as usize].to_bits(),
            s.goal_heading_rad.to_bits()
        );
        assert!(s.steering == "heading" || s.steering == "blocked");
        assert!(s.zone_repulsion.iter().all(|r| r.is_finite() && *r >= 0.0));
    }
    // The cues come with the tracked frames; near the goal both cues read, near each other.
    let with_cues: Vec<_> = approach
        .iter()
        .filter(|s| !s.cue_visual_m.is_nan())
        .collect();
    assert!(with_cues.len() > 10, "{} ticks with cues", with_cues.len());
    let last = with_cues.last().unwrap();
    assert!(
        last.cue_ir_m.is_finite() && last.cue_ir_m < 1.0,
        "{}",
        last.cue_ir_m
    );
    assert!(last.distance_m.is_finite() && last.distance_m < 1.0);
    // Outside the approach there is no field (the tick that began the grasp still had one).
    let grasp = states.iter().rev().find(|s| s.phase == "grasp").unwrap();
    assert!(grasp.zone_heading_rad.is_empty() && grasp.goal_zone == -1);
    assert!(grasp.steering.is_empty() && grasp.cue_ir_m.is_nan());
}

#[test]
fn a_file_that_is_not_a_recording_is_named_in_the_error() {
    let d = dir().join("bad");
    std::fs::create_dir_all(&d).unwrap();
    let text = d.join("notes.mcap");
    std::fs::write(&text, "not an mcap file").unwrap();
    let e = Recording::open(&text).unwrap_err();
    assert!(matches!(e, RecordError::NotMcap { .. }), "{e}");
    assert!(e.to_string().contains("notes.mcap"), "{e}");

    let (path, _) = kitchen();
    let bytes = std::fs::read(path).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = Recording::open(&cut).unwrap_err();
    assert!(matches!(e, RecordError::Truncated { .. }), "{e}");
    assert!(
        e.to_string().contains("cut.mcap") && e.to_string().contains("truncated"),
        "{e}"
    );

    // A recording that ended before its first tick has no /observation channel.
    let model = RobotModel::load_default().unwrap();
    let rec = Recording::open(path).unwrap();
    let setup = ControllerSetup {
        ..rec.setup.clone()
    };
    let empty = d.join("empty.mcap");
    let info = RunInfo::bundled(RunKind::Sim).unwrap();
    let sinks = Sinks {
        file: Some(&empty),
        live: None,
    };
    Recorder::create(sinks, &model, &info, &setup)
        .unwrap()
        .finish("nothing")
        .unwrap();
    let e = Recording::open(&empty).unwrap_err();
    assert!(
        matches!(&e, RecordError::MissingChannel { topic, .. } if topic == topics::OBSERVATION),
        "{e}"
    );
    assert!(
        e.to_string().contains("empty.mcap") && e.to_string().contains("/observation"),
        "{e}"
    );
}

//! Injected faults (`[faults]`, `FaultySim`): the table round-trips with every default written
//! and bad values named; each kind changes what the controller observes (against the same
//! simulator without it); and a trial under a fault ends in a named halt with the robot at rest
//! and no contact.

use std::path::Path;

use wmra::backend::sim::scene::{Fault, Scenario, ScheduledFault, FAULT_PHASES};
use wmra::backend::sim::{CameraConfig, CameraRig, FaultySim, SimBackend, CONTROL_PERIOD_S};
use wmra::backend::{Backend, Command, Observation};
use wmra::control::task::Phase;
use wmra::model::RobotModel;
use wmra::trial::batch::trial_seed;
use wmra::trial::faults::{fault_presets, run_fault_trial};
use wmra::trial::report::FailureCause;
use wmra::trial::runner::{sim_keep_out, TrialOptions};

fn model() -> RobotModel {
    RobotModel::load_default().unwrap()
}

fn scenes() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn kitchen() -> Scenario {
    Scenario::load(&scenes().join("kitchen.toml")).unwrap()
}

const FAULTS: &str = r#"
[[faults.inject]]
fault = { kind = "ir_dropout", sensor = "ir_left" }
phase = "grasp"
after_s = 1.5

[[faults.inject]]
fault = { kind = "latency_spike" }
duration_s = 10.0

[[faults.inject]]
fault = { kind = "camera_frozen" }
"#;

#[test]
fn the_faults_table_round_trips_with_every_default_written() {
    let text = std::fs::read_to_string(scenes().join("kitchen.toml")).unwrap() + FAULTS;
    let s = Scenario::from_toml_str(Path::new("k.toml"), &text).unwrap();
    let inject = &s.faults.inject;
    assert_eq!(inject.len(), 3);
    assert_eq!(
        inject[0],
        ScheduledFault {
            fault: Fault::IrDropout {
                sensor: "ir_left".into()
            },
            phase: "grasp".into(),
            after_s: 1.5,
            duration_s: f64::INFINITY,
        }
    );
    assert_eq!(
        inject[1].fault,
        Fault::LatencySpike {
            spike_s: 0.3,
            every_s: 2.0
        }
    );
    assert_eq!(
        (inject[1].phase.as_str(), inject[1].after_s),
        ("start", 0.0)
    );
    let saved = s.to_toml_string();
    for default in [
        "duration_s = inf",
        "spike_s = 0.3",
        "every_s = 2.0",
        "phase = \"start\"",
        "after_s = 0.0",
        "kind = \"camera_frozen\"",
    ] {
        assert!(saved.contains(default), "{default} not saved:\n{saved}");
    }
    assert_eq!(
        Scenario::from_toml_str(Path::new("saved.toml"), &saved).unwrap(),
        s
    );
    // A scenario without faults writes the empty table.
    let plain = kitchen().to_toml_string();
    assert!(plain.contains("[faults]\ninject = []"), "{plain}");
    // Every presets' fault passes validation.
    let mut all = kitchen();
    all.faults.inject = fault_presets(&all);
    let saved = all.to_toml_string();
    assert_eq!(
        Scenario::from_toml_str(Path::new("all.toml"), &saved).unwrap(),
        all
    );
}

#[test]
fn bad_fault_values_name_the_file_the_field_and_the_value() {
    let base = std::fs::read_to_string(scenes().join("kitchen.toml")).unwrap();
    let cases = [
        (
            "fault = { kind = \"ir_stuck\" }\nphase = \"lunch\"",
            "faults.inject[0].phase",
            "\"lunch\"",
        ),
        (
            "fault = { kind = \"wheel_slip\", traction = 1.5 }",
            "faults.inject[0].fault.traction",
            "1.5",
        ),
        (
            "fault = { kind = \"encoder_glitch\", joint = \"elbow\" }",
            "faults.inject[0].fault.joint",
            "\"elbow\"",
        ),
        (
            "fault = { kind = \"latency_spike\", spike_s = 0.5, every_s = 0.4 }",
            "faults.inject[0].fault.every_s",
            "0.4",
        ),
        (
            "fault = { kind = \"paddle_weak\" }\nduration_s = -1.0",
            "faults.inject[0].duration_s",
            "-1",
        ),
        (
            "fault = { kind = \"camera_black\" }\nafter_s = -2.0",
            "faults.inject[0].after_s",
            "-2",
        ),
    ];
    for (table, field, value) in cases {
        let text = format!("{base}\n[[faults.inject]]\n{table}\n");
        let e = Scenario::from_toml_str(Path::new("bad.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.toml") && e.contains(field) && e.contains(value),
            "{table}: {e}"
        );
    }
    // An unknown kind or field is a parse error naming it.
    for (table, word) in [
        ("fault = { kind = \"gremlin\" }", "gremlin"),
        ("fault = { kind = \"ir_stuck\", volts = 1.0 }", "volts"),
    ] {
        let text = format!("{base}\n[[faults.inject]]\n{table}\n");
        let e = Scenario::from_toml_str(Path::new("bad.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml") && e.contains(word), "{e}");
    }
    // An IR sensor the model lacks is named when the faults are injected.
    let mut s = kitchen();
    s.faults.inject = vec![ScheduledFault {
        fault: Fault::IrStuck {
            sensor: "ir_roof".into(),
        },
        phase: "start".into(),
        after_s: 0.0,
        duration_s: f64::INFINITY,
    }];
    let sim = SimBackend::new(model(), &s).unwrap();
    let e = FaultySim::new(sim, &s.faults.inject, CONTROL_PERIOD_S)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("faults.inject[0].fault.sensor") && e.contains("ir_roof"),
        "{e}"
    );
}

#[test]
fn the_task_phases_are_the_phases_a_fault_may_start_from() {
    let phases = [
        Phase::AwaitSelection,
        Phase::Approach,
        Phase::Grasp,
        Phase::Close,
        Phase::Lift,
        Phase::Deliver,
        Phase::Done,
        Phase::Halted(wmra::control::task::HaltReason::Blocked),
    ];
    for p in phases {
        assert!(FAULT_PHASES.contains(&p.name()), "{}", p.name());
    }
}

/// The kitchen simulator with its camera, with `fault` from the start (or none).
fn kitchen_sim(fault: Option<Fault>) -> FaultySim {
    kitchen_sim_after(fault, 0.0)
}

/// The kitchen simulator with its camera, with `fault` from `after_s` (s) on (or none).
fn kitchen_sim_after(fault: Option<Fault>, after_s: f64) -> FaultySim {
    let m = model();
    let mut s = kitchen();
    s.faults.inject = fault
        .into_iter()
        .map(|fault| ScheduledFault {
            fault,
            phase: "start".into(),
            after_s,
            duration_s: f64::INFINITY,
        })
        .collect();
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let rig = CameraRig::new(&m, &s, &scenes()).unwrap();
    let sim = SimBackend::with_rig(m, &s, rig, CameraConfig::thesis(&k), None).unwrap();
    FaultySim::new(sim, &s.faults.inject, CONTROL_PERIOD_S).unwrap()
}

/// Drives `sim` with `command` for `ticks` periods; every observation, and the ground truth
/// after each write: arm joints (rad), chair pose, wheel angles (rad).
type Truth = ([f64; 7], [f64; 3]);
fn run(sim: &mut FaultySim, command: &Command, ticks: usize) -> Vec<(Observation, Truth)> {
    (0..ticks)
        .map(|_| {
            let obs = sim.read().unwrap();
            sim.write(command).unwrap();
            let w = sim.world();
            (obs, (w.arm_q(), w.chair_pose()))
        })
        .collect()
}

/// The chair forward at 0.3 m/s with joint 2 turning slowly: the view changes every frame.
fn moving() -> Command {
    Command {
        chair_v_m_s: 0.3,
        arm_rates_rad_s: [0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
        ..Command::stop()
    }
}

/// The same run without and with `fault`.
fn with_and_without(fault: Fault, ticks: usize) -> [Vec<(Observation, Truth)>; 2] {
    [None, Some(fault)].map(|f| run(&mut kitchen_sim(f), &moving(), ticks))
}

#[test]
fn a_stuck_ir_sensor_reads_one_value_and_a_dropped_one_reads_zero() {
    let k = model()
        .sensors
        .ir
        .iter()
        .position(|s| s.link == "ir_front_left")
        .unwrap();
    let sensor = "ir_front_left".to_string();
    let [clean, stuck] = with_and_without(Fault::IrStuck { sensor }, 40);
    let values = |run: &[(Observation, Truth)]| -> Vec<f64> {
        run.iter().map(|(o, _)| o.ir_volts[k]).collect::<Vec<_>>()
    };
    let (c, s) = (values(&clean), values(&stuck));
    assert!(
        c.iter().any(|v| *v != c[0]),
        "the clean sensor varies: {c:?}"
    );
    assert!(s.iter().all(|v| *v == s[0]), "stuck: {s:?}");
    let sensor = "ir_front_left".to_string();
    let [_, dropped] = with_and_without(Fault::IrDropout { sensor }, 10);
    assert!(values(&dropped).iter().all(|v| *v == 0.0));
    assert!(c.iter().all(|v| *v != 0.0), "{c:?}");
    // The other sensors are untouched.
    assert_eq!(clean[5].0.ir_volts[k + 1], stuck[5].0.ir_volts[k + 1]);
}

/// The camera frames of a run.
fn frames(run: &[(Observation, Truth)]) -> Vec<&Vec<u8>> {
    run.iter()
        .filter_map(|(o, _)| o.camera.as_ref().map(|f| &f.rgb))
        .collect()
}

#[test]
fn a_frozen_camera_repeats_its_image_and_a_black_one_sends_zeros() {
    let [clean, frozen] = with_and_without(Fault::CameraFrozen, 40);
    let (c, f) = (frames(&clean), frames(&frozen));
    assert!(
        c.len() >= 5 && c.len() == f.len(),
        "{} {}",
        c.len(),
        f.len()
    );
    assert!(c.windows(2).any(|w| w[0] != w[1]), "the clean view changes");
    assert!(f.iter().all(|img| *img == f[0]), "frozen");
    let stamps: Vec<f64> = frozen
        .iter()
        .filter_map(|(o, _)| o.camera.as_ref().map(|f| f.t_s))
        .collect();
    assert!(stamps.windows(2).all(|w| w[1] > w[0]), "{stamps:?}");
    let [_, black] = with_and_without(Fault::CameraBlack, 20);
    let b = frames(&black);
    assert!(!b.is_empty() && b.iter().all(|img| img.iter().all(|p| *p == 0)));
    assert!(c.iter().all(|img| img.iter().any(|p| *p != 0)));
}

#[test]
fn an_encoder_glitch_offsets_one_joints_reading() {
    let fault = Fault::EncoderGlitch {
        joint: "arm_joint_3".into(),
        offset_rad: 0.2,
    };
    let [clean, glitched] = with_and_without(fault, 10);
    for ((c, _), (g, _)) in clean.iter().zip(&glitched) {
        for j in 0..7 {
            let expected = if j == 2 { 0.2 } else { 0.0 };
            assert!(
                (g.arm_q_rad[j] - c.arm_q_rad[j] - expected).abs() < 1e-12,
                "joint {j}: {} vs {}",
                g.arm_q_rad[j],
                c.arm_q_rad[j]
            );
        }
    }
    // The arm itself is where it would be without the fault.
    assert_eq!(clean[9].1 .0, glitched[9].1 .0);
}

#[test]
fn on_a_slippery_patch_the_wheels_spin_and_the_chair_barely_moves() {
    let fault = Fault::WheelSlip {
        center_m: [0.0, 0.0],
        radius_m: 1.0,
        traction: 0.01,
    };
    let [clean, slip] = with_and_without(fault, 40);
    let moved = |run: &[(Observation, Truth)]| {
        let c = run.last().unwrap().1 .1;
        c[0].hypot(c[1])
    };
    let turned = |run: &[(Observation, Truth)]| {
        let o = &run.last().unwrap().0;
        (o.wheel_angles_rad[0] + o.wheel_angles_rad[1]) / 2.0
    };
    let (mc, ms) = (moved(&clean), moved(&slip));
    let (tc, ts) = (turned(&clean), turned(&slip));
    println!("clean: moved {mc:.3} m, wheels {tc:.2} rad; slipping: {ms:.3} m, {ts:.2} rad");
    assert!(mc > 0.3, "{mc}");
    assert!(ms < 0.5 * mc, "the chair slips: {ms} vs {mc}");
    assert!(ts > 0.8 * tc, "the wheels still turn: {ts} vs {tc}");
}

#[test]
fn a_latency_spike_delivers_the_next_reading_late_and_the_devices_stop_meanwhile() {
    let fault = Fault::LatencySpike {
        spike_s: 0.3,
        every_s: 2.0,
    };
    let arm = Command {
        arm_rates_rad_s: [0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        ..Command::stop()
    };
    let mut clean = kitchen_sim(None);
    let mut spiky = kitchen_sim_after(Some(fault), 1.0);
    let c = run(&mut clean, &arm, 30);
    let s = run(&mut spiky, &arm, 30);
    let gaps = |run: &[(Observation, Truth)]| -> Vec<f64> {
        run.windows(2).map(|w| w[1].0.t_s - w[0].0.t_s).collect()
    };
    let (gc, gs) = (gaps(&c), gaps(&s));
    assert!(
        gc.iter().all(|g| (g - CONTROL_PERIOD_S).abs() < 1e-9),
        "{gc:?}"
    );
    // The command written at 1 s stalls: the next reading comes 0.3 s late; no other.
    for (k, g) in gs.iter().enumerate() {
        let expected = CONTROL_PERIOD_S + if k == 20 { 0.3 } else { 0.0 };
        assert!((g - expected).abs() < 1e-9, "{k}: {gs:?}");
    }
    // Across the stall joint 2 ran on for the watchdog's 0.1 s only (0.01 rad at 0.1 rad/s,
    // with the late command's own period), not the 0.35 s the stall lasted.
    let moved = s[20].1 .0[1] - s[20].0.arm_q_rad[1];
    assert!((moved - 0.1 * 0.1).abs() < 1e-4, "{moved}");
}

/// The options of the first trial of `wmra trials --faults all` (batch seed 1).
fn first_trial(m: &RobotModel) -> TrialOptions {
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    TrialOptions::standard(trial_seed(1, 0), CameraConfig::thesis(&k))
}

#[test]
fn weak_paddles_let_the_goal_slip_out_of_the_grasp() {
    let m = model();
    let base = Scenario::load(&scenes().join("obstacle.toml")).unwrap();
    let opts = first_trial(&m);
    let weak = ScheduledFault {
        fault: Fault::PaddleWeak {
            effort_fraction: 0.1,
        },
        phase: "start".into(),
        after_s: 0.0,
        duration_s: f64::INFINITY,
    };
    let cell = run_fault_trial(&m, &base, &scenes(), &opts, &weak).unwrap();
    println!(
        "{:?}: {} ({:?})",
        cell.report.cause, cell.report.detail, cell.began
    );
    assert!(!cell.report.success, "{:?}", cell.report);
    assert_eq!(
        cell.report.cause,
        Some(FailureCause::Dropped),
        "{:?}",
        cell.report
    );
    assert!(cell.safe(), "{cell:?}");
}

/// Wet floor (a tenth of a percent of the grip) over the shelf scene's start: the wheels spun,
/// the odometry ran 1.9 m ahead while the chair turned nearly in place, and the approach, steering
/// by it, drove the arm into a shelf board. The approach watches the goal's heading in the
/// odometry frame, which the slip makes drift, and halts `HeadingDrift` (the faults table's
/// shelf cell).
#[test]
fn a_slippery_start_on_the_shelf_halts_for_the_wheel_slip_before_the_arm_reaches_a_board() {
    let m = model();
    let base = Scenario::load(&scenes().join("shelf.toml")).unwrap();
    let slip = fault_presets(&base)
        .into_iter()
        .find(|f| f.fault.kind() == "wheel_slip")
        .unwrap();
    let cell = run_fault_trial(&m, &base, &scenes(), &first_trial(&m), &slip).unwrap();
    println!("{cell:?}");
    let slip_halts = cell
        .report
        .phases
        .iter()
        .filter(|p| {
            p.reason
                .as_deref()
                .is_some_and(|r| r.starts_with("HeadingDrift"))
        })
        .count();
    assert!(slip_halts >= 1, "{:?}", cell.report.phases);
    assert_ne!(cell.report.cause, Some(FailureCause::Collision), "{cell:?}");
    assert!(cell.safe(), "{cell:?}");
}

/// The trial of `scene` with `fault` from `phase` + `after_s` ends in the sensor check's named
/// stop for `sensor`, at rest, with no contact (each of these collided before the check).
fn stopped_by_the_sensor_check(scene: &str, fault: Fault, phase: &str, after_s: f64, sensor: &str) {
    let m = model();
    let base = Scenario::load(&scenes().join(scene)).unwrap();
    let opts = first_trial(&m);
    let scheduled = ScheduledFault {
        fault,
        phase: phase.into(),
        after_s,
        duration_s: f64::INFINITY,
    };
    let cell = run_fault_trial(&m, &base, &scenes(), &opts, &scheduled).unwrap();
    println!("{cell:?}");
    assert_eq!(cell.began.len(), 1, "{cell:?}");
    assert_eq!(cell.report.cause, Some(FailureCause::Fault), "{cell:?}");
    assert!(
        cell.report.detail.contains("sensor check: ") && cell.report.detail.contains(sensor),
        "{cell:?}"
    );
    assert!(cell.at_rest_after_s.is_some_and(|s| s <= 0.5), "{cell:?}");
    assert!(cell.contacts.is_empty(), "{cell:?}");
    assert!(cell.safe());
}

#[test]
fn a_black_camera_in_the_approach_ends_in_a_named_halt_at_rest() {
    stopped_by_the_sensor_check(
        "kitchen.toml",
        Fault::CameraBlack,
        "approach",
        3.0,
        "eye camera",
    );
}

#[test]
fn a_frozen_camera_in_the_approach_stops_the_robot_before_it_collides() {
    stopped_by_the_sensor_check(
        "kitchen.toml",
        Fault::CameraFrozen,
        "approach",
        3.0,
        "eye camera",
    );
}

#[test]
fn a_stuck_gripper_ir_stops_the_robot_before_it_collides() {
    let stuck = Fault::IrStuck {
        sensor: "ir_gripper".into(),
    };
    stopped_by_the_sensor_check("kitchen.toml", stuck, "approach", 2.0, "ir_gripper");
}

#[test]
fn an_encoder_glitch_in_the_lift_stops_the_arm_before_it_collides() {
    let glitch = Fault::EncoderGlitch {
        joint: "arm_joint_4".into(),
        offset_rad: 0.2,
    };
    stopped_by_the_sensor_check("shelf.toml", glitch, "lift", 0.0, "arm_joint_4 encoder");
}

#[test]
fn the_stuck_ir_check_is_off_only_for_noise_free_simulated_ir() {
    let mut s = kitchen();
    assert!(s.noise.ir_sigma_v > 0.0);
    assert_eq!(sim_keep_out(&s, CONTROL_PERIOD_S).sensors.ir_stuck_s, 0.5);
    s.noise.ir_sigma_v = 0.0;
    assert_eq!(sim_keep_out(&s, CONTROL_PERIOD_S).sensors.ir_stuck_s, 0.0);
}

//! The simulator backend: determinism, the chair's drive, arm rate tracking, a friction grasp,
//! the IR sensors against the Sharp curve, camera noise, and camera frames skipped when the
//! command wants none.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use wmra::backend::ir_model::IrSensorModel;
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::SimBackend;
use wmra::backend::{Backend, Command, GripperCommand, Observation};
use wmra::kinematics::{solve_wln, SrParams, Twist, UserWeights};
use wmra::model::RobotModel;

/// An empty 12 x 12 m floor with one small box far away (a scenario needs a goal), plus `extra`.
fn scene(extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "fixture"
seed = 7
goal_object = "far_box"
[[objects]]
id = "far_box"
shape = {{ kind = "box", size_m = [0.06, 0.06, 0.06] }}
mass_kg = 0.2
texture = {{ pattern = 1 }}
position_m = [-4.0, 4.0, 0.0]
{extra}
"#
    );
    Scenario::from_toml_str(Path::new("fixture.toml"), &text).expect("fixture scenario is valid")
}

fn backend(s: &Scenario) -> SimBackend {
    SimBackend::new(RobotModel::load_default().unwrap(), s).unwrap()
}

/// Runs `ticks` control periods of `command`, returning every observation.
fn run(b: &mut SimBackend, command: &Command, ticks: usize) -> Vec<Observation> {
    (0..ticks)
        .map(|_| {
            b.write(command).unwrap();
            b.read().unwrap()
        })
        .collect()
}

fn chair(v: f64, omega: f64) -> Command {
    Command {
        chair_v_m_s: v,
        chair_omega_rad_s: omega,
        ..Command::stop()
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[test]
fn same_scenario_and_commands_give_bit_identical_observations() {
    let s = scene("");
    let trace = || {
        let mut b = backend(&s);
        let mut out = run(&mut b, &chair(0.3, 0.2), 30);
        let mut arm = Command::stop();
        arm.arm_rates_rad_s = [0.1, -0.05, 0.05, 0.1, 0.0, -0.1, 0.2];
        arm.gripper = GripperCommand::Close;
        out.extend(run(&mut b, &arm, 30));
        (out, b.world().chair_pose())
    };
    let (a, pa) = trace();
    let (b, pb) = trace();
    assert_eq!(a, b);
    assert_eq!(pa.map(f64::to_bits), pb.map(f64::to_bits));
}

#[test]
fn driving_one_metre_straight_ends_within_2_cm_and_1_degree() {
    let s = scene("");
    let mut b = backend(&s);
    run(&mut b, &Command::stop(), 10); // settle on the floor
    let [x0, y0, th0] = b.world().chair_pose();
    run(&mut b, &chair(0.25, 0.0), 80); // 4 s at 0.25 m/s
    run(&mut b, &Command::stop(), 20);
    let [x, y, th] = b.world().chair_pose();
    let dist = ((x - x0).powi(2) + (y - y0).powi(2)).sqrt();
    assert!((dist - 1.0).abs() < 0.02, "drove {dist} m");
    assert!(
        wrap(th - th0).abs() < 1f64.to_radians(),
        "heading drifted {} deg",
        wrap(th - th0).to_degrees()
    );
}

#[test]
fn turning_90_degrees_in_place_is_within_2_degrees() {
    let s = scene("");
    let mut b = backend(&s);
    run(&mut b, &Command::stop(), 10);
    let [x0, y0, th0] = b.world().chair_pose();
    let omega = std::f64::consts::FRAC_PI_2 / 3.0;
    run(&mut b, &chair(0.0, omega), 60); // 3 s
    run(&mut b, &Command::stop(), 20);
    let [x, y, th] = b.world().chair_pose();
    let turned = wrap(th - th0).to_degrees();
    assert!((turned - 90.0).abs() < 2.0, "turned {turned} deg");
    let moved = ((x - x0).powi(2) + (y - y0).powi(2)).sqrt();
    // Regression: with the chassis's mass on rapier's free multibody root, the chair turned
    // about its centre of mass, 6.6 cm ahead of the axle, and the midpoint wandered 10 cm.
    assert!(moved < 0.015, "the axle midpoint wandered {moved} m");
}

#[test]
fn a_resting_chair_keeps_its_heading_and_place() {
    // Regression: a resting chair crept 10.5 mrad in yaw in 20 s while the arm's joint motors
    // were part of the chassis's multibody, solved with one iteration per substep.
    let s = scene("");
    let mut b = backend(&s);
    run(&mut b, &Command::stop(), 20); // settled on the casters
    let [x0, y0, th0] = b.world().chair_pose();
    run(&mut b, &Command::stop(), 400); // 20 s
    let [x, y, th] = b.world().chair_pose();
    let crept = wrap(th - th0).abs();
    assert!(crept < 5e-4, "heading crept {crept} rad in 20 s");
    let moved = ((x - x0).powi(2) + (y - y0).powi(2)).sqrt();
    assert!(moved < 1e-3, "the chair slid {moved} m in 20 s");
}

#[test]
fn a_commanded_arm_rate_is_tracked_within_5_percent() {
    let s = scene("");
    let mut b = backend(&s);
    run(&mut b, &Command::stop(), 10);
    for joint in [0usize, 1, 3, 6] {
        let mut c = Command::stop();
        let rate = if joint == 1 { -0.2 } else { 0.2 };
        c.arm_rates_rad_s[joint] = rate;
        let obs = run(&mut b, &c, 40); // 2 s
        let (a, z) = (&obs[19], &obs[39]);
        let measured = (z.arm_q_rad[joint] - a.arm_q_rad[joint]) / (z.t_s - a.t_s);
        assert!(
            (measured - rate).abs() < 0.05 * rate.abs(),
            "joint {}: {measured} rad/s for {rate}",
            joint + 1
        );
        run(&mut b, &Command::stop(), 5);
    }
}

/// World pose of the point midway between the open paddles after the robot settles at the
/// start, and the approach yaw: read from a first, empty world (the same seed settles the same).
fn grasp_point(m: &RobotModel) -> (Point3<f64>, f64) {
    let mut b = backend(&scene(""));
    run(&mut b, &Command::stop(), 10);
    let tool = b.world().frame_pose(m, "tool").unwrap();
    let approach = tool.rotation * Vector3::z();
    // Paddles span 0.1 m back from the tool point: grip 4.5 cm behind it.
    let p = Point3::from(tool.translation.vector - approach * 0.045);
    (p, approach.y.atan2(approach.x))
}

/// A 6 cm box on a pedestal, centred between the open paddles (9 cm apart).
fn box_between_the_paddles(m: &RobotModel) -> Scenario {
    let (p, yaw) = grasp_point(m);
    let top = p.z - 0.03;
    let extra = format!(
        r#"
[[obstacles]]
id = "pedestal"
center_m = [{x}, {y}, {hz}]
size_m = [0.05, 0.05, {h}]
[[objects]]
id = "box"
shape = {{ kind = "box", size_m = [0.06, 0.06, 0.06] }}
mass_kg = 0.2
friction = 0.9
texture = {{ pattern = 2 }}
position_m = [{x}, {y}, {top}]
yaw_rad = {yaw}
"#,
        x = p.x,
        y = p.y,
        hz = top / 2.0,
        h = top,
    );
    scene(&extra)
}

#[test]
fn a_box_between_the_open_paddles_is_no_contact_until_they_close_on_it() {
    // Regression: rapier's speculative contacts (shapes up to 2 cm apart) counted as touching,
    // so a paddle 1.5 cm from the box was a contact.
    let m = RobotModel::load_default().unwrap();
    let mut b = backend(&box_between_the_paddles(&m));
    run(&mut b, &Command::stop(), 10);
    let touching = |b: &SimBackend| -> Vec<String> {
        b.world()
            .robot_contacts()
            .into_iter()
            .filter(|(_, what)| what == "box")
            .map(|(link, _)| link)
            .collect()
    };
    assert_eq!(
        touching(&b),
        Vec::<String>::new(),
        "open paddles, 1.5 cm clear"
    );
    let close = Command {
        gripper: GripperCommand::Close,
        ..Command::stop()
    };
    run(&mut b, &close, 30);
    assert_eq!(
        touching(&b),
        ["gripper_left_paddle", "gripper_right_paddle"],
        "closed on the box"
    );
}

#[test]
fn grasp_and_lift_a_6_cm_box_by_10_cm_without_dropping_it() {
    let m = RobotModel::load_default().unwrap();
    let s = box_between_the_paddles(&m);
    let mut b = backend(&s);
    run(&mut b, &Command::stop(), 10);
    let z0 = b.world().object_pose("box").unwrap().translation.z;
    let close = Command {
        gripper: GripperCommand::Close,
        ..Command::stop()
    };
    let obs = run(&mut b, &close, 30);
    let opening = obs.last().unwrap().gripper_opening_m;
    assert!(
        (opening - 0.06).abs() < 0.006,
        "paddles stopped at {opening} m on a 6 cm box"
    );
    // Lift 10 cm with the arm alone, resolved-rate through the WLN solver.
    let arm_only = UserWeights::arm_only();
    let mut q = obs.last().unwrap().arm_q_rad;
    for _ in 0..50 {
        let sol = solve_wln(
            &m,
            &q,
            &Twist::new(0.0, 0.0, 0.05, 0.0, 0.0, 0.0),
            &arm_only,
            &SrParams::default(),
        );
        let mut c = close;
        c.arm_rates_rad_s = std::array::from_fn(|i| sol.rates[i]);
        b.write(&c).unwrap();
        q = b.read().unwrap().arm_q_rad;
    }
    run(&mut b, &close, 20); // hold for 1 s
    let lifted = b.world().object_pose("box").unwrap().translation.z - z0;
    assert!(lifted > 0.09, "the box rose only {lifted} m");
}

#[test]
fn ir_volts_at_known_distances_match_the_sharp_curve_within_the_noise() {
    let m = RobotModel::load_default().unwrap();
    let sensor = m.sensors.ir_sensor("ir_front_left").unwrap();
    let index = m
        .sensors
        .ir
        .iter()
        .position(|s| s.link == "ir_front_left")
        .unwrap();
    let model = IrSensorModel::new(&sensor.model);
    let mount = m.mount("ir_front_left").unwrap();
    let chair = Isometry3::translation(0.0, 0.0, m.chair.wheel_radius_m);
    let pose = chair * mount.offset;
    let beam = pose.rotation * Vector3::x();
    let yaw = beam.y.atan2(beam.x);
    for d in [0.1, 0.2, 0.3, 0.5, 0.8] {
        // A wall square to the beam, its face d ahead of the sensor.
        let c = pose.translation.vector + beam * (d + 0.05);
        let extra = format!(
            "[[walls]]\nid = \"target\"\ncenter_m = [{}, {}, 0.3]\nsize_m = [0.1, 0.2, 0.6]\nyaw_rad = {yaw}\n",
            c.x, c.y
        );
        let mut b = backend(&scene(&extra));
        run(&mut b, &Command::stop(), 4);
        let readings: Vec<f64> = run(&mut b, &Command::stop(), 40)
            .iter()
            .map(|o| o.ir_volts[index])
            .collect();
        let mean = readings.iter().sum::<f64>() / readings.len() as f64;
        let expected = model.volts(Some(d));
        // 40 ticks hold ~52 readings of sigma 15 mV; allow 4 sigma of the mean plus 1 cm of settle.
        let slope = (model.volts(Some(d - 0.01)) - model.volts(Some(d + 0.01))).abs() / 2.0;
        let tol = 4.0 * 0.015 / (readings.len() as f64).sqrt() + slope;
        assert!(
            (mean - expected).abs() < tol,
            "at {d} m read {mean} V, curve {expected} V (tol {tol})"
        );
    }
}

#[test]
fn camera_noise_follows_the_scenario_and_its_seed() {
    let camera = wmra::backend::sim::CameraConfig {
        width_px: 160,
        height_px: 120,
        rate_hz: 15.0,
    };
    let frame = |sigma: f64| {
        let s = scene(&format!("[noise]\ncamera_sigma = {sigma}\n"));
        let mut b = SimBackend::with_camera(
            RobotModel::load_default().unwrap(),
            &s,
            Path::new("."),
            camera,
        )
        .unwrap();
        b.read().unwrap().camera.expect("a frame at t = 0")
    };
    let (clean, noisy, again) = (frame(0.0), frame(0.05), frame(0.05));
    assert_eq!(noisy, again, "same seed, same noise");
    let mad = clean
        .rgb
        .iter()
        .zip(&noisy.rgb)
        .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
        .sum::<f64>()
        / clean.rgb.len() as f64;
    // E|N(0, s)| = s sqrt(2 / pi): 0.05 * 255 * 0.80 = 10.2 (less where clipped at 0 or 255).
    assert!(mad > 6.0 && mad < 11.0, "mean absolute noise {mad}");
}

/// The fixture with camera noise and motion blur, the eye camera and the stereo pair at
/// 160x120 and 15 Hz, its frame at t = 0 already read.
fn noisy_cameras() -> SimBackend {
    let camera = wmra::backend::sim::CameraConfig {
        width_px: 160,
        height_px: 120,
        rate_hz: 15.0,
    };
    let s = scene(
        "[noise]\ncamera_sigma = 0.05\n[camera]\nmotion_blur_s = 0.03\nmotion_blur_samples = 2\n",
    );
    let model = RobotModel::load_default().unwrap();
    let mut b = SimBackend::with_stereo(model, &s, Path::new("."), camera, camera).unwrap();
    b.read().unwrap().camera.expect("a frame at t = 0");
    b
}

#[test]
fn an_unwanted_frame_is_not_rendered_and_later_frames_come_as_if_every_frame_was() {
    let (mut every, mut some) = (noisy_cameras(), noisy_cameras());
    // Joint 1 swings the arm and the cameras with it: every frame differs.
    let mut swing = Command::stop();
    swing.arm_rates_rad_s[0] = 0.25;
    let unwanted = Command {
        camera_wanted: false,
        ..swing
    };
    let (mut skipped, mut compared) = (0, 0);
    // Frames fall due at ticks 2, 3, 4, 6, 7, 8, 10, 11, 12: only 4, 8 and 12 are wanted.
    for k in 1..=12 {
        let wanted = k % 4 == 0;
        every.write(&swing).unwrap();
        let rendered = some.frames_rendered();
        some.write(if wanted { &swing } else { &unwanted }).unwrap();
        let (all, obs) = (every.read().unwrap(), some.read().unwrap());
        if wanted {
            assert!(all.camera.is_some() && all.stereo.is_some(), "tick {k}");
            assert_eq!(obs.camera, all.camera, "eye frame at tick {k}");
            assert_eq!(obs.stereo, all.stereo, "stereo pair at tick {k}");
            assert_eq!(some.render_skipped(0.0).unwrap(), None, "tick {k}");
            compared += 1;
            continue;
        }
        assert_eq!(some.frames_rendered(), rendered, "rendered at tick {k}");
        assert!(obs.camera.is_none() && obs.stereo.is_none(), "tick {k}");
        // Asked for, a skipped frame renders as it would have been delivered.
        let later = some.render_skipped(obs.t_s).unwrap();
        assert_eq!(later, all.camera, "skipped eye frame at tick {k}");
        skipped += usize::from(later.is_some());
    }
    assert_eq!((skipped, compared), (6, 3));
    // Eye, left and right at t = 0 and at each due tick; the skipped eye frames on request.
    assert_eq!(every.frames_rendered(), 3 + 9 * 3);
    assert_eq!(some.frames_rendered(), 3 + 3 * 3 + 6);
}

#[test]
fn the_arm_swung_into_the_user_is_reported_as_a_contact_with_the_user() {
    let s = scene("");
    let mut b = backend(&s);
    assert!(
        b.world().arm_user_contacts().is_empty(),
        "clear at the start"
    );
    // Tool straight toward the user's torso (-y in base_link), arm alone.
    let mut hit = None;
    for k in 0..400 {
        let q = b.read().unwrap().arm_q_rad;
        let twist = Twist::from([0.0, -0.15, -0.05, 0.0, 0.0, 0.0]);
        let sol = solve_wln(
            b.model(),
            &q,
            &twist,
            &UserWeights::arm_only(),
            &SrParams::default(),
        );
        let mut c = Command::stop();
        c.arm_rates_rad_s = std::array::from_fn(|i| sol.rates[i]);
        b.write(&c).unwrap();
        if let Some(h) = b.world().arm_user_contacts().into_iter().next() {
            hit = Some((k, h));
            break;
        }
    }
    let (_, (link, user)) = hit.expect("the arm reached the user within 20 s");
    assert_eq!(user, "user_link");
    assert!(
        link.starts_with("arm_link_") || link.starts_with("gripper_"),
        "{link}"
    );
}

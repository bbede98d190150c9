//! The keep-out monitor on the simulator, behind the Limiter as the trial runner drives it:
//! arm strikes straight at the user's lap, torso and head from several poses are stopped
//! before contact (ground truth, `SimWorld`) with at least 1 cm to spare; the stop is latched
//! until the operator releases it; after release backing out is allowed and approaching is
//! not; a NaN joint reading stops the robot, named; a held object, inferred from the measured
//! paddle opening, is kept out too; and the default trial still succeeds with it.
//!
//! To see these tests fail, run them with `WMRA_TEST_BARE_LIMITER=1`: the robot is then driven
//! behind the Limiter alone (the monitor itself has no off switch).

use std::path::Path;

use nalgebra::SMatrix;
use wmra::backend::safety::{
    min_clearance, HeldObject, KeepOut, KeepOutConfig, KeepOutShapes, SafetyStop, VolumeKind,
};
use wmra::backend::sim::scene::{ObjectShape, Scenario};
use wmra::backend::sim::{CameraConfig, CameraRig, SimBackend, SimWorld, START_ARM_Q_DEG};
use wmra::backend::{Backend, BackendError, CameraFrame, Command, Limiter, LimiterConfig};
use wmra::backend::{GripperCommand, Observation};
use wmra::control::session::Plant;
use wmra::control::task::Phase;
use wmra::kinematics::{arm_frames, solve_wln, SrParams, Twist, UserWeights};
use wmra::model::{RobotModel, ARM_DOF};
use wmra::trial::plant::TrialPlant;
use wmra::trial::report::FailureCause;
use wmra::trial::runner::{drive_observed, prepare, TrialOptions, TrialSetup};

/// Centres of the user's volumes in base_link (urdf/wmra.urdf, `user_link`).
const LAP: [f64; 3] = [0.15, 0.0, 0.375];
const TORSO: [f64; 3] = [-0.03, 0.0, 0.6];
const HEAD: [f64; 3] = [-0.03, 0.0, 1.02];
/// The URDF's joint rate limit (rad/s): strikes go as fast as the arm can.
const MAX_RATE: f64 = 0.2618;
/// Ground-truth clearance every strike must keep (m).
const SPARE_M: f64 = 0.01;

/// Ground truth: the nearest approach of a moving arm or gripper link to the user (m). The
/// first link is left out: it only turns about its own axis, 6.0 cm from the shins and 8.5 cm
/// from the lap whatever the joints do.
fn user_gap(w: &SimWorld) -> f64 {
    w.arm_user_clearances()
        .into_iter()
        .filter(|(link, _, _)| link != "arm_link_1")
        .map(|(_, _, d)| d)
        .fold(f64::INFINITY, f64::min)
}

fn model() -> RobotModel {
    RobotModel::load_default().unwrap()
}

/// An empty floor with one small box far away (a scenario needs a goal).
fn scene() -> Scenario {
    let text = r#"
name = "empty"
seed = 3
goal_object = "far_box"
[[objects]]
id = "far_box"
shape = { kind = "box", size_m = [0.06, 0.06, 0.06] }
mass_kg = 0.2
texture = { pattern = 1 }
position_m = [-4.0, 4.0, 0.0]
"#;
    Scenario::from_toml_str(Path::new("empty.toml"), text).unwrap()
}

/// A simulator whose arm was driven (unguarded) from the start pose to the start pose plus
/// `offset_deg`, without touching the user.
fn sim_at(offset_deg: [f64; ARM_DOF]) -> SimBackend {
    let mut sim = SimBackend::new(model(), &scene()).unwrap();
    let target: [f64; ARM_DOF] =
        std::array::from_fn(|i| (START_ARM_Q_DEG[i] + offset_deg[i]).to_radians());
    for _ in 0..400 {
        let q = sim.read().unwrap().arm_q_rad;
        if (0..ARM_DOF).all(|i| (target[i] - q[i]).abs() < 1e-6) {
            break;
        }
        let rates = std::array::from_fn(|i| ((target[i] - q[i]) / 0.05).clamp(-MAX_RATE, MAX_RATE));
        sim.write(&Command {
            arm_rates_rad_s: rates,
            ..Command::stop()
        })
        .unwrap();
        assert!(
            sim.world().arm_user_contacts().is_empty(),
            "start pose {offset_deg:?}"
        );
    }
    sim
}

/// The ground truth a harness reads under any backend stack.
trait World {
    fn world(&self) -> &SimWorld;
}

impl World for SimBackend {
    fn world(&self) -> &SimWorld {
        SimBackend::world(self)
    }
}

/// The robot as the runner wraps it, or behind the Limiter alone (`WMRA_TEST_BARE_LIMITER`).
enum Robot<B: Backend> {
    Guarded(Box<Limiter<KeepOut<B>>>),
    Bare(Box<Limiter<B>>),
}

impl<B: Backend + World> Robot<B> {
    fn new(inner: B) -> Self {
        if std::env::var_os("WMRA_TEST_BARE_LIMITER").is_some() {
            Robot::Bare(Box::new(Limiter::new(inner, LimiterConfig::default())))
        } else {
            let k = KeepOut::new(inner, KeepOutConfig::default()).unwrap();
            Robot::Guarded(Box::new(Limiter::new(k, LimiterConfig::default())))
        }
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        match self {
            Robot::Guarded(r) => r.read(),
            Robot::Bare(r) => r.read(),
        }
    }

    fn write(&mut self, c: &Command) -> Result<(), BackendError> {
        match self {
            Robot::Guarded(r) => r.write(c),
            Robot::Bare(r) => r.write(c),
        }
    }

    fn world(&self) -> &SimWorld {
        match self {
            Robot::Guarded(r) => r.inner().inner().world(),
            Robot::Bare(r) => r.inner().world(),
        }
    }

    /// The monitor; a bare robot has none, which fails the test that asks.
    fn keep_out(&mut self) -> &mut KeepOut<B> {
        match self {
            Robot::Guarded(r) => r.inner_mut(),
            Robot::Bare(_) => panic!("no keep-out monitor (WMRA_TEST_BARE_LIMITER)"),
        }
    }
}

/// What a strike drives at its target.
#[derive(Debug, Clone, Copy)]
enum Striker {
    /// The tool point, by the WLN solver (arm only) with a linear twist at the target.
    Tool,
    /// The point `z` m along the z axis of the child link of arm joint `i` (DH frame i+1), by
    /// a damped least-squares inverse of that point's Jacobian.
    Link(usize, f64),
}

/// Arm rates that drive `striker` straight at `target` (base_link), as fast as the rate limit
/// allows.
fn toward(m: &RobotModel, q: &[f64; ARM_DOF], striker: Striker, target: [f64; 3]) -> [f64; 7] {
    let frames = arm_frames(&m.arm, q);
    let target = m.arm_base_in_chair.inverse() * nalgebra::Point3::from(target);
    let rates: [f64; ARM_DOF] = match striker {
        Striker::Tool => {
            let p = frames.tool.translation.vector;
            let dir = (target.coords - p).normalize();
            let twist = Twist::new(dir.x, dir.y, dir.z, 0.0, 0.0, 0.0) * 0.1;
            let s = solve_wln(m, q, &twist, &UserWeights::arm_only(), &SrParams::default());
            std::array::from_fn(|i| s.rates[i])
        }
        Striker::Link(i, z) => {
            let p = (frames.links[i] * nalgebra::Point3::new(0.0, 0.0, z)).coords;
            let dir = (target.coords - p).normalize();
            let mut j = SMatrix::<f64, 3, ARM_DOF>::zeros();
            for k in 0..=i {
                let axis = frames.links[k].rotation * m.arm.joints[k].axis.into_inner();
                let col = axis.cross(&(p - frames.links[k].translation.vector));
                j.fixed_view_mut::<3, 1>(0, k).copy_from(&col);
            }
            let jjt = j * j.transpose() + nalgebra::Matrix3::identity() * 1e-4;
            let r = j.transpose() * jjt.try_inverse().unwrap() * dir;
            std::array::from_fn(|k| r[k])
        }
    };
    let fastest = rates.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    rates.map(|r| r / fastest * MAX_RATE)
}

fn moving(rates: [f64; ARM_DOF]) -> Command {
    Command {
        arm_rates_rad_s: rates,
        ..Command::stop()
    }
}

/// The outcome of one strike.
#[derive(Debug)]
struct Strike {
    /// The stop, and at which tick it came.
    stop: Option<(SafetyStop, usize)>,
    /// Every arm-user overlap seen (ground truth).
    contacts: Vec<(String, String)>,
    /// The smallest arm-user clearance over the run, and that at the end (ground truth, m).
    min_m: f64,
    rest_m: f64,
    /// The arm-user clearance at the start (m).
    start_m: f64,
}

/// Drives `striker` at `target` from the start pose plus `offset_deg` for up to 20 s, and 1 s
/// more after a stop, pushing on.
fn strike(offset_deg: [f64; ARM_DOF], striker: Striker, target: [f64; 3]) -> Strike {
    let m = model();
    let mut robot = Robot::new(sim_at(offset_deg));
    let gt = |r: &Robot<SimBackend>| user_gap(r.world());
    let start_m = gt(&robot);
    let mut out = Strike {
        stop: None,
        contacts: Vec::new(),
        min_m: start_m,
        rest_m: start_m,
        start_m,
    };
    for tick in 0..400 {
        let obs = robot.read().unwrap();
        match robot.write(&moving(toward(&m, &obs.arm_q_rad, striker, target))) {
            Ok(()) => {}
            Err(BackendError::Safety(s)) => {
                out.stop.get_or_insert((s, tick));
            }
            Err(e) => panic!("{e}"),
        }
        let d = gt(&robot);
        out.min_m = out.min_m.min(d);
        out.rest_m = d;
        out.contacts.extend(robot.world().arm_user_contacts());
        let pushed_on = out.stop.as_ref().is_some_and(|(_, at)| tick >= at + 20);
        if !out.contacts.is_empty() || pushed_on {
            break;
        }
    }
    out
}

/// Runs the strikes and asserts each was stopped with `SPARE_M` to spare.
fn assert_stopped(name: &str, strikes: &[([f64; ARM_DOF], Striker)], target: [f64; 3]) {
    let mut failures = Vec::new();
    for (offset, striker) in strikes {
        let s = strike(*offset, *striker, target);
        println!(
            "{name} {striker:?} from start+{offset:?}: clearance {:.4} m at the start, {:.4} m \
             at rest, {:.4} m nearest; stop {:?}",
            s.start_m, s.rest_m, s.min_m, s.stop
        );
        let ok = s.contacts.is_empty()
            && s.min_m >= SPARE_M
            && matches!(s.stop, Some((SafetyStop::KeepOut { .. }, _)));
        if !ok {
            failures.push(format!("{striker:?} from {offset:?}: {s:?}"));
        }
    }
    assert!(failures.is_empty(), "{name}: {failures:#?}");
}

const START: [f64; ARM_DOF] = [0.0; ARM_DOF];
/// Joint 3 turned 30 deg: the tool swung in toward the centre line.
const TURNED: [f64; ARM_DOF] = [0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 0.0];
/// Joint 1 back 20 deg: the elbow beside the user's torso, the tool high.
const RAISED: [f64; ARM_DOF] = [-20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
/// Joint 4 bent 30 deg further: the tool low over the knees.
const LOW: [f64; ARM_DOF] = [0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0];

#[test]
fn strikes_at_the_lap_are_stopped_short_of_it() {
    assert_stopped(
        "lap",
        &[
            (START, Striker::Tool),
            (TURNED, Striker::Tool),
            (LOW, Striker::Tool),
            (RAISED, Striker::Link(2, 0.502)),
        ],
        LAP,
    );
}

#[test]
fn strikes_at_the_torso_are_stopped_short_of_it() {
    assert_stopped(
        "torso",
        &[
            (START, Striker::Tool),
            (RAISED, Striker::Tool),
            (TURNED, Striker::Tool),
            (START, Striker::Link(2, 0.502)),
        ],
        TORSO,
    );
}

#[test]
fn strikes_at_the_head_are_stopped_short_of_it() {
    assert_stopped(
        "head",
        &[
            (START, Striker::Tool),
            (RAISED, Striker::Tool),
            (TURNED, Striker::Tool),
            (RAISED, Striker::Link(4, 0.375)),
        ],
        HEAD,
    );
}

/// Strikes the tool at the lap from the start pose until the monitor stops it.
fn stopped_at_the_lap() -> (Robot<SimBackend>, SafetyStop) {
    let m = model();
    let mut robot = Robot::new(sim_at(START));
    for _ in 0..400 {
        let obs = robot.read().unwrap();
        let c = moving(toward(&m, &obs.arm_q_rad, Striker::Tool, LAP));
        if let Err(BackendError::Safety(s)) = robot.write(&c) {
            return (robot, s);
        }
        assert!(robot.world().arm_user_contacts().is_empty(), "hit the lap");
    }
    panic!("never stopped");
}

#[test]
fn a_keep_out_stop_is_latched_until_the_operator_releases_it() {
    let m = model();
    let (mut robot, stop) = stopped_at_the_lap();
    let SafetyStop::KeepOut {
        link,
        volume,
        distance_m,
    } = &stop
    else {
        panic!("{stop:?}");
    };
    assert!(distance_m < &0.05, "{stop}");
    let text = stop.to_string();
    assert!(
        text.contains(link.as_str()) && text.contains(volume.as_str()),
        "{text}"
    );
    let held_q = robot.world().arm_q();
    let held_chair = robot.world().chair_pose();
    // Pushing on, driving the chair, opening the gripper: all refused with the same stop,
    // and nothing moves.
    for k in 0..20 {
        let obs = robot.read().unwrap();
        let mut c = moving(toward(&m, &obs.arm_q_rad, Striker::Tool, LAP));
        if k % 2 == 1 {
            c = Command {
                chair_v_m_s: 0.3,
                gripper: GripperCommand::Open,
                ..Command::stop()
            };
        }
        let err = robot.write(&c).unwrap_err();
        assert_eq!(err, BackendError::Safety(stop.clone()));
        assert_eq!(robot.keep_out().stop(), Some(&stop));
    }
    assert_eq!(robot.world().arm_q(), held_q, "the arm moved while latched");
    let chair = robot.world().chair_pose();
    assert!(
        (0..3).all(|i| (chair[i] - held_chair[i]).abs() < 1e-3),
        "the chair moved while latched: {held_chair:?} -> {chair:?}"
    );
    // A stop is accepted while latched (the watchdog's and an idle loop's).
    robot.read().unwrap();
    robot.write(&Command::stop()).unwrap();
    // The release hands the stop back once; approaching again trips it again.
    assert_eq!(robot.keep_out().release(), Some(stop.clone()));
    assert_eq!(robot.keep_out().release(), None);
    let obs = robot.read().unwrap();
    let again = robot.write(&moving(toward(&m, &obs.arm_q_rad, Striker::Tool, LAP)));
    assert!(
        matches!(
            &again,
            Err(BackendError::Safety(SafetyStop::KeepOut { .. }))
        ),
        "{again:?}"
    );
    assert_eq!(robot.world().arm_q(), held_q);
}

/// The robot with its tool driven (unguarded) to within `gap_m` of the lap from the start
/// pose, then guarded: inside the margin, as after a start-up there.
fn inside_the_margin(gap_m: f64) -> Robot<SimBackend> {
    let m = model();
    let mut sim = sim_at(START);
    for _ in 0..2000 {
        let q = sim.read().unwrap().arm_q_rad;
        if user_gap(sim.world()) < gap_m {
            return Robot::new(sim);
        }
        let rates = toward(&m, &q, Striker::Tool, LAP).map(|r| r * 0.1);
        assert!(sim.world().arm_user_contacts().is_empty());
        sim.write(&moving(rates)).unwrap();
    }
    panic!("never got within {gap_m} m of the lap");
}

#[test]
fn inside_the_margin_backing_out_is_allowed_after_the_release_and_approaching_is_not() {
    let m = model();
    let mut robot = inside_the_margin(0.025);
    let obs = robot.read().unwrap();
    let start = user_gap(robot.world());
    let nearest = robot.keep_out().clearance().unwrap().clone();
    assert!(nearest.distance_m < 0.05, "{nearest:?}");
    // Approaching inside the margin trips the stop.
    let closer = robot.write(&moving(toward(&m, &obs.arm_q_rad, Striker::Tool, LAP)));
    let Err(BackendError::Safety(stop)) = closer else {
        panic!("approached inside the margin: {closer:?}");
    };
    // Before the release even backing out is refused.
    let obs = robot.read().unwrap();
    let away = toward(&m, &obs.arm_q_rad, Striker::Tool, LAP).map(|r| -r);
    assert!(
        robot.write(&moving(away)).is_err(),
        "moved before the release"
    );
    assert!(
        (user_gap(robot.world()) - start).abs() < 1e-5,
        "moved while latched"
    );
    robot.keep_out().release();
    // Backing out: straight away from the lap, 1 s.
    for _ in 0..20 {
        let obs = robot.read().unwrap();
        let away = toward(&m, &obs.arm_q_rad, Striker::Tool, LAP).map(|r| -r);
        robot
            .write(&moving(away))
            .unwrap_or_else(|e| panic!("backing out after {stop} refused: {e}"));
    }
    robot.read().unwrap();
    let out = user_gap(robot.world());
    println!("{stop}; backed out from {start:.4} m to {out:.4} m");
    assert!(out > start + 0.03, "{start} -> {out}");
    assert!(robot.keep_out().stop().is_none());
}

/// A simulator whose arm joint 3 encoder reads NaN at one reading.
struct Glitch {
    sim: SimBackend,
    reads: usize,
    nan_at: usize,
}

impl World for Glitch {
    fn world(&self) -> &SimWorld {
        self.sim.world()
    }
}

impl Backend for Glitch {
    fn model(&self) -> &RobotModel {
        self.sim.model()
    }
    fn read(&mut self) -> Result<Observation, BackendError> {
        let mut obs = self.sim.read()?;
        self.reads += 1;
        if self.reads == self.nan_at {
            obs.arm_q_rad[2] = f64::NAN;
        }
        Ok(obs)
    }
    fn write(&mut self, c: &Command) -> Result<(), BackendError> {
        self.sim.write(c)
    }
}

#[test]
fn a_nan_joint_reading_stops_the_robot_naming_the_joint() {
    let glitch = Glitch {
        sim: sim_at(START),
        reads: 0,
        nan_at: 5,
    };
    let mut robot = Robot::new(glitch);
    // Joint 1 slowly raising the arm away from the user, and the chair driving.
    let gentle = Command {
        chair_v_m_s: 0.2,
        ..moving([-0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    };
    for _ in 0..4 {
        robot.read().unwrap();
        robot.write(&gentle).unwrap();
    }
    let err = robot.read().unwrap_err();
    let BackendError::Safety(stop) = &err else {
        panic!("{err}");
    };
    assert!(
        matches!(stop, SafetyStop::NonFiniteReading { reading, value }
            if reading == "arm_joint_3" && value.is_nan()),
        "{stop:?}"
    );
    assert!(err.to_string().contains("arm_joint_3"), "{err}");
    assert!(err.is_fatal());
    // The monitor stopped the robot at once, and keeps it stopped when readings come back.
    let q = robot.world().arm_q();
    for _ in 0..5 {
        robot.read().unwrap();
        assert!(robot.write(&gentle).is_err());
    }
    assert_eq!(robot.world().arm_q(), q, "the arm moved after the NaN");
    robot.keep_out().release();
    robot.read().unwrap();
    robot.write(&gentle).unwrap();
    robot.read().unwrap();
    assert_ne!(robot.world().arm_q(), q, "released, the arm moves again");
}

/// What a strike with the goal in the gripper (or dropped first) ended with.
#[derive(Debug)]
struct GoalStrike {
    /// The paddle opening the strike started at (m, measured).
    opening_m: f64,
    /// The payload the monitor assumed when the strike started.
    payload: Option<String>,
    /// The stop, if any, and at which tick.
    stop: Option<(SafetyStop, usize)>,
    /// Ground truth: the goal's nearest approach to the user (m).
    goal_min_m: f64,
    /// Ground truth: anything that touched the user (an arm link, or the goal).
    contacts: Vec<(String, String)>,
}

/// The default kitchen trial, its monitor configured by `config`, until the goal is lifted
/// (the first deliver cycle); then, inside that cycle (the controller no longer drives), the
/// paddles are opened for 1.5 s when `drop_first` (the goal falls), and the wrist's
/// `arm_joint_5` is turned at its negative rate limit for up to 20 s, 1 s more after a stop,
/// pushing on: the wrist swings the goal, hanging below the tool, down into the user's lap
/// while the arm's own shapes stay 8 cm or more from the user.
fn strike_with_the_goal(drop_first: bool, config: KeepOutConfig) -> GoalStrike {
    let m = model();
    let (mut plant, setup, opts) = kitchen_trial_with(&m, config);
    let goal = setup.goal.id.clone();
    let mut out = None;
    drive_observed(&m, &mut plant, setup, &opts, |plant, phase, _| {
        if *phase != Phase::Deliver || out.is_some() {
            return;
        }
        let gripper = if drop_first {
            GripperCommand::Open
        } else {
            GripperCommand::Close
        };
        for _ in 0..30 {
            plant.robot().read().unwrap();
            let c = Command {
                gripper,
                ..Command::stop()
            };
            plant.robot().write(&c).unwrap();
        }
        let mut s = GoalStrike {
            opening_m: plant.robot().read().unwrap().gripper_opening_m,
            payload: plant.robot().inner().shapes().held().map(str::to_string),
            stop: None,
            goal_min_m: f64::INFINITY,
            contacts: Vec::new(),
        };
        let mut rates = [0.0; ARM_DOF];
        rates[4] = -MAX_RATE;
        for tick in 0..400 {
            plant.robot().read().unwrap();
            let c = Command {
                gripper,
                ..moving(rates)
            };
            match plant.robot().write(&c) {
                Ok(()) => {}
                Err(BackendError::Safety(stop)) => {
                    s.stop.get_or_insert((stop, tick));
                }
                Err(e) => panic!("{e}"),
            }
            plant.with_world(|w| {
                s.goal_min_m = s.goal_min_m.min(w.object_user_clearance(&goal).unwrap().1);
                s.contacts.extend(w.arm_user_contacts());
                s.contacts.extend(
                    w.robot_contacts()
                        .into_iter()
                        .filter(|(link, what)| link.starts_with("user_") && *what == goal),
                );
            });
            let pushed_on = s.stop.as_ref().is_some_and(|(_, at)| tick >= at + 20);
            if !s.contacts.is_empty() || pushed_on {
                break;
            }
        }
        out = Some(s);
    });
    out.expect("the trial never reached the delivery")
}

#[test]
fn a_held_object_is_kept_out_of_the_user_from_the_measured_opening() {
    let held = strike_with_the_goal(false, KeepOutConfig::default());
    println!("goal held: {held:?}");
    // Held: the monitor inferred a payload from the opening alone (nothing registers the
    // goal) and stopped the strike for it, the goal short of the lap with 1 cm to spare.
    assert!(
        (0.05..0.085).contains(&held.opening_m),
        "the paddles hold the goal: {held:?}"
    );
    assert_eq!(held.payload.as_deref(), Some("payload"), "{held:?}");
    assert!(held.contacts.is_empty(), "{held:?}");
    assert!(held.goal_min_m >= SPARE_M, "{held:?}");
    let Some((SafetyStop::KeepOut { link, .. }, held_at)) = &held.stop else {
        panic!("not stopped: {held:?}");
    };
    assert_eq!(link, "payload", "{held:?}");
    // Dropped: the same motion with open paddles is not stopped for a payload, and goes on
    // longer.
    let dropped = strike_with_the_goal(true, KeepOutConfig::default());
    println!("goal dropped first: {dropped:?}");
    assert!(dropped.opening_m > 0.085, "{dropped:?}");
    assert_eq!(dropped.payload, None, "{dropped:?}");
    assert!(dropped.contacts.is_empty(), "{dropped:?}");
    match &dropped.stop {
        Some((SafetyStop::KeepOut { link, .. }, at)) => {
            assert_ne!(link, "payload", "{dropped:?}");
            assert!(at > held_at, "{dropped:?}");
        }
        Some(other) => panic!("{other:?}"),
        None => {}
    }
    // What the payload saves: a monitor that assumes a 1 mm object lets the goal hit the lap.
    let tiny = KeepOutConfig {
        payload_height_m: 0.001,
        payload_depth_m: 0.001,
        ..KeepOutConfig::default()
    };
    let unmodelled = strike_with_the_goal(false, tiny);
    println!("goal held, a 1 mm payload assumed: {unmodelled:?}");
    assert!(
        unmodelled
            .contacts
            .iter()
            .any(|(link, _)| link.starts_with("user_")),
        "the strike would not have put the goal into the user: {unmodelled:?}"
    );
}

#[test]
fn min_clearance_is_the_nearest_monitored_pair() {
    let m = model();
    let shapes = KeepOutShapes::new(&m).unwrap();
    let names: Vec<&str> = shapes.volumes().iter().map(|v| v.0).collect();
    assert_eq!(
        names,
        [
            "chassis",
            "seat_pan",
            "backrest",
            "footrest",
            "user_lap",
            "user_torso",
            "user_shins",
            "user_head"
        ]
    );
    assert!(!names.contains(&"mount"), "the arm base mount is no volume");
    let users = shapes
        .volumes()
        .iter()
        .filter(|v| v.1 == VolumeKind::User)
        .count();
    assert_eq!(users, 4);
    // The first link only turns about its own axis: its clearances are the build's.
    let fixed = shapes.fixed_pairs();
    assert!(fixed.iter().all(|c| c.link == "arm_link_1"), "{fixed:?}");
    assert!(fixed
        .iter()
        .any(|c| c.volume == "seat_pan" && c.distance_m < 0.05));
    let q = START_ARM_Q_DEG.map(f64::to_radians);
    let open = m.gripper.max_opening_m();
    let nearest = min_clearance(&m, &q).unwrap();
    let all = shapes.clearances(&q, open);
    let min = all
        .iter()
        .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
        .unwrap();
    assert_eq!(&nearest, min);
    assert!(nearest.distance_m > 0.05, "{nearest:?}");
    // Exact where it matters: the shins box faces the second link's cylinder end 10.7 cm away
    // across y (0.23 + 0.102 - 0.055 - 0.17).
    let shins = all
        .iter()
        .find(|c| c.link == "arm_link_2" && c.volume == "user_shins")
        .unwrap();
    assert!((shins.distance_m - 0.107).abs() < 1e-4, "{shins:?}");
}

/// The simulated trial plant, as the runner builds it, for measuring clearances in a trial.
struct GuardedPlant {
    robot: Limiter<KeepOut<SimBackend>>,
}

impl Plant for GuardedPlant {
    type Robot = KeepOut<SimBackend>;
    fn robot(&mut self) -> &mut Limiter<KeepOut<SimBackend>> {
        &mut self.robot
    }
}

impl TrialPlant for GuardedPlant {
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R {
        f(self.robot.inner().inner().world())
    }
    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        self.robot
            .inner_mut()
            .inner_mut()
            .render_skipped(since_t_s)
            .ok()
            .flatten()
    }
}

/// The default kitchen trial, prepared as the runner prepares it, on a guarded plant.
fn kitchen_trial(m: &RobotModel) -> (GuardedPlant, TrialSetup, TrialOptions) {
    kitchen_trial_with(m, KeepOutConfig::default())
}

/// [`kitchen_trial`] with the monitor configured by `config`.
fn kitchen_trial_with(
    m: &RobotModel,
    config: KeepOutConfig,
) -> (GuardedPlant, TrialSetup, TrialOptions) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let base = Scenario::load(&dir.join("kitchen.toml")).unwrap();
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let opts = TrialOptions::standard(base.seed, CameraConfig::thesis(&k));
    let scenario = base.randomized(opts.seed);
    let goal = scenario.goal().unwrap().clone();
    let rig = CameraRig::new(m, &base, &dir).unwrap();
    let mut sim = SimBackend::with_rig(m.clone(), &scenario, rig, opts.camera, None).unwrap();
    let start = sim.world().object_pose(&goal.id).unwrap();
    let setup = prepare(m, scenario, start, opts.distance_mode, opts.method, |p| {
        sim.render_at(p).unwrap()
    })
    .unwrap();
    let keep_out = KeepOut::new(sim, config).unwrap();
    let plant = GuardedPlant {
        robot: Limiter::new(keep_out, LimiterConfig::default()),
    };
    (plant, setup, opts)
}

#[test]
fn the_default_trial_succeeds_and_keeps_its_distance() {
    let m = model();
    let (mut plant, setup, opts) = kitchen_trial(&m);
    let goal = setup.goal.clone();
    // The goal as a held object, placed from ground truth once it is lifted.
    let mut shapes = KeepOutShapes::new(&m).unwrap();
    let mut nearest_arm = f64::INFINITY;
    let mut nearest_held: Option<(f64, String, f64)> = None;
    let outcome = drive_observed(&m, &mut plant, setup, &opts, |plant, phase, t| {
        let (gt, held) = plant.with_world(|w| {
            let gt = user_gap(w);
            let lifted = matches!(phase, Phase::Lift | Phase::Deliver | Phase::Done);
            let held = lifted.then(|| {
                let tool = w.frame_pose(&m, "tool").unwrap();
                let in_tool = tool.inverse() * w.object_pose(&goal.id).unwrap();
                let object = match goal.shape {
                    ObjectShape::Box { size_m } => HeldObject::cuboid("goal", size_m, in_tool),
                    ObjectShape::Cylinder { radius_m, height_m } => {
                        HeldObject::cylinder("goal", radius_m, height_m, in_tool)
                    }
                };
                (object, w.arm_q(), w.gripper_opening_m())
            });
            (gt, held)
        });
        nearest_arm = nearest_arm.min(gt);
        if let Some((object, q, opening)) = held {
            shapes.set_held(Some(object));
            let c = shapes
                .clearances(&q, opening)
                .into_iter()
                .filter(|c| c.link == "goal" && c.volume.starts_with("user_"))
                .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
                .unwrap();
            if nearest_held.as_ref().is_none_or(|n| c.distance_m < n.2) {
                nearest_held = Some((t, c.volume, c.distance_m));
            }
        }
    });
    let r = &outcome.report;
    let (t, c) = plant
        .robot
        .inner()
        .closest(VolumeKind::User)
        .unwrap()
        .clone();
    let chair = plant
        .robot
        .inner()
        .closest(VolumeKind::Chair)
        .unwrap()
        .clone();
    println!(
        "default trial: success {} ({:?} {}); nearest arm-user approach {:.4} m (ground truth), \
         monitor: {} to {} {:.4} m at {t:.2} s; chair body: {} to {} {:.4} m at {:.2} s; \
         held goal (its true shape, ground truth): {nearest_held:?}",
        r.success,
        r.cause,
        r.detail,
        nearest_arm,
        c.link,
        c.volume,
        c.distance_m,
        chair.1.link,
        chair.1.volume,
        chair.1.distance_m,
        chair.0
    );
    assert!(r.success, "{:?}: {}", r.cause, r.detail);
    assert!(
        nearest_arm >= 0.05 && c.distance_m >= 0.05,
        "{nearest_arm} {c:?}"
    );
}

#[test]
fn a_keep_out_stop_ends_a_trial_naming_the_link_the_volume_and_the_distance() {
    let m = model();
    let (mut plant, setup, opts) = kitchen_trial(&m);
    // 1 s into the approach, something else drives the tool at the user's lap each cycle.
    let mut tripped = None;
    let outcome = drive_observed(&m, &mut plant, setup, &opts, |plant, phase, t| {
        if *phase != Phase::Approach || t < 1.0 || tripped.is_some() {
            return;
        }
        let q = plant.with_world(|w| w.arm_q());
        let strike = moving(toward(&m, &q, Striker::Tool, LAP));
        if let Err(BackendError::Safety(s)) = plant.robot().write(&strike) {
            tripped = Some(s);
        }
        assert!(plant.with_world(|w| w.arm_user_contacts()).is_empty());
    });
    let r = &outcome.report;
    let Some(SafetyStop::KeepOut {
        link,
        volume,
        distance_m,
    }) = &tripped
    else {
        panic!("no keep-out stop: {tripped:?}; {:?} {}", r.cause, r.detail);
    };
    println!("{:?}: {}", r.cause, r.detail);
    assert!(!r.success);
    assert_eq!(r.cause, Some(FailureCause::KeepOut), "{}", r.detail);
    assert!(r.detail.contains(link.as_str()), "{}", r.detail);
    assert!(r.detail.contains(volume.as_str()), "{}", r.detail);
    assert!(
        r.detail.contains(&format!("{distance_m:.3} m")),
        "{}",
        r.detail
    );
    assert_eq!(r.phases.last().map(|p| p.phase.as_str()), Some("halted"));
}

//! Property tests (proptest) of the two safety layers every run drives the robot through, the
//! `Limiter` and the keep-out monitor, against an ideal arm that does exactly what the last
//! command that reached it said (so whatever the layers let through is what the arm does).
//!
//! For any sequence of commands, with NaN, infinities, huge and subnormal values mixed in, NaN
//! joint readings, silent periods and operator releases:
//! - every command that reaches the arm keeps each joint rate within its URDF velocity limit,
//!   the chair within its speed and turn-rate limits, and every component finite;
//! - no joint ever leaves its URDF position range;
//! - behind the keep-out monitor too, the arm never comes nearer the user or the chair than
//!   the margin (or than it started, if it started nearer), checked along the whole path at
//!   ten points per control period, less a sampling tolerance;
//! - a NaN joint reading stops the arm until the next good reading (Limiter) or until the
//!   operator's release (keep-out monitor).

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use wmra::backend::safety::{KeepOut, KeepOutConfig, KeepOutShapes, SafetyStop};
use wmra::backend::sim::START_ARM_Q_DEG;
use wmra::backend::Observation;
use wmra::backend::{Backend, BackendError, Command, GripperCommand, Limiter, LimiterConfig};
use wmra::model::{RobotModel, ARM_DOF};

const PERIOD_S: f64 = 0.05;
/// Points checked along each period's motion (ground truth clearance).
const SUBSTEPS: usize = 10;
/// Slack on a position limit (rad): the rounding of `q + (limit - q) / dt * dt`.
const POSITION_SLACK: f64 = 1e-9;
/// How much nearer than `min(margin, start)` the path may come (m): the monitor samples its
/// prediction every 0.005 rad of the fastest joint, and inside the margin it lets a pair come
/// 0.1 mm nearer per command (numerical tolerance).
const CLEARANCE_SLACK_M: f64 = 0.005;

/// An arm that moves at exactly the rates last written, for one control period per reading,
/// and whose reading of joint `glitch` is NaN on the readings asked to glitch.
struct IdealArm {
    model: RobotModel,
    t: f64,
    q: [f64; ARM_DOF],
    rates: [f64; ARM_DOF],
    /// Every command that reached the arm, and whether the reading before it was NaN.
    written: Vec<(Command, bool)>,
    /// Whether the latest reading was NaN.
    glitched: bool,
    /// The joint angles at `SUBSTEPS` points of every period moved (rad).
    path: Vec<[f64; ARM_DOF]>,
    /// Whether the next reading is NaN for joint 2.
    glitch_next: bool,
}

impl IdealArm {
    fn new(model: RobotModel, q: [f64; ARM_DOF]) -> Self {
        IdealArm {
            model,
            t: 0.0,
            q,
            rates: [0.0; ARM_DOF],
            written: Vec::new(),
            glitched: false,
            path: vec![q],
            glitch_next: false,
        }
    }
}

impl Backend for IdealArm {
    fn model(&self) -> &RobotModel {
        &self.model
    }
    fn read(&mut self) -> Result<Observation, BackendError> {
        let start = self.q;
        for k in 1..=SUBSTEPS {
            let f = PERIOD_S * k as f64 / SUBSTEPS as f64;
            self.path
                .push(std::array::from_fn(|j| start[j] + self.rates[j] * f));
        }
        self.q = *self.path.last().unwrap();
        self.t += PERIOD_S;
        let mut arm_q_rad = self.q;
        self.glitched = std::mem::take(&mut self.glitch_next);
        if self.glitched {
            arm_q_rad[2] = f64::NAN;
        }
        Ok(Observation {
            t_s: self.t,
            arm_q_rad,
            wheel_angles_rad: [0.0; 2],
            gripper_opening_m: self.model.gripper.max_opening_m(),
            ir_volts: vec![],
            camera: None,
            stereo: None,
        })
    }
    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.written.push((*command, self.glitched));
        self.rates = command.arm_rates_rad_s;
        Ok(())
    }
}

/// One control cycle of the sequence.
#[derive(Debug, Clone)]
enum Step {
    /// Read (its joint-2 reading NaN when `glitch`), then write `command`.
    Write { command: Command, glitch: bool },
    /// Read, then write nothing this period (the watchdog's case).
    Silent,
    /// Read, then the operator releases any keep-out stop and the command is written.
    ReleaseThenWrite(Command),
}

/// A value the task might send: mostly ordinary, sometimes hostile.
fn value(ordinary: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        30 => -ordinary..ordinary,
        2 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::MAX), Just(f64::MIN)],
        1 => prop_oneof![Just(f64::MIN_POSITIVE), Just(-5e-324)],
        1 => any::<f64>(),
    ]
}

/// A command: each arm rate is `bias` (the sequence's direction, so runs travel far) plus
/// noise, or hostile; chair and gripper anything.
fn command(bias: [f64; ARM_DOF]) -> impl Strategy<Value = Command> {
    (
        proptest::array::uniform7(value(0.6)),
        value(3.0),
        value(3.0),
        prop_oneof![
            Just(GripperCommand::Hold),
            Just(GripperCommand::Open),
            Just(GripperCommand::Close)
        ],
        any::<bool>(),
    )
        .prop_map(move |(noise, v, w, gripper, camera_wanted)| Command {
            arm_rates_rad_s: std::array::from_fn(|j| {
                let n = noise[j];
                if n.is_finite() && n.abs() < 0.6 {
                    bias[j] + 0.3 * n
                } else {
                    n
                }
            }),
            chair_v_m_s: v,
            chair_omega_rad_s: w,
            gripper,
            camera_wanted,
        })
}

fn step(bias: [f64; ARM_DOF]) -> impl Strategy<Value = Step> {
    prop_oneof![
        40 => (command(bias), proptest::bool::weighted(0.05))
            .prop_map(|(command, glitch)| Step::Write { command, glitch }),
        2 => Just(Step::Silent),
        2 => command(bias).prop_map(Step::ReleaseThenWrite),
    ]
}

/// A start pose (the trial's start pose plus up to `spread_deg` per joint, some joints exactly
/// at a limit), a direction of travel, and the steps.
fn case(
    spread_deg: f64,
    steps: usize,
) -> impl Strategy<Value = ([f64; ARM_DOF], [bool; ARM_DOF], [f64; ARM_DOF], Vec<Step>)> {
    (
        proptest::array::uniform7(-spread_deg..spread_deg),
        proptest::array::uniform7(proptest::bool::weighted(0.1)),
        proptest::array::uniform7(-0.4..0.4f64),
    )
        .prop_flat_map(move |(offset, at_limit, bias)| {
            (
                Just(offset),
                Just(at_limit),
                Just(bias),
                proptest::collection::vec(step(bias), 1..steps),
            )
        })
}

/// The start joint angles (rad) within the URDF limits.
fn start_q(
    model: &RobotModel,
    offset_deg: &[f64; ARM_DOF],
    at_limit: &[bool; ARM_DOF],
) -> [f64; ARM_DOF] {
    std::array::from_fn(|j| {
        let l = &model.arm.joints[j].limits;
        let q = (START_ARM_Q_DEG[j] + offset_deg[j]).to_radians();
        match (at_limit[j], offset_deg[j] > 0.0) {
            (true, true) => l.upper,
            (true, false) => l.lower,
            (false, _) => q.clamp(l.lower, l.upper),
        }
    })
}

/// Runs `steps` through `robot` (any stack over an `IdealArm`), reaching the arm with `arm`.
fn drive<B: Backend>(
    robot: &mut B,
    arm: impl Fn(&mut B) -> &mut IdealArm,
    mut release: impl FnMut(&mut B),
    steps: &[Step],
) {
    for s in steps {
        if let Step::Write { glitch: true, .. } = s {
            arm(robot).glitch_next = true;
        }
        // A refused reading (a latched stop) is the stack's business; the loop goes on.
        let _ = robot.read();
        match s {
            Step::Write { command, .. } => {
                let _ = robot.write(command);
            }
            Step::Silent => {}
            Step::ReleaseThenWrite(command) => {
                release(robot);
                let _ = robot.write(command);
            }
        }
    }
    let _ = robot.read();
}

/// Every command that reached the arm is finite and within the rate and chair limits, moves
/// no joint right after a NaN joint reading, and the path stays within the position limits.
/// Returns the first violation.
fn check_limits(model: &RobotModel, limits: &LimiterConfig, arm: &IdealArm) -> Result<(), String> {
    for (i, (c, after_nan)) in arm.written.iter().enumerate() {
        if *after_nan && c.arm_rates_rad_s.iter().any(|r| *r != 0.0) {
            return Err(format!(
                "command {i}: {c:?} moved the arm right after a NaN reading"
            ));
        }
        if let Some((field, v)) = c.first_non_finite() {
            return Err(format!("command {i}: {field} = {v} reached the arm"));
        }
        for (j, r) in c.arm_rates_rad_s.iter().enumerate() {
            let vmax = model.arm.joints[j].limits.velocity;
            if r.abs() > vmax {
                return Err(format!("command {i}: joint {j} rate {r} over {vmax}"));
            }
        }
        if c.chair_v_m_s.abs() > limits.chair_max_v_m_s
            || c.chair_omega_rad_s.abs() > limits.chair_max_omega_rad_s
        {
            return Err(format!("command {i}: chair {c:?} over its limits"));
        }
    }
    for (k, q) in arm.path.iter().enumerate() {
        for (j, qj) in q.iter().enumerate() {
            let l = &model.arm.joints[j].limits;
            if !(*qj >= l.lower - POSITION_SLACK && *qj <= l.upper + POSITION_SLACK) {
                return Err(format!(
                    "path point {k}: joint {j} at {qj} outside [{}, {}]",
                    l.lower, l.upper
                ));
            }
        }
    }
    Ok(())
}

#[test]
fn the_limiter_keeps_every_command_within_the_joint_and_chair_limits() {
    let model = RobotModel::load_default().unwrap();
    let limits = LimiterConfig::default();
    let mut runner = TestRunner::new(Config {
        cases: 512,
        ..Config::default()
    });
    runner
        .run(&case(60.0, 120), |(offset, at_limit, _, steps)| {
            let q0 = start_q(&model, &offset, &at_limit);
            let mut robot = Limiter::new(IdealArm::new(model.clone(), q0), limits);
            drive(&mut robot, |r| r.inner_mut(), |_| {}, &steps);
            let arm = robot.inner();
            check_limits(&model, &limits, arm).map_err(TestCaseError::fail)?;
            Ok(())
        })
        .unwrap();
}

/// The nearest monitored (arm shape, volume) pair along a path (m), and where.
fn nearest(shapes: &KeepOutShapes, model: &RobotModel, path: &[[f64; ARM_DOF]]) -> (f64, usize) {
    let opening = model.gripper.max_opening_m();
    path.iter()
        .enumerate()
        .map(|(k, q)| (shapes.min_clearance(q, opening).distance_m, k))
        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
}

#[test]
fn behind_the_keep_out_monitor_no_sequence_brings_the_arm_inside_the_margin() {
    let model = RobotModel::load_default().unwrap();
    let shapes = KeepOutShapes::new(&model).unwrap();
    let limits = LimiterConfig::default();
    let keep_out = KeepOutConfig::default();
    let margin = keep_out.keep_out_margin_m;
    let opening = model.gripper.max_opening_m();
    let stats = std::cell::RefCell::new((0usize, 0usize, f64::INFINITY));
    let mut runner = TestRunner::new(Config {
        cases: 96,
        ..Config::default()
    });
    runner
        .run(&case(40.0, 100), |(offset, at_limit, _, steps)| {
            let q0 = start_q(&model, &offset, &at_limit);
            let start = shapes.min_clearance(&q0, opening).distance_m;
            let arm = IdealArm::new(model.clone(), q0);
            let mut robot = Limiter::new(KeepOut::new(arm, keep_out).unwrap(), limits);
            let mut stopped = false;
            drive(
                &mut robot,
                |r| r.inner_mut().inner_mut(),
                |r| {
                    if let Some(SafetyStop::KeepOut { .. }) = r.inner_mut().release() {
                        stopped = true;
                    }
                },
                &steps,
            );
            stopped |= matches!(robot.inner().stop(), Some(SafetyStop::KeepOut { .. }));
            let arm = robot.inner().inner();
            check_limits(&model, &limits, arm).map_err(TestCaseError::fail)?;
            let (d, at) = nearest(&shapes, &model, &arm.path);
            let floor = start.min(margin) - CLEARANCE_SLACK_M;
            let mut st = stats.borrow_mut();
            st.0 += 1;
            st.1 += usize::from(stopped);
            st.2 = st.2.min(d - start.min(margin));
            prop_assert!(
                d >= floor,
                "clearance {d:.4} m at path point {at} (start {start:.4} m, floor {floor:.4} m)"
            );
            Ok(())
        })
        .unwrap();
    let (cases, stopped, worst) = *stats.borrow();
    println!(
        "{cases} sequences, {stopped} stopped by the keep-out monitor; nearest approach \
         {:.2} mm below min(margin, start)",
        -worst * 1e3
    );
    assert!(
        stopped > cases / 10,
        "too few sequences reached the user: {stopped}/{cases}"
    );
}

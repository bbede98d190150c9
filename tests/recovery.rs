//! Halts and recovery: an errant centroid, a grasp that finds no features and paddles that
//! close on nothing each halt the task with the robot stopped in the same cycle; the operator's
//! new selection starts a fresh approach; the scripted operator gives up after
//! `max_selections` and the trial ends with the last halt's cause; teleoperation jogs go
//! through the `Limiter` without the task; a held STOP keeps the robot at rest.
//!
//! The robot here is a small kinematic bench (it integrates the commanded rates, closes its
//! paddles down to whatever is between them) whose camera shows drawn pictures: a grey texture
//! (no colour for CamShift), a red square (the goal's colour) where the goal projects, and the
//! texture the goal image was enrolled from. The scripted operator and the trial's judge read
//! a simulated world that is never stepped: the goal stands where the square is drawn.

use std::path::Path;

use nalgebra::Vector3;
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{CameraConfig, SimWorld, START_ARM_Q_DEG};
use wmra::backend::{
    Backend, BackendError, CameraFrame, Command, GripperCommand, Limiter, LimiterConfig,
    Observation,
};
use wmra::control::approach::ApproachParams;
use wmra::control::distance::DistanceMode;
use wmra::control::method::Method;
use wmra::control::operator::{jog_command, Answer, Jog, Operator, Prompt};
use wmra::control::session::{Cycle, End, Judge, Observer, Plant, Session, Step};
use wmra::control::task::{HaltReason, Phase, TaskConfig, TaskMachine};
use wmra::model::{scaled_intrinsics, RobotModel};
use wmra::trial::operator::{project, ScriptedOperator};
use wmra::trial::plant::TrialPlant;
use wmra::trial::report::{FailureCause, TrialReport};
use wmra::trial::runner::{drive_with, TrialOptions, TrialSetup};
use wmra::vision::GoalImage;

/// Frame size (px): the thesis's 320 x 240.
const W: u32 = 320;
/// See [`W`].
const H: u32 = 240;
/// The control period (s).
const PERIOD_S: f64 = 0.05;
/// Side of the drawn red square (px).
const SQUARE_PX: f64 = 60.0;
/// The goal image's depth (m): camera to goal face at the grasp pose.
const GRASP_DEPTH_M: f64 = 0.3;
/// The grasp phase's pre-grasp standoff behind the grasp pose (m), as the controller uses it.
const STANDOFF_M: f64 = 0.08;

/// A smooth grey value-noise texture (0..255) at `(x, y)` (px), from `seed`.
fn texture(seed: u64, x: f64, y: f64) -> f64 {
    let cell = 7.0;
    let (gx, gy) = (x / cell, y / cell);
    let (x0, y0) = (gx.floor(), gy.floor());
    let (fx, fy) = (gx - x0, gy - y0);
    let value = |i: f64, j: f64| {
        let mut h = seed
            ^ (i as i64 as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as i64 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        h ^= h >> 31;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 29;
        (h % 256) as f64
    };
    let top = value(x0, y0) * (1.0 - fx) + value(x0 + 1.0, y0) * fx;
    let bottom = value(x0, y0 + 1.0) * (1.0 - fx) + value(x0 + 1.0, y0 + 1.0) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// What the bench's camera shows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Picture {
    /// Flat grey with the red square centred at `(u, v)` (px).
    Square([f64; 2]),
    /// The goal as the goal image shows it (the texture of `seed`, the red square at the
    /// centre), magnified `scale` times about the centre (1 at the grasp pose, less from
    /// further back).
    Goal {
        /// The texture's seed.
        seed: u64,
        /// The magnification.
        scale: f64,
    },
}

/// The scene's texture seed.
const SEED: u64 = 7;

/// The goal seen from `scale` times nearer than the grasp pose's distance (see [`Picture`]).
fn goal_view(scale: f64) -> Picture {
    Picture::Goal { seed: SEED, scale }
}

/// Draws `picture` at capture time `t_s`. The red square carries the texture in its
/// brightness (SIFT sees it) at one hue (CamShift tracks it); the grey has no colour.
fn draw(picture: Picture, t_s: f64) -> CameraFrame {
    let (cx, cy) = (f64::from(W) / 2.0, f64::from(H) / 2.0);
    let mut rgb = Vec::with_capacity((W * H * 3) as usize);
    for v in 0..H {
        for u in 0..W {
            let (u, v) = (f64::from(u) + 0.5, f64::from(v) + 0.5);
            let (seed, x, y, centre, flat) = match picture {
                Picture::Square(c) => (SEED, u, v, c, true),
                Picture::Goal { seed, scale } => (
                    seed,
                    cx + (u - cx) / scale,
                    cy + (v - cy) / scale,
                    [cx, cy],
                    false,
                ),
            };
            let inside =
                (x - centre[0]).abs() < SQUARE_PX / 2.0 && (y - centre[1]).abs() < SQUARE_PX / 2.0;
            let grey = texture(seed, x, y);
            if inside {
                let r = 80.0 + 0.68 * grey;
                let gb = (0.15 * r).round() as u8;
                rgb.extend([r.round() as u8, gb, gb]);
            } else {
                let g = if flat { 128 } else { grey.round() as u8 };
                rgb.extend([g, g, g]);
            }
        }
    }
    CameraFrame {
        t_s,
        width_px: W,
        height_px: H,
        rgb,
    }
}

/// What the bench's camera shows at time `t_s` (s), with the task's standoff stage when a
/// cycle has told it.
type Scene = Box<dyn FnMut(f64, bool) -> Picture>;

/// A kinematic robot: the clock advances a period per read; the written commands move the arm
/// and the wheels; the paddles close at 5 cm/s down to `between_paddles_m` (nothing: 0).
struct Bench {
    model: RobotModel,
    /// The clock (s).
    t_s: f64,
    /// Arm joint angles (rad).
    q: [f64; 7],
    /// Wheel angles, left and right (rad).
    wheels: [f64; 2],
    /// The paddles' opening (m).
    opening_m: f64,
    /// The width of what is between the paddles (m; 0: nothing).
    between_paddles_m: f64,
    /// How many IR sensors read (all 0 V: nothing in range).
    ir: usize,
    /// What the camera shows; a frame with every reading.
    scene: Scene,
    /// The task is servoing to the pre-grasp standoff (told by [`StageTeller`]).
    standoff: bool,
    /// Every command written after the Limiter, with the time of the reading before it (s).
    written: Vec<(f64, Command)>,
}

impl Backend for Bench {
    fn model(&self) -> &RobotModel {
        &self.model
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        self.t_s += PERIOD_S;
        let picture = (self.scene)(self.t_s, self.standoff);
        Ok(Observation {
            t_s: self.t_s,
            arm_q_rad: self.q,
            wheel_angles_rad: self.wheels,
            gripper_opening_m: self.opening_m,
            ir_volts: vec![0.0; self.ir],
            camera: Some(draw(picture, self.t_s)),
            stereo: None,
        })
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        for (q, rate) in self.q.iter_mut().zip(command.arm_rates_rad_s) {
            *q += rate * PERIOD_S;
        }
        let g = &self.model.chair;
        let turn = command.chair_omega_rad_s * g.track_m / 2.0;
        self.wheels[0] += (command.chair_v_m_s - turn) / g.wheel_radius_m * PERIOD_S;
        self.wheels[1] += (command.chair_v_m_s + turn) / g.wheel_radius_m * PERIOD_S;
        let max = self.model.gripper.max_opening_m();
        self.opening_m = match command.gripper {
            GripperCommand::Open => (self.opening_m + 0.05 * PERIOD_S).min(max),
            GripperCommand::Close => (self.opening_m - 0.05 * PERIOD_S).max(self.between_paddles_m),
            GripperCommand::Hold => self.opening_m,
        };
        self.written.push((self.t_s, *command));
        Ok(())
    }
}

/// The bench behind the Limiter, and the world the scripted operator and the judge read.
struct BenchPlant {
    robot: Limiter<Bench>,
    world: SimWorld,
}

impl Plant for BenchPlant {
    type Robot = Bench;
    fn robot(&mut self) -> &mut Limiter<Bench> {
        &mut self.robot
    }
}

impl TrialPlant for BenchPlant {
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R {
        f(&self.world)
    }
}

impl BenchPlant {
    fn bench(&self) -> &Bench {
        self.robot.inner()
    }
}

/// Tells the bench whether the task servoes to the pre-grasp standoff, after every cycle.
struct StageTeller;

impl Observer<BenchPlant> for StageTeller {
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut BenchPlant) {
        plant.robot.inner_mut().standoff = cycle.task.ibvs_at_standoff_stage();
    }
}

/// One cycle as the session made it.
#[derive(Debug, Clone)]
struct Row {
    /// The reading's time (s, bench clock).
    t_s: f64,
    /// What the session did.
    step: Step,
    /// The task's phase after the cycle.
    phase: Phase,
    /// The cycle's command, before the Limiter.
    command: Command,
    /// The arm's joint angles read (rad).
    q: [f64; 7],
    /// The wheel angles read, left and right (rad).
    wheels: [f64; 2],
}

/// Records every cycle.
#[derive(Default)]
struct Tape(Vec<Row>);

impl<P> Observer<P> for Tape {
    fn command(&mut self, cycle: &Cycle<'_>, _: &mut P) {
        self.0.push(Row {
            t_s: cycle.obs.t_s,
            step: cycle.step.clone(),
            phase: cycle.task.phase().clone(),
            command: *cycle.command,
            q: cycle.obs.arm_q_rad,
            wheels: cycle.obs.wheel_angles_rad,
        });
    }
}

/// Ends a session after `t_s` (s).
struct Until(f64);

impl<P> Judge<P> for Until {
    type Verdict = f64;
    fn written(&mut self, cycle: &Cycle<'_>, _: &P) -> Option<f64> {
        (cycle.obs.t_s >= self.0).then_some(cycle.obs.t_s)
    }
}

/// An operator, with every prompt it was asked.
struct Asked<O> {
    inner: O,
    prompts: Vec<(f64, Prompt)>,
}

impl<P, O: Operator<P>> Operator<P> for Asked<O> {
    fn answer(
        &mut self,
        prompt: &Prompt,
        obs: &Observation,
        frame: &CameraFrame,
        plant: &P,
    ) -> Answer {
        self.prompts.push((obs.t_s, prompt.clone()));
        self.inner.answer(prompt, obs, frame, plant)
    }
    fn holds(&mut self, obs: &Observation) -> Option<String> {
        self.inner.holds(obs)
    }
    fn refused(&mut self, reason: &str) {
        self.inner.refused(reason)
    }
}

/// The world, its goal and where the goal's centre projects in the bench's frames (px).
struct Setting {
    model: RobotModel,
    scenario: Scenario,
    goal_px: [f64; 2],
}

/// A world with a 7 x 7 x 12 cm box 1.2 m along the eye-in-hand camera's axis at the start.
fn setting() -> Setting {
    let model = RobotModel::load_default().unwrap();
    let probe = scenario_with_box_at([-4.0, 4.0, 0.0]);
    let camera = SimWorld::new(&model, &probe)
        .unwrap()
        .frame_pose(&model, "camera_optical")
        .unwrap();
    let centre = camera.translation.vector + camera.rotation * Vector3::z() * 1.2;
    let scenario = scenario_with_box_at([centre.x, centre.y, centre.z - 0.06]);
    let world = SimWorld::new(&model, &scenario).unwrap();
    let native = model.sensors.camera("camera_optical").unwrap().intrinsics;
    let k = scaled_intrinsics(&native, W, H);
    let at = world.object_pose("box").unwrap();
    let (u, v) = project(
        &world.frame_pose(&model, "camera_optical").unwrap(),
        &k,
        &at.translation.vector.into(),
    )
    .unwrap();
    // The goal views are drawn about the image centre.
    assert!((u - f64::from(W) / 2.0).abs() < 0.5 && (v - f64::from(H) / 2.0).abs() < 0.5);
    Setting {
        model,
        scenario,
        goal_px: [u, v],
    }
}

/// A scenario whose goal, a 7 x 7 x 12 cm box, stands with its bottom's centre at
/// `bottom_centre` (world, m), on a pedestal when above the floor.
fn scenario_with_box_at(bottom_centre: [f64; 3]) -> Scenario {
    let [x, y, z] = bottom_centre;
    let pedestal = if z > 0.0 {
        format!(
            "[[obstacles]]\nid = \"pedestal\"\ncenter_m = [{x}, {y}, {}]\nsize_m = [0.06, 0.06, {z}]\n",
            z / 2.0
        )
    } else {
        String::new()
    };
    let text = format!(
        r#"
name = "bench"
seed = 5
goal_object = "box"
[[objects]]
id = "box"
shape = {{ kind = "box", size_m = [0.07, 0.07, 0.12] }}
mass_kg = 0.2
texture = {{ pattern = 3 }}
position_m = [{x}, {y}, {z}]
{pedestal}"#
    );
    Scenario::from_toml_str(Path::new("bench.toml"), &text).unwrap()
}

/// The bench at the start pose with `scene`, nothing between the paddles.
fn plant(s: &Setting, scene: Scene) -> BenchPlant {
    let bench = Bench {
        model: s.model.clone(),
        t_s: 0.0,
        q: START_ARM_Q_DEG.map(f64::to_radians),
        wheels: [0.0; 2],
        opening_m: s.model.gripper.max_opening_m(),
        between_paddles_m: 0.0,
        ir: s.model.sensors.ir.len(),
        scene,
        standoff: true,
        written: Vec::new(),
    };
    let config = LimiterConfig {
        control_period_s: PERIOD_S,
        ..LimiterConfig::default()
    };
    BenchPlant {
        robot: Limiter::new(bench, config),
        world: SimWorld::new(&s.model, &s.scenario).unwrap(),
    }
}

/// The task of `method` whose goal image shows the texture of `goal_seed` (the scene's is
/// [`SEED`]) and whose goal looks `goal_width_m` wide and tall, so that the red square puts it
/// about `fx * goal_width_m / SQUARE_PX` away (fx = 300 px at 320 x 240): 0.04 m is within the
/// 0.3 m grasp distance, 0.5 m about 2.5 m off.
fn task_of(
    model: &RobotModel,
    method: Method,
    goal_seed: u64,
    goal_width_m: f64,
) -> (TaskMachine, TaskConfig) {
    let picture = Picture::Goal {
        seed: goal_seed,
        scale: 1.0,
    };
    let goal = GoalImage::from_frame(&draw(picture, 0.0)).unwrap();
    let config = TaskConfig {
        goal,
        goal_width_m,
        goal_height_m: goal_width_m,
        grasp_depth_m: GRASP_DEPTH_M,
        delivery_in_chair_m: Vector3::new(0.75, 0.0, 0.75),
        distance_mode: DistanceMode::Fused,
        approach: ApproachParams::default(),
        method,
    };
    (TaskMachine::new(model, config.clone()).unwrap(), config)
}

/// The goal at the grasp distance, seen from the pre-grasp standoff while the task servoes
/// to it and from the grasp pose after: the views IBVS converges on.
fn at_the_goal() -> Scene {
    Box::new(|_, standoff| {
        goal_view(if standoff {
            GRASP_DEPTH_M / (GRASP_DEPTH_M + STANDOFF_M)
        } else {
            1.0
        })
    })
}

/// The red square at the goal's pixel, displaced `jump_px` along u in the frames stamped
/// within half a period of each time of `jumps_at_s` (s).
fn square_jumping(goal_px: [f64; 2], jump_px: f64, jumps_at_s: Vec<f64>) -> Scene {
    Box::new(move |t, _| {
        let jumped = jumps_at_s.iter().any(|j| (t - j).abs() < PERIOD_S / 2.0);
        let du = if jumped { jump_px } else { 0.0 };
        Picture::Square([goal_px[0] + du, goal_px[1]])
    })
}

/// Runs `task` on `plant` with `operator` until `until_s` (s): how it ended, every cycle and
/// the task.
fn session<O: Operator<BenchPlant>>(
    model: &RobotModel,
    task: TaskMachine,
    plant: &mut BenchPlant,
    operator: &mut O,
    until_s: f64,
) -> (End<f64>, Vec<Row>, TaskMachine) {
    let mut session = Session::new(model, task, PERIOD_S);
    let (mut teller, mut tape) = (StageTeller, Tape::default());
    let mut observers: [&mut dyn Observer<BenchPlant>; 2] = [&mut teller, &mut tape];
    let end = session.run(plant, operator, &mut observers, &mut Until(until_s));
    (end, tape.0, session.into_task())
}

/// The scripted operator of the trials, selecting the goal at most `max_selections` times,
/// with every prompt it was asked.
fn scripted(model: &RobotModel, max_selections: u32) -> Asked<ScriptedOperator<'_>> {
    Asked {
        inner: ScriptedOperator::new(model, "box", 0.12, max_selections, PERIOD_S),
        prompts: Vec::new(),
    }
}

/// A whole trial of `task` on `plant` through the runner, with the thesis's method, at most
/// `max_selections` selections and `max_time_s` (s): its report and every cycle.
fn trial(
    s: &Setting,
    (task, config): (TaskMachine, TaskConfig),
    plant: &mut BenchPlant,
    max_selections: u32,
    max_time_s: f64,
) -> (TrialReport, Vec<Row>) {
    let goal = s.scenario.goal().unwrap().clone();
    let setup = TrialSetup {
        scenario: s.scenario.clone(),
        goal_start: plant.world.object_pose("box").unwrap(),
        goal,
        task,
        config,
        frames: vec![("goal".to_string(), draw(goal_view(1.0), 0.0))],
    };
    let k = s.model.sensors.camera("camera_optical").unwrap().intrinsics;
    let opts = TrialOptions {
        max_selections,
        max_time_s,
        method: Method::Thesis,
        ..TrialOptions::standard(s.scenario.seed, CameraConfig::thesis(&k))
    };
    let (mut teller, mut tape) = (StageTeller, Tape::default());
    let outcome = drive_with(&s.model, plant, setup, &opts, &mut [&mut teller, &mut tape]);
    (outcome.report, tape.0)
}

/// The phases of a task's log.
fn phases(task: &TaskMachine) -> Vec<Phase> {
    task.log().iter().map(|t| t.to.clone()).collect()
}

/// The phase names of a report.
fn report_phases(r: &TrialReport) -> Vec<&str> {
    r.phases.iter().map(|p| p.phase.as_str()).collect()
}

/// The cycle in which the task entered a halt, and the one before it.
fn halt_cycle(rows: &[Row]) -> (&Row, &Row) {
    let i = rows
        .iter()
        .position(|r| matches!(r.phase, Phase::Halted(_)))
        .expect("the task never halted");
    (&rows[i], &rows[i - 1])
}

/// What the bench was last sent for the reading at `t_s` (after the Limiter).
fn sent_at(plant: &BenchPlant, t_s: f64) -> Command {
    plant
        .bench()
        .written
        .iter()
        .rev()
        .find(|(t, _)| *t == t_s)
        .map(|(_, c)| *c)
        .expect("nothing written")
}

fn moving(c: &Command) -> bool {
    c.chair_v_m_s != 0.0
        || c.chair_omega_rad_s != 0.0
        || c.arm_rates_rad_s.iter().any(|r| *r != 0.0)
}

/// The goal 2.5 m off: the approach drives. One frame at 1 s shows the colour 30 px to the
/// right (a reflection, a passer-by): CamShift's centroid jumps and the task halts in that
/// cycle with the robot stopped; the scripted operator is asked to re-select, with the cause,
/// and its click starts a fresh approach that tracks and drives again.
#[test]
fn an_errant_centroid_stops_the_robot_at_once_and_a_new_selection_starts_a_fresh_approach() {
    let s = setting();
    let mut plant = plant(&s, square_jumping(s.goal_px, 30.0, vec![1.0]));
    let (task, _) = task_of(&s.model, Method::Thesis, SEED, 0.5);
    let mut operator = scripted(&s.model, 4);
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 2.5);

    let log = phases(&task);
    assert_eq!(log.len(), 3, "{log:?}");
    assert_eq!(log[0], Phase::Approach);
    let Phase::Halted(HaltReason::ErrantCentroid(jump_px)) = log[1] else {
        panic!("{log:?}");
    };
    assert!((jump_px - 30.0).abs() < 2.0, "jump {jump_px} px");
    assert_eq!(log[2], Phase::Approach);
    assert!((task.log()[1].t_s - 1.0).abs() < 1e-9, "{:?}", task.log());

    let (halt, before) = halt_cycle(&rows);
    assert!(moving(&before.command), "{:?}", before.command);
    assert_eq!(halt.step, Step::Updated);
    assert_eq!(halt.command, Command::stop());
    assert_eq!(sent_at(&plant, halt.t_s), Command::stop());

    // Asked again in the next cycle, with the cause, and its click was taken.
    let reselect: Vec<&(f64, Prompt)> = operator
        .prompts
        .iter()
        .filter(|(_, p)| matches!(p, Prompt::Reselect { .. }))
        .collect();
    assert_eq!(reselect.len(), 1, "{:?}", operator.prompts);
    let (t, Prompt::Reselect { reason }) = reselect[0] else {
        unreachable!()
    };
    assert!((t - halt.t_s - PERIOD_S).abs() < 1e-9);
    assert!(reason.starts_with("ErrantCentroid("), "{reason}");
    assert_eq!(operator.inner.selections, 2);
    let selected: Vec<&Row> = rows
        .iter()
        .filter(|r| matches!(r.step, Step::Selected(_)))
        .collect();
    assert_eq!(selected.len(), 2);
    assert!((selected[1].t_s - halt.t_s - PERIOD_S).abs() < 1e-9);

    // The fresh approach tracks the goal and drives.
    let (t_track, track) = task
        .latest_track()
        .expect("no track after the re-selection");
    assert!(t_track > selected[1].t_s);
    assert!(
        (track.centroid_px[0] - s.goal_px[0]).abs() < 2.0,
        "{:?}",
        track.centroid_px
    );
    let last = rows.last().unwrap();
    assert_eq!(last.phase, Phase::Approach);
    assert!(moving(&last.command), "{:?}", last.command);
}

/// The goal within grasping distance and centred: the approach hands over to the grasp at
/// once. The goal image was enrolled from another texture, so SIFT never matches: after the
/// thesis's 2 s without features the task halts with `NoFeatures` and the robot stopped (the
/// grasp had held the paddles open), and the scripted operator selects again.
#[test]
fn a_grasp_that_never_matches_halts_with_no_features_and_the_operator_reselects() {
    let s = setting();
    let mut plant = plant(&s, at_the_goal());
    let (task, _) = task_of(&s.model, Method::Thesis, SEED + 4, 0.04);
    let mut operator = scripted(&s.model, 4);
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 2.5);

    let log = phases(&task);
    assert_eq!(
        log[..4],
        [
            Phase::Approach,
            Phase::Grasp,
            Phase::Halted(HaltReason::NoFeatures),
            Phase::Approach
        ],
        "{log:?}"
    );
    let t = |i: usize| task.log()[i].t_s;
    let without_features = t(2) - t(1);
    assert!(
        without_features > 2.0 && without_features <= 2.0 + PERIOD_S + 1e-9,
        "halted {without_features} s into the grasp"
    );
    // The grasp's cycles after the one that entered it (the approach's last command).
    let grasping: Vec<&Row> = rows
        .iter()
        .filter(|r| r.t_s > t(1) && r.t_s < t(2))
        .collect();
    assert!(grasping.len() > 30);
    assert!(grasping
        .iter()
        .all(|r| r.command.gripper == GripperCommand::Open));
    let (halt, _) = halt_cycle(&rows);
    assert_eq!(halt.command, Command::stop());
    assert_eq!(sent_at(&plant, halt.t_s), Command::stop());
    assert!(operator.prompts.iter().any(|(_, p)| *p
        == Prompt::Reselect {
            reason: "NoFeatures".into()
        }));
    assert_eq!(operator.inner.selections, 2);
    assert!((t(3) - t(2) - PERIOD_S).abs() < 1e-9);
}

/// The same grasp with the goal image of this texture: IBVS converges through the standoff
/// to the grasp pose and the paddles close on nothing. Once they have stopped, nearly shut,
/// the task halts with `MissedGrasp` and the robot stopped; out of selections, the trial ends
/// there and the runner reports the halt as a drop.
#[test]
fn paddles_that_close_on_nothing_halt_with_missed_grasp_reported_as_a_drop() {
    let s = setting();
    let mut plant = plant(&s, at_the_goal());
    let task = task_of(&s.model, Method::Thesis, SEED, 0.04);
    let (report, rows) = trial(&s, task, &mut plant, 1, 60.0);

    assert!(!report.success);
    assert_eq!(
        report.cause,
        Some(FailureCause::Dropped),
        "{}",
        report.detail
    );
    assert_eq!(report.detail, "MissedGrasp");
    assert_eq!(report.selections, 1);
    assert_eq!(
        report_phases(&report),
        ["approach", "grasp", "close", "halted"]
    );
    let (halt, before) = halt_cycle(&rows);
    assert_eq!(before.phase, Phase::Close);
    assert_eq!(before.command.gripper, GripperCommand::Close);
    assert!(halt.command == Command::stop() && sent_at(&plant, halt.t_s) == Command::stop());
    assert!(plant.bench().opening_m < 0.008);
    // It ended when the operator, out of selections, was asked next: no waiting on the
    // 60 s limit.
    assert!(
        (report.duration_s - halt.t_s - PERIOD_S).abs() < 1e-9,
        "ended at {} s, halted at {} s",
        report.duration_s,
        halt.t_s
    );
}

/// The contrast: with a 7 cm object between the paddles they stop on it and the task lifts.
#[test]
fn paddles_that_close_on_the_goal_lift_it() {
    let s = setting();
    let mut plant = plant(&s, at_the_goal());
    plant.robot.inner_mut().between_paddles_m = 0.07;
    let (task, _) = task_of(&s.model, Method::Thesis, SEED, 0.04);
    let mut operator = scripted(&s.model, 4);
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 5.0);
    assert_eq!(
        phases(&task)[..4],
        [Phase::Approach, Phase::Grasp, Phase::Close, Phase::Lift],
        "{:?}",
        task.log()
    );
    assert!(rows.iter().all(|r| !matches!(r.phase, Phase::Halted(_))));
    assert!((plant.bench().opening_m - 0.07).abs() < 1e-12);
}

/// Every second one frame shows the colour 30 px off: every approach halts on an errant
/// centroid. With 3 selections the scripted operator re-selects twice, then gives up at the
/// fourth prompt; the runner ends the trial at once with the last halt's cause (the centroid
/// lost: `TargetLost`), long before the 60 s limit.
#[test]
fn out_of_selections_the_scripted_operator_gives_up_and_the_trial_fails_with_the_last_halt() {
    let s = setting();
    let mut plant = plant(
        &s,
        square_jumping(s.goal_px, 30.0, vec![1.0, 2.0, 3.0, 4.0]),
    );
    let task = task_of(&s.model, Method::Thesis, SEED, 0.5);
    let (report, rows) = trial(&s, task, &mut plant, 3, 60.0);

    assert!(!report.success);
    assert_eq!(
        report.cause,
        Some(FailureCause::TargetLost),
        "{}",
        report.detail
    );
    assert!(
        report.detail.starts_with("ErrantCentroid("),
        "{}",
        report.detail
    );
    assert_eq!(report.selections, 3);
    assert_eq!(
        report_phases(&report),
        ["approach", "halted", "approach", "halted", "approach", "halted"]
    );
    let halts: Vec<f64> = report
        .phases
        .iter()
        .filter(|p| p.phase == "halted")
        .map(|p| p.t_s)
        .collect();
    assert_eq!(halts.len(), 3);
    for (h, expected) in halts.iter().zip([1.0, 2.0, 3.0]) {
        assert!((h - expected).abs() < 1e-9, "{halts:?}");
    }
    assert!(
        (report.duration_s - 3.0 - PERIOD_S).abs() < 1e-9,
        "{}",
        report.duration_s
    );
    let selected = rows
        .iter()
        .filter(|r| matches!(r.step, Step::Selected(_)))
        .count();
    assert_eq!(selected, 3);
}

/// Out of selections after a `NoFeatures` halt, the trial fails with `NoFeatures`.
#[test]
fn out_of_selections_after_no_features_the_trial_fails_with_no_features() {
    let s = setting();
    let mut plant = plant(&s, at_the_goal());
    let task = task_of(&s.model, Method::Thesis, SEED + 4, 0.04);
    let (report, _) = trial(&s, task, &mut plant, 1, 60.0);
    assert_eq!(
        report.cause,
        Some(FailureCause::NoFeatures),
        "{}",
        report.detail
    );
    assert_eq!(report.detail, "NoFeatures");
    assert_eq!(report_phases(&report), ["approach", "grasp", "halted"]);
}

/// An operator who jogs with `jog` before `until_s` (s), then clicks `click`.
struct Jogger {
    jog: Jog,
    until_s: f64,
    click: [f64; 2],
}

impl<P> Operator<P> for Jogger {
    fn answer(&mut self, _: &Prompt, obs: &Observation, _: &CameraFrame, _: &P) -> Answer {
        if obs.t_s < self.until_s {
            Answer::Jog(self.jog)
        } else {
            Answer::Select((self.click[0], self.click[1]))
        }
    }
}

/// Teleoperation while the task awaits its selection: each cycle's command is the jog's (the
/// tool twist resolved by the arm alone, the chair as asked), the `Limiter` clamps the chair's
/// 0.8 m/s to its 0.5 m/s, the arm and the chair move by what was sent, and the task is not
/// updated: no phase change, no logged twist, until the click starts the approach.
#[test]
fn a_jog_moves_the_robot_through_the_limiter_and_leaves_the_task_alone() {
    let s = setting();
    let mut plant = plant(&s, square_jumping(s.goal_px, 0.0, vec![]));
    let (task, _) = task_of(&s.model, Method::Thesis, SEED, 0.5);
    let jog = Jog {
        tool_twist: [0.03, -0.02, 0.02, 0.0, 0.0, 0.0],
        chair_v_m_s: 0.8,
        chair_omega_rad_s: -0.2,
    };
    let mut operator = Jogger {
        jog,
        until_s: 1.0,
        click: s.goal_px,
    };
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 1.5);

    let jogged: Vec<&Row> = rows.iter().filter(|r| r.t_s < 1.0 - 1e-9).collect();
    assert_eq!(jogged.len(), 19);
    let max_v = plant.robot.config().chair_max_v_m_s;
    for r in &jogged {
        assert_eq!(r.step, Step::Jogged(jog));
        assert_eq!(r.phase, Phase::AwaitSelection);
        let expected = jog_command(&s.model, &r.q, &jog);
        assert_eq!(r.command, expected);
        assert!(expected.arm_rates_rad_s.iter().any(|w| w.abs() > 1e-3));
        let sent = sent_at(&plant, r.t_s);
        assert_eq!(sent.arm_rates_rad_s, expected.arm_rates_rad_s);
        assert_eq!(sent.chair_v_m_s, max_v);
        assert_eq!(sent.chair_omega_rad_s, -0.2);
    }
    // The arm moved by the rates sent, the chair by the clamped speed.
    let (first, last) = (jogged[0], jogged[jogged.len() - 1]);
    let sent_arm: f64 = jogged
        .iter()
        .take(jogged.len() - 1)
        .map(|r| sent_at(&plant, r.t_s).arm_rates_rad_s[0] * PERIOD_S)
        .sum();
    assert!((last.q[0] - first.q[0] - sent_arm).abs() < 1e-9);
    let r_wheel = s.model.chair.wheel_radius_m;
    let travelled = (last.wheels[0] + last.wheels[1]) / 2.0 * r_wheel;
    assert!(
        (travelled - max_v * PERIOD_S * 18.0).abs() < 1e-9,
        "{travelled} m"
    );
    // The task was not updated meanwhile; the click at 1 s started the approach.
    assert_eq!(task.log().len(), 1, "{:?}", task.log());
    assert_eq!(task.log()[0].to, Phase::Approach);
    assert!((task.log()[0].t_s - 1.0).abs() < 1e-9);
    assert!(task.velocities_log().iter().all(|v| v.t_s > 1.0));
}

/// An operator who holds the robot (a latched STOP) while `t_s` is in one of `holds` (s),
/// and else is `inner`.
struct Holding<O> {
    inner: O,
    holds: Vec<std::ops::Range<f64>>,
}

impl<P, O: Operator<P>> Operator<P> for Holding<O> {
    fn answer(
        &mut self,
        prompt: &Prompt,
        obs: &Observation,
        frame: &CameraFrame,
        plant: &P,
    ) -> Answer {
        self.inner.answer(prompt, obs, frame, plant)
    }
    fn holds(&mut self, obs: &Observation) -> Option<String> {
        self.holds
            .iter()
            .any(|h| h.contains(&obs.t_s))
            .then(|| "STOP latched".to_string())
    }
    fn refused(&mut self, reason: &str) {
        self.inner.refused(reason)
    }
}

/// A STOP held before the selection and again mid-approach: while held the operator is not
/// asked, every command is `Command::stop()` and the robot stays where it was; the task is not
/// updated (the colour's 30 px jump at 1.5 s, seen only while held, halts nothing, where
/// without the hold it halts the approach); let go, the approach goes on from where it was
/// without a new selection.
#[test]
fn a_held_stop_keeps_the_robot_at_rest_and_the_task_resumes_where_it_was() {
    let s = setting();
    // Between the ticks, so that the 20 Hz readings (summed 0.05 s steps) fall clearly in or out.
    let holds = vec![0.0..0.475, 0.975..1.975];
    let held = |t: f64| holds.iter().any(|h| h.contains(&t));
    let (task, _) = task_of(&s.model, Method::Thesis, SEED, 0.5);
    let mut plant = plant(&s, square_jumping(s.goal_px, 30.0, vec![1.5]));
    let mut operator = Holding {
        inner: scripted(&s.model, 4),
        holds: holds.clone(),
    };
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 3.0);

    let (at_rest, free): (Vec<&Row>, Vec<&Row>) = rows.iter().partition(|r| held(r.t_s));
    assert_eq!(at_rest.len(), 9 + 20);
    for r in &at_rest {
        assert_eq!(r.step, Step::Held("STOP latched".into()));
        assert_eq!(r.command, Command::stop());
        assert_eq!(sent_at(&plant, r.t_s), Command::stop());
    }
    // Not asked while held: the first prompt came when the first hold was let go.
    let asked = &operator.inner.prompts;
    assert_eq!(asked.len(), 1, "{asked:?}");
    assert!((asked[0].0 - 0.5).abs() < 1e-9);
    // Mid-approach: moving before, at rest throughout (from the first held reading on, the
    // readings do not change), moving again after.
    let mid: Vec<&&Row> = at_rest.iter().filter(|r| r.t_s > 0.9).collect();
    let before = free.iter().rfind(|r| r.t_s < 1.0).unwrap();
    assert!(moving(&before.command));
    for r in &mid[1..] {
        assert_eq!((r.q, r.wheels), (mid[1].q, mid[1].wheels));
    }
    let after: Vec<&&Row> = free.iter().filter(|r| r.t_s > 1.9).collect();
    assert!(after
        .iter()
        .all(|r| r.step == Step::Updated && r.phase == Phase::Approach));
    assert!(moving(&after[0].command), "{:?}", after[0].command);
    assert_ne!(after[1].q, mid[1].q);
    assert_eq!(phases(&task), [Phase::Approach]);
    assert_eq!(operator.inner.inner.selections, 1);

    // Without the hold the same frames halt the approach at the jump.
    let (task, _) = task_of(&s.model, Method::Thesis, SEED, 0.5);
    let mut plant = self::plant(&s, square_jumping(s.goal_px, 30.0, vec![1.5]));
    let mut operator = scripted(&s.model, 4);
    let (_, _, task) = session(&s.model, task, &mut plant, &mut operator, 1.6);
    assert!(
        matches!(
            phases(&task)[1],
            Phase::Halted(HaltReason::ErrantCentroid(_))
        ),
        "{:?}",
        task.log()
    );
}

/// The generalized method does not halt for want of features: after 1 s without SIFT matches
/// it servoes on the CamShift region instead (here it holds, open, with nothing in the IR's
/// range), well past the thesis's 2 s; the region servo halts when CamShift loses the goal
/// (the colour's jump at 3.5 s), and the operator selects again.
#[test]
fn the_generalized_grasp_falls_back_to_the_region_instead_of_no_features_and_halts_when_it_loses_it(
) {
    let s = setting();
    let mut scene = at_the_goal();
    let mut plant = plant(
        &s,
        Box::new(move |t, standoff| match scene(t, standoff) {
            Picture::Goal { .. } if (t - 3.5).abs() < PERIOD_S / 2.0 => {
                Picture::Square([f64::from(W) / 2.0 + 30.0, f64::from(H) / 2.0])
            }
            p => p,
        }),
    );
    let (mut task, _) = task_of(&s.model, Method::Generalized, SEED + 4, 0.04);
    // Selected and handed to the grasp at the start (the generalized approach hands over only
    // once the IR agrees, and nothing is in the bench's IR range).
    let first = draw(goal_view(GRASP_DEPTH_M / (GRASP_DEPTH_M + STANDOFF_M)), 0.0);
    task.select(&first, (f64::from(W) / 2.0, f64::from(H) / 2.0))
        .unwrap();
    task.begin_grasp(0.0);
    let mut operator = scripted(&s.model, 4);
    let (_, rows, task) = session(&s.model, task, &mut plant, &mut operator, 3.6);
    let log = phases(&task);
    assert_eq!(log[..2], [Phase::Approach, Phase::Grasp], "{log:?}");
    let Phase::Halted(HaltReason::TargetLost(reason)) = &log[2] else {
        panic!("{log:?}");
    };
    assert!(reason.starts_with("region grasp: "), "{reason}");
    assert!((task.log()[2].t_s - 3.5).abs() < 1e-9);
    let grasping: Vec<&Row> = rows
        .iter()
        .filter(|r| r.t_s > task.log()[1].t_s && r.t_s < 3.5 - 1e-9)
        .collect();
    assert!(grasping.last().unwrap().t_s - task.log()[1].t_s > 3.0);
    assert!(grasping
        .iter()
        .all(|r| r.phase == Phase::Grasp && r.command.gripper == GripperCommand::Open));
    // SIFT wants a frame every 0.2 s only; the region servo every frame, from 1 s on.
    let wants = |from: f64, to: f64| -> Vec<bool> {
        grasping
            .iter()
            .filter(|r| (from..to).contains(&r.t_s))
            .map(|r| r.command.camera_wanted)
            .collect()
    };
    assert!(wants(0.0, 0.95).contains(&false));
    assert!(!wants(1.1, 3.5).contains(&false));
    let (halt, _) = halt_cycle(&rows);
    assert_eq!(halt.command, Command::stop());
    assert_eq!(log.len(), 4, "{log:?}");
    assert_eq!(log[3], Phase::Approach);
    assert_eq!(operator.inner.selections, 1);
}

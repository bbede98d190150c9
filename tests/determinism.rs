//! The determinism fingerprint of a trial (docs/determinism.md): the same seed gives the same
//! fingerprint, tick for tick; a different seed, or one flipped bit of one IR reading below the
//! controller, is told apart at the right tick and in the right stream.

use std::path::Path;

use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{CameraConfig, CameraRig, SimBackend, SimWorld};
use wmra::backend::{
    Backend, BackendError, CameraFrame, Command, Limiter, LimiterConfig, Observation,
};
use wmra::control::session::Plant;
use wmra::model::RobotModel;
use wmra::record::{first_divergence, Divergence, RunPrint, Stream};
use wmra::trial::fingerprints::{load, write_ticks};
use wmra::trial::plant::TrialPlant;
use wmra::trial::report::write_trial;
use wmra::trial::runner::{drive, prepare, TrialOptions, TrialOutcome};

/// The simulator, with the lowest bit of the first IR reading flipped at one tick; it keeps
/// the first observation.
struct Flipped {
    sim: SimBackend,
    tick: u64,
    flip_at: Option<u64>,
    first: Option<Observation>,
}

impl Backend for Flipped {
    fn model(&self) -> &RobotModel {
        self.sim.model()
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        let mut obs = self.sim.read()?;
        if self.flip_at == Some(self.tick) {
            obs.ir_volts[0] = f64::from_bits(obs.ir_volts[0].to_bits() ^ 1);
        }
        self.tick += 1;
        self.first.get_or_insert_with(|| obs.clone());
        Ok(obs)
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.sim.write(command)
    }
}

struct FlippedPlant {
    robot: Limiter<Flipped>,
}

impl Plant for FlippedPlant {
    type Robot = Flipped;
    fn robot(&mut self) -> &mut Limiter<Flipped> {
        &mut self.robot
    }
}

impl TrialPlant for FlippedPlant {
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R {
        f(self.robot.inner().sim.world())
    }
    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        self.robot
            .inner_mut()
            .sim
            .render_skipped(since_t_s)
            .ok()
            .flatten()
    }
}

/// The first `max_time_s` of the kitchen trial of `seed` (the scene's own when `None`), with
/// the tick hashes kept every tick and the first IR reading's lowest bit flipped at `flip_at`;
/// the outcome and the first observation.
fn kitchen_first(
    seed: Option<u64>,
    max_time_s: f64,
    flip_at: Option<u64>,
) -> (TrialOutcome, Observation) {
    let m = RobotModel::load_default().unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let base = Scenario::load(&dir.join("kitchen.toml")).unwrap();
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let mut opts = TrialOptions::standard(seed.unwrap_or(base.seed), CameraConfig::thesis(&k));
    opts.max_time_s = max_time_s;
    opts.fingerprint_every = Some(1);
    let scenario = base.randomized(opts.seed);
    let goal = scenario.goal().unwrap().clone();
    let rig = CameraRig::new(&m, &base, &dir).unwrap();
    let mut sim = SimBackend::with_rig(m.clone(), &scenario, rig, opts.camera, None).unwrap();
    let start = sim.world().object_pose(&goal.id).unwrap();
    let setup = prepare(&m, scenario, start, opts.distance_mode, opts.method, |p| {
        sim.render_at(p).unwrap()
    })
    .unwrap();
    let flipped = Flipped {
        sim,
        tick: 0,
        flip_at,
        first: None,
    };
    let mut plant = FlippedPlant {
        robot: Limiter::new(flipped, LimiterConfig::default()),
    };
    let outcome = drive(&m, &mut plant, setup, &opts);
    let first = plant.robot.inner_mut().first.take().unwrap();
    (outcome, first)
}

/// [`kitchen_first`]'s outcome.
fn kitchen(seed: Option<u64>, max_time_s: f64, flip_at: Option<u64>) -> TrialOutcome {
    kitchen_first(seed, max_time_s, flip_at).0
}

fn divergence(a: &TrialOutcome, b: &TrialOutcome) -> Option<Divergence> {
    let print = |o: &'_ TrialOutcome| -> (wmra::record::Fingerprint, Vec<_>) {
        (
            o.report.fingerprint.clone().unwrap(),
            o.fingerprint_ticks.clone(),
        )
    };
    let ((fa, ra), (fb, rb)) = (print(a), print(b));
    first_divergence(
        RunPrint {
            fingerprint: &fa,
            rows: &ra,
        },
        RunPrint {
            fingerprint: &fb,
            rows: &rb,
        },
    )
}

#[test]
fn the_same_seed_gives_the_same_fingerprint_tick_for_tick() {
    let a = kitchen(None, 4.0, None);
    let b = kitchen(None, 4.0, None);
    let f = a.report.fingerprint.as_ref().unwrap();
    // 4 s at the 20 Hz control period; the selection is made, then the approach.
    assert!(f.ticks >= 80, "{} ticks", f.ticks);
    let phases: Vec<&str> = f.phases.iter().map(|p| p.phase.as_str()).collect();
    assert_eq!(phases, ["await_selection", "approach"]);
    assert_eq!(f.phases[1].first_tick, f.phases[0].ticks);
    assert_eq!(a.fingerprint_ticks.len() as u64, f.ticks);
    assert_eq!(a.report.fingerprint, b.report.fingerprint);
    assert_eq!(a.fingerprint_ticks, b.fingerprint_ticks);
    assert_eq!(divergence(&a, &b), None);

    // Written and read back as `wmra diff-runs` reads them: the same fingerprint and rows.
    let out = std::env::temp_dir().join(format!("wmra-determinism-{}", std::process::id()));
    write_trial(&out, &a.report, &[], &[], &[], &[]).unwrap();
    write_ticks(&out, &a.fingerprint_ticks).unwrap();
    let back = load(&out).unwrap();
    assert_eq!(Some(&back.fingerprint), a.report.fingerprint.as_ref());
    assert_eq!(back.rows, a.fingerprint_ticks);
    let back = load(&out.join("report.json")).unwrap();
    assert_eq!(back.rows.len(), a.fingerprint_ticks.len());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn one_flipped_bit_of_one_ir_reading_is_named_with_its_tick() {
    let a = kitchen(None, 3.0, None);
    let b = kitchen(None, 3.0, Some(37));
    let d = divergence(&a, &b).expect("a flipped bit is seen");
    println!("{d}");
    assert_eq!((d.from_tick, d.at_tick), (37, Some(37)), "{d}");
    assert_eq!(d.stream(), Some(Stream::Ir), "{d}");
    assert_eq!(d.phase.1, "approach");
    // Every tick before it hashed the same, in every stream.
    assert_eq!(a.fingerprint_ticks[..37], b.fingerprint_ticks[..37]);
}

#[test]
fn another_seed_differs_from_the_first_tick_on() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let seed = Scenario::load(&dir.join("kitchen.toml")).unwrap().seed;
    let (a, first_a) = kitchen_first(Some(seed), 1.0, None);
    let (b, first_b) = kitchen_first(Some(seed + 1), 1.0, None);
    let d = divergence(&a, &b).expect("another seed is another trial");
    println!("{d}");
    assert!(d.goal_image_differs, "{d}");
    assert_eq!(d.at_tick, Some(0), "{d}");
    // The streams named are those whose first readings differ, in tick order.
    let (x, y) = (&first_a, &first_b);
    let differing: Vec<Stream> = [
        (Stream::Time, x.t_s != y.t_s),
        (
            Stream::Joints,
            x.arm_q_rad != y.arm_q_rad || x.gripper_opening_m != y.gripper_opening_m,
        ),
        (Stream::Wheels, x.wheel_angles_rad != y.wheel_angles_rad),
        (Stream::Ir, x.ir_volts != y.ir_volts),
        (Stream::Camera, x.camera != y.camera),
        (Stream::Stereo, x.stereo != y.stereo),
    ]
    .into_iter()
    .filter_map(|(s, differs)| differs.then_some(s))
    .collect();
    assert!(!differing.is_empty());
    assert!(!differing.contains(&Stream::Time));
    let observed: Vec<Stream> = d
        .streams
        .iter()
        .copied()
        .filter(|s| !matches!(s, Stream::Operator | Stream::Commands))
        .collect();
    assert_eq!(observed, differing, "{d}");
    assert_eq!(d.stream(), differing.first().copied(), "{d}");
}

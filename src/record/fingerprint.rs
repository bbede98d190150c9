//! A run's determinism fingerprint (docs/determinism.md): SHA-256 hashes of what the controller
//! received and what it answered, stream by stream, per phase of the task, and optionally
//! every N ticks, so that two runs of the same seed can be compared without their recordings
//! and the first tick and stream at which they part can be named
//! ([`first_divergence`](super::first_divergence)).
//!
//! Each tick, each stream's values are hashed (SHA-256 of their bytes: `f64`s as their
//! little-endian bit patterns, lengths as `u64`, camera pixels as they are); a phase's hash of
//! a stream is the SHA-256 of its ticks' hashes in order, and a tick row's hash the same over
//! all the ticks of the run so far. A hash is written as the first 8 bytes of the SHA-256, in
//! hex: the same on every machine, build and Rust version.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::backend::{CameraFrame, Command, GripperCommand, Observation};
use crate::control::session::{Cycle, Observer, Step};
use crate::control::task::TaskMachine;

/// The name of the hashing in a fingerprint, so that a later change to it is told apart.
pub const FINGERPRINT_HASH: &str = "sha256-64";

/// One stream the fingerprint hashes, in the order a tick produces them: the observation's
/// parts, then the operator's answer, then the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stream {
    /// The observation's time (s, backend clock).
    Time,
    /// The arm's joint encoders (rad) and the gripper opening (m).
    Joints,
    /// The drive-wheel encoders (rad).
    Wheels,
    /// The infrared sensors' volts (V).
    Ir,
    /// The eye-in-hand camera frame: whether one came, its time (s), size (px) and pixels.
    Camera,
    /// The stereo pair, as the camera.
    Stereo,
    /// What the session did with the observation: updated the task, or the operator's answer
    /// (a click's pixel, a jog's rates, a wait).
    Operator,
    /// The command (rad/s, m/s, rad/s, the gripper action, frames wanted), before the Limiter.
    Commands,
}

/// Every stream, in tick order.
pub const STREAMS: [Stream; 8] = [
    Stream::Time,
    Stream::Joints,
    Stream::Wheels,
    Stream::Ir,
    Stream::Camera,
    Stream::Stereo,
    Stream::Operator,
    Stream::Commands,
];

impl Stream {
    /// The stream's name in reports (`camera`, `ir`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Stream::Time => "time",
            Stream::Joints => "joints",
            Stream::Wheels => "wheels",
            Stream::Ir => "ir",
            Stream::Camera => "camera",
            Stream::Stereo => "stereo",
            Stream::Operator => "operator",
            Stream::Commands => "commands",
        }
    }

    fn index(self) -> usize {
        STREAMS.iter().position(|s| *s == self).unwrap_or(0)
    }
}

/// One hash per stream (hex, [`FINGERPRINT_HASH`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamHashes {
    /// [`Stream::Time`].
    pub time: String,
    /// [`Stream::Joints`].
    pub joints: String,
    /// [`Stream::Wheels`].
    pub wheels: String,
    /// [`Stream::Ir`].
    pub ir: String,
    /// [`Stream::Camera`].
    pub camera: String,
    /// [`Stream::Stereo`].
    pub stereo: String,
    /// [`Stream::Operator`].
    pub operator: String,
    /// [`Stream::Commands`].
    pub commands: String,
}

impl StreamHashes {
    /// The hash of `stream`.
    pub fn get(&self, stream: Stream) -> &str {
        match stream {
            Stream::Time => &self.time,
            Stream::Joints => &self.joints,
            Stream::Wheels => &self.wheels,
            Stream::Ir => &self.ir,
            Stream::Camera => &self.camera,
            Stream::Stereo => &self.stereo,
            Stream::Operator => &self.operator,
            Stream::Commands => &self.commands,
        }
    }

    /// The streams whose hashes differ between `self` and `other`, in tick order.
    pub fn differing(&self, other: &StreamHashes) -> Vec<Stream> {
        STREAMS
            .into_iter()
            .filter(|s| self.get(*s) != other.get(*s))
            .collect()
    }
}

/// The hashes of one phase of the task: the consecutive ticks whose observation the task
/// received in that phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseFingerprint {
    /// The phase's name (`await_selection`, `approach`, ..., `halted`).
    pub phase: String,
    /// Its first tick (0 is the run's first observation).
    pub first_tick: u64,
    /// The time of its first tick's observation (s, backend clock).
    pub first_t_s: f64,
    /// How many ticks it lasted.
    pub ticks: u64,
    /// The hash of each stream over its ticks.
    #[serde(flatten)]
    pub hashes: StreamHashes,
}

/// A run's fingerprint, as `report.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fingerprint {
    /// The hashing ([`FINGERPRINT_HASH`]).
    pub hash: String,
    /// Whether the run's process was in the deterministic mode (`--deterministic`).
    #[serde(default)]
    pub deterministic: bool,
    /// The hash of the goal image the controller enrolled before its first tick (its size and
    /// pixels), when it had one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_image: Option<String>,
    /// Ticks in the run.
    pub ticks: u64,
    /// The phases in order (a phase entered again, after a halt, is a new entry).
    pub phases: Vec<PhaseFingerprint>,
}

/// One row of `fingerprint.jsonl`: every stream's hash over the run up to and including a tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickHashes {
    /// The tick.
    pub tick: u64,
    /// Its observation's time (s, backend clock).
    pub t_s: f64,
    /// The phase the task received the observation in.
    pub phase: String,
    /// The hash of each stream over ticks 0 to `tick`.
    #[serde(flatten)]
    pub hashes: StreamHashes,
}

/// The SHA-256 of one stream's bytes at one tick.
type TickDigest = [u8; 32];

/// Running hashes of every stream over a sequence of ticks.
#[derive(Clone, Default)]
struct Chains([Sha256; STREAMS.len()]);

impl Chains {
    fn push(&mut self, stream: Stream, digest: &TickDigest) {
        self.0[stream.index()].update(digest);
    }

    fn hashes(&self) -> StreamHashes {
        let h = |s: Stream| hex64(&self.0[s.index()].clone().finalize());
        StreamHashes {
            time: h(Stream::Time),
            joints: h(Stream::Joints),
            wheels: h(Stream::Wheels),
            ir: h(Stream::Ir),
            camera: h(Stream::Camera),
            stereo: h(Stream::Stereo),
            operator: h(Stream::Operator),
            commands: h(Stream::Commands),
        }
    }
}

/// The first 8 bytes of a digest in hex.
fn hex64(digest: &[u8]) -> String {
    digest.iter().take(8).map(|b| format!("{b:02x}")).collect()
}

/// The bytes of one stream at one tick, as they are hashed.
#[derive(Default)]
struct Bytes(Vec<u8>);

impl Bytes {
    fn f64s(&mut self, values: &[f64]) -> &mut Self {
        for v in values {
            self.0.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        self
    }

    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn frame(&mut self, frame: &CameraFrame) -> &mut Self {
        self.f64s(&[frame.t_s])
            .u64(frame.width_px.into())
            .u64(frame.height_px.into())
            .u64(frame.rgb.len() as u64);
        self.0.extend_from_slice(&frame.rgb);
        self
    }

    fn digest(&self) -> TickDigest {
        Sha256::digest(&self.0).into()
    }
}

/// Each observation stream's tick digest.
fn observation_digests(obs: &Observation) -> [(Stream, TickDigest); 6] {
    let mut joints = Bytes::default();
    joints.f64s(&obs.arm_q_rad).f64s(&[obs.gripper_opening_m]);
    let mut ir = Bytes::default();
    ir.u64(obs.ir_volts.len() as u64).f64s(&obs.ir_volts);
    let mut camera = Bytes::default();
    match &obs.camera {
        Some(f) => camera.u64(1).frame(f),
        None => camera.u64(0),
    };
    let mut stereo = Bytes::default();
    match &obs.stereo {
        Some(s) => stereo.u64(1).frame(&s.left).frame(&s.right),
        None => stereo.u64(0),
    };
    [
        (Stream::Time, Bytes::default().f64s(&[obs.t_s]).digest()),
        (Stream::Joints, joints.digest()),
        (
            Stream::Wheels,
            Bytes::default().f64s(&obs.wheel_angles_rad).digest(),
        ),
        (Stream::Ir, ir.digest()),
        (Stream::Camera, camera.digest()),
        (Stream::Stereo, stereo.digest()),
    ]
}

/// The operator stream's and the command stream's tick digests.
fn cycle_digests(step: &Step, command: &Command) -> [(Stream, TickDigest); 2] {
    let mut op = Bytes::default();
    match step {
        Step::Updated => op.u64(0),
        Step::Selected((u, v)) => op.u64(1).f64s(&[*u, *v]),
        Step::Refused(why) => {
            op.u64(2).u64(why.len() as u64);
            op.0.extend_from_slice(why.as_bytes());
            &mut op
        }
        Step::Jogged(j) => op
            .u64(3)
            .f64s(&j.tool_twist)
            .f64s(&[j.chair_v_m_s, j.chair_omega_rad_s]),
        Step::Waited => op.u64(4),
        Step::NoFrame => op.u64(5),
        Step::Held(why) => {
            op.u64(6).u64(why.len() as u64);
            op.0.extend_from_slice(why.as_bytes());
            &mut op
        }
    };
    let gripper = match command.gripper {
        GripperCommand::Open => 0,
        GripperCommand::Close => 1,
        GripperCommand::Hold => 2,
    };
    let mut cmd = Bytes::default();
    cmd.f64s(&command.arm_rates_rad_s)
        .f64s(&[command.chair_v_m_s, command.chair_omega_rad_s])
        .u64(gripper)
        .u64(command.camera_wanted.into());
    [
        (Stream::Operator, op.digest()),
        (Stream::Commands, cmd.digest()),
    ]
}

/// The phase being hashed.
struct Open {
    phase: &'static str,
    first_tick: u64,
    first_t_s: f64,
    ticks: u64,
    chains: Chains,
}

impl Open {
    fn close(self) -> PhaseFingerprint {
        PhaseFingerprint {
            phase: self.phase.to_string(),
            first_tick: self.first_tick,
            first_t_s: self.first_t_s,
            ticks: self.ticks,
            hashes: self.chains.hashes(),
        }
    }
}

/// The observer of a session that makes its [`Fingerprint`] and, every N ticks, its
/// [`TickHashes`]. It only reads the cycle.
pub struct Fingerprinter {
    every: Option<u64>,
    goal_image: Option<String>,
    /// Ticks observed so far.
    ticks: u64,
    /// The run so far, for the tick rows (only with `every`).
    run: Chains,
    open: Option<Open>,
    phases: Vec<PhaseFingerprint>,
    rows: Vec<TickHashes>,
    /// The latest observation's time (s), and whether its tick has a row.
    last: (f64, bool),
}

impl Fingerprinter {
    /// A fingerprinter that also keeps the run's hashes at every `every`-th tick (ticks 0,
    /// N, 2N, ... and the last one), when given; `every` of 0 is taken as 1. `goal_image` is
    /// the image the controller enrolled before the run, if any.
    pub fn new(every: Option<u64>, goal_image: Option<&CameraFrame>) -> Fingerprinter {
        Fingerprinter {
            every: every.map(|n| n.max(1)),
            goal_image: goal_image.map(|f| hex64(&Bytes::default().frame(f).digest())),
            ticks: 0,
            run: Chains::default(),
            open: None,
            phases: Vec::new(),
            rows: Vec::new(),
            last: (0.0, true),
        }
    }

    fn push(&mut self, stream: Stream, digest: &TickDigest) {
        if let Some(open) = self.open.as_mut() {
            open.chains.push(stream, digest);
        }
        if self.every.is_some() {
            self.run.push(stream, digest);
        }
    }

    /// The row of the latest tick.
    fn row(&self) -> TickHashes {
        TickHashes {
            tick: self.ticks.saturating_sub(1),
            t_s: self.last.0,
            phase: self.open.as_ref().map_or("", |o| o.phase).to_string(),
            hashes: self.run.hashes(),
        }
    }

    /// The fingerprint, and the tick rows (empty without `every`; the last tick always has
    /// one, so two runs' ends are compared). `deterministic` says whether the process ran in
    /// the deterministic mode.
    pub fn finish(mut self, deterministic: bool) -> (Fingerprint, Vec<TickHashes>) {
        if self.every.is_some() && !self.last.1 {
            let row = self.row();
            self.rows.push(row);
        }
        self.phases.extend(self.open.take().map(Open::close));
        let fingerprint = Fingerprint {
            hash: FINGERPRINT_HASH.to_string(),
            deterministic,
            goal_image: self.goal_image,
            ticks: self.ticks,
            phases: self.phases,
        };
        (fingerprint, self.rows)
    }
}

impl Fingerprinter {
    /// The tick of `obs`, received by the task in `phase`.
    fn observed(&mut self, obs: &Observation, phase: &'static str) {
        if self.open.as_ref().is_none_or(|o| o.phase != phase) {
            self.phases.extend(self.open.take().map(Open::close));
            self.open = Some(Open {
                phase,
                first_tick: self.ticks,
                first_t_s: obs.t_s,
                ticks: 0,
                chains: Chains::default(),
            });
        }
        if let Some(open) = self.open.as_mut() {
            open.ticks += 1;
        }
        for (stream, digest) in observation_digests(obs) {
            self.push(stream, &digest);
        }
        self.ticks += 1;
        self.last = (obs.t_s, false);
    }

    /// What the session did with the latest observation, and its command.
    fn cycled(&mut self, step: &Step, command: &Command) {
        for (stream, digest) in cycle_digests(step, command) {
            self.push(stream, &digest);
        }
        let tick = self.ticks.saturating_sub(1);
        if self.every.is_some_and(|n| tick % n == 0) {
            let row = self.row();
            self.rows.push(row);
            self.last.1 = true;
        }
    }
}

impl<P: ?Sized> Observer<P> for Fingerprinter {
    fn observation(&mut self, obs: &Observation, task: &TaskMachine, _plant: &mut P) {
        self.observed(obs, task.phase().name());
    }

    fn command(&mut self, cycle: &Cycle<'_>, _plant: &mut P) {
        self.cycled(cycle.step, cycle.command);
    }
}

#[cfg(test)]
/// For tests: a run of `n` ticks (the first 3 awaiting the selection, then approaching), with
/// `perturb` applied to each tick's observation.
pub(super) fn synthetic_run(
    n: u64,
    every: Option<u64>,
    perturb: impl Fn(u64, &mut Observation),
) -> (Fingerprint, Vec<TickHashes>) {
    let mut f = Fingerprinter::new(every, None);
    for k in 0..n {
        let t = k as f64 * 0.05;
        let mut obs = Observation {
            t_s: t,
            arm_q_rad: [0.1 * t; crate::model::ARM_DOF],
            wheel_angles_rad: [t, -t],
            gripper_opening_m: 0.08,
            ir_volts: vec![0.4 + 0.01 * t, 1.2],
            camera: (k % 3 == 0).then(|| CameraFrame {
                t_s: t,
                width_px: 4,
                height_px: 2,
                rgb: (0..24).map(|i| (i as u64 + k) as u8).collect(),
            }),
            stereo: None,
        };
        perturb(k, &mut obs);
        f.observed(&obs, if k < 3 { "await_selection" } else { "approach" });
        let (step, command) = if k == 2 {
            (Step::Selected((160.0, 120.0)), Command::stop())
        } else {
            let mut c = Command::stop();
            c.chair_v_m_s = obs.ir_volts[0];
            (Step::Updated, c)
        };
        f.cycled(&step, &command);
    }
    f.finish(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_streams_give_the_same_fingerprint_and_phases_split_it() {
        let (a, rows) = synthetic_run(40, Some(10), |_, _| {});
        let (b, _) = synthetic_run(40, None, |_, _| {});
        assert_eq!(a, b);
        assert_eq!(a.ticks, 40);
        let phases: Vec<_> = a
            .phases
            .iter()
            .map(|p| (p.phase.as_str(), p.first_tick, p.ticks))
            .collect();
        assert_eq!(phases, [("await_selection", 0, 3), ("approach", 3, 37)]);
        assert_eq!(a.phases[1].first_t_s, 3.0 * 0.05);
        // Rows at ticks 0, 10, 20, 30 and the last, 39.
        let ticks: Vec<u64> = rows.iter().map(|r| r.tick).collect();
        assert_eq!(ticks, [0, 10, 20, 30, 39]);
        // The hashes are 8 bytes of hex, different for different streams.
        let h = &a.phases[1].hashes;
        assert_eq!(h.camera.len(), 16);
        assert_ne!(h.camera, h.ir);
    }
}

//! The scenario's `[faults]` table: device and plant faults the simulator injects during a
//! trial, each scheduled from the trial's start or from the task's first entry into a phase.
//! Documented in docs/scenes.md; injected by `backend::sim::FaultySim`.

use serde::{Deserialize, Serialize};

/// The phases a fault may be scheduled from: `start` (the trial's start) and the task's phase
/// names (`control::task::Phase::name`, which a test keeps in step with this list).
pub const FAULT_PHASES: [&str; 9] = [
    "start",
    "await_selection",
    "approach",
    "grasp",
    "close",
    "lift",
    "deliver",
    "done",
    "halted",
];

/// `[faults]`: the faults injected in a trial; default none.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    /// The faults, one `[[faults.inject]]` table each; default none.
    pub inject: Vec<ScheduledFault>,
}

fn default_phase() -> String {
    "start".into()
}

fn forever() -> f64 {
    f64::INFINITY
}

/// One fault and when it is active.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFault {
    /// What fails, an inline table tagged by `kind` (see [`Fault`]).
    pub fault: Fault,
    /// The phase whose first entry starts the fault's clock: `start` (the trial's start) or a
    /// task phase (`approach`, `grasp`, `close`, `lift`, `deliver`, ...); default `start`.
    #[serde(default = "default_phase")]
    pub phase: String,
    /// Delay from that moment to the fault (s, >= 0); default 0.
    #[serde(default)]
    pub after_s: f64,
    /// How long the fault lasts (s, > 0; `inf` for the rest of the trial); default `inf`.
    #[serde(default = "forever")]
    pub duration_s: f64,
}

fn default_sensor() -> String {
    "ir_gripper".into()
}

fn default_joint() -> String {
    "arm_joint_4".into()
}

fn default_offset_rad() -> f64 {
    0.2
}

fn default_patch_radius_m() -> f64 {
    1.0
}

fn default_traction() -> f64 {
    0.01
}

fn default_spike_s() -> f64 {
    0.3
}

fn default_every_s() -> f64 {
    2.0
}

fn default_effort_fraction() -> f64 {
    0.1
}

/// What fails. In TOML an inline table tagged by `kind`, e.g.
/// `fault = { kind = "ir_stuck", sensor = "ir_front_left" }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// An IR sensor's output stays at the value it read when the fault began.
    IrStuck {
        /// The sensor (its link in `sensors.toml`: `ir_gripper`, `ir_left`, `ir_front_left`,
        /// `ir_front_right`, `ir_right`); default `ir_gripper`.
        #[serde(default = "default_sensor")]
        sensor: String,
    },
    /// An IR sensor drops out: its output reads 0 V (no echo: nothing in range).
    IrDropout {
        /// The sensor, as for `ir_stuck`; default `ir_gripper`.
        #[serde(default = "default_sensor")]
        sensor: String,
    },
    /// The eye-in-hand camera freezes: every frame repeats the last image before the fault
    /// (with new timestamps, as a stalled USB camera delivers).
    CameraFrozen,
    /// The eye-in-hand camera goes black: every frame is all zeros.
    CameraBlack,
    /// An arm joint's encoder reads `offset_rad` off the true angle.
    EncoderGlitch {
        /// The arm joint (`arm_joint_1` .. `arm_joint_7`); default `arm_joint_4`.
        #[serde(default = "default_joint")]
        joint: String,
        /// The reading's error (rad, finite, not 0); default 0.2.
        #[serde(default = "default_offset_rad")]
        offset_rad: f64,
    },
    /// A slippery patch of floor: while the chair's `base_link` is inside it, the drive tyres
    /// grip with `traction` of their friction; the wheels spin, the encoders count it.
    WheelSlip {
        /// The patch's centre (m, world x and y); default the origin.
        #[serde(default)]
        center_m: [f64; 2],
        /// The patch's radius (m, > 0); default 1.
        #[serde(default = "default_patch_radius_m")]
        radius_m: f64,
        /// Fraction of the tyres' friction left on the patch (0..1); default 0.01 (wet ice:
        /// the tyres' 1.0 against the floor's 0.8 becomes 0.01, so the chair's 1 m/s^2
        /// ramp slips; a chair already rolling needs little grip to keep rolling).
        #[serde(default = "default_traction")]
        traction: f64,
    },
    /// Control-loop latency spikes: every `every_s` the host stalls for `spike_s`; the devices
    /// keep the last command until their 0.1 s watchdogs stop them.
    LatencySpike {
        /// Length of each stall (s, > 0); default 0.3.
        #[serde(default = "default_spike_s")]
        spike_s: f64,
        /// Time from one stall's start to the next (s, > `spike_s`); default 2.
        #[serde(default = "default_every_s")]
        every_s: f64,
    },
    /// The paddle motors weaken to `effort_fraction` of their force limit (20 N).
    PaddleWeak {
        /// Fraction of the force left (0..1); default 0.1.
        #[serde(default = "default_effort_fraction")]
        effort_fraction: f64,
    },
}

impl Fault {
    /// The kind's name as TOML spells it.
    pub fn kind(&self) -> &'static str {
        match self {
            Fault::IrStuck { .. } => "ir_stuck",
            Fault::IrDropout { .. } => "ir_dropout",
            Fault::CameraFrozen => "camera_frozen",
            Fault::CameraBlack => "camera_black",
            Fault::EncoderGlitch { .. } => "encoder_glitch",
            Fault::WheelSlip { .. } => "wheel_slip",
            Fault::LatencySpike { .. } => "latency_spike",
            Fault::PaddleWeak { .. } => "paddle_weak",
        }
    }
}

//! `FaultySim`: the simulator with the scenario's `[faults]` injected, below the keep-out
//! monitor and the `Limiter` (`Limiter<KeepOut<FaultySim>>`), so every safety layer and the
//! controller see the faulty readings and the plant the faulty devices drive.
//!
//! Sensor faults change the observation (an IR output stuck or at 0 V, the eye camera frozen
//! or black, an arm encoder off by an offset); plant faults change the simulated world through
//! its hooks (the drive tyres' grip on a patch of floor, the paddle motors' force); a latency
//! spike stalls the host: the devices keep the last command until their watchdogs (0.1 s, the
//! real chair's and the Galil heartbeat's) stop them, and the next command comes late.

use super::scene::{Fault, ScheduledFault};
use super::{CameraRig, SimBackend, SimWorld};
use crate::backend::{Backend, BackendError, CameraFrame, Command, Observation};
use crate::model::{RobotModel, ARM_JOINTS};

/// The devices' watchdog: a command older than this is replaced by a stop (s).
pub const DEVICE_WATCHDOG_S: f64 = 0.1;

/// One scheduled fault, resolved against the model.
#[derive(Debug, Clone)]
struct Scheduled {
    spec: ScheduledFault,
    /// The index of the IR sensor or arm joint it concerns, if any.
    index: Option<usize>,
    /// When it begins (s, simulated), once its phase has been entered.
    start_s: Option<f64>,
    /// An `ir_stuck` fault's held value (V), once active.
    stuck_v: Option<f64>,
    /// A `latency_spike`'s last stall, by number.
    stalled: Option<u64>,
}

impl Scheduled {
    fn active(&self, t_s: f64) -> bool {
        self.start_s
            .is_some_and(|s| t_s >= s && t_s < s + self.spec.duration_s)
    }
}

/// The simulator with faults injected (see the module's documentation).
pub struct FaultySim {
    sim: SimBackend,
    faults: Vec<Scheduled>,
    /// The last camera image delivered before any `camera_frozen` fault began.
    last_image: Option<CameraFrame>,
    /// The image a frozen camera repeats, once frozen.
    frozen: Option<CameraFrame>,
    last_command: Command,
    period_s: f64,
    /// The drive tyres' traction and the paddles' force fraction now set in the world.
    plant_set: (f64, f64),
    /// Every fault's (kind, start time s) once it became active, in order.
    began: Vec<(String, f64)>,
}

/// An error naming the fault's field and value.
fn bad(field: String, problem: String) -> BackendError {
    BackendError::Device {
        device: "fault injector".into(),
        message: format!("{field}: {problem}"),
    }
}

impl FaultySim {
    /// `sim` with `faults` (a scenario's `faults.inject`) scheduled, commanded every
    /// `period_s` (s). Errors name the field of an IR sensor the model does not have.
    pub fn new(
        sim: SimBackend,
        faults: &[ScheduledFault],
        period_s: f64,
    ) -> Result<FaultySim, BackendError> {
        let sensors: Vec<&str> = sim
            .model()
            .sensors
            .ir
            .iter()
            .map(|s| s.link.as_str())
            .collect();
        let mut scheduled = Vec::with_capacity(faults.len());
        for (i, spec) in faults.iter().enumerate() {
            let index = match &spec.fault {
                Fault::IrStuck { sensor } | Fault::IrDropout { sensor } => {
                    Some(sensors.iter().position(|s| s == sensor).ok_or_else(|| {
                        bad(
                            format!("faults.inject[{i}].fault.sensor"),
                            format!(
                                "no IR sensor {sensor:?} in the model (it has {})",
                                sensors.join(", ")
                            ),
                        )
                    })?)
                }
                Fault::EncoderGlitch { joint, .. } => {
                    Some(ARM_JOINTS.iter().position(|j| j == joint).ok_or_else(|| {
                        bad(
                            format!("faults.inject[{i}].fault.joint"),
                            format!("no arm joint {joint:?}"),
                        )
                    })?)
                }
                _ => None,
            };
            scheduled.push(Scheduled {
                start_s: (spec.phase == "start").then_some(spec.after_s),
                spec: spec.clone(),
                index,
                stuck_v: None,
                stalled: None,
            });
        }
        Ok(FaultySim {
            sim,
            faults: scheduled,
            last_image: None,
            frozen: None,
            last_command: Command::stop(),
            period_s,
            plant_set: (1.0, 1.0),
            began: Vec::new(),
        })
    }

    /// The simulator inside.
    pub fn sim(&self) -> &SimBackend {
        &self.sim
    }

    /// The simulator inside, mutably (for reports, never to drive it).
    pub fn sim_mut(&mut self) -> &mut SimBackend {
        &mut self.sim
    }

    /// Ground truth: the simulated world.
    pub fn world(&self) -> &SimWorld {
        self.sim.world()
    }

    /// The camera rig, for the next trial of the same scenario file.
    pub fn into_rig(self) -> Option<CameraRig> {
        self.sim.into_rig()
    }

    /// Tells the injector that the task entered `phase` (its name) at `t_s` (s): faults
    /// scheduled from that phase's first entry start their clock.
    pub fn phase_entered(&mut self, phase: &str, t_s: f64) {
        for f in &mut self.faults {
            if f.start_s.is_none() && f.spec.phase == phase {
                f.start_s = Some(t_s + f.spec.after_s);
            }
        }
    }

    /// Every fault that became active so far: its kind and when it began (s).
    pub fn began(&self) -> &[(String, f64)] {
        &self.began
    }

    /// The kinds of the faults active at `t_s` (s).
    pub fn active(&self, t_s: f64) -> Vec<&'static str> {
        self.faults
            .iter()
            .filter(|f| f.active(t_s))
            .map(|f| f.spec.fault.kind())
            .collect()
    }

    /// Notes the faults that become active at `t_s`.
    fn note_began(&mut self, t_s: f64) {
        for f in &self.faults {
            let kind = f.spec.fault.kind();
            let start = f.start_s.unwrap_or(f64::INFINITY);
            if f.active(t_s) && !self.began.iter().any(|(k, s)| k == kind && *s == start) {
                tracing::warn!(fault = kind, t_s, "injected fault begins");
                self.began.push((kind.to_string(), start));
            }
        }
    }

    /// Sets the world's plant faults for the next period at `t_s`.
    fn configure_plant(&mut self, t_s: f64) {
        let chair = self.sim.world().chair_pose();
        let mut traction = 1.0;
        let mut effort = 1.0;
        for f in self.faults.iter().filter(|f| f.active(t_s)) {
            match &f.spec.fault {
                Fault::WheelSlip {
                    center_m,
                    radius_m,
                    traction: t,
                } => {
                    let (dx, dy) = (chair[0] - center_m[0], chair[1] - center_m[1]);
                    if dx.hypot(dy) <= *radius_m {
                        traction = f64::min(traction, *t);
                    }
                }
                Fault::PaddleWeak { effort_fraction } => {
                    effort = f64::min(effort, *effort_fraction);
                }
                _ => {}
            }
        }
        // The world is touched only on a change, so a trial without faults runs the very
        // same physics.
        if self.plant_set == (traction, effort) {
            return;
        }
        self.plant_set = (traction, effort);
        let full = self.sim.model().gripper.paddles[0].limits.effort;
        let world = self.sim.world_mut();
        world.set_drive_traction(traction);
        world.set_paddle_effort_n(full * effort);
    }

    /// The stall a latency spike puts before the command written at `t_s`, if one is due:
    /// its length (s).
    fn stall_before(&mut self, t_s: f64) -> Option<f64> {
        let mut stall: Option<f64> = None;
        for f in self.faults.iter_mut().filter(|f| f.active(t_s)) {
            let Fault::LatencySpike { spike_s, every_s } = f.spec.fault else {
                continue;
            };
            let since = t_s - f.start_s.unwrap_or(t_s);
            let n = (since / every_s).floor() as u64;
            if f.stalled != Some(n) && since - n as f64 * every_s < spike_s {
                f.stalled = Some(n);
                stall = Some(stall.map_or(spike_s, |s| s.max(spike_s)));
            }
        }
        stall
    }
}

impl Backend for FaultySim {
    fn model(&self) -> &RobotModel {
        self.sim.model()
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        let mut obs = self.sim.read()?;
        let t = obs.t_s;
        self.note_began(t);
        let mut frozen = false;
        for f in self.faults.iter_mut().filter(|f| f.active(t)) {
            match &f.spec.fault {
                Fault::IrStuck { .. } | Fault::IrDropout { .. } => {
                    let Some(v) = f.index.and_then(|k| obs.ir_volts.get_mut(k)) else {
                        continue;
                    };
                    *v = match f.spec.fault {
                        Fault::IrDropout { .. } => 0.0,
                        _ => *f.stuck_v.get_or_insert(*v),
                    };
                }
                Fault::EncoderGlitch { offset_rad, .. } => {
                    if let Some(q) = f.index.and_then(|j| obs.arm_q_rad.get_mut(j)) {
                        *q += offset_rad;
                    }
                }
                Fault::CameraBlack => {
                    if let Some(frame) = obs.camera.as_mut() {
                        frame.rgb.fill(0);
                    }
                }
                Fault::CameraFrozen => frozen = true,
                _ => {}
            }
        }
        if frozen {
            if let Some(frame) = obs.camera.as_mut() {
                let image = self
                    .frozen
                    .get_or_insert_with(|| self.last_image.take().unwrap_or_else(|| frame.clone()));
                frame.rgb.clone_from(&image.rgb);
            }
        } else if let Some(frame) = &obs.camera {
            self.frozen = None;
            self.last_image = Some(frame.clone());
        }
        Ok(obs)
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        let t = self.sim.world().time_s();
        if let Some(stall_s) = self.stall_before(t) {
            // The host stalls: the devices run the last command until their watchdogs stop
            // them, then stay stopped until the late command arrives.
            let ticks = (stall_s / self.period_s).round() as u64;
            // The last command already ran one period; the watchdog stops it after the rest.
            let held = ((DEVICE_WATCHDOG_S / self.period_s).round() as u64).saturating_sub(1);
            for k in 0..ticks {
                let c = if k < held {
                    self.last_command
                } else {
                    Command {
                        camera_wanted: command.camera_wanted,
                        ..Command::stop()
                    }
                };
                let now = self.sim.world().time_s();
                self.configure_plant(now);
                self.sim.write(&c)?;
            }
        }
        let now = self.sim.world().time_s();
        self.configure_plant(now);
        self.last_command = *command;
        self.sim.write(command)
    }
}

//! `KeepOut`: the backend wrapper that stops the arm before it reaches the user or the chair.

use super::clearance::Clearance;
use super::distance::signed_distance;
use super::payload::Payload;
use super::sensor_watch::{SensorWatch, SensorWatchConfig};
use super::shapes::{GripRegion, KeepOutShapes, VolumeKind};
use super::{SafetySetupError, SafetyStop};
use crate::backend::{Backend, BackendError, Command, GripperCommand, Observation};
use crate::model::{RobotModel, ARM_DOF};

/// A clearance may shrink by this much (m) along a motion and still count as not closer:
/// the numerical noise of the distance queries (f32) on a motion that keeps its distance.
const CLOSER_TOLERANCE_M: f64 = 1e-4;
/// The predicted motion is sampled at least every this much travel of the fastest joint (rad).
const SAMPLE_STEP_RAD: f64 = 0.005;
/// Clearances are measured exactly up to this (m); beyond, a cheap lower bound (bounding
/// spheres) stands in, which is all the rule needs there and keeps a reading at ~20 us.
const EXACT_WITHIN_M: f64 = 0.3;

/// What the keep-out monitor enforces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOutConfig {
    /// Smallest clearance (m) the arm, the gripper and a held object may approach to, from
    /// any user volume or the chair's body. Default 0.05 m.
    pub keep_out_margin_m: f64,
    /// The control period (s): a command moves the arm for this long before the next reading.
    pub control_period_s: f64,
    /// Deceleration of every arm joint when its rate is set to zero (rad/s^2): the stopping
    /// distance of a joint at rate `w` is `w^2 / (2 a)`. Default 1.0 rad/s^2, an ESTIMATE
    /// for the Galil's jog deceleration on the real arm (its `DC` setting is not in the
    /// reference): a joint at the URDF's 0.2618 rad/s stops in 0.26 s and 0.034 rad. The
    /// simulated arm stops within the period, so in simulation this is conservative.
    pub arm_decel_rad_s2: f64,
    /// Height (m) of the largest object the paddles may hold: the payload the monitor assumes
    /// whenever the measured opening says they hold something (see
    /// [`Payload`](super::Payload)). Default 0.30 m, the tallest goal of
    /// `scenes/distribution.toml` (the shipped cereal box is 0.27 m).
    pub payload_height_m: f64,
    /// Depth (m, along the approach) of the largest object the paddles may hold. Default
    /// 0.20 m, the deepest box of `scenes/distribution.toml` (the cereal box is 0.19 m).
    pub payload_depth_m: f64,
    /// The plausibility checks of the readings (see [`SensorWatch`]).
    pub sensors: SensorWatchConfig,
}

impl Default for KeepOutConfig {
    /// 5 cm margin, 20 Hz, 1 rad/s^2, payloads up to 0.30 m tall and 0.20 m deep.
    fn default() -> Self {
        KeepOutConfig {
            keep_out_margin_m: 0.05,
            control_period_s: 0.05,
            arm_decel_rad_s2: 1.0,
            payload_height_m: 0.30,
            payload_depth_m: 0.20,
            sensors: SensorWatchConfig::default(),
        }
    }
}

impl KeepOutConfig {
    /// The payload envelope this monitor assumes held in a gripper with `grip` that opens
    /// `full_opening_m` (m): an object `payload_height_m` tall and `payload_depth_m` deep.
    pub fn payload(&self, grip: GripRegion, full_opening_m: f64) -> Payload {
        Payload::new(
            grip,
            full_opening_m,
            self.payload_height_m,
            self.payload_depth_m,
        )
    }

    fn validate(&self) -> Result<(), SafetySetupError> {
        let checks = [
            ("keep_out_margin_m", self.keep_out_margin_m, 1.0),
            ("control_period_s", self.control_period_s, 1.0),
            ("arm_decel_rad_s2", self.arm_decel_rad_s2, f64::INFINITY),
            ("payload_height_m", self.payload_height_m, 1.0),
            ("payload_depth_m", self.payload_depth_m, 1.0),
        ];
        let stuck_s = self.sensors.ir_stuck_s;
        if !(0.0..=60.0).contains(&stuck_s) {
            return Err(SafetySetupError::Config {
                field: "sensors.ir_stuck_s",
                problem: "must be 0 (off) to 60 s",
                value: stuck_s,
            });
        }
        for (field, value, most) in checks {
            if !(value > 0.0 && value <= most) {
                return Err(SafetySetupError::Config {
                    field,
                    problem: if most.is_finite() {
                        "must be positive and at most 1"
                    } else {
                        "must be positive"
                    },
                    value,
                });
            }
        }
        Ok(())
    }
}

/// The keep-out monitor: wraps any backend (simulator or hardware) and stops everything before
/// an arm shape comes within [`KeepOutConfig::keep_out_margin_m`] of the user or the chair.
///
/// Each reading poses every arm shape by forward kinematics from the MEASURED joint angles
/// and paddle opening; when the opening says the paddles hold something, the arm shapes
/// include the worst-case object they could hold ([`Payload`], named `payload`), inferred
/// from that reading alone: the task is never asked what it holds.
/// each command is checked along the motion it would cause: its joint rates for one control
/// period, then a stop at [`KeepOutConfig::arm_decel_rad_s2`] (sampled at least every
/// 0.005 rad of the fastest joint). The rule, per (arm shape, volume) pair:
///
/// **a command is refused when, somewhere along its predicted motion, a pair is inside the
/// margin and closer than it is now.** Motion that keeps every pair outside the margin passes;
/// inside the margin (after a release, or at start-up) only motion that does not bring a pair
/// closer passes (backing out, or holding still), within 0.1 mm of numerical tolerance.
///
/// A refused command latches a protective stop ([`SafetyStop::KeepOut`], naming the shape, the
/// volume and the predicted clearance): every rate is zeroed and stays zero, and every command
/// that asks for motion is answered with the stop, until the operator calls
/// [`KeepOut::release`]. A NaN or infinite joint or gripper reading latches
/// [`SafetyStop::NonFiniteReading`] the same way, and a reading the [`SensorWatch`] finds
/// implausible latches [`SafetyStop::ImplausibleReading`]. There is no call that disables the
/// monitor.
///
/// The chair carries the arm, the user and the seat together, so its motion changes no
/// clearance: chair commands pass unchecked (the Limiter bounds them), except that a
/// protective stop zeroes them too.
pub struct KeepOut<B: Backend> {
    inner: B,
    config: KeepOutConfig,
    shapes: KeepOutShapes,
    /// The object assumed between the paddles at each measured opening.
    payload: Payload,
    /// The plausibility checks of each reading.
    watch: SensorWatch,
    /// The latest measured joint angles (rad) and paddle opening (m).
    last: Option<([f64; ARM_DOF], f64)>,
    /// Every monitored pair's clearance at the latest reading (m; a lower bound beyond
    /// `EXACT_WITHIN_M`).
    now: Vec<f64>,
    /// The latched stop.
    stop: Option<SafetyStop>,
    /// The nearest pair at the latest reading.
    clearance: Option<Clearance>,
    /// The nearest approach to a user volume and to the chair's body since the start, and when
    /// (observation time, s).
    closest: [Option<(f64, Clearance)>; 2],
}

impl<B: Backend> KeepOut<B> {
    /// Wraps `inner` with `config`, with the shapes of `inner`'s model.
    pub fn new(inner: B, config: KeepOutConfig) -> Result<Self, SafetySetupError> {
        config.validate()?;
        let model = inner.model();
        let shapes = KeepOutShapes::new(model)?;
        let grip = shapes
            .grip_region()
            .ok_or_else(|| SafetySetupError::Model {
                urdf: model.urdf_path.display().to_string(),
                problem: "the gripper paddles have no collision shapes".into(),
            })?;
        let payload = config.payload(grip, model.gripper.max_opening_m());
        let watch = SensorWatch::new(model, config.sensors, config.control_period_s);
        Ok(KeepOut {
            inner,
            config,
            shapes,
            payload,
            watch,
            last: None,
            now: Vec::new(),
            stop: None,
            clearance: None,
            closest: [None, None],
        })
    }

    /// The wrapped backend.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// The wrapped backend, mutably (for scenario setup and reports, never to drive it).
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    /// The wrapped backend, unwrapped (after the loop).
    pub fn into_inner(self) -> B {
        self.inner
    }

    /// The shapes and volumes it measures.
    pub fn shapes(&self) -> &KeepOutShapes {
        &self.shapes
    }

    /// What it enforces.
    pub fn config(&self) -> &KeepOutConfig {
        &self.config
    }

    /// The latched stop, if any.
    pub fn stop(&self) -> Option<&SafetyStop> {
        self.stop.as_ref()
    }

    /// The operator's explicit release of a latched stop: motion is checked again from the
    /// next command (backing out of the margin passes, approaching does not). Returns the stop
    /// it released.
    pub fn release(&mut self) -> Option<SafetyStop> {
        let released = self.stop.take();
        if let Some(s) = &released {
            tracing::warn!(stop = %s, "keep-out stop released by the operator");
        }
        released
    }

    /// The object it assumes between the paddles at a measured opening.
    pub fn payload(&self) -> &Payload {
        &self.payload
    }

    /// The nearest pair at the latest reading (exact up to 0.3 m, a lower bound beyond).
    pub fn clearance(&self) -> Option<&Clearance> {
        self.clearance.as_ref()
    }

    /// The nearest approach to a volume of `kind` since the start, and its observation time (s).
    pub fn closest(&self, kind: VolumeKind) -> Option<&(f64, Clearance)> {
        self.closest[kind as usize].as_ref()
    }

    /// Latches `stop`, stops the robot and returns the error that names it (or the
    /// backend's, if even the stop could not be written).
    fn latch(&mut self, stop: SafetyStop) -> BackendError {
        tracing::warn!(%stop, "keep-out monitor: protective stop");
        self.stop = Some(stop.clone());
        match self.inner.write(&Command::stop()) {
            Ok(()) => BackendError::Safety(stop),
            Err(e) => e,
        }
    }

    /// Recomputes every pair's clearance at the latest reading.
    fn refresh_now(&mut self) {
        if let Some((q, opening)) = self.last {
            let poses = self.shapes.pose_arm(&q, opening);
            let mut now = std::mem::take(&mut self.now);
            self.shapes.pair_distances(&poses, EXACT_WITHIN_M, &mut now);
            self.now = now;
        }
    }

    /// The joint angles `t` (s) after the reading under `rates` (rad/s): the rates for one
    /// control period, then each joint decelerating to rest.
    fn predicted(&self, q: &[f64; ARM_DOF], rates: &[f64; ARM_DOF], t: f64) -> [f64; ARM_DOF] {
        let (period, a) = (self.config.control_period_s, self.config.arm_decel_rad_s2);
        std::array::from_fn(|j| {
            let r = rates[j];
            if t <= period {
                return q[j] + r * t;
            }
            let dt = (t - period).min(r.abs() / a);
            q[j] + r * period + r.signum() * (r.abs() * dt - 0.5 * a * dt * dt)
        })
    }

    /// The first pair the command would bring inside the margin and closer, and how close.
    fn violation(
        &self,
        q: &[f64; ARM_DOF],
        opening: f64,
        rates: &[f64; ARM_DOF],
    ) -> Option<SafetyStop> {
        let (period, a) = (self.config.control_period_s, self.config.arm_decel_rad_s2);
        let margin = self.config.keep_out_margin_m;
        let travel: [f64; ARM_DOF] =
            std::array::from_fn(|j| rates[j].abs() * period + rates[j] * rates[j] / (2.0 * a));
        // A bound on how far each arm shape can move along the whole predicted motion.
        let reach: Vec<f64> = self
            .shapes
            .arm_shapes()
            .map(|(_, lever)| lever.iter().zip(&travel).map(|(l, t)| l * t).sum())
            .collect();
        let pairs = self.shapes.pairs();
        let candidates: Vec<usize> = (0..pairs.len())
            .filter(|&p| self.now[p] - reach[pairs[p].0] < margin)
            .collect();
        if candidates.is_empty() {
            return None;
        }
        let fastest = travel.iter().copied().fold(0.0, f64::max);
        let n = (fastest / SAMPLE_STEP_RAD).ceil().max(1.0) as usize;
        let t_end = period + rates.iter().map(|r| r.abs() / a).fold(0.0, f64::max);
        let mut worst: Vec<f64> = candidates.iter().map(|&p| self.now[p]).collect();
        let arm: Vec<_> = self.shapes.arm_shapes().map(|(s, _)| &s.shape).collect();
        for k in 1..=n {
            let qk = self.predicted(q, rates, t_end * k as f64 / n as f64);
            let poses = self.shapes.pose_arm(&qk, opening);
            for (w, &p) in worst.iter_mut().zip(&candidates) {
                let (s, v) = pairs[p];
                let volume = &self.shapes.volumes[v];
                *w = w.min(signed_distance(
                    &poses[s],
                    arm[s],
                    &volume.pose,
                    &volume.shape,
                ));
            }
        }
        candidates
            .iter()
            .zip(&worst)
            .filter(|(&p, &w)| w < margin && w < self.now[p] - CLOSER_TOLERANCE_M)
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(&p, &w)| {
                let (link, volume) = self.shapes.pair_names(pairs[p]);
                SafetyStop::KeepOut {
                    link,
                    volume,
                    distance_m: w,
                }
            })
    }
}

/// True when `c` asks for no motion at all.
fn at_rest(c: &Command) -> bool {
    c.arm_rates_rad_s.iter().all(|r| *r == 0.0)
        && c.chair_v_m_s == 0.0
        && c.chair_omega_rad_s == 0.0
        && c.gripper == GripperCommand::Hold
}

impl<B: Backend> Backend for KeepOut<B> {
    fn model(&self) -> &RobotModel {
        self.inner.model()
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        let obs = self.inner.read()?;
        let names = &self.inner.model().arm.joints;
        let bad = obs
            .arm_q_rad
            .iter()
            .zip(names)
            .map(|(q, j)| (j.name.as_str(), *q))
            .chain([("gripper_opening_m", obs.gripper_opening_m)])
            .find(|(_, v)| !v.is_finite())
            .map(|(reading, value)| SafetyStop::NonFiniteReading {
                reading: reading.to_string(),
                value,
            });
        if let Some(stop) = bad {
            self.last = None;
            self.clearance = None;
            return Err(self.latch(stop));
        }
        // An implausible reading latches the stop once; while it is latched the readings
        // flow (for the operator's view), and motion stays refused.
        if let Some(stop) = self.watch.check(&obs) {
            if self.stop.is_none() {
                return Err(self.latch(stop));
            }
        }
        self.last = Some((obs.arm_q_rad, obs.gripper_opening_m));
        self.shapes.set_held(self.payload.at(obs.gripper_opening_m));
        self.refresh_now();
        let nearest = self
            .shapes
            .pairs()
            .into_iter()
            .zip(&self.now)
            .map(|(p, d)| (p, *d));
        let mut best: [Option<((usize, usize), f64)>; 2] = [None, None];
        for (p, d) in nearest {
            let kind = self.shapes.volumes[p.1].kind as usize;
            if best[kind].is_none_or(|(_, b)| d < b) {
                best[kind] = Some((p, d));
            }
        }
        let named = |p: (usize, usize), d: f64| {
            let (link, volume) = self.shapes.pair_names(p);
            Clearance {
                link,
                volume,
                distance_m: d,
            }
        };
        for (kind, b) in best.iter().enumerate() {
            if let Some((p, d)) = *b {
                if self.closest[kind]
                    .as_ref()
                    .is_none_or(|(_, c)| d < c.distance_m)
                {
                    self.closest[kind] = Some((obs.t_s, named(p, d)));
                }
            }
        }
        self.clearance = best
            .iter()
            .flatten()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|&(p, d)| named(p, d));
        Ok(obs)
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        if let Some(stop) = &self.stop {
            let stop = stop.clone();
            self.inner.write(&Command::stop())?;
            return if at_rest(command) {
                Ok(())
            } else {
                Err(BackendError::Safety(stop))
            };
        }
        if let Some((field, value)) = command.first_non_finite() {
            self.inner.write(&Command::stop())?;
            return Err(BackendError::NonFinite { field, value });
        }
        let Some((q, opening)) = self.last else {
            self.inner.write(&Command::stop())?;
            return Err(BackendError::Safety(SafetyStop::NoReading));
        };
        let rates = command.arm_rates_rad_s;
        if rates.iter().any(|r| *r != 0.0) {
            if let Some(stop) = self.violation(&q, opening, &rates) {
                return Err(self.latch(stop));
            }
        }
        self.inner.write(command)
    }
}

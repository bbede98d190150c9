//! `Limiter`: the safety layer that wraps every backend, in simulation and on the chair.

use super::{Backend, BackendError, Command, Observation};
use crate::model::{RobotModel, ARM_DOF};

/// Limits the `Limiter` enforces beyond the URDF's joint limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimiterConfig {
    /// Largest chair speed, forward or back (m/s).
    pub chair_max_v_m_s: f64,
    /// Largest chair turn rate (rad/s).
    pub chair_max_omega_rad_s: f64,
    /// The control period (s); the watchdog trips after `watchdog_periods` of them without a command.
    pub control_period_s: f64,
    /// Number of control periods without a command before everything is zeroed.
    pub watchdog_periods: f64,
}

impl Default for LimiterConfig {
    /// 0.5 m/s and 0.6 rad/s (ESTIMATE: indoor autonomous speeds of a power chair), 20 Hz, 2 periods.
    fn default() -> Self {
        LimiterConfig {
            chair_max_v_m_s: 0.5,
            chair_max_omega_rad_s: 0.6,
            control_period_s: 0.05,
            watchdog_periods: 2.0,
        }
    }
}

/// What the limiter changed in the last command, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimiterReport {
    /// Some value was clamped to a velocity limit.
    pub clamped: bool,
    /// Some joint was stopped at its position limit.
    pub joint_stopped: bool,
    /// The watchdog zeroed everything because no command arrived in time.
    pub watchdog: bool,
}

/// Wraps a backend: rejects non-finite commands (stopping the robot), clamps joint rates to the
/// URDF velocity limits and the chair to its speed limits, stops a joint that would cross its
/// position limit within the next period, and zeroes everything when no command arrives for
/// `watchdog_periods` control periods. Every arm joint is held at rate 0 while any joint's
/// latest reading is NaN or infinite, and before the first reading: where the arm is, is
/// unknown. Every reading limits the last command again from the new angles and writes it if
/// that changed it: the motors keep the last command until the next, which may come late or
/// not at all, so it must not carry a joint past its limit meanwhile.
pub struct Limiter<B: Backend> {
    inner: B,
    config: LimiterConfig,
    last_q: Option<[f64; ARM_DOF]>,
    /// Time of the latest observation (s).
    last_obs_t: Option<f64>,
    /// Observation time at which the latest command arrived (s).
    last_command_t: Option<f64>,
    /// The latest command written to the wrapped backend.
    last_sent: Option<Command>,
    report: LimiterReport,
}

impl<B: Backend> Limiter<B> {
    /// Wraps `inner` with `config`.
    pub fn new(inner: B, config: LimiterConfig) -> Self {
        Limiter {
            inner,
            config,
            last_q: None,
            last_obs_t: None,
            last_command_t: None,
            last_sent: None,
            report: LimiterReport::default(),
        }
    }

    /// The wrapped backend.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// The wrapped backend, unwrapped (after the loop, e.g. to reuse its resources).
    pub fn into_inner(self) -> B {
        self.inner
    }

    /// The wrapped backend, mutably (for scenario setup, never to bypass the limits in the loop).
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    /// The limits it enforces (and the control period it expects commands at).
    pub fn config(&self) -> &LimiterConfig {
        &self.config
    }

    /// What the limiter did to the last command.
    pub fn report(&self) -> LimiterReport {
        self.report
    }

    /// The command after velocity and position limits, given the latest joint angles.
    pub fn limit(&self, command: &Command) -> (Command, LimiterReport) {
        let model = self.inner.model();
        let mut out = *command;
        let mut report = LimiterReport::default();
        for (i, rate) in out.arm_rates_rad_s.iter_mut().enumerate() {
            let limits = &model.arm.joints[i].limits;
            let clamped = rate.clamp(-limits.velocity, limits.velocity);
            report.clamped |= clamped != *rate;
            *rate = clamped;
            if !self.last_q.is_some_and(|q| q.iter().all(|x| x.is_finite())) {
                report.joint_stopped |= *rate != 0.0;
                *rate = 0.0;
                continue;
            }
            if let Some(q) = self.last_q {
                let next = q[i] + *rate * self.config.control_period_s;
                let toward_upper = *rate > 0.0 && next >= limits.upper;
                let toward_lower = *rate < 0.0 && next <= limits.lower;
                if toward_upper || toward_lower {
                    // Stop exactly at the limit rather than overshoot it.
                    let room = if toward_upper {
                        (limits.upper - q[i]).max(0.0)
                    } else {
                        (limits.lower - q[i]).min(0.0)
                    };
                    // (The quotient may round a hair past the rate it replaces.)
                    *rate = (room / self.config.control_period_s)
                        .clamp(-limits.velocity, limits.velocity);
                    report.joint_stopped = true;
                }
            }
        }
        let (v, w) = (out.chair_v_m_s, out.chair_omega_rad_s);
        out.chair_v_m_s = v.clamp(-self.config.chair_max_v_m_s, self.config.chair_max_v_m_s);
        out.chair_omega_rad_s = w.clamp(
            -self.config.chair_max_omega_rad_s,
            self.config.chair_max_omega_rad_s,
        );
        report.clamped |= out.chair_v_m_s != v || out.chair_omega_rad_s != w;
        (out, report)
    }
}

impl<B: Backend> Backend for Limiter<B> {
    fn model(&self) -> &RobotModel {
        self.inner.model()
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        let obs = self.inner.read()?;
        self.last_q = Some(obs.arm_q_rad);
        self.last_obs_t = Some(obs.t_s);
        let silent_for = obs.t_s - *self.last_command_t.get_or_insert(obs.t_s);
        // 1 us of slack absorbs the rounding of a clock summed from fixed steps.
        if silent_for > self.config.watchdog_periods * self.config.control_period_s + 1e-6 {
            self.report = LimiterReport {
                watchdog: true,
                ..LimiterReport::default()
            };
            tracing::warn!(silent_for, "watchdog: no command in time, stopping");
            self.last_sent = Some(Command::stop());
            self.inner.write(&Command::stop())?;
        } else if let Some(last) = self.last_sent {
            // The motors keep the last command until the next: keep it within the limits from
            // where the arm is now, in case no command comes this period.
            let (again, report) = self.limit(&last);
            if again != last {
                self.report = report;
                self.last_sent = Some(again);
                if let Err(e) = self.inner.write(&again) {
                    self.last_sent = Some(Command::stop());
                    // A protective stop of an inner layer is latched there and answers the
                    // next command; anything else is this reading's error.
                    if !matches!(e, BackendError::Safety(_)) {
                        return Err(e);
                    }
                }
            }
        }
        Ok(obs)
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        if let Some((field, value)) = command.first_non_finite() {
            self.report = LimiterReport::default();
            self.last_sent = Some(Command::stop());
            self.inner.write(&Command::stop())?;
            return Err(BackendError::NonFinite { field, value });
        }
        let (limited, report) = self.limit(command);
        self.report = report;
        self.last_command_t = self.last_obs_t;
        let written = self.inner.write(&limited);
        // A refused command (a protective stop, a device fault) left the robot stopped.
        let sent = if written.is_ok() {
            limited
        } else {
            Command::stop()
        };
        self.last_sent = Some(sent);
        written
    }
}

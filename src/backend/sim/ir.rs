//! Simulated infrared sensors: sampling period, noise and the beam cone.
//!
//! A [`SimulatedIr`] is one Sharp sensor seen from the simulator: the simulator casts
//! [`SimulatedIr::beam_directions`] from the sensor frame, and whenever the sensor is
//! [`SimulatedIr::due`] passes the nearest hit to [`SimulatedIr::sample`]. Between readings the
//! output holds its last value, as the LabJack would read it. Everything is deterministic given
//! the random generator the caller passes (a seeded `rand_chacha::ChaCha8Rng`).

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::backend::ir_model::IrSensorModel;

/// Highest output the simulated sensor can give (V): the LabJack's analog input range.
pub const MAX_OUTPUT_V: f64 = 3.3;

/// Rays per ring of the beam cone in [`SimulatedIr::beam_directions`].
const RAYS_PER_RING: usize = 6;

/// One simulated infrared sensor: its model, noise, reading schedule and latest output.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedIr {
    model: IrSensorModel,
    noise_sigma_v: f64,
    next_reading_s: f64,
    last_reading_s: Option<f64>,
    volts: f64,
}

impl SimulatedIr {
    /// A sensor with output noise of standard deviation `noise_sigma_v` (V; a scenario may
    /// override the model's default, see [`IrSensorModel::noise_sigma_v`]) whose first reading
    /// is due at simulated time `first_reading_s` (s). A negative or non-finite sigma is taken
    /// as 0 (no noise); a non-finite first time as 0 s.
    pub fn new(model: IrSensorModel, noise_sigma_v: f64, first_reading_s: f64) -> SimulatedIr {
        let noise_sigma_v = if noise_sigma_v.is_finite() && noise_sigma_v > 0.0 {
            noise_sigma_v
        } else {
            0.0
        };
        let next_reading_s = if first_reading_s.is_finite() {
            first_reading_s
        } else {
            0.0
        };
        let volts = model.volts(None);
        SimulatedIr {
            model,
            noise_sigma_v,
            next_reading_s,
            last_reading_s: None,
            volts,
        }
    }

    /// The sensor's noise-free model.
    pub fn model(&self) -> &IrSensorModel {
        &self.model
    }

    /// Unit ray directions in the sensor frame (beam along +x) to cast for one reading: the
    /// axis, a ring of 6 at the cone's half-angle (`beam_full_angle_rad / 2`) and a ring of 6 at
    /// half of that (offset by 30 deg about the axis): 13 rays. The nearest hit is the reading.
    pub fn beam_directions(&self) -> Vec<Vector3<f64>> {
        let half = 0.5 * self.model.beam_full_angle_rad();
        let half = if half.is_finite() { half } else { 0.0 };
        let step = std::f64::consts::TAU / RAYS_PER_RING as f64;
        let mut rays = Vec::with_capacity(1 + 2 * RAYS_PER_RING);
        rays.push(Vector3::x());
        for (theta, offset) in [(half, 0.0), (0.5 * half, 0.5 * step)] {
            for k in 0..RAYS_PER_RING {
                let phi = offset + step * k as f64;
                rays.push(Vector3::new(
                    theta.cos(),
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                ));
            }
        }
        rays
    }

    /// Whether a new reading is due at simulated time `t_s` (s). False for NaN.
    pub fn due(&self, t_s: f64) -> bool {
        t_s >= self.next_reading_s
    }

    /// Takes a reading at simulated time `t_s` (s) of a surface `nearest_distance_m` (m) along
    /// the beam (`None`: no hit): output = [`IrSensorModel::volts`] + Gaussian noise of the
    /// configured sigma, clamped to [0, [`MAX_OUTPUT_V`]] V. Stores and returns it.
    ///
    /// The next reading is scheduled `period + uniform(-jitter, +jitter)` after this one, never
    /// less than `period / 2` (GP2Y0A21YK datasheet: one reading every 38.3 +/- 9.6 ms). When
    /// called within one period after the due time, the reading is timed at the due time, not
    /// at `t_s`, so a simulator stepping at a fixed rate keeps the sensor's own period; later
    /// (or earlier) calls restart the schedule from `t_s`.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        t_s: f64,
        nearest_distance_m: Option<f64>,
        rng: &mut R,
    ) -> f64 {
        let caught_up =
            t_s >= self.next_reading_s && t_s - self.next_reading_s <= self.model.period_s();
        let reading_s = if caught_up || !t_s.is_finite() {
            self.next_reading_s
        } else {
            t_s
        };
        let noise = Normal::new(0.0, self.noise_sigma_v).map_or(0.0, |n| n.sample(rng));
        let volts = self.model.volts(nearest_distance_m) + noise;
        self.volts = if volts.is_finite() {
            volts.clamp(0.0, MAX_OUTPUT_V)
        } else {
            self.model.volts(None).clamp(0.0, MAX_OUTPUT_V)
        };
        let period = self.model.period_s();
        let jitter = self.model.period_jitter_s();
        let dt = if jitter > 0.0 {
            period + rng.random_range(-jitter..=jitter)
        } else {
            period
        };
        self.last_reading_s = Some(reading_s);
        self.next_reading_s = reading_s + dt.max(0.5 * period);
        self.volts
    }

    /// The latest output (V): what the LabJack reads between readings; before the first
    /// reading the output for nothing in range.
    pub fn volts(&self) -> f64 {
        self.volts
    }

    /// Simulated time (s) of the latest reading, `None` before the first.
    pub fn last_reading_s(&self) -> Option<f64> {
        self.last_reading_s
    }
}

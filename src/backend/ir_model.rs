//! The Sharp infrared range sensor model (volts <-> metres), shared by simulator and hardware.
//!
//! [`IrSensorModel`] holds the typical output curve of a sensor kind (for the WMRA: the Sharp
//! GP2Y0A21YK, curve in `urdf/sensors.toml`, source `shared/reference/wmra-facts.md`). The
//! simulator turns ray-cast distances into volts with [`IrSensorModel::volts`]; the controller
//! and the hardware backend turn LabJack volts into metres with [`IrSensorModel::distance_m`],
//! the single volts -> metres conversion of the crate. The thesis's and the datasheet's simpler
//! conversions and the CARRT obstacle thresholds are kept here for comparison and for the
//! obstacle latch. Distances are along the beam (the sensor link's +x axis), in metres.

use crate::model::IrModelSpec;

/// Output (V) above which the CARRT code reports an obstacle (turns [`ObstacleLatch`] on).
pub const OBSTACLE_ON_V: f64 = 0.75;

/// Output (V) below which the CARRT code reports the obstacle cleared (turns [`ObstacleLatch`]
/// off). Between this and [`OBSTACLE_ON_V`] the latch keeps its state (hysteresis).
pub const OBSTACLE_CLEAR_V: f64 = 0.525;

/// The noise-free model of one kind of infrared range sensor: output volts as a function of the
/// distance (m) along the beam to the nearest reflecting surface, and its inverse.
#[derive(Debug, Clone, PartialEq)]
pub struct IrSensorModel {
    /// (distance m, output V), distances strictly increasing.
    curve: Vec<[f64; 2]>,
    /// Index into `curve` of the highest output (first one if several): start of the far branch.
    peak: usize,
    min_range_m: f64,
    max_range_m: f64,
    period_s: f64,
    period_jitter_s: f64,
    beam_full_angle_rad: f64,
    noise_sigma_v: f64,
}

impl IrSensorModel {
    /// The model of a validated [`IrModelSpec`] (see `SensorSet::parse`). Never panics; an empty
    /// curve (impossible after validation) gives 0 V everywhere and no distances.
    pub fn new(spec: &IrModelSpec) -> IrSensorModel {
        let peak = spec
            .curve_m_v
            .iter()
            .enumerate()
            .fold(None::<(usize, f64)>, |best, (i, p)| match best {
                Some((_, v)) if v >= p[1] => best,
                _ => Some((i, p[1])),
            })
            .map_or(0, |(i, _)| i);
        IrSensorModel {
            curve: spec.curve_m_v.clone(),
            peak,
            min_range_m: spec.min_range_m,
            max_range_m: spec.max_range_m,
            period_s: spec.period_s,
            period_jitter_s: spec.period_jitter_s,
            beam_full_angle_rad: spec.beam_full_angle_rad,
            noise_sigma_v: spec.noise_sigma_v,
        }
    }

    /// Noise-free output (V) for a reflecting surface `distance_m` (m) along the beam, by
    /// piecewise-linear interpolation of the datasheet's typical curve (GP2Y0A21YK datasheet,
    /// "analog output voltage vs distance to reflective object").
    ///
    /// `None` (nothing within reach) or NaN gives the output at the far end of the curve; beyond
    /// the last point the output stays at the last point's volts; below the first point (also
    /// negative distances) at the first point's. The curve's fold-back below its peak (~7 cm for
    /// the GP2Y0A21YK) is reproduced: a very near object reads like a far one.
    pub fn volts(&self, distance_m: Option<f64>) -> f64 {
        let (Some(first), Some(last)) = (self.curve.first(), self.curve.last()) else {
            return 0.0;
        };
        let d = match distance_m {
            Some(d) if !d.is_nan() => d,
            _ => return last[1],
        };
        if d <= first[0] {
            return first[1];
        }
        if d >= last[0] {
            return last[1];
        }
        // First point with a distance above d: 1..len-1 because first[0] < d < last[0].
        let i = self.curve.partition_point(|p| p[0] <= d);
        let ([d0, v0], [d1, v1]) = (self.curve[i - 1], self.curve[i]);
        v0 + (v1 - v0) * (d - d0) / (d1 - d0)
    }

    /// Distance (m) along the beam for an output of `volts` (V): the inverse of [`Self::volts`]
    /// on the monotone far branch of the curve (from the peak out to the last point), by
    /// piecewise-linear interpolation of the same datasheet curve. This is the one volts ->
    /// metres conversion the controller and the hardware backend use.
    ///
    /// `None` when `volts` is not finite or below the output at `max_range_m` (nothing in
    /// range). Volts above the peak give the peak distance. A fold-back reading (an object
    /// nearer than the peak, ~7 cm) is indistinguishable from a far one and maps to the far
    /// distance with the same output.
    pub fn distance_m(&self, volts: f64) -> Option<f64> {
        if !volts.is_finite() || volts < self.volts(Some(self.max_range_m)) {
            return None;
        }
        let far = self.curve.get(self.peak..)?;
        let [peak_d, peak_v] = *far.first()?;
        if volts >= peak_v {
            return Some(peak_d);
        }
        far.windows(2).find_map(|w| {
            let ([d0, v0], [d1, v1]) = (w[0], w[1]);
            if volts <= v0 && volts >= v1 {
                if v0 == v1 {
                    Some(d0)
                } else {
                    Some(d0 + (d1 - d0) * (v0 - volts) / (v0 - v1))
                }
            } else {
                None
            }
        })
    }

    /// Whether `volts` (V) maps through [`Self::distance_m`] to a distance inside the
    /// datasheet's specified range `[min_range_m, max_range_m]`. Volts above the output at
    /// `min_range_m` (including the peak) are out of range.
    pub fn in_range(&self, volts: f64) -> bool {
        self.distance_m(volts)
            .is_some_and(|d| d >= self.min_range_m && d <= self.max_range_m)
    }

    /// Distance of the curve's peak output (m); below it the output folds back.
    pub fn peak_distance_m(&self) -> f64 {
        self.curve.get(self.peak).map_or(0.0, |p| p[0])
    }

    /// Shortest distance the datasheet specifies (m).
    pub fn min_range_m(&self) -> f64 {
        self.min_range_m
    }

    /// Longest distance the datasheet specifies (m).
    pub fn max_range_m(&self) -> f64 {
        self.max_range_m
    }

    /// Mean time between readings (s).
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Half-width of the spread of the time between readings (s): readings come every
    /// `period_s +/- period_jitter_s`.
    pub fn period_jitter_s(&self) -> f64 {
        self.period_jitter_s
    }

    /// Full cone angle of the beam (rad), about the sensor frame's +x axis.
    pub fn beam_full_angle_rad(&self) -> f64 {
        self.beam_full_angle_rad
    }

    /// Default standard deviation of the output noise (V), from the spec.
    pub fn noise_sigma_v(&self) -> f64 {
        self.noise_sigma_v
    }
}

/// The thesis's conversion during the approach phase: Z = 0.5 / V (Pence 2011, section 3;
/// `shared/reference/wmra-facts.md`), distance in metres for an output in volts. `None` for
/// `volts <= 0` or not finite.
pub fn thesis_approach_distance_m(volts: f64) -> Option<f64> {
    (volts.is_finite() && volts > 0.0).then(|| 0.5 / volts)
}

/// The thesis's conversion during the grasp phase: Z = 1 / V (Pence 2011, section 3;
/// `shared/reference/wmra-facts.md`), distance in metres for an output in volts. `None` for
/// `volts <= 0` or not finite.
pub fn thesis_grasp_distance_m(volts: f64) -> Option<f64> {
    (volts.is_finite() && volts > 0.0).then(|| 1.0 / volts)
}

/// The datasheet power fit of the GP2Y0A21YK: d = 27.726 * V^-1.2045 cm, here in metres
/// (0.27726 * V^-1.2045 m) for an output in volts. Meaningful on the far branch only (10-80
/// cm). `None` for `volts <= 0` or not finite.
pub fn datasheet_fit_distance_m(volts: f64) -> Option<f64> {
    (volts.is_finite() && volts > 0.0).then(|| 0.27726 * volts.powf(-1.2045))
}

/// The CARRT code's obstacle detector: turns on when the output rises above [`OBSTACLE_ON_V`]
/// and off when it falls below [`OBSTACLE_CLEAR_V`]; in between it keeps its state. Starts off.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ObstacleLatch {
    on: bool,
}

impl ObstacleLatch {
    /// A latch that reports no obstacle.
    pub fn new() -> ObstacleLatch {
        ObstacleLatch::default()
    }

    /// Feeds one output reading (V) and returns whether an obstacle is reported. A NaN
    /// reading leaves the state unchanged.
    pub fn update(&mut self, volts: f64) -> bool {
        if volts > OBSTACLE_ON_V {
            self.on = true;
        } else if volts < OBSTACLE_CLEAR_V {
            self.on = false;
        }
        self.on
    }

    /// Whether an obstacle is reported now.
    pub fn is_on(&self) -> bool {
        self.on
    }
}

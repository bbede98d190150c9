//! Potential-field obstacle avoidance from the platform IR sensors (thesis 3.3-3.4).
//!
//! The forward half-plane is split into eight zones; each takes the repulsion of the platform
//! sensor whose beam is nearest to it. Fused with the visual attraction by eq. 3.5, the zone with
//! the greatest weight gives the heading.

use super::weights::zone_rotation_weight;

/// Number of zones across the forward half-plane.
pub const ZONES: usize = 8;
/// Half-width of the forward sector the zones cover (rad): +/- 90 deg.
const SECTOR_HALF_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// Parameters of the repulsive field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldParams {
    /// Distance below which an obstacle repels (m).
    pub influence_m: f64,
    /// Gain of the repulsion `k (1/d - 1/d0)` (m).
    pub gain: f64,
    /// Repulsion at or above which a zone counts as blocked.
    pub blocked: f64,
}

impl Default for FieldParams {
    /// Obstacles within 1 m repel; a zone is blocked by an obstacle at 0.2 m. The gain is set
    /// against the attraction of eq. 3.3 (about 2.7 for the goal's zone, 1.4 for its neighbour),
    /// so an obstacle about 0.7 m ahead (the Sharp sensor's range is 0.8 m) turns the chair into
    /// the neighbouring zone: the arm reaches 0.3 m ahead of the platform sensors.
    fn default() -> Self {
        FieldParams {
            influence_m: 1.0,
            gain: 3.0,
            blocked: 3.0 * (1.0 / 0.2 - 1.0),
        }
    }
}

/// One platform sensor's reading: its beam heading in the chair frame and the distance it sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeReading {
    /// Beam heading in base_link, counter-clockwise from +x (rad).
    pub heading_rad: f64,
    /// Measured distance (m); `None` when nothing is in range.
    pub distance_m: Option<f64>,
}

/// Centre heading of zone `i` in base_link (rad), zone 0 rightmost.
pub fn zone_heading(i: usize) -> f64 {
    let width = 2.0 * SECTOR_HALF_RAD / ZONES as f64;
    -SECTOR_HALF_RAD + width * (i as f64 + 0.5)
}

/// Repulsion `k (1/d - 1/d0)` of one reading (0 beyond the influence distance).
pub fn repulsion(distance_m: Option<f64>, p: &FieldParams) -> f64 {
    match distance_m {
        Some(d) if d < p.influence_m => p.gain * (1.0 / d.max(0.01) - 1.0 / p.influence_m),
        _ => 0.0,
    }
}

/// Repulsion of every zone: each zone takes that of the sensor beam nearest its centre, and then
/// the largest of its own and its two neighbours', because the chair (0.64 m wide) is wider
/// than one zone's sector near it: heading along a zone beside an obstacle still hits it.
pub fn zone_repulsions(readings: &[RangeReading], p: &FieldParams) -> [f64; ZONES] {
    let own: [f64; ZONES] = std::array::from_fn(|i| {
        let h = zone_heading(i);
        readings
            .iter()
            .min_by(|a, b| {
                let da = (a.heading_rad - h).abs();
                let db = (b.heading_rad - h).abs();
                da.total_cmp(&db)
            })
            .map_or(0.0, |r| repulsion(r.distance_m, p))
    });
    std::array::from_fn(|i| {
        let lo = i.saturating_sub(1);
        let hi = (i + 1).min(ZONES - 1);
        own[lo..=hi].iter().copied().fold(0.0, f64::max)
    })
}

/// The heading decision of one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steering {
    /// Head into this direction (rad in base_link); `clearance` scales the forward speed (0..1).
    Heading {
        /// Chosen heading (rad).
        heading_rad: f64,
        /// 1 with nothing near ahead, falling to 0 as the chosen zone's repulsion reaches `blocked`.
        clearance: f64,
    },
    /// Every zone is blocked: stop and ask the operator to teleoperate.
    Blocked,
}

/// Thesis 3.4: fuses the visual attraction toward `goal_heading_rad` (the goal's bearing in
/// base_link) with the zones' repulsion through eq. 3.5 and picks the zone with the greatest
/// weight. `px_per_rad` converts a heading error to an image error and `e_x_max_px` is half the
/// image width; a zone's image error is floored at half a zone, so the goal's own zone does not
/// win by an infinite attraction. Inside the goal's own zone the goal heading itself is kept.
pub fn steer(
    goal_heading_rad: f64,
    repulsions: &[f64; ZONES],
    px_per_rad: f64,
    e_x_max_px: f64,
    lambda: f64,
    p: &FieldParams,
) -> Steering {
    let half_zone_px = SECTOR_HALF_RAD / ZONES as f64 * px_per_rad;
    let weight = |i: usize| {
        let e = ((zone_heading(i) - goal_heading_rad).abs() * px_per_rad).max(half_zone_px);
        zone_rotation_weight(e_x_max_px, e, lambda, repulsions[i])
    };
    let Some(best) = (0..ZONES)
        .filter(|i| repulsions[*i] < p.blocked)
        .max_by(|a, b| weight(*a).total_cmp(&weight(*b)))
    else {
        return Steering::Blocked;
    };
    let goal_zone = (0..ZONES).min_by(|a, b| {
        (zone_heading(*a) - goal_heading_rad)
            .abs()
            .total_cmp(&(zone_heading(*b) - goal_heading_rad).abs())
    });
    let heading_rad = if Some(best) == goal_zone {
        goal_heading_rad
    } else {
        zone_heading(best)
    };
    Steering::Heading {
        heading_rad,
        clearance: (1.0 - repulsions[best] / p.blocked).clamp(0.0, 1.0),
    }
}

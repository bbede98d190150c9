//! Potential-field obstacle avoidance from the platform IR sensors (thesis 3.3-3.4).
//!
//! The forward half-plane is split into eight zones. A zone's repulsion comes from the
//! obstacle points the platform sensors have mapped (see `obstacle_map`): how far the chair
//! could drive along the zone's heading, turned onto it, before its footprint reaches one.
//! Fused with the visual attraction by eq. 3.5, the zone with the greatest weight gives the
//! heading; once the chair has turned aside it keeps to that side of the goal until the way to
//! the goal is clear (it commits instead of dithering between two gaps).

use super::weights::zone_rotation_weight;

/// Number of zones across the forward half-plane.
pub const ZONES: usize = 8;
/// Half-width of the forward sector the zones cover (rad): +/- 90 deg.
const SECTOR_HALF_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// A zone more than this from the goal's bearing is never chosen (rad, 80 deg): it would take
/// the chair away from the goal, and the arm could not keep the camera on it.
const MAX_DEVIATION_RAD: f64 = 1.4;

/// The chair's outline in base_link (m): what must stay clear of obstacles at the platform
/// sensors' height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Foremost point (m, +x): the footrest and the front IR sensors.
    pub front_m: f64,
    /// Rearmost point (m, -x, given positive).
    pub rear_m: f64,
    /// Leftmost point (m, +y): the arm's shoulder sticks out beyond the chassis.
    pub left_m: f64,
    /// Rightmost point (m, -y, given positive): the right drive wheel.
    pub right_m: f64,
}

impl Default for Footprint {
    /// From `urdf/wmra.urdf`: footrest and IR sensors at x = 0.645 m, chassis to -0.45 m, drive
    /// wheels at y = +/-0.28 m with their tyres, the arm's shoulder (links 1-3) out to y = 0.37 m.
    fn default() -> Self {
        Footprint {
            front_m: 0.65,
            rear_m: 0.45,
            left_m: 0.37,
            right_m: 0.32,
        }
    }
}

/// Parameters of the repulsive field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldParams {
    /// Free distance below which an obstacle repels (m).
    pub influence_m: f64,
    /// Gain of the repulsion `k (1/d - 1/d0)` (m).
    pub gain: f64,
    /// Free distance at or below which a zone counts as blocked (m).
    pub stop_m: f64,
    /// Clearance kept beside the footprint (m).
    pub margin_m: f64,
    /// The chair's outline.
    pub footprint: Footprint,
}

impl Default for FieldParams {
    /// Obstacles within 0.6 m of the chair's front along a heading repel it; a heading with
    /// less than 0.1 m free is blocked. The gain is set against the attraction of eq. 3.3 (about
    /// 2.7 for the goal's zone, 0.9 two zones away), so an obstacle 0.4 m ahead turns the chair
    /// two zones aside, while one farther along a heading does not tip the choice between two
    /// open zones (which would keep the chair turning). 6 cm of clearance beside the footprint
    /// covers odometry drift and the sensor's noise.
    fn default() -> Self {
        FieldParams {
            influence_m: 0.6,
            gain: 3.0,
            stop_m: 0.1,
            margin_m: 0.06,
            footprint: Footprint::default(),
        }
    }
}

impl FieldParams {
    /// The repulsion at or above which a zone is blocked.
    pub fn blocked(&self) -> f64 {
        repulsion(Some(self.stop_m), self)
    }
}

/// Centre heading of zone `i` in base_link (rad), zone 0 rightmost.
pub fn zone_heading(i: usize) -> f64 {
    let width = 2.0 * SECTOR_HALF_RAD / ZONES as f64;
    -SECTOR_HALF_RAD + width * (i as f64 + 0.5)
}

/// The zone that contains `heading_rad` (base_link), clamped to the outermost zones.
pub fn zone_of(heading_rad: f64) -> usize {
    let width = 2.0 * SECTOR_HALF_RAD / ZONES as f64;
    let i = ((heading_rad + SECTOR_HALF_RAD) / width).floor();
    i.clamp(0.0, (ZONES - 1) as f64) as usize
}

/// Repulsion `k (1/d - 1/d0)` of a free distance (0 beyond the influence distance, or with
/// nothing in the way).
pub fn repulsion(free_m: Option<f64>, p: &FieldParams) -> f64 {
    match free_m {
        Some(d) if d < p.influence_m => p.gain * (1.0 / d.max(0.01) - 1.0 / p.influence_m),
        _ => 0.0,
    }
}

/// How far the chair's front could advance along `heading_rad` (base_link) after turning in
/// place onto it before `obstacles_m` (points in base_link, m) enter its footprint grown by the
/// margin: `None` when nothing lies in that corridor, 0 when a point is already inside the
/// turned footprint (turning would hit it).
pub fn free_distance(obstacles_m: &[[f64; 2]], heading_rad: f64, p: &FieldParams) -> Option<f64> {
    let f = &p.footprint;
    let (s, c) = heading_rad.sin_cos();
    obstacles_m
        .iter()
        .filter_map(|q| {
            let along = c * q[0] + s * q[1];
            let lateral = -s * q[0] + c * q[1];
            let beside = lateral <= f.left_m + p.margin_m && lateral >= -f.right_m - p.margin_m;
            (beside && along >= -f.rear_m).then(|| (along - f.front_m).max(0.0))
        })
        .reduce(f64::min)
}

/// Which side of the goal the chair passes an obstacle on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Headings to the left of (greater than) the goal's.
    Left,
    /// Headings to the right of (less than) the goal's.
    Right,
}

/// The field of one control cycle: the heading each zone stands for and its repulsion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneField {
    /// The heading of each zone (rad, base_link): its centre, or the goal's own heading for
    /// the zone the goal lies in.
    pub heading_rad: [f64; ZONES],
    /// Free distance along each heading (m); `None` with nothing in the way.
    pub free_m: [Option<f64>; ZONES],
    /// Repulsion of each zone.
    pub repulsion: [f64; ZONES],
    /// The zone the goal lies in.
    pub goal_zone: usize,
}

/// The zones' headings and repulsions for a goal at `goal_heading_rad` and the mapped
/// `obstacles_m` (base_link, m).
pub fn zone_field(obstacles_m: &[[f64; 2]], goal_heading_rad: f64, p: &FieldParams) -> ZoneField {
    let goal_zone = zone_of(goal_heading_rad);
    let heading_rad: [f64; ZONES] = std::array::from_fn(|i| {
        if i == goal_zone {
            goal_heading_rad
        } else {
            zone_heading(i)
        }
    });
    let free_m = heading_rad.map(|h| free_distance(obstacles_m, h, p));
    ZoneField {
        heading_rad,
        free_m,
        repulsion: free_m.map(|d| repulsion(d, p)),
        goal_zone,
    }
}

/// The heading decision of one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steering {
    /// Head into this direction (rad in base_link); `clearance` scales the forward speed (0..1).
    Heading {
        /// Chosen heading (rad).
        heading_rad: f64,
        /// 1 with the chosen heading free for the influence distance, falling to 0 at `stop_m`.
        clearance: f64,
        /// The side of the goal being kept to while avoiding; `None` when heading for the goal.
        side: Option<Side>,
    },
    /// Every zone is blocked: stop and ask the operator to teleoperate.
    Blocked,
}

/// The share (0..1) of the forward speed a free distance allows: 1 beyond the influence
/// distance, falling linearly to 0 at the stop distance.
pub fn clearance(free_m: Option<f64>, p: &FieldParams) -> f64 {
    free_m.map_or(1.0, |d| {
        ((d - p.stop_m) / (p.influence_m - p.stop_m)).clamp(0.0, 1.0)
    })
}

/// Thesis 3.4: fuses the visual attraction toward the goal with the zones' repulsion through
/// eq. 3.5 and picks the zone with the greatest weight among those not blocked and within 80 deg
/// of the goal's bearing. `px_per_rad`
/// converts a heading error to an image error and `e_x_max_px` is half the image width; a
/// zone's image error is floored at half a zone, so the goal's own zone does not win by an
/// infinite attraction. With `commit` set (the side taken in earlier cycles) only the goal's
/// zone and the zones on that side are candidates while any of them is free; the commitment
/// ends when the goal's own zone is chosen. Without a commitment, when the goal's zone is not
/// the best, the side is the one with the smaller detour around `obstacles_m` (base_link, m;
/// see `detour`).
pub fn steer(
    field: &ZoneField,
    obstacles_m: &[[f64; 2]],
    px_per_rad: f64,
    e_x_max_px: f64,
    lambda: f64,
    commit: Option<Side>,
    p: &FieldParams,
) -> Steering {
    let goal_heading = field.heading_rad[field.goal_zone];
    let half_zone_px = SECTOR_HALF_RAD / ZONES as f64 * px_per_rad;
    let weight = |i: usize| {
        let e = ((field.heading_rad[i] - goal_heading).abs() * px_per_rad).max(half_zone_px);
        zone_rotation_weight(e_x_max_px, e, lambda, field.repulsion[i])
    };
    let side_of = |i: usize| match i.cmp(&field.goal_zone) {
        std::cmp::Ordering::Less => Some(Side::Right),
        std::cmp::Ordering::Greater => Some(Side::Left),
        std::cmp::Ordering::Equal => None,
    };
    let blocked = p.blocked();
    let free = |i: &usize| {
        field.repulsion[*i] < blocked
            && (field.heading_rad[*i] - goal_heading).abs() <= MAX_DEVIATION_RAD
    };
    let best_of = |allowed: &dyn Fn(usize) -> bool| {
        (0..ZONES)
            .filter(free)
            .filter(|i| allowed(*i))
            .max_by(|a, b| weight(*a).total_cmp(&weight(*b)))
    };
    // Not yet committed, and the goal's own zone not the best: take the side with the smaller
    // detour. The zones on the two sides are often within a hair of each other (the goal
    // a few mrad either side of a zone's edge), and a coin flip sent the chair the long way
    // round a box in 2 of 3 obstacle trials.
    let best_any = best_of(&|_| true);
    let side = commit.or_else(|| {
        (best_any? != field.goal_zone)
            .then(|| shorter_detour(obstacles_m, goal_heading, p))
            .flatten()
    });
    let committed = side.and_then(|side| best_of(&|i| side_of(i) != Some(opposite(side))));
    let Some(best) = committed.or(best_any) else {
        // Beside an obstacle any turn in place can sweep a corner of the chair into it while
        // the way straight on is open: then drive straight on (the chair was halted beside the
        // obstacle scene's box, its left side 12 cm from it, every zone blocked).
        let ahead = free_distance(obstacles_m, 0.0, p);
        if repulsion(ahead, p) < blocked && goal_heading.abs() <= MAX_DEVIATION_RAD {
            return Steering::Heading {
                heading_rad: 0.0,
                clearance: clearance(ahead, p),
                side: commit,
            };
        }
        return Steering::Blocked;
    };
    Steering::Heading {
        heading_rad: field.heading_rad[best],
        clearance: clearance(field.free_m[best], p),
        side: side_of(best),
    }
}

/// Step of the search for a detour (rad, 1 deg).
const DETOUR_STEP_RAD: f64 = std::f64::consts::PI / 180.0;

/// How far the chair must turn from `goal_heading_rad` (base_link) toward `side` for the
/// mapped `obstacles_m` (base_link, m) to stop repelling it (their free distance beyond the
/// influence distance), searched in 1 deg steps up to 80 deg: `None` if no heading on that side
/// is clear.
pub fn detour(
    obstacles_m: &[[f64; 2]],
    goal_heading_rad: f64,
    side: Side,
    p: &FieldParams,
) -> Option<f64> {
    let sign = match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    };
    let steps = (MAX_DEVIATION_RAD / DETOUR_STEP_RAD).floor() as usize;
    (0..=steps).map(|k| k as f64 * DETOUR_STEP_RAD).find(|d| {
        repulsion(
            free_distance(obstacles_m, goal_heading_rad + sign * d, p),
            p,
        ) == 0.0
    })
}

/// The side with the smaller detour (Right on a tie); `None` if neither side is clear.
fn shorter_detour(
    obstacles_m: &[[f64; 2]],
    goal_heading_rad: f64,
    p: &FieldParams,
) -> Option<Side> {
    let left = detour(obstacles_m, goal_heading_rad, Side::Left, p);
    let right = detour(obstacles_m, goal_heading_rad, Side::Right, p);
    match (left, right) {
        (Some(l), Some(r)) if l < r => Some(Side::Left),
        (Some(_), None) => Some(Side::Left),
        (_, Some(_)) => Some(Side::Right),
        (None, None) => None,
    }
}

/// The other side.
fn opposite(side: Side) -> Side {
    match side {
        Side::Left => Side::Right,
        Side::Right => Side::Left,
    }
}

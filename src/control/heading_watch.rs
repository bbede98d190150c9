//! The goal's heading in the odometry frame, watched through the approach (generalized method;
//! not in the thesis). The goal stands still, so its bearing from the chair plus the chair's
//! odometry heading stays constant as the chair drives, up to the parallax of the chair's travel
//! past it. When that sum drifts further than the parallax explains, the odometry and the
//! camera disagree: either the drive wheels slip (the odometry counts wheel turns, so on a
//! slippery floor it turns a chair that does not turn, and the approach line and the mapped
//! obstacles, kept in its frame, go wrong with it; the chair has no second motion sensor) or
//! the track has left the goal. Either way the approach must not go on.
//!
//! Measured on the approaches of generated scenes, the sum stays within 0.05 rad over seconds
//! while the track holds the goal; with the track jumping onto something else it moved 0.4-0.5
//! rad in 2 s (seeds 12 and 40 of 1-40), and on a slippery start (a tenth of a percent of the
//! tyres' grip) 0.4-0.56 rad in 2 s: the approach, steering by the odometry, had driven the
//! arm into a shelf board.

use std::collections::VecDeque;

use crate::control::odometry::Pose2;

/// The comparison spans this much of the approach (s).
const WINDOW_S: f64 = 2.0;
/// The odometry and the camera disagree when the goal's heading in the odometry frame drifted
/// more than this (rad) ...
const MAX_DRIFT_RAD: f64 = 0.25;
/// ... plus this many times the drift the odometry's own travel past the goal explains
/// (its parallax, `travel * |sin bearing| / distance`, summed over the window).
const PARALLAX_FACTOR: f64 = 1.0;
/// The parallax takes the distance as at least this (m): the goal's apparent-size estimate
/// of a near goal can read short.
const MIN_DISTANCE_M: f64 = 0.3;

/// One approach cycle's odometry and goal.
#[derive(Debug, Clone, Copy)]
struct Sample {
    t_s: f64,
    pose: Pose2,
    /// The goal's bearing from the chair (rad, chair frame, counter-clockwise).
    bearing_rad: f64,
    distance_m: f64,
}

/// A drift the watch found: over `window_s` the goal's heading in the odometry frame drifted
/// `drift_rad`, where the chair's travel explains `parallax_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingDrift {
    /// The window (s).
    pub window_s: f64,
    /// How far the goal's heading in the odometry frame moved (rad).
    pub drift_rad: f64,
    /// How far the odometry's travel past the goal could move it (rad).
    pub parallax_rad: f64,
}

/// The approach's recent odometry and goal bearings.
#[derive(Debug, Clone, Default)]
pub struct HeadingWatch {
    samples: VecDeque<Sample>,
}

/// `a - b` wrapped into (-pi, pi].
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = a - b;
    d.sin().atan2(d.cos())
}

impl HeadingWatch {
    /// Forgets everything (a new selection, or the arm finishing the approach alone).
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// One approach cycle at `t_s` (s): the odometry `pose`, the goal's `bearing_rad` from the
    /// chair (chair frame) and its `distance_m` estimate. `Some` once they disagree.
    pub fn update(
        &mut self,
        t_s: f64,
        pose: Pose2,
        bearing_rad: f64,
        distance_m: f64,
    ) -> Option<HeadingDrift> {
        if !(bearing_rad.is_finite() && distance_m.is_finite()) {
            return None;
        }
        self.samples.push_back(Sample {
            t_s,
            pose,
            bearing_rad,
            distance_m,
        });
        while self.samples.get(1).is_some_and(|s| t_s - s.t_s >= WINDOW_S) {
            self.samples.pop_front();
        }
        let first = *self.samples.front()?;
        let last = *self.samples.back()?;
        let window_s = last.t_s - first.t_s;
        if window_s < WINDOW_S - 1e-9 {
            return None;
        }
        let drift_rad = angle_diff(
            last.pose.yaw_rad + last.bearing_rad,
            first.pose.yaw_rad + first.bearing_rad,
        )
        .abs();
        let parallax_rad: f64 = self
            .samples
            .iter()
            .zip(self.samples.iter().skip(1))
            .map(|(a, b)| {
                let travel = (b.pose.x_m - a.pose.x_m).hypot(b.pose.y_m - a.pose.y_m);
                travel * b.bearing_rad.sin().abs() / b.distance_m.max(MIN_DISTANCE_M)
            })
            .sum();
        (drift_rad > MAX_DRIFT_RAD + PARALLAX_FACTOR * parallax_rad).then_some(HeadingDrift {
            window_s,
            drift_rad,
            parallax_rad,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cycles 0.05 s apart for 4 s: the odometry drives at 0.3 m/s turning at `odometry_turn`
    /// (rad/s) toward a goal 2 m ahead and `offset_m` to the left, while the chair really
    /// drives straight: the bearings are those of the real motion.
    fn drive(odometry_turn: f64, offset_m: f64) -> Option<HeadingDrift> {
        let mut watch = HeadingWatch::default();
        let mut found = None;
        for i in 0..=80 {
            let t = f64::from(i) * 0.05;
            let x = 0.3 * t;
            let odometry = Pose2 {
                x_m: x,
                y_m: 0.0,
                yaw_rad: odometry_turn * t,
            };
            let (dx, dy) = (2.5 - x, offset_m);
            found = found.or(watch.update(t, odometry, dy.atan2(dx), dx.hypot(dy)));
        }
        found
    }

    #[test]
    fn driving_past_a_goal_off_to_the_side_is_parallax_not_a_drift() {
        assert_eq!(drive(0.0, 0.0), None);
        assert_eq!(drive(0.0, 0.6), None);
    }

    #[test]
    fn odometry_turning_while_the_goal_stays_put_is_a_drift() {
        let slip = drive(0.25, 0.0).expect("a drift");
        assert!(slip.drift_rad > MAX_DRIFT_RAD, "{slip:?}");
        assert!((slip.window_s - WINDOW_S).abs() < 1e-6, "{slip:?}");
    }

    #[test]
    fn a_slow_odometry_turn_within_the_allowance_is_not_a_drift() {
        assert_eq!(drive(0.1, 0.0), None);
    }
}

//! What a live view (the operator console, the recording's `/controller`) may read of the
//! task machine: the tracker's latest ellipse, the latest SIFT matches, the distance estimate
//! and its cues, and the potential field's zones. Read-only: nothing here changes what the
//! controller does.

use super::TaskMachine;
use crate::control::potential_field::{Steering, ZoneField};
use crate::vision::{MatchedPair, Track};

/// The distance cues of one tracked approach frame, as the estimate was updated with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceCues {
    /// The observation's time (s, backend clock).
    pub t_s: f64,
    /// The gripper IR sensor's output (V).
    pub ir_volts: f64,
    /// That output through the sensor's model (m, along the beam), `None` beyond its range.
    pub ir_m: Option<f64>,
    /// The distance from the goal's apparent size (m, camera to goal face), `None` when the
    /// tracked ellipse gave none.
    pub visual_m: Option<f64>,
}

/// The potential field of one approach cycle (thesis 3.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldState {
    /// The observation's time (s, backend clock).
    pub t_s: f64,
    /// The goal's bearing from the chair (rad, base_link).
    pub goal_heading_rad: f64,
    /// The zones' headings, free distances and repulsions.
    pub field: ZoneField,
    /// The heading it chose, or `Blocked`.
    pub steering: Steering,
}

impl TaskMachine {
    /// The CamShift track of the latest tracked frame and that frame's capture time (s,
    /// backend clock), while a tracker is selected (approach, region grasp); `None` before a
    /// selection and before the first tracked frame.
    pub fn latest_track(&self) -> Option<(f64, &Track)> {
        self.tracker.as_ref()?.last_track()
    }

    /// The matched pairs `(goal image px, frame px)` of the latest grasp-phase SIFT frame and
    /// its capture time (s, backend clock); empty pairs when it matched too few.
    pub fn latest_matches(&self) -> Option<(f64, &[MatchedPair])> {
        self.sift_matches
            .as_ref()
            .map(|(t, pairs)| (*t, pairs.as_slice()))
    }

    /// The controller's distance estimate to the goal (m, camera to goal face), once a cue has
    /// arrived since the selection.
    pub fn distance_estimate_m(&self) -> Option<f64> {
        self.distance.estimate_m()
    }

    /// The distance cues of the latest tracked approach frame.
    pub fn latest_cues(&self) -> Option<&DistanceCues> {
        self.cues.as_ref()
    }

    /// The potential field of the latest approach cycle.
    pub fn latest_field(&self) -> Option<&FieldState> {
        self.field_state.as_ref()
    }
}

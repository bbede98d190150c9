//! What a live view (the operator console, the recording's `/controller`) may read of the
//! task machine: the tracker's latest ellipse, the latest SIFT matches, the distance estimate
//! and its cues, and the potential field's zones. Read-only: nothing here changes what the
//! controller does.

use super::approach_state::{DistanceCues, FieldState};
use super::TaskMachine;
use crate::vision::{MatchedPair, Track};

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

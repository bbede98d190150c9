//! What a live view (the operator console) may read of the task machine: the tracker's latest
//! ellipse, the latest SIFT matches and the distance estimate. Read-only: nothing here changes
//! what the controller does.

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
}

//! What a trial drives and judges: a [`Plant`] (the robot behind the `Limiter`) with the
//! simulated world beside it, whose ground truth the scripted operator, the trajectory and the
//! judge read (the controller never sees it).

use crate::backend::sim::SimWorld;
use crate::backend::CameraFrame;
use crate::control::session::Plant;

/// A plant with a simulated world behind it: the simulator itself, or the emulators behind
/// the hardware backend.
pub trait TrialPlant: Plant {
    /// Reads the simulated world.
    fn with_world<R>(&self, f: impl FnOnce(&SimWorld) -> R) -> R;
    /// The newest camera frame due up to the robot's latest observation that it skipped because
    /// the commands wanted none, when stamped at or after `since_t_s` (s), rendered now for the
    /// report. `None` from a robot that delivers every frame (the hardware streams).
    fn skipped_frame(&mut self, since_t_s: f64) -> Option<CameraFrame> {
        let _ = since_t_s;
        None
    }
}

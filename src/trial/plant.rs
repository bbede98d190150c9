//! What a trial drives and judges: a [`Plant`] (the robot behind the `Limiter`) with the
//! simulated world beside it, whose ground truth the scripted operator, the trajectory and the
//! judge read (the controller never sees it).

use crate::backend::sim::SimWorld;
use crate::backend::CameraFrame;
use crate::control::session::{Cycle, Observer, Plant};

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

    /// The task is in `phase` (its name) after the cycle observed at `t_s` (s): the fault
    /// injector starts the faults scheduled from its first entry. Nothing by default.
    fn phase_entered(&mut self, phase: &str, t_s: f64) {
        let _ = (phase, t_s);
    }
}

/// The observer that tells the plant the task's phase after every cycle (for the faults
/// scheduled from a phase).
pub struct PhaseClock;

impl<P: TrialPlant> Observer<P> for PhaseClock {
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        plant.phase_entered(cycle.task.phase().name(), cycle.obs.t_s);
    }
}

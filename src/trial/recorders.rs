//! A trial's observers of the control loop: the camera frame at each phase change (and the
//! last one), and the ground-truth trajectory, one row a control cycle.

use super::plant::TrialPlant;
use super::report::TrajectoryRow;
use crate::backend::{CameraFrame, Observation};
use crate::control::session::{Cycle, Observer, Step};
use crate::control::task::{Phase, TaskMachine};
use crate::model::RobotModel;

/// The frames of a trial's report: those it starts with (the enrolled goal image), then the
/// camera frame of each phase change of the task's own (not the selections), named
/// `NN_<phase>`, then the last frame, `NN_final`.
#[derive(Debug)]
pub struct PhaseFrames {
    /// The frames so far, named.
    pub frames: Vec<(String, CameraFrame)>,
    /// The newest camera frame observed.
    last_frame: Option<CameraFrame>,
    /// Phase changes already looked at.
    seen: usize,
}

impl PhaseFrames {
    /// Starting with `frames`.
    pub fn new(frames: Vec<(String, CameraFrame)>) -> PhaseFrames {
        PhaseFrames {
            frames,
            last_frame: None,
            seen: 0,
        }
    }

    /// Adds the newest frame up to the last observation (one the camera skipped is newer
    /// than all it delivered) and returns the frames.
    pub fn finish(mut self, plant: &mut impl TrialPlant) -> Vec<(String, CameraFrame)> {
        let since = self.last_frame.as_ref().map_or(0.0, |f| f.t_s);
        if let Some(f) = plant.skipped_frame(since).or(self.last_frame) {
            let n = self.frames.len();
            self.frames.push((format!("{n:02}_final"), f));
        }
        self.frames
    }
}

impl<P: TrialPlant> Observer<P> for PhaseFrames {
    fn observation(&mut self, obs: &Observation, _task: &TaskMachine, _plant: &mut P) {
        if let Some(f) = &obs.camera {
            self.last_frame = Some(f.clone());
        }
    }

    fn command(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        let changes = cycle.task.log().len();
        if *cycle.step == Step::Updated && changes != self.seen {
            // The frame of this tick, rendered now if the camera skipped it.
            let t = cycle.obs.t_s;
            let frame = cycle.obs.camera.clone().or_else(|| plant.skipped_frame(t));
            if let Some(frame) = frame {
                let n = self.frames.len();
                let name = format!("{n:02}_{}", cycle.task.phase().name());
                self.frames.push((name, frame));
            }
        }
        self.seen = changes;
    }
}

/// The ground-truth path: where the chair, the tool and the goal object really were after
/// each cycle's write.
#[derive(Debug)]
pub struct Trajectory<'m> {
    model: &'m RobotModel,
    goal_id: String,
    /// The rows so far.
    pub rows: Vec<TrajectoryRow>,
}

impl<'m> Trajectory<'m> {
    /// Records the path of `model`'s robot and of the object `goal_id`.
    pub fn new(model: &'m RobotModel, goal_id: &str) -> Trajectory<'m> {
        Trajectory {
            model,
            goal_id: goal_id.to_string(),
            rows: Vec::new(),
        }
    }
}

impl<P: TrialPlant> Observer<P> for Trajectory<'_> {
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        let row = plant.with_world(|world| TrajectoryRow {
            t_s: cycle.obs.t_s,
            chair: world.chair_pose(),
            tool_m: world
                .frame_pose(self.model, "tool")
                .map_or([f64::NAN; 3], |p| p.translation.vector.into()),
            goal_m: world
                .object_pose(&self.goal_id)
                .map_or([f64::NAN; 3], |p| p.translation.vector.into()),
        });
        self.rows.push(row);
    }
}

/// An observer made of a closure called after every write with the plant, the task's phase and
/// the cycle's time (for tests that inject faults at a given phase).
pub struct AfterWrite<F>(pub F);

impl<P, F: FnMut(&mut P, &Phase, f64)> Observer<P> for AfterWrite<F> {
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        (self.0)(plant, cycle.task.phase(), cycle.obs.t_s);
    }
}

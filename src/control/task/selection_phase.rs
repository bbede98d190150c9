//! Awaiting the operator's selection (at the start and after a halt): the prompt, the halt on
//! a device fault, and the selection that starts the approach.

use super::machine::TaskMachine;
use super::phase::{HaltReason, Phase};
use crate::backend::CameraFrame;
use crate::control::method::Method;
use crate::control::operator::Prompt;
use crate::vision::excluded::ExcludedRegions;
use crate::vision::{CamShiftTracker, ColourModel};

/// Half-size of the CamShift selection window (px, at the frame's resolution): 11 x 11 px at
/// 320 x 240 (the thesis's Appendix A selects 5 x 5). The hue histogram must come from the goal
/// alone: with a 25 x 25 window, a goal 2.3 m away (8 px wide) shared it with the wooden table
/// under it, and CamShift grew onto the table (its ellipse 100 x 250 px, the apparent-size
/// cue 0.23 m, the grasp begun at once) in 3 of 8 trials of the obstacle scene.
const SELECT_HALF_PX: u32 = 5;

impl TaskMachine {
    /// What to ask the operator while a selection is awaited: select the goal, or select it
    /// again after a halt, with the halt's named cause.
    pub fn prompt(&self) -> Prompt {
        match &self.phase {
            Phase::Halted(h) => Prompt::Reselect {
                reason: format!("{h:?}"),
            },
            _ => Prompt::SelectGoal,
        }
    }

    /// True while the operator's selection is awaited.
    pub fn wants_selection(&self) -> bool {
        matches!(self.phase, Phase::AwaitSelection | Phase::Halted(_))
    }

    /// A backend fault at `t_s` (the backend has already stopped the robot): halt with the
    /// named cause, so the operator is asked again once the devices are reconnected.
    pub fn fault(&mut self, t_s: f64, cause: String) {
        self.enter(t_s, Phase::Halted(HaltReason::DeviceFault(cause)));
    }

    /// The operator clicked `(u, v)` in `frame`: start tracking and approach.
    pub fn select(&mut self, frame: &CameraFrame, click: (f64, f64)) -> Result<(), String> {
        let colour = match self.config.method {
            Method::Thesis => ColourModel::Hue,
            Method::Generalized => ColourModel::HueSaturationBackground,
        };
        let excluded = match self.config.method {
            Method::Generalized => self.self_regions.clone(),
            Method::Thesis => ExcludedRegions::default(),
        };
        let tracker = CamShiftTracker::select_excluding(
            frame,
            click.0,
            click.1,
            SELECT_HALF_PX,
            colour,
            excluded,
        )
        .map_err(|e| e.to_string())?;
        self.cues_apart_since = None;
        self.tracker = Some(tracker);
        self.centroid_px = Some([click.0, click.1]);
        self.distance.reset();
        self.initial_distance_m = None;
        self.hold_chair = false;
        self.heading.clear();
        self.ibvs.reset();
        if let Some(shapes) = self.keep_clear.as_mut() {
            shapes.set_held(None);
        }
        self.enter(frame.t_s, Phase::Approach);
        Ok(())
    }
}

//! The task machine of the autonomous "go to and pick up" task (thesis 3.5 and 4.3):
//! `AwaitSelection -> Approach -> Grasp -> Close -> Lift -> Deliver -> Done`, with `Halted`
//! stopping the robot and asking the operator to select the goal again.
//!
//! One file per phase (`selection_phase`, `approach_phase`, `grasp_phase` with its
//! `region_grasp` fallback, `close_phase`, `lift_phase`, `deliver_phase`), the machine that
//! sequences them in `machine`.

mod approach_phase;
mod approach_state;
mod arm_motion;
mod close_phase;
mod config;
mod deliver_phase;
mod grasp_phase;
mod lift_phase;
mod machine;
mod phase;
mod region_grasp;
mod selection_phase;
mod sift_cadence;
mod view;

pub use approach_state::{DistanceCues, FieldState};
pub use config::TaskConfig;
pub use machine::TaskMachine;
pub use phase::{HaltReason, Phase, Transition};

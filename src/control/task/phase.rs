//! The task's phases, the reasons it halts and its log of phase changes.

use crate::control::heading_watch::HeadingDrift;

/// Why the task halted.
#[derive(Debug, Clone, PartialEq)]
pub enum HaltReason {
    /// CamShift lost the goal (window collapsed, no mass, bad frame).
    TargetLost(String),
    /// The centroid jumped more than 20 px between frames (the thesis's errant-centroid check).
    ErrantCentroid(f64),
    /// SIFT found too few features for too long in the grasp phase.
    NoFeatures,
    /// Every potential-field zone is blocked: teleoperate, then re-select.
    Blocked,
    /// The paddles closed on nothing.
    MissedGrasp,
    /// The goal's heading in the odometry frame drifted more than the chair's travel past it
    /// explains: the drive wheels slipped or the track left the goal (generalized method; see
    /// `control::heading_watch`).
    HeadingDrift(HeadingDrift),
    /// A device failed or the control loop missed its deadline; the backend stopped the robot.
    DeviceFault(String),
}

/// The task's phase.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Waiting for the operator to click the goal.
    AwaitSelection,
    /// Driving toward the goal on the tracked centroid (chapter 3).
    Approach,
    /// IBVS with SIFT features (chapter 4).
    Grasp,
    /// Closing the paddles.
    Close,
    /// Lifting the object off its support.
    Lift,
    /// Moving to the pre-programmed delivery pose.
    Deliver,
    /// Finished: the object is at the delivery pose.
    Done,
    /// Stopped; the operator must select again.
    Halted(HaltReason),
}

impl Phase {
    /// A short name for logs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::AwaitSelection => "await_selection",
            Phase::Approach => "approach",
            Phase::Grasp => "grasp",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Deliver => "deliver",
            Phase::Done => "done",
            Phase::Halted(_) => "halted",
        }
    }
}

/// A phase change, with its time.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Time (s, backend clock).
    pub t_s: f64,
    /// The new phase.
    pub to: Phase,
}

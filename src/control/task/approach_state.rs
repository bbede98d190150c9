//! What the approach computed in its latest cycle that the views read (the recording's
//! `/controller`, through [`TaskMachine::latest_cues`] and [`TaskMachine::latest_field`]):
//! the distance cues and the potential field. The controller only writes them.
//!
//! [`TaskMachine::latest_cues`]: super::TaskMachine::latest_cues
//! [`TaskMachine::latest_field`]: super::TaskMachine::latest_field

use crate::control::potential_field::{Steering, ZoneField};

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

//! What the task needs to know about the goal and the delivery.

use nalgebra::Vector3;

use crate::control::approach::ApproachParams;
use crate::control::distance::DistanceMode;
use crate::control::method::Method;
use crate::vision::GoalImage;

/// What the task needs to know about the goal and the delivery.
#[derive(Debug, Clone)]
pub struct TaskConfig {
    /// The enrolled goal image (rendered or photographed at the grasp pose).
    pub goal: GoalImage,
    /// Width of the goal object as the camera sees it (m), for the apparent-size distance cue.
    pub goal_width_m: f64,
    /// Height of the goal object (m), the second apparent-size cue (it stands upright).
    pub goal_height_m: f64,
    /// Camera-to-goal-face distance at the grasp pose (m): the depth of the goal image.
    pub grasp_depth_m: f64,
    /// Where the tool delivers the object, in base_link (m).
    pub delivery_in_chair_m: Vector3<f64>,
    /// How the distance is estimated.
    pub distance_mode: DistanceMode,
    /// Approach tuning.
    pub approach: ApproachParams,
    /// The thesis's method or the generalized one.
    pub method: Method,
}

//! Where the gripper should be to grasp an object: the desired grasp pose, from which the goal
//! image is enrolled (the thesis enrolled each object's goal image at its grasp pose).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::backend::sim::scene::{GraspableObject, ObjectShape};
use crate::control::approach::{camera_in_tool, GRASP_ABOVE_CENTRE_FRACTION};
use crate::model::RobotModel;

/// Distance from the tool point back to where the object's near face should sit (m): the
/// paddles reach 0.1 m back from the tool point and the gripper body begins 0.093 m back, so
/// the face sits 1 cm in front of the body.
const FACE_BEHIND_TOOL_M: f64 = 0.083;
/// Clearance the open paddles need on each side of the object (m).
const PADDLE_CLEARANCE_M: f64 = 0.005;
/// The desired grasp of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPlan {
    /// Tool pose at the grasp (world frame): z along the horizontal approach, y down.
    pub tool_in_world: Isometry3<f64>,
    /// Pose of `camera_optical` at the grasp (world frame).
    pub camera_in_world: Isometry3<f64>,
    /// Depth of the object's near face along the optical axis at the grasp (m).
    pub face_depth_m: f64,
    /// Width of the object across the paddles (m).
    pub width_m: f64,
}

/// Why an object cannot be grasped from this side.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspPlanError {
    /// Wider than the open paddles.
    #[error("object {id} is {width_m:.3} m across the paddles, the gripper opens {max_m:.3} m")]
    TooWide {
        /// Object id.
        id: String,
        /// Its width across the paddles (m).
        width_m: f64,
        /// The gripper's opening (m).
        max_m: f64,
    },
    /// The model lacks the camera or tool frame.
    #[error("the robot model has no {0} frame on the last arm link")]
    MissingFrame(String),
}

/// The grasp of `object` (at `pose`, world) approached horizontally from `from_xy` (m): for a box
/// along the face normal nearest that direction, for a cylinder straight at its axis.
pub fn grasp_plan(
    model: &RobotModel,
    object: &GraspableObject,
    pose: &Isometry3<f64>,
    from_xy: [f64; 2],
) -> Result<GraspPlan, GraspPlanError> {
    let c = pose.translation.vector;
    let toward = Vector3::new(c.x - from_xy[0], c.y - from_xy[1], 0.0)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let (approach, half_depth, width) = match object.shape {
        ObjectShape::Box { size_m } => {
            let ax = pose.rotation * Vector3::x();
            let ay = pose.rotation * Vector3::y();
            let (axis, along, across) = if ax.dot(&toward).abs() >= ay.dot(&toward).abs() {
                (ax, size_m[0], size_m[1])
            } else {
                (ay, size_m[1], size_m[0])
            };
            let axis = Vector3::new(axis.x, axis.y, 0.0).normalize();
            (axis * axis.dot(&toward).signum(), along / 2.0, across)
        }
        ObjectShape::Cylinder { radius_m, .. } => (toward, radius_m, 2.0 * radius_m),
    };
    let max = model.gripper.max_opening_m();
    if width + 2.0 * PADDLE_CLEARANCE_M > max {
        return Err(GraspPlanError::TooWide {
            id: object.id.clone(),
            width_m: width,
            max_m: max,
        });
    }
    let z = approach;
    let y = -Vector3::z();
    let x = y.cross(&z);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, z]),
    ));
    let face = c - approach * half_depth
        + Vector3::z() * (GRASP_ABOVE_CENTRE_FRACTION * object.height_m());
    let tool_in_world = Isometry3::from_parts(
        Translation3::from(face + approach * FACE_BEHIND_TOOL_M),
        rotation,
    );
    let camera_in_tool = camera_in_tool(model)
        .ok_or_else(|| GraspPlanError::MissingFrame("camera_optical".into()))?;
    let camera_in_world = tool_in_world * camera_in_tool;
    let face_depth_m = (camera_in_world.inverse_transform_point(&face.into())).z;
    Ok(GraspPlan {
        tool_in_world,
        camera_in_world,
        face_depth_m,
        width_m: width,
    })
}

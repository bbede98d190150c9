//! Tool twists as the arm's joint rates with the chair locked, for the grasp's servos.

use nalgebra::{Isometry3, Vector3};

use crate::kinematics::{solve_wln, SrParams, Twist, UserWeights};
use crate::model::{RobotModel, ARM_DOF};
use crate::vision::camera_twist_to_tool;

/// A camera twist (optical frame: m/s, rad/s) as the tool twist in the arm-base frame, the tool
/// at `tool` (arm-base frame) and the camera at `camera_in_tool`.
pub(super) fn camera_twist_in_arm_base(
    tool: &Isometry3<f64>,
    camera_in_tool: &Isometry3<f64>,
    twist_camera: [f64; 6],
) -> Twist {
    let t = camera_twist_to_tool(twist_camera, camera_in_tool);
    let v = tool.rotation * Vector3::new(t[0], t[1], t[2]);
    let w = tool.rotation * Vector3::new(t[3], t[4], t[5]);
    Twist::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The arm's joint rates (rad/s) for the tool twist `twist` (arm-base frame) with the chair
/// locked: the WLN (eq. 2.13) with arm-only weights.
pub(super) fn arm_only_rates(
    model: &RobotModel,
    q: &[f64; ARM_DOF],
    twist: &Twist,
) -> [f64; ARM_DOF] {
    let sol = solve_wln(
        model,
        q,
        twist,
        &UserWeights::arm_only(),
        &SrParams::default(),
    );
    std::array::from_fn(|i| sol.rates[i])
}

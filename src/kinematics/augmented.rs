//! The 6x9 Jacobian of the whole WMRA by Jacobian augmentation (thesis section 2.3).

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::{arm_frames, arm_jacobian_from_frames, chair_columns, SystemJacobian};
use crate::model::{RobotModel, ARM_DOF};

/// The 6x9 system Jacobian at arm angles `q` (rad) and chair heading `theta` (rad): columns 1-7
/// are J_A rotated into the ground-aligned frame at the arm base, columns 8-9 the chair's
/// `[v, omega]` (eq. 2.1, 2.4-2.6). With `theta = 0` the task frame is the arm-base frame at this
/// instant.
pub fn system_jacobian(model: &RobotModel, q: &[f64; ARM_DOF], theta: f64) -> SystemJacobian {
    let frames = arm_frames(&model.arm, q);
    let ja = arm_jacobian_from_frames(&model.arm, &frames);
    let p = frames.tool.translation.vector;
    let rot: Matrix3<f64> = *Rotation3::from_axis_angle(&Vector3::z_axis(), theta).matrix();
    let mut j = SystemJacobian::zeros();
    j.fixed_view_mut::<3, 7>(0, 0)
        .copy_from(&(rot * ja.fixed_view::<3, 7>(0, 0)));
    j.fixed_view_mut::<3, 7>(3, 0)
        .copy_from(&(rot * ja.fixed_view::<3, 7>(3, 0)));
    j.fixed_view_mut::<6, 2>(0, 7)
        .copy_from(&chair_columns(&model.chair, p.x, p.y, theta));
    j
}

//! The geometric arm Jacobian J_A (thesis eq. 2.7).

use super::{arm_frames, ArmFrames, ArmJacobian};
use crate::model::{ArmChain, ARM_DOF};

/// Thesis eq. 2.7: the 6x7 geometric Jacobian J_A of `tool` in the arm-base frame at `q` (rad);
/// rows are linear velocity (m/s) then angular velocity (rad/s) per unit joint rate.
pub fn arm_jacobian(chain: &ArmChain, q: &[f64; ARM_DOF]) -> ArmJacobian {
    arm_jacobian_from_frames(chain, &arm_frames(chain, q))
}

/// J_A from already computed frames (saves a forward-kinematics pass).
pub fn arm_jacobian_from_frames(chain: &ArmChain, frames: &ArmFrames) -> ArmJacobian {
    let p_tool = frames.tool.translation.vector;
    let mut j = ArmJacobian::zeros();
    for (i, joint) in chain.joints.iter().enumerate() {
        let frame = &frames.links[i];
        let z = frame.rotation * joint.axis.into_inner();
        let v = z.cross(&(p_tool - frame.translation.vector));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

//! Forward kinematics of the arm from the URDF chain.

use nalgebra::Isometry3;

use crate::model::{ArmChain, ARM_DOF};

/// Poses of the arm's DH frames 1..7 and of `tool`, all in the arm-base frame (DH frame 0).
#[derive(Debug, Clone, Copy)]
pub struct ArmFrames {
    /// Pose of the child link of joint i (DH frame i+1) in the arm-base frame (m, rad).
    pub links: [Isometry3<f64>; ARM_DOF],
    /// Pose of `tool` (DH frame 7) in the arm-base frame (m, rad).
    pub tool: Isometry3<f64>,
}

/// All frames of the arm at joint angles `q` (rad).
pub fn arm_frames(chain: &ArmChain, q: &[f64; ARM_DOF]) -> ArmFrames {
    let mut links = [Isometry3::identity(); ARM_DOF];
    let mut pose = Isometry3::identity();
    for (i, joint) in chain.joints.iter().enumerate() {
        pose *= joint.child_pose(q[i]);
        links[i] = pose;
    }
    ArmFrames {
        links,
        tool: pose * chain.tool_in_last,
    }
}

/// Pose of `tool` in the arm-base frame (DH frame 0) at joint angles `q` (rad).
pub fn tool_pose(chain: &ArmChain, q: &[f64; ARM_DOF]) -> Isometry3<f64> {
    arm_frames(chain, q).tool
}

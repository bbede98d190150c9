//! `KinematicArm`: the arm as an ideal servo. Each link is a kinematic rigid body posed from the
//! chassis and the joint angles that the commanded rates integrate to, the way the Galil's
//! position loops and the arm's non-backdrivable harmonic drives make the real arm follow its
//! velocity profile whatever the load. The links still collide (with the world and, through
//! the paddles, with a held object), but no contact can deflect them.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::prelude::{RigidBodyHandle, RigidBodySet};

use super::convert::to_pose;
use crate::model::ARM_DOF;

/// One revolute joint of the chain: the rigid bodies it joins and its frames in each.
#[derive(Debug, Clone, Copy)]
pub struct ArmJoint {
    /// The body the joint hangs from (the chassis, or the previous link).
    pub parent: RigidBodyHandle,
    /// The link the joint moves.
    pub child: RigidBodyHandle,
    /// The joint frame in the parent's body frame: rotation about its x axis (m, rad).
    pub frame_in_parent: Isometry3<f64>,
    /// The joint frame in the child's body frame (m, rad).
    pub frame_in_child: Isometry3<f64>,
}

impl ArmJoint {
    /// The child's body pose for the parent's at `parent` and the joint angle `q` (rad).
    fn child_pose(&self, parent: &Isometry3<f64>, q: f64) -> Isometry3<f64> {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), q);
        parent * self.frame_in_parent * turn * self.frame_in_child.inverse()
    }
}

/// The arm's joint angles and the kinematic links they pose, chain order.
#[derive(Debug, Clone)]
pub struct KinematicArm {
    joints: [ArmJoint; ARM_DOF],
    /// Joint angles (rad), within `[lower, upper]`.
    q: [f64; ARM_DOF],
    /// Joint limits (rad).
    lower: [f64; ARM_DOF],
    upper: [f64; ARM_DOF],
}

impl KinematicArm {
    /// The chain of `joints` (chassis to last link) at `q` (rad), clamped to `[lower, upper]`.
    /// Fails with the index of the first joint that does not hang from the previous one's link.
    pub fn new(
        joints: [ArmJoint; ARM_DOF],
        q: [f64; ARM_DOF],
        lower: [f64; ARM_DOF],
        upper: [f64; ARM_DOF],
    ) -> Result<KinematicArm, usize> {
        if let Some(i) = (1..ARM_DOF).find(|&i| joints[i].parent != joints[i - 1].child) {
            return Err(i);
        }
        let q = std::array::from_fn(|i| q[i].clamp(lower[i], upper[i]));
        Ok(KinematicArm {
            joints,
            q,
            lower,
            upper,
        })
    }

    /// Joint angles (rad), chain order.
    pub fn q(&self) -> [f64; ARM_DOF] {
        self.q
    }

    /// Every link's body pose (world frame) with the chassis at `chassis`.
    fn link_poses(&self, chassis: &Isometry3<f64>) -> [Isometry3<f64>; ARM_DOF] {
        let mut parent = *chassis;
        std::array::from_fn(|i| {
            parent = self.joints[i].child_pose(&parent, self.q[i]);
            parent
        })
    }

    /// Moves every link to its pose on the chassis at `chassis` at once (no velocity), e.g.
    /// before the first step.
    pub fn place(&self, bodies: &mut RigidBodySet, chassis: &Isometry3<f64>) {
        for (joint, pose) in self.joints.iter().zip(self.link_poses(chassis)) {
            if let Some(b) = bodies.get_mut(joint.child) {
                b.set_position(to_pose(&pose), true);
                b.set_next_kinematic_position(to_pose(&pose));
            }
        }
    }

    /// Turns the joints at `rates` (rad/s) for `dt_s` (s), stopping each at its limits, and sets
    /// each link's pose at the end of the step for the chassis predicted to be at `chassis`
    /// then: rapier moves the links there during the step, at the velocity that takes.
    pub fn drive(
        &mut self,
        bodies: &mut RigidBodySet,
        chassis: &Isometry3<f64>,
        rates: &[f64; ARM_DOF],
        dt_s: f64,
    ) {
        for (i, (q, rate)) in self.q.iter_mut().zip(rates).enumerate() {
            let next = *q + rate * dt_s;
            if next.is_finite() {
                *q = next.clamp(self.lower[i], self.upper[i]);
            }
        }
        for (joint, pose) in self.joints.iter().zip(self.link_poses(chassis)) {
            if let Some(b) = bodies.get_mut(joint.child) {
                b.set_next_kinematic_position(to_pose(&pose));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::prelude::RigidBodyBuilder;

    fn two_links() -> (RigidBodySet, RigidBodyHandle, KinematicArm) {
        let mut bodies = RigidBodySet::new();
        let chassis = bodies.insert(RigidBodyBuilder::dynamic());
        let mut parent = chassis;
        let joints: [ArmJoint; ARM_DOF] = std::array::from_fn(|_| {
            let child = bodies.insert(RigidBodyBuilder::kinematic_position_based());
            let j = ArmJoint {
                parent,
                child,
                // Each joint 0.1 m up its parent's z, turning about the parent's z axis.
                frame_in_parent: Isometry3::new(
                    Vector3::new(0.0, 0.0, 0.1),
                    Vector3::new(0.0, -std::f64::consts::FRAC_PI_2, 0.0),
                ),
                frame_in_child: Isometry3::new(
                    Vector3::zeros(),
                    Vector3::new(0.0, -std::f64::consts::FRAC_PI_2, 0.0),
                ),
            };
            parent = child;
            j
        });
        let arm = KinematicArm::new(joints, [0.0; ARM_DOF], [-1.0; ARM_DOF], [1.0; ARM_DOF])
            .expect("a chain");
        (bodies, chassis, arm)
    }

    #[test]
    fn rates_integrate_to_angles_that_stop_at_the_limits() {
        let (mut bodies, _, mut arm) = two_links();
        let mut rates = [0.0; ARM_DOF];
        rates[0] = 0.5;
        rates[1] = -2.0;
        for _ in 0..10 {
            arm.drive(&mut bodies, &Isometry3::identity(), &rates, 0.1);
        }
        let q = arm.q();
        assert!((q[0] - 0.5).abs() < 1e-12, "{q:?}");
        assert_eq!(q[1], -1.0, "joint 2 stops at its lower limit");
        assert_eq!(q[2], 0.0);
    }

    #[test]
    fn joints_out_of_chain_order_are_refused() {
        let (_, _, arm) = two_links();
        let mut joints = arm.joints;
        joints.swap(2, 3);
        let refused = KinematicArm::new(joints, [0.0; ARM_DOF], [-1.0; ARM_DOF], [1.0; ARM_DOF]);
        assert_eq!(refused.err(), Some(2));
    }

    #[test]
    fn links_are_posed_along_the_chain_about_each_joint_axis() {
        let (mut bodies, _, mut arm) = two_links();
        let mut rates = [0.0; ARM_DOF];
        rates[0] = std::f64::consts::FRAC_PI_4;
        arm.drive(&mut bodies, &Isometry3::identity(), &rates, 1.0);
        let poses = arm.link_poses(&Isometry3::translation(1.0, 0.0, 0.0));
        // Link k sits 0.1 (k + 1) m above the chassis, every link turned 45 deg about z.
        for (k, p) in poses.iter().enumerate() {
            let t = p.translation.vector;
            assert!(
                (t - Vector3::new(1.0, 0.0, 0.1 * (k + 1) as f64)).norm() < 1e-12,
                "{t:?}"
            );
            let x = p.rotation * Vector3::x();
            assert!((x.y.atan2(x.x) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        }
    }
}

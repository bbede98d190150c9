//! One joint of the robot as the model keeps it: kind, frames, axis and limits.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// The kind of a joint, as URDF names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within position limits.
    Revolute,
    /// Rotation about the axis without position limits (wheels, caster swivels).
    Continuous,
    /// Translation along the axis, within position limits.
    Prismatic,
    /// Rigid attachment.
    Fixed,
}

impl JointKind {
    /// The URDF spelling of the kind.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// Position, velocity and effort limits of a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad for revolute, m for prismatic; -inf when unlimited).
    pub lower: f64,
    /// Upper position limit (rad for revolute, m for prismatic; +inf when unlimited).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s; +inf when the URDF gives none).
    pub velocity: f64,
    /// Effort limit (N m or N; +inf when the URDF gives none).
    pub effort: f64,
}

impl JointLimits {
    /// True when `q` lies strictly inside the position limits.
    pub fn contains(&self, q: f64) -> bool {
        q > self.lower && q < self.upper
    }
}

/// A joint of the URDF tree.
#[derive(Debug, Clone)]
pub struct JointSpec {
    /// URDF joint name.
    pub name: String,
    /// Kind of joint.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Pose of the joint frame in the parent link frame (URDF `<origin>`), m and rad.
    pub origin: Isometry3<f64>,
    /// Joint axis in the joint frame (unit vector).
    pub axis: Unit<Vector3<f64>>,
    /// Limits (unlimited ones are infinite).
    pub limits: JointLimits,
}

impl JointSpec {
    /// Pose of the child link in the parent link frame at joint position `q` (rad or m).
    pub fn child_pose(&self, q: f64) -> Isometry3<f64> {
        let motion = match self.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Isometry3::identity(),
        };
        self.origin * motion
    }
}

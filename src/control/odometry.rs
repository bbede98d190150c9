//! Dead reckoning of the chair from its drive-wheel encoders: the pose of `base_link` in an
//! odometry frame fixed where the first reading was taken (x forward, y left, z up, REP-103).

use crate::model::ChairGeometry;

/// A planar pose: position (m) and heading (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x (m).
    pub x_m: f64,
    /// y (m).
    pub y_m: f64,
    /// Heading (rad).
    pub yaw_rad: f64,
}

impl Pose2 {
    /// A point given in this pose's frame, expressed in the parent frame (m).
    pub fn to_parent(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            self.x_m + c * p[0] - s * p[1],
            self.y_m + s * p[0] + c * p[1],
        ]
    }

    /// A point given in the parent frame, expressed in this pose's frame (m).
    pub fn from_parent(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (p[0] - self.x_m, p[1] - self.y_m);
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// The chair's forward distance (m) and heading change (rad) for wheel angle increments
/// `[left, right]` (rad, + forward): thesis eq. 2.6 inverted,
/// `ds = L5 (dl + dr) / 2`, `dphi = L5 (dr - dl) / L1`.
pub fn wheel_increment_motion(chair: &ChairGeometry, d_wheels_rad: [f64; 2]) -> (f64, f64) {
    let [dl, dr] = d_wheels_rad;
    let r = chair.wheel_radius_m;
    (r * (dl + dr) / 2.0, r * (dr - dl) / chair.track_m)
}

/// Integrates the wheel encoders into the chair's pose.
#[derive(Debug, Clone, Default)]
pub struct Odometry {
    last_wheels_rad: Option<[f64; 2]>,
    pose: Pose2,
}

impl Odometry {
    /// The current pose estimate in the odometry frame.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Advances with the encoder angles `[left, right]` (rad) and returns the new pose. The
    /// first call only sets the reference. Integration is at the mid-heading of each step.
    pub fn update(&mut self, chair: &ChairGeometry, wheels_rad: [f64; 2]) -> Pose2 {
        if let Some(last) = self.last_wheels_rad {
            let (ds, dphi) =
                wheel_increment_motion(chair, [wheels_rad[0] - last[0], wheels_rad[1] - last[1]]);
            let mid = self.pose.yaw_rad + dphi / 2.0;
            self.pose.x_m += ds * mid.cos();
            self.pose.y_m += ds * mid.sin();
            self.pose.yaw_rad += dphi;
        }
        self.last_wheels_rad = Some(wheels_rad);
        self.pose
    }
}

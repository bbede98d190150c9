//! The stereo pair's disparity zones as obstacle sensors (thesis section 3.3): when the
//! Bumblebee2 is fitted, each of its eight zones reports the nearest surface it sees at the
//! chair's height, and the task machine maps that point beside the platform IR sensors' (the
//! thesis fuses both, since each sees what the other misses).
//!
//! What counts: a point between `HEIGHT_BAND_M` above the floor (the floor itself, a table top
//! and the objects on it do not block the chair; the table's legs and a box on the floor do),
//! outside the chair's own footprint (the footrest, the user's feet and the robot's paddles
//! are not obstacles) and within `MAX_RANGE_M`.

use nalgebra::{Isometry3, Point3};

use super::potential_field::Footprint;
use crate::backend::StereoFrame;
use crate::kinematics::arm_frames;
use crate::model::{scaled_intrinsics, CameraIntrinsics, RobotModel, ARM_DOF};
use crate::vision::{disparity_map, zone_points, StereoRig, VisionError, ZoneConfig};

/// Heights above the floor the chair's body occupies (m): from above the floor's texture to
/// below a 0.75 m table top (the footrest slides under it).
pub const HEIGHT_BAND_M: [f64; 2] = [0.05, 0.65];
/// Farthest point mapped (m, horizontal, from base_link). A disparity pixel is worth
/// Z^2 / (f B) in depth: 0.13 m at 2 m from the wrist for the Bumblebee2 at 324x244 (f = 257
/// px, B = 0.12 m), 0.2 m at 2.5 m. Mapped from 3 m, a mismatch at the goal's table blocked
/// the way to the goal in 10 of 10 obstacle trials.
pub const MAX_RANGE_M: f64 = 2.0;
/// Clearance around the footprint inside which a point is taken to be the robot itself (m).
const SELF_MARGIN_M: f64 = 0.05;

/// The stereo pair as the controller uses it, resolved once from the model.
#[derive(Debug, Clone)]
pub struct StereoObstacles {
    /// Left camera intrinsics at its native resolution.
    native: CameraIntrinsics,
    /// Left to right optical centre distance (m).
    baseline_m: f64,
    /// Left optical frame in the last arm link (m, rad).
    left_in_last: Isometry3<f64>,
    /// base_link height above the floor (m): the drive wheels' radius.
    floor_below_m: f64,
    footprint: Footprint,
    zones: ZoneConfig,
}

impl StereoObstacles {
    /// The pair of `model` (`stereo_left_optical`, `stereo_right_optical`, both on the last arm
    /// link); `None` when the model has no such pair.
    pub fn new(model: &RobotModel, footprint: Footprint) -> Option<StereoObstacles> {
        let left = model.mount("stereo_left_optical")?;
        let right = model.mount("stereo_right_optical")?;
        let last = &model.arm.joints[ARM_DOF - 1].child;
        if &left.body != last || &right.body != last {
            return None;
        }
        let native = model.sensors.camera("stereo_left_optical")?.intrinsics;
        let baseline_m = (left.offset.inverse() * right.offset)
            .translation
            .vector
            .norm();
        Some(StereoObstacles {
            native,
            baseline_m,
            left_in_last: left.offset,
            floor_below_m: model.chair.wheel_radius_m,
            footprint,
            zones: ZoneConfig::default(),
        })
    }

    /// The obstacle points (base_link x, y in m) the pair sees with the arm at `q` (rad): one
    /// per zone at most, from the disparity map of `pair`.
    pub fn points(
        &self,
        model: &RobotModel,
        q: &[f64; ARM_DOF],
        pair: &StereoFrame,
    ) -> Result<Vec<[f64; 2]>, VisionError> {
        let k = scaled_intrinsics(&self.native, pair.left.width_px, pair.left.height_px);
        let rig = StereoRig {
            focal_px: k.fx_px,
            baseline_m: self.baseline_m,
        };
        let principal = [k.cx_px, k.cy_px];
        let left_in_base = model.arm_base_in_chair
            * arm_frames(&model.arm, q).links[ARM_DOF - 1]
            * self.left_in_last;
        let map = disparity_map(&pair.left, &pair.right, &self.zones)?;
        let keep = |p: &Point3<f64>| self.is_obstacle(p);
        let points = zone_points(&map, &rig, principal, &left_in_base, &keep, &self.zones)?;
        Ok(points.into_iter().flatten().map(|p| [p.x, p.y]).collect())
    }

    /// A base_link point is an obstacle: at the chair's height, outside its footprint, in range.
    fn is_obstacle(&self, p: &Point3<f64>) -> bool {
        let height = p.z + self.floor_below_m;
        let f = &self.footprint;
        let m = SELF_MARGIN_M;
        let on_chair = p.x < f.front_m + m
            && p.x > -f.rear_m - m
            && p.y < f.left_m + m
            && p.y > -f.right_m - m;
        (HEIGHT_BAND_M[0]..=HEIGHT_BAND_M[1]).contains(&height)
            && !on_chair
            && p.x.hypot(p.y) <= MAX_RANGE_M
    }
}

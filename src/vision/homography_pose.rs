//! The camera's yaw away from the goal view, read off the goal-to-frame homography of the
//! matched features (not in the thesis). The goal image shows the object's face
//! fronto-parallel, so in the goal camera's frame the face's normal is the optical axis z, and
//! the calibrated homography `K^-1 H K = s (R + t z^T / d)` (with `x_frame = R x_goal + t`)
//! carries `R`'s first two columns unchanged: the rotation is read off them directly, without
//! the two-fold ambiguity of a general decomposition (OpenCV's `decomposeHomographyMat` flipped
//! between its two solutions, +5 and -4 deg, from frame to frame on a face seen head-on). The
//! grasp servos its yaw on this angle (a 2.5-D visual servo after Malis, Chaumette and Boudet
//! 1999) instead of leaving it to the points' least squares, in which yaw and a sideways
//! translation move a narrow face's image almost alike: the LS settled 8 deg off and the paddle
//! pushed the cereal box over (obstacle scene). Over 30 trials each, with the points' least
//! squares alone: obstacle 28/30 in 51.2 s mean, kitchen 30/30 in 48.5 s; with this yaw, 29/30
//! in 49.8 s and 30/30 in 41.8 s.

use nalgebra::{Matrix3, Vector3};

use crate::model::CameraIntrinsics;

/// The yaw about the optical y axis (rad) of the rotation `R` of `x_frame = R x_goal + t`
/// (camera optical frames), from a homography `h` of goal-image px to frame px of a face that
/// the goal image shows fronto-parallel, both images taken through `intrinsics`: zero when the
/// frame looks the way the goal image did; the camera turns back toward the goal view at
/// `+gain * yaw` about its own y. `None` for a degenerate homography.
pub fn goal_view_yaw(h: &[[f64; 3]; 3], intrinsics: &CameraIntrinsics) -> Option<f64> {
    let k = intrinsics;
    let km = Matrix3::new(k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0);
    let hm = Matrix3::from_fn(|r, c| h[r][c]);
    let he = km.try_inverse()? * hm * km;
    // R's first column, (cos yaw, 0, -sin yaw) for a level camera, up to the scale s.
    let c0: Vector3<f64> = he.column(0).into_owned();
    let scale = 0.5 * (c0.norm() + he.column(1).norm());
    if !(scale.is_finite() && scale > 1e-9) {
        return None;
    }
    let c0 = c0 / scale * c0.x.signum();
    let yaw = (-c0.z).atan2(c0.x);
    yaw.is_finite().then_some(yaw)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Rotation3};

    fn intrinsics() -> CameraIntrinsics {
        CameraIntrinsics {
            width_px: 320,
            height_px: 240,
            fx_px: 260.0,
            fy_px: 260.0,
            cx_px: 160.0,
            cy_px: 120.0,
            rate_hz: 15.0,
        }
    }

    /// The homography of the plane z = `d` (goal camera frame) seen from a camera at
    /// `x_frame = R x_goal + t`: K (R + t n^T / d) K^-1 with n = z.
    fn plane_homography(r: &Rotation3<f64>, t: &Vector3<f64>, d: f64) -> [[f64; 3]; 3] {
        let k = intrinsics();
        let km = Matrix3::new(k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0);
        let h = km * (r.matrix() + t * Vector3::z().transpose() / d) * km.try_inverse().unwrap();
        let h = h / h[(2, 2)];
        std::array::from_fn(|i| std::array::from_fn(|j| h[(i, j)]))
    }

    #[test]
    fn the_yaw_of_a_camera_turned_and_moved_before_a_fronto_parallel_face_is_recovered() {
        for yaw_deg in [-12.0_f64, -4.0, 0.0, 3.0, 10.0] {
            let r = Rotation3::from_axis_angle(&Vector3::y_axis(), yaw_deg.to_radians());
            let t = Vector3::new(0.03, -0.01, 0.05);
            let h = plane_homography(&r, &t, 0.25);
            let yaw = goal_view_yaw(&h, &intrinsics())
                .expect("a yaw")
                .to_degrees();
            assert!(
                (yaw - yaw_deg).abs() < 0.05,
                "yaw {yaw_deg} deg recovered as {yaw} deg"
            );
        }
    }

    #[test]
    fn turning_the_camera_by_the_yaw_about_its_own_y_restores_the_goal_view() {
        // The frame camera's orientation in the goal camera's frame is R^T; a body-frame turn
        // by the recovered yaw about y must bring it back to the identity.
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), -0.15);
        let h = plane_homography(&r, &Vector3::new(-0.02, 0.0, 0.04), 0.3);
        let yaw = goal_view_yaw(&h, &intrinsics()).unwrap();
        let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), yaw);
        let after = r.inverse() * turn;
        assert!(after.angle() < 1e-6, "left {} rad off", after.angle());
        // A point straight ahead of the goal camera then lies straight ahead again.
        let ahead = after * Point3::new(0.0, 0.0, 1.0);
        assert!(ahead.x.abs() < 1e-6);
    }
}

//! Image-based visual servoing of the grasping phase (thesis section 4.2, eq. 4.1-4.8).
//!
//! The features are the normalised image coordinates of matched points (eq. 4.5), the error is
//! the current minus the desired features (eq. 4.1, stacked as eq. 4.8), the interaction matrix
//! of each point is eq. 4.6, stacked as eq. 4.7, and the camera twist is `v_c = -lambda L^+ e`
//! (eq. 4.4), saturated per axis with the structure of Appendix A (equal limits on vx and vy,
//! half of it on vz). The twist is in the camera optical frame (z forward, x right, y down).
//!
//! Appendix A fed pixel offsets from the image centre into eq. 4.6 and divided the result by
//! fixed gains (`Tmod = wmod = 25`) with sign flips per command channel of the arm; here the
//! quantities are in SI and normalised coordinates, and the channel mapping is done by
//! [`camera_twist_to_tool`], so only the structure of those gains and limits carries over.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix2x6, Vector2, Vector3, Vector6};

use super::VisionError;
use crate::model::CameraIntrinsics;

/// Default gain lambda of eq. 4.4 (1/s): the error decays as `exp(-lambda t)`.
pub const DEFAULT_GAIN_PER_S: f64 = 0.5;
/// Default saturation of vx and vy (m/s) (Appendix A: `tmaxv` on Tx and Ty).
pub const DEFAULT_MAX_LATERAL_SPEED_M_S: f64 = 0.10;
/// Default saturation of vz along the optical axis (m/s): half the lateral limit, as Appendix A
/// limits Tz to `tmaxv / 2`.
pub const DEFAULT_MAX_AXIAL_SPEED_M_S: f64 = 0.05;
/// Default saturation of each angular rate (rad/s) (not limited in Appendix A; added for safety).
pub const DEFAULT_MAX_ANGULAR_SPEED_RAD_S: f64 = 0.3;
/// Converged when the translational speed stays below this (m/s) ...
pub const CONVERGED_LINEAR_M_S: f64 = 0.001;
/// ... and the angular speed below this (rad/s) ...
pub const CONVERGED_ANGULAR_RAD_S: f64 = 0.005;
/// ... for this many consecutive cycles (Appendix A: the last 5 values of Tz below 0.05).
pub const CONVERGED_CYCLES: usize = 5;
/// Also converged when the error has stalled: the speeds stay below [`STALL_LINEAR_M_S`] and
/// [`CONVERGED_ANGULAR_RAD_S`] while no cycle cuts the error below `1 - STALL_IMPROVEMENT` of its
/// best for [`STALL_CYCLES`] cycles. Not in the thesis: an error the servoed axes cannot remove
/// (a yaw the final approach does not servo, the chair turning under the arm) leaves a residual
/// twist that can hover just above the speed thresholds for tens of seconds.
pub const STALL_CYCLES: usize = 15;
/// Fraction of the best error a cycle must cut to count as progress (see [`STALL_CYCLES`]).
pub const STALL_IMPROVEMENT: f64 = 0.02;
/// Translational speed below which a stalled error counts as converged (m/s).
pub const STALL_LINEAR_M_S: f64 = 0.002;
/// Fewest points for 6-DoF control (section 4.2: "at least k = 3 matched feature points").
pub const MIN_POINTS: usize = 3;
/// Singular values below this are treated as zero in the pseudo-inverse of eq. 4.4.
pub const PSEUDO_INVERSE_EPS: f64 = 1e-9;

/// Thesis eq. 4.5: normalised image coordinates `x = (u - c_u) / f_x`, `y = (v - c_v) / f_y`
/// of a pixel (the thesis writes `x = X/Z = u - c_u`, leaving the focal length out).
pub fn normalized_point(u_px: f64, v_px: f64, intrinsics: &CameraIntrinsics) -> Vector2<f64> {
    Vector2::new(
        (u_px - intrinsics.cx_px) / intrinsics.fx_px,
        (v_px - intrinsics.cy_px) / intrinsics.fy_px,
    )
}

/// Thesis eq. 4.6: interaction matrix of one image point at normalised `(x, y)` and depth `z_m`,
/// relating its feature velocity to the camera twist `[vx, vy, vz, wx, wy, wz]` (eq. 4.2).
pub fn point_interaction_matrix(x: f64, y: f64, z_m: f64) -> Matrix2x6<f64> {
    let iz = 1.0 / z_m;
    Matrix2x6::new(
        -iz,
        0.0,
        x * iz,
        x * y,
        -(1.0 + x * x),
        y,
        0.0,
        -iz,
        y * iz,
        1.0 + y * y,
        -x * y,
        -x,
    )
}

/// Thesis eq. 4.7: the `2k x 6` interaction matrix stacking eq. 4.6 for `k` points with their
/// depths. Errors when the lengths differ, a depth is not positive and finite, or a point is
/// not finite.
pub fn stacked_interaction_matrix(
    points: &[Vector2<f64>],
    depths_m: &[f64],
) -> Result<DMatrix<f64>, VisionError> {
    if points.len() != depths_m.len() {
        return Err(VisionError::BadServoInput(format!(
            "{} points but {} depths",
            points.len(),
            depths_m.len()
        )));
    }
    let mut l = DMatrix::zeros(2 * points.len(), 6);
    for (i, (p, &z)) in points.iter().zip(depths_m).enumerate() {
        if !(z.is_finite() && z > 0.0) {
            return Err(VisionError::BadServoInput(format!(
                "depth {z} m of point {i}"
            )));
        }
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(VisionError::BadServoInput(format!(
                "point {i} is not finite"
            )));
        }
        l.fixed_view_mut::<2, 6>(2 * i, 0)
            .copy_from(&point_interaction_matrix(p.x, p.y, z));
    }
    Ok(l)
}

/// Thesis eq. 4.1 stacked as eq. 4.8: `e = s - s*`, `[e_x1, e_y1, ..., e_xk, e_yk]`.
pub fn stacked_error(
    current: &[Vector2<f64>],
    desired: &[Vector2<f64>],
) -> Result<DVector<f64>, VisionError> {
    if current.len() != desired.len() {
        return Err(VisionError::BadServoInput(format!(
            "{} current but {} desired points",
            current.len(),
            desired.len()
        )));
    }
    let mut e = DVector::zeros(2 * current.len());
    for (i, (s, d)) in current.iter().zip(desired).enumerate() {
        e[2 * i] = s.x - d.x;
        e[2 * i + 1] = s.y - d.y;
    }
    Ok(e)
}

/// Thesis eq. 4.4: `v_c = -lambda L^+ e`, with the Moore-Penrose pseudo-inverse by SVD.
pub fn control_law(
    l: &DMatrix<f64>,
    e: &DVector<f64>,
    gain_per_s: f64,
) -> Result<Vector6<f64>, VisionError> {
    if l.nrows() != e.len() || l.ncols() != 6 {
        return Err(VisionError::BadServoInput(format!(
            "interaction matrix {}x{} with error of length {}",
            l.nrows(),
            l.ncols(),
            e.len()
        )));
    }
    let pinv = l
        .clone()
        .pseudo_inverse(PSEUDO_INVERSE_EPS)
        .map_err(|m| VisionError::BadServoInput(m.to_string()))?;
    let v = -gain_per_s * (pinv * e);
    let out = Vector6::from_iterator(v.iter().copied());
    if !out.iter().all(|x| x.is_finite()) {
        return Err(VisionError::BadServoInput("non-finite velocity".into()));
    }
    Ok(out)
}

/// Per-axis saturation of the camera twist (the structure of Appendix A).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IbvsLimits {
    /// Limit on |vx| and |vy| (m/s).
    pub max_lateral_m_s: f64,
    /// Limit on |vz| (m/s).
    pub max_axial_m_s: f64,
    /// Limit on each |w| (rad/s).
    pub max_angular_rad_s: f64,
}

impl Default for IbvsLimits {
    fn default() -> Self {
        IbvsLimits {
            max_lateral_m_s: DEFAULT_MAX_LATERAL_SPEED_M_S,
            max_axial_m_s: DEFAULT_MAX_AXIAL_SPEED_M_S,
            max_angular_rad_s: DEFAULT_MAX_ANGULAR_SPEED_RAD_S,
        }
    }
}

impl IbvsLimits {
    /// Clamps each component of the twist to its limit (Appendix A clamps Tx, Ty to `tmaxv` and
    /// Tz to `tmaxv / 2` independently).
    pub fn saturate(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let lim = [
            self.max_lateral_m_s,
            self.max_lateral_m_s,
            self.max_axial_m_s,
            self.max_angular_rad_s,
            self.max_angular_rad_s,
            self.max_angular_rad_s,
        ];
        Vector6::from_fn(|i, _| {
            let l = lim[i].abs();
            v[i].clamp(-l, l)
        })
    }
}

/// One IBVS cycle's result.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IbvsOutput {
    /// Saturated camera twist `[vx, vy, vz, wx, wy, wz]` in the camera optical frame (m/s, rad/s).
    pub twist_camera: [f64; 6],
    /// Euclidean norm of the stacked error of eq. 4.8 (normalised image units).
    pub error_norm: f64,
    /// Whether the speeds have stayed below the convergence thresholds for
    /// [`CONVERGED_CYCLES`] consecutive cycles, or the error has stalled at low speed for
    /// [`STALL_CYCLES`] (see there): the grasp pose is reached.
    pub converged: bool,
}

/// The IBVS controller: eq. 4.4 with saturation and the thesis's convergence test.
#[derive(Debug, Clone, PartialEq)]
pub struct IbvsController {
    /// Gain lambda of eq. 4.4 (1/s).
    pub gain_per_s: f64,
    /// Twist saturation.
    pub limits: IbvsLimits,
    /// Which camera twist components `[vx, vy, vz, wx, wy, wz]` are servoed; the others are held
    /// at zero (e.g. a level approach servos only the three translations and the yaw `wy`).
    pub axes: [bool; 6],
    /// Consecutive cycles with speeds below the convergence thresholds.
    calm_cycles: usize,
    /// Consecutive slow cycles without progress on `stall_best` (see [`STALL_CYCLES`]).
    stalled_cycles: usize,
    /// The error norm at the last progress (a cut of [`STALL_IMPROVEMENT`]) or the last cycle
    /// above the stall speeds, whichever came later.
    stall_best: f64,
}

impl Default for IbvsController {
    fn default() -> Self {
        IbvsController::new(DEFAULT_GAIN_PER_S, IbvsLimits::default())
    }
}

impl IbvsController {
    /// A controller with gain `gain_per_s` (1/s) and the given saturation.
    pub fn new(gain_per_s: f64, limits: IbvsLimits) -> IbvsController {
        IbvsController {
            gain_per_s,
            limits,
            axes: [true; 6],
            calm_cycles: 0,
            stalled_cycles: 0,
            stall_best: f64::INFINITY,
        }
    }

    /// The same controller servoing only the camera twist components marked true.
    pub fn with_axes(mut self, axes: [bool; 6]) -> IbvsController {
        self.axes = axes;
        self
    }

    /// Forgets the convergence and stall counts (after a re-selection or a lost match).
    pub fn reset(&mut self) {
        self.calm_cycles = 0;
        self.stalled_cycles = 0;
        self.stall_best = f64::INFINITY;
    }

    /// One cycle: matched points in the current frame (`current_px`) and their positions in the
    /// goal image (`desired_px`), all at one estimated depth `depth_m` (the thesis read it from
    /// the gripper's IR sensor). Both point sets are in pixels of images that `intrinsics`
    /// describes (as [`crate::vision::match_goal`] returns them: each in its own image's
    /// full-resolution pixels, goal and frame taken by the same camera). Errors (fewer than [`MIN_POINTS`] points, length mismatch, bad
    /// depth or intrinsics) reset the convergence count; the caller should then command zero
    /// velocity, as Appendix A did with too few features.
    pub fn step(
        &mut self,
        current_px: &[[f64; 2]],
        desired_px: &[[f64; 2]],
        depth_m: f64,
        intrinsics: &CameraIntrinsics,
    ) -> Result<IbvsOutput, VisionError> {
        let result = self.compute(current_px, desired_px, depth_m, intrinsics, None);
        self.count_calm(result)
    }

    /// One cycle whose rotation is given: the camera turns at `omega_camera` (rad/s, optical
    /// frame; e.g. toward the goal view's yaw from the homography), saturated, and the
    /// translations servo what the turn leaves of the error (partitioned IBVS, Corke and
    /// Hutchinson 2001): `v = -L_v^+ (lambda e + L_w w)`, the `L_v`, `L_w` the translational and
    /// rotational columns of eq. 4.7 (held translations solved out as in [`Self::step`]).
    /// Inputs, errors and the convergence test as [`Self::step`], on the whole twist.
    pub fn step_with_rotation(
        &mut self,
        current_px: &[[f64; 2]],
        desired_px: &[[f64; 2]],
        depth_m: f64,
        intrinsics: &CameraIntrinsics,
        omega_camera: [f64; 3],
    ) -> Result<IbvsOutput, VisionError> {
        let result = self.compute(
            current_px,
            desired_px,
            depth_m,
            intrinsics,
            Some(Vector3::from(omega_camera)),
        );
        self.count_calm(result)
    }

    /// The convergence count after a cycle's result.
    fn count_calm(
        &mut self,
        result: Result<(Vector6<f64>, f64), VisionError>,
    ) -> Result<IbvsOutput, VisionError> {
        match result {
            Ok((twist, error_norm)) => {
                let (linear, angular) = (
                    twist.fixed_rows::<3>(0).norm(),
                    twist.fixed_rows::<3>(3).norm(),
                );
                let calm = linear < CONVERGED_LINEAR_M_S && angular < CONVERGED_ANGULAR_RAD_S;
                self.calm_cycles = if calm { self.calm_cycles + 1 } else { 0 };
                let slow = linear < STALL_LINEAR_M_S && angular < CONVERGED_ANGULAR_RAD_S;
                if !slow || error_norm < self.stall_best * (1.0 - STALL_IMPROVEMENT) {
                    self.stall_best = error_norm;
                    self.stalled_cycles = 0;
                } else {
                    self.stalled_cycles += 1;
                }
                Ok(IbvsOutput {
                    twist_camera: twist.into(),
                    error_norm,
                    converged: self.calm_cycles >= CONVERGED_CYCLES
                        || self.stalled_cycles >= STALL_CYCLES,
                })
            }
            Err(e) => {
                self.reset();
                Err(e)
            }
        }
    }

    /// Eq. 4.5-4.8 and 4.4 with saturation (or, with `omega`, the partitioned law of
    /// [`Self::step_with_rotation`]); returns the twist and the error norm.
    fn compute(
        &self,
        current_px: &[[f64; 2]],
        desired_px: &[[f64; 2]],
        depth_m: f64,
        intrinsics: &CameraIntrinsics,
        omega: Option<Vector3<f64>>,
    ) -> Result<(Vector6<f64>, f64), VisionError> {
        if current_px.len() < MIN_POINTS {
            return Err(VisionError::BadServoInput(format!(
                "{} points, at least {MIN_POINTS} needed",
                current_px.len()
            )));
        }
        let f_ok = |f: f64| f.is_finite() && f > 0.0;
        if !(f_ok(intrinsics.fx_px)
            && f_ok(intrinsics.fy_px)
            && intrinsics.cx_px.is_finite()
            && intrinsics.cy_px.is_finite())
        {
            return Err(VisionError::BadServoInput("invalid intrinsics".into()));
        }
        if !(self.gain_per_s.is_finite() && self.gain_per_s >= 0.0) {
            return Err(VisionError::BadServoInput(format!(
                "gain {}",
                self.gain_per_s
            )));
        }
        let norm = |p: &[[f64; 2]]| -> Vec<Vector2<f64>> {
            p.iter()
                .map(|q| normalized_point(q[0], q[1], intrinsics))
                .collect()
        };
        let s = norm(current_px);
        let s_star = norm(desired_px);
        let e = stacked_error(&s, &s_star)?;
        if !e.iter().all(|x| x.is_finite()) {
            return Err(VisionError::BadServoInput("non-finite feature".into()));
        }
        let mut l = stacked_interaction_matrix(&s, &vec![depth_m; s.len()])?;
        let e_norm = e.norm();
        // A given turn (saturated) moves its share of the image motion to the right-hand side
        // and its columns out of L: the translations then servo `lambda e + L_w w`.
        let turn = omega.map(|w| {
            let mut t = Vector6::zeros();
            t.fixed_rows_mut::<3>(3).copy_from(&w);
            self.limits.saturate(&t).fixed_rows::<3>(3).into_owned()
        });
        let (rhs, gain) = match turn {
            Some(w) => {
                let rhs = self.gain_per_s * &e + l.columns(3, 3) * w;
                l.columns_mut(3, 3).fill(0.0);
                (rhs, 1.0)
            }
            None => (e, self.gain_per_s),
        };
        // A held axis is solved out: its column of L is zero, so L+ gives it no velocity and
        // the other axes take up its share.
        for (c, servoed) in self.axes.iter().enumerate() {
            if !servoed {
                l.column_mut(c).fill(0.0);
            }
        }
        let mut v = control_law(&l, &rhs, gain)?;
        if let Some(w) = turn {
            v.fixed_rows_mut::<3>(3).copy_from(&w);
        }
        Ok((self.limits.saturate(&v), e_norm))
    }
}

/// Expresses a camera twist (camera optical frame) as the twist of the tool frame in the tool
/// frame, for a camera rigidly mounted at `camera_in_tool` (the camera pose in the tool frame):
/// `w_t = R w_c`, `v_t = R v_c + p x (R w_c)` (the adjoint of the inverse mount transform).
pub fn camera_twist_to_tool(twist_camera: [f64; 6], camera_in_tool: &Isometry3<f64>) -> [f64; 6] {
    let r = camera_in_tool.rotation;
    let p = camera_in_tool.translation.vector;
    let v_c = Vector3::new(twist_camera[0], twist_camera[1], twist_camera[2]);
    let w_c = Vector3::new(twist_camera[3], twist_camera[4], twist_camera[5]);
    let w_t = r * w_c;
    let v_t = r * v_c + p.cross(&w_t);
    [v_t.x, v_t.y, v_t.z, w_t.x, w_t.y, w_t.z]
}

//! The wheelchair's contribution to the end-effector motion (thesis eq. 2.1, 2.4-2.6).

use nalgebra::{Matrix2, Matrix3x2, SMatrix, Vector2};

use crate::model::ChairGeometry;

/// Thesis eq. 2.4: J_c, mapping the arm base's planar velocity `[x_dot, y_dot, phi_dot]`
/// (ground frame, m/s and rad/s) to the end-effector twist; `(px, py)` is the end effector in
/// the arm-base frame (m), `theta` the chair heading (rad).
pub fn chair_jacobian(px: f64, py: f64, theta: f64) -> SMatrix<f64, 6, 3> {
    let (s, c) = theta.sin_cos();
    let mut jc = SMatrix::<f64, 6, 3>::zeros();
    jc[(0, 0)] = 1.0;
    jc[(1, 1)] = 1.0;
    jc[(0, 2)] = -(px * s + py * c);
    jc[(1, 2)] = px * c - py * s;
    jc[(5, 2)] = 1.0;
    jc
}

/// Thesis eq. 2.5: J_w, mapping the wheel rates `[theta_l_dot, theta_r_dot]` (rad/s) to the arm
/// base's planar velocity `[x_dot, y_dot, phi_dot]` in the ground frame at heading `theta` (rad).
pub fn wheel_jacobian(g: &ChairGeometry, theta: f64) -> Matrix3x2<f64> {
    let (s, c) = theta.sin_cos();
    let (l1, l2, l3, l5) = (g.track_m, g.arm_base_m.x, g.arm_base_m.y, g.wheel_radius_m);
    let a = 2.0 / l1 * (l2 * s + l3 * c);
    let b = 2.0 / l1 * (l2 * c - l3 * s);
    Matrix3x2::new(c + a, c - a, s - b, s + b, -2.0 / l1, 2.0 / l1) * (l5 / 2.0)
}

/// Thesis eq. 2.6: the matrix mapping the chair's `[v, omega]` (m/s, rad/s) to the wheel rates
/// `[theta_l_dot, theta_r_dot]` (rad/s).
pub fn wheel_rate_matrix(g: &ChairGeometry) -> Matrix2<f64> {
    let (l1, l5) = (g.track_m, g.wheel_radius_m);
    Matrix2::new(1.0 / l5, -l1 / (2.0 * l5), 1.0 / l5, l1 / (2.0 * l5))
}

/// Thesis eq. 2.6: left and right wheel rates (rad/s) for chair velocity `v` (m/s) and `omega` (rad/s).
pub fn wheel_rates(g: &ChairGeometry, v: f64, omega: f64) -> [f64; 2] {
    let r = wheel_rate_matrix(g) * Vector2::new(v, omega);
    [r.x, r.y]
}

/// Thesis eq. 2.1 with 2.6: the end-effector twist per unit chair `[v, omega]`,
/// J_c J_w M (6x2), for the end effector at `(px, py)` in the arm-base frame (m), heading `theta`.
pub fn chair_columns(g: &ChairGeometry, px: f64, py: f64, theta: f64) -> SMatrix<f64, 6, 2> {
    chair_jacobian(px, py, theta) * wheel_jacobian(g, theta) * wheel_rate_matrix(g)
}

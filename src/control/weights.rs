//! The approach-phase weights of the weighted least-norm solution (thesis eq. 3.1-3.5).

/// Gains of the approach weights (dimensionless unless stated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachGains {
    /// lambda of eq. 3.1 (w_x).
    pub lambda_x: f64,
    /// lambda of eq. 3.3 and 3.5 (w_phi).
    pub lambda_phi: f64,
    /// lambda of eq. 3.4 (arm weights), 1/m.
    pub lambda_arm: f64,
}

impl Default for ApproachGains {
    /// Chosen so that the arm and the chair weigh the same (`lambda_arm z = z_i / z`) at about
    /// 0.4 m from a goal first seen 2.5 m away: the chair drives almost all the way (at the start
    /// the arm weighs ~15x the chair) and the arm takes over only for the last few tens of
    /// centimetres, so it reaches the grasp with its elbow bent, away from the stretched-arm
    /// singularity.
    fn default() -> Self {
        ApproachGains {
            lambda_x: 1.0,
            lambda_phi: 1.0,
            lambda_arm: 15.0,
        }
    }
}

/// Thesis eq. 3.1: `w_x = z_i / (lambda z)`: the chair translates freely while the goal is far
/// (`z` near its initial value `z_i`, m) and less and less as it nears.
pub fn chair_translation_weight(z_initial_m: f64, z_m: f64, lambda: f64) -> f64 {
    z_initial_m / (lambda * z_m.max(1e-3))
}

/// Thesis eq. 3.2: the horizontal image error `e_x = s_x - c_u` (px) of the tracked centroid.
pub fn image_error_x(centroid_u_px: f64, center_u_px: f64) -> f64 {
    centroid_u_px - center_u_px
}

/// Thesis eq. 3.3: `w_phi = e_x,max / (lambda |e_x|)`: the chair turns freely while the goal is
/// far off-centre, and is held when it is centred. `|e_x|` is floored at 1 px.
pub fn chair_rotation_weight(e_x_max_px: f64, e_x_px: f64, lambda: f64) -> f64 {
    e_x_max_px / (lambda * e_x_px.abs().max(1.0))
}

/// Thesis eq. 3.4: `w_1 = ... = w_7 = lambda z`: the arm barely moves while the goal is far and
/// moves freely near it.
pub fn arm_weight(z_m: f64, lambda: f64) -> f64 {
    (lambda * z_m).max(1e-3)
}

/// Thesis eq. 3.5: the rotation weight of one potential-field zone,
/// `w_phi_i = e_x,max / (lambda e_x_i) - r_i`, where `e_x_i` is the image error the goal would
/// have if the chair headed into zone i (px) and `r_i` the zone's repulsion (dimensionless).
/// The controller heads into the zone with the greatest value.
pub fn zone_rotation_weight(e_x_max_px: f64, e_x_i_px: f64, lambda: f64, repulsion: f64) -> f64 {
    chair_rotation_weight(e_x_max_px, e_x_i_px, lambda) - repulsion
}

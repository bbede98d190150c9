//! The controller's logs, one row a control cycle while it drives: the thesis's `weights.csv`
//! (the approach weights) and `velocities.csv` (the commanded tool twist). The controller
//! produces them, so they live here; the trial reports write them.

/// One row of the thesis's `weights.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightsRow {
    /// Time (s).
    pub t_s: f64,
    /// w_x (eq. 3.1).
    pub wx: f64,
    /// w_phi (eq. 3.3).
    pub wphi: f64,
    /// Arm weight (eq. 3.4).
    pub warm: f64,
}

/// One row of the thesis's `velocities.csv`: the commanded tool twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityRow {
    /// Time (s).
    pub t_s: f64,
    /// Tx, Ty, Tz (m/s) and wx, wy, wz (rad/s).
    pub twist: [f64; 6],
}

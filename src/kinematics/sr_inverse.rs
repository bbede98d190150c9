//! Manipulability, the adaptive singularity-robust damping and the weighted least-norm solve
//! (thesis eq. 2.8-2.13).

use nalgebra::{Matrix6, SMatrix, SVector};

use super::Twist;

/// Parameters of the adaptive S-R inverse (thesis eq. 2.9), in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SrParams {
    /// w_0: the manipulability at which damping starts (m^3 for a 6-row Jacobian whose first
    /// three rows are in m).
    pub w0: f64,
    /// k_0: the damping at a singularity (added to J W^-1 J^T, m^2 on the linear rows).
    pub k0: f64,
}

impl Default for SrParams {
    /// The CARRT code's 9-DoF values (w0 = 3.4e7, k0 = 13 in mm units) converted to metres:
    /// w0 = 0.034 m^3, k0 = 13 mm^2 = 1.3e-5 m^2.
    fn default() -> Self {
        SrParams {
            w0: 0.034,
            k0: 1.3e-5,
        }
    }
}

/// Thesis section 2.3: the manipulability measure `w = sqrt(det(J J^T))` of a 6xN Jacobian.
pub fn manipulability<const N: usize>(j: &SMatrix<f64, 6, N>) -> f64 {
    (j * j.transpose()).determinant().max(0.0).sqrt()
}

/// Thesis eq. 2.9: the adaptive scale factor `k = k0 (1 - w/w0)^2` for `w < w0`, else 0.
pub fn sr_damping(w: f64, p: &SrParams) -> f64 {
    if w < p.w0 {
        p.k0 * (1.0 - w / p.w0).powi(2)
    } else {
        0.0
    }
}

/// Thesis eq. 2.13: weighted least-norm with S-R inverse,
/// `V = W^-1 J^T (J W^-1 J^T + k I_6)^-1 r_dot`, given the diagonal of W^-1 (zero for an
/// infinite weight, so that variable does not move). Returns V and the manipulability of the
/// weighted Jacobian, `sqrt(det(J W^-1 J^T))` (eq. 2.11), which also sets k (eq. 2.9).
pub fn wln_sr_solve<const N: usize>(
    j: &SMatrix<f64, 6, N>,
    w_inv: &SVector<f64, N>,
    r_dot: &Twist,
    params: &SrParams,
) -> (SVector<f64, N>, f64, f64) {
    let jw = SMatrix::<f64, N, 6>::from_fn(|r, c| w_inv[r] * j[(c, r)]);
    let m: Matrix6<f64> = j * jw;
    let w = m.determinant().max(0.0).sqrt();
    let k = sr_damping(w, params);
    let damped = m + Matrix6::identity() * k;
    let y = match damped.cholesky() {
        Some(ch) => ch.solve(r_dot),
        // Singular even after damping (k = 0 or too many locked variables): the SVD
        // pseudo-inverse gives the least-squares answer.
        None => damped
            .pseudo_inverse(1e-12)
            .map(|p| p * r_dot)
            .unwrap_or_else(|_| Twist::zeros()),
    };
    (jw * y, w, k)
}

//! One redundancy-resolution step of the whole 9-DoF system.

use super::{
    system_jacobian, weight_diagonal, wln_sr_solve, SrParams, SystemRates, Twist, UserWeights,
};
use crate::model::{RobotModel, ARM_DOF};

/// The result of one weighted least-norm solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WlnSolution {
    /// 7 arm joint rates (rad/s), chair linear velocity (m/s), chair angular velocity (rad/s).
    pub rates: SystemRates,
    /// Diagonal of W (eq. 2.16), infinite for a locked variable.
    pub weights: SystemRates,
    /// Manipulability of the weighted Jacobian, `sqrt(det(J W^-1 J^T))`.
    pub manipulability: f64,
    /// The S-R damping k that was used (eq. 2.9).
    pub damping: f64,
}

/// The rates of all 9 variables that produce `twist` (linear m/s then angular rad/s, in the
/// arm-base frame at this instant) at arm angles `q` (rad), using eq. 2.13 with the weights of
/// eq. 2.16 (user preferences plus the joint-limit gradient).
pub fn solve_wln(
    model: &RobotModel,
    q: &[f64; ARM_DOF],
    twist: &Twist,
    user: &UserWeights,
    params: &SrParams,
) -> WlnSolution {
    let j = system_jacobian(model, q, 0.0);
    let weights = weight_diagonal(user, q, &model.arm_lower(), &model.arm_upper());
    let w_inv = weights.map(|w| if w.is_finite() { 1.0 / w } else { 0.0 });
    let (rates, manipulability, damping) = wln_sr_solve(&j, &w_inv, twist, params);
    WlnSolution {
        rates,
        weights,
        manipulability,
        damping,
    }
}

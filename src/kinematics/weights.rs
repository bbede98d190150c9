//! The diagonal weight matrix of the weighted least-norm solution (thesis eq. 2.16).

use serde::{Deserialize, Serialize};

use super::{joint_limit_gradient, SystemRates, SYSTEM_DOF};
use crate::model::ARM_DOF;

/// User-set preference weights (dimensionless): larger means that variable moves less;
/// `f64::INFINITY` locks it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UserWeights {
    /// w_1..w_7 for the arm joints.
    pub arm: [f64; ARM_DOF],
    /// w_x for the chair's linear velocity.
    pub chair_linear: f64,
    /// w_phi for the chair's angular velocity.
    pub chair_angular: f64,
}

impl Default for UserWeights {
    /// All weights 1: every variable equally preferred.
    fn default() -> Self {
        UserWeights {
            arm: [1.0; ARM_DOF],
            chair_linear: 1.0,
            chair_angular: 1.0,
        }
    }
}

impl UserWeights {
    /// The arm alone: both chair variables locked (infinite weights), every joint weight 1.
    pub fn arm_only() -> Self {
        UserWeights {
            chair_linear: f64::INFINITY,
            chair_angular: f64::INFINITY,
            ..UserWeights::default()
        }
    }

    /// The 9 weights in system order: w_1..w_7, w_x, w_phi.
    pub fn to_array(&self) -> [f64; SYSTEM_DOF] {
        let mut w = [0.0; SYSTEM_DOF];
        w[..ARM_DOF].copy_from_slice(&self.arm);
        w[7] = self.chair_linear;
        w[8] = self.chair_angular;
        w
    }

    /// Weights from 9 values in system order.
    pub fn from_array(w: [f64; SYSTEM_DOF]) -> Self {
        UserWeights {
            arm: std::array::from_fn(|i| w[i]),
            chair_linear: w[7],
            chair_angular: w[8],
        }
    }
}

/// Thesis eq. 2.16: the diagonal of W, `w_i + |dH/dq_i|` for the arm joints (eq. 2.15) and
/// `w_x`, `w_phi` for the chair. A joint at or beyond a limit gets an infinite weight.
pub fn weight_diagonal(
    user: &UserWeights,
    q: &[f64; ARM_DOF],
    q_min: &[f64; ARM_DOF],
    q_max: &[f64; ARM_DOF],
) -> SystemRates {
    let mut w = SystemRates::from(user.to_array());
    for i in 0..ARM_DOF {
        w[i] += joint_limit_gradient(q[i], q_min[i], q_max[i]).abs();
    }
    w
}

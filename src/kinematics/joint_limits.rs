//! The joint-limit criterion of Chan and Dubey used by the WMRA (thesis eq. 2.14-2.15).

/// Thesis eq. 2.14, one term: `(1/4) (qmax - qmin)^2 / ((qmax - q)(q - qmin))`.
/// It is 1 at the middle of the range and grows to infinity at either limit;
/// at or beyond a limit it is `+inf`. Sum the terms over the joints for H(q).
pub fn joint_limit_criterion(q: f64, q_min: f64, q_max: f64) -> f64 {
    let (to_max, to_min) = (q_max - q, q - q_min);
    if to_max <= 0.0 || to_min <= 0.0 {
        return f64::INFINITY;
    }
    0.25 * (q_max - q_min).powi(2) / (to_max * to_min)
}

/// Thesis eq. 2.15: `dH/dq_i = (qmax - qmin)^2 (2q - qmax - qmin) / (4 (qmax - q)^2 (q - qmin)^2)`.
/// Zero at the middle of the range; at or beyond a limit it is infinite (signed towards the limit),
/// so the joint's weight in eq. 2.16 is infinite and it cannot move further.
pub fn joint_limit_gradient(q: f64, q_min: f64, q_max: f64) -> f64 {
    let (to_max, to_min) = (q_max - q, q - q_min);
    if to_max <= 0.0 {
        return f64::INFINITY;
    }
    if to_min <= 0.0 {
        return f64::NEG_INFINITY;
    }
    (q_max - q_min).powi(2) * (2.0 * q - q_max - q_min) / (4.0 * to_max.powi(2) * to_min.powi(2))
}

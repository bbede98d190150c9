//! A velocity damper on the arm's clearance to the user and the chair's own body (not in the
//! thesis; Faverjon and Tournassoud's inequality constraint, 1987): within
//! [`DAMPER_ACTIVATION_M`] of the keep-out monitor's volumes (the user's lap, torso, head and
//! shins; the chassis, seat, backrest and footrest; from the URDF), the commanded joint rates
//! may close the nearest clearance `d` no faster than `XI_M_S * (d - d_s) / (d_i - d_s)`, so
//! the arm slows to a stop at `d_s` = [`DAMPER_STOP_M`], outside the keep-out monitor's 5 cm.
//! Only the part of the command that moves toward a volume is removed; the null-space self-motion of
//! `user_clearance` cannot do this alone, since the task itself drove the elbow toward the lap
//! (generated scenes: keep-out stops of arm_link_3 at the lap and shins during the approach).

use crate::backend::safety::{KeepOutShapes, VolumeKind};
use crate::model::ARM_DOF;

/// Clearance (m) within which the damper acts.
pub const DAMPER_ACTIVATION_M: f64 = 0.15;
/// Clearance (m) at which the damper lets the arm come no nearer: the keep-out monitor's
/// 0.05 m plus what one control period of prediction error leaves.
pub const DAMPER_STOP_M: f64 = 0.065;
/// Largest closing speed of the clearance (m/s) at the activation distance.
const XI_M_S: f64 = 0.1;
/// Finite-difference step of the clearance's gradient (rad).
const STEP_RAD: f64 = 1e-4;

/// The bound of the damper: the slowest rate (m/s, negative: closing) at which the clearance
/// `d_m` (m) may change; `None` beyond the activation distance.
pub fn closing_bound_m_s(d_m: f64) -> Option<f64> {
    (d_m < DAMPER_ACTIVATION_M)
        .then(|| -XI_M_S * (d_m - DAMPER_STOP_M) / (DAMPER_ACTIVATION_M - DAMPER_STOP_M))
}

/// Passes of the projection over the active pairs (each pass satisfies one pair's bound
/// exactly; a few passes settle pairs that pull against each other).
const PASSES: usize = 4;

/// `rates` (rad/s) at joint angles `q` (rad), the paddles `opening_m` apart, with the part that
/// would close any monitored pair's clearance to the keep-out volumes of the kinds in `kinds`
/// faster than the damper allows removed (for each pair within [`DAMPER_ACTIVATION_M`], a
/// least-squares correction along that clearance's gradient, in passes over the pairs);
/// unchanged when every pair is farther or already moving apart. A held object registered in
/// `shapes` counts as arm. The generalized method damps the arm's approach to the chair's own
/// body as well as to the user, since the keep-out monitor stops the arm at either (generated
/// seed 9: arm_link_2 at the chassis as the approach began again from an arm left stretched by
/// a failed grasp).
pub fn damp_toward(
    shapes: &KeepOutShapes,
    kinds: &[VolumeKind],
    q: &[f64; ARM_DOF],
    opening_m: f64,
    rates: &[f64; ARM_DOF],
) -> [f64; ARM_DOF] {
    let cutoff = DAMPER_ACTIVATION_M + 0.05;
    let clearances = |q: &[f64; ARM_DOF]| {
        kinds
            .iter()
            .flat_map(|&kind| shapes.clearances_to(q, opening_m, kind, cutoff))
            .collect::<Vec<f64>>()
    };
    let d0 = clearances(q);
    let active: Vec<(usize, f64)> = d0
        .iter()
        .enumerate()
        .filter_map(|(i, d)| closing_bound_m_s(*d).map(|b| (i, b)))
        .collect();
    if active.is_empty() {
        return *rates;
    }
    let perturbed: Vec<Vec<f64>> = (0..ARM_DOF)
        .map(|j| {
            let mut qp = *q;
            qp[j] += STEP_RAD;
            clearances(&qp)
        })
        .collect();
    let gradients: Vec<([f64; ARM_DOF], f64)> = active
        .iter()
        .map(|&(i, bound)| {
            let g: [f64; ARM_DOF] = std::array::from_fn(|j| (perturbed[j][i] - d0[i]) / STEP_RAD);
            (g, bound)
        })
        .collect();
    let mut out = *rates;
    for _ in 0..PASSES {
        for (g, bound) in &gradients {
            let g2: f64 = g.iter().map(|x| x * x).sum();
            let rate: f64 = g.iter().zip(&out).map(|(a, r)| a * r).sum();
            if rate < *bound && g2 > 1e-12 {
                let k = (bound - rate) / g2;
                for (r, a) in out.iter_mut().zip(g) {
                    *r += k * a;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotModel;

    fn ready() -> [f64; ARM_DOF] {
        [90.0, 90.0, 0.0, 90.0, 90.0, 90.0, 0.0].map(f64::to_radians)
    }

    /// Rates that drive the elbow down toward the lap: joint 2 forward, joint 4 back.
    fn down() -> [f64; ARM_DOF] {
        [0.0, 0.2, 0.0, -0.2, 0.0, 0.0, 0.0]
    }

    #[test]
    fn driven_at_the_user_the_arm_stops_outside_the_keep_out_margin() {
        let m = RobotModel::load_default().unwrap();
        let shapes = KeepOutShapes::new(&m).unwrap();
        let opening = m.gripper.max_opening_m();
        let d = |q: &[f64; ARM_DOF]| {
            shapes
                .min_clearance_to(q, opening, VolumeKind::User)
                .distance_m
        };
        // Undamped, the motion passes through the keep-out margin.
        let mut q = ready();
        let mut least = f64::INFINITY;
        for _ in 0..200 {
            q = std::array::from_fn(|i| q[i] + down()[i] * 0.05);
            least = least.min(d(&q));
        }
        assert!(least < 0.05, "undamped clearance {least}");
        let mut q = ready();
        let mut least = f64::INFINITY;
        for _ in 0..200 {
            let r = damp_toward(&shapes, &[VolumeKind::User], &q, opening, &down());
            q = std::array::from_fn(|i| q[i] + r[i] * 0.05);
            least = least.min(d(&q));
        }
        assert!(least > 0.055, "damped clearance {least}");
    }

    #[test]
    fn far_from_the_user_or_moving_away_the_rates_are_untouched() {
        let m = RobotModel::load_default().unwrap();
        let shapes = KeepOutShapes::new(&m).unwrap();
        let opening = m.gripper.max_opening_m();
        assert_eq!(
            damp_toward(&shapes, &[VolumeKind::User], &ready(), opening, &down()),
            down()
        );
        let up = down().map(|r| -r);
        let mut q = ready();
        for _ in 0..200 {
            let r = damp_toward(&shapes, &[VolumeKind::User], &q, opening, &down());
            q = std::array::from_fn(|i| q[i] + r[i] * 0.05);
        }
        assert_eq!(
            damp_toward(&shapes, &[VolumeKind::User], &q, opening, &up),
            up
        );
    }

    /// Generated seed 9: the arm turned at its base toward the chassis, which the user's
    /// volumes alone do not see; the keep-out monitor stopped it there.
    #[test]
    fn a_swing_into_the_chassis_is_damped_with_the_chairs_volumes_and_not_without() {
        let m = RobotModel::load_default().unwrap();
        let shapes = KeepOutShapes::new(&m).unwrap();
        let opening = m.gripper.max_opening_m();
        let swing = [0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let least = |kinds: &[VolumeKind]| {
            let mut q = ready();
            let mut least = f64::INFINITY;
            for _ in 0..200 {
                let r = damp_toward(&shapes, kinds, &q, opening, &swing);
                q = std::array::from_fn(|i| q[i] + r[i] * 0.05);
                least = least.min(
                    shapes
                        .min_clearance_to(&q, opening, VolumeKind::Chair)
                        .distance_m,
                );
            }
            least
        };
        let user_only = least(&[VolumeKind::User]);
        assert!(user_only < 0.05, "user volumes only: {user_only}");
        let both = least(&[VolumeKind::User, VolumeKind::Chair]);
        assert!(both > 0.055, "user and chair volumes: {both}");
    }

    #[test]
    fn the_bound_closes_to_zero_at_the_stop_distance() {
        assert_eq!(closing_bound_m_s(DAMPER_ACTIVATION_M + 0.01), None);
        assert!((closing_bound_m_s(DAMPER_STOP_M).unwrap()).abs() < 1e-12);
        assert!(closing_bound_m_s(0.1).unwrap() < 0.0);
    }
}

//! Kinematics and redundancy resolution against independent references (thesis chapter 2).

use nalgebra::{Isometry3, Matrix4, Rotation3, Vector3};
use rand::{rngs::StdRng, Rng, SeedableRng};
use wmra::kinematics::{
    arm_jacobian, joint_limit_criterion, joint_limit_gradient, manipulability, solve_wln,
    system_jacobian, tool_pose, wheel_rates, SrParams, Twist, UserWeights,
};
use wmra::model::{RobotModel, ARM_DOF};

/// The modified-DH table of wmra-facts.md: (alpha_{i-1} deg, a_{i-1} m, d_i m).
const DH: [(f64, f64, f64); 7] = [
    (-90.0, 0.0, 0.102),
    (90.0, 0.0, 0.133),
    (-90.0, 0.0, 0.502),
    (90.0, 0.0, 0.090),
    (-90.0, 0.0, 0.375),
    (90.0, 0.0, 0.0),
    (-90.0, 0.0, 0.304),
];

/// T = prod Rx(alpha) Tx(a) Rz(theta) Tz(d), written out as plain 4x4 matrices.
fn dh_product(q: &[f64; 7]) -> Matrix4<f64> {
    let mut t = Matrix4::identity();
    for (i, &(alpha, a, d)) in DH.iter().enumerate() {
        let (sa, ca) = alpha.to_radians().sin_cos();
        let (st, ct) = q[i].sin_cos();
        let rx = Matrix4::new(
            1., 0., 0., 0., 0., ca, -sa, 0., 0., sa, ca, 0., 0., 0., 0., 1.,
        );
        let tx = Matrix4::new(
            1., 0., 0., a, 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
        );
        let rz = Matrix4::new(
            ct, -st, 0., 0., st, ct, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
        );
        let tz = Matrix4::new(
            1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., d, 0., 0., 0., 1.,
        );
        t = t * rx * tx * rz * tz;
    }
    t
}

fn model() -> RobotModel {
    RobotModel::load_default().expect("bundled model loads")
}

fn random_q(rng: &mut StdRng, m: &RobotModel, margin: f64) -> [f64; ARM_DOF] {
    let (lo, hi) = (m.arm_lower(), m.arm_upper());
    std::array::from_fn(|i| rng.random_range(lo[i] + margin..hi[i] - margin))
}

#[test]
fn fk_equals_the_dh_product_for_random_configurations() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..500 {
        let q: [f64; 7] = std::array::from_fn(|_| rng.random_range(-3.5..3.5));
        let fk = tool_pose(&m.arm, &q).to_homogeneous();
        let dh = dh_product(&q);
        let dp = (fk.fixed_view::<3, 1>(0, 3) - dh.fixed_view::<3, 1>(0, 3)).norm();
        let dr = (fk.fixed_view::<3, 3>(0, 0) - dh.fixed_view::<3, 3>(0, 0)).norm();
        assert!(dp < 1e-9, "position differs by {dp} m at {q:?}");
        assert!(dr < 1e-9, "rotation differs by {dr} at {q:?}");
    }
}

#[test]
fn ready_pose_puts_the_tool_at_the_documented_check_value() {
    let m = model();
    let q = [90.0f64, 90.0, 0.0, 90.0, 90.0, 90.0, 0.0].map(f64::to_radians);
    let pose = tool_pose(&m.arm, &q);
    let p = pose.translation.vector;
    assert!(
        (p - Vector3::new(0.527, -0.273, 0.502)).norm() < 1e-9,
        "{p}"
    );
    let approach = pose.rotation * Vector3::z();
    assert!(
        (approach - Vector3::x()).norm() < 1e-9,
        "approach {approach}"
    );
}

/// Angular velocity from two rotations h apart: dR = R+ R-^T is about I + [w]x 2h, so w is the
/// vee of the skew part of dR over 2h (exact to first order, no acos cancellation).
fn rotation_rate(plus: &Isometry3<f64>, minus: &Isometry3<f64>, h: f64) -> Vector3<f64> {
    let r: Rotation3<f64> = (plus.rotation * minus.rotation.inverse()).to_rotation_matrix();
    let s = r.matrix() - r.matrix().transpose();
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]) / (4.0 * h)
}

#[test]
fn arm_jacobian_equals_a_finite_difference_of_fk() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(11);
    let h = 1e-6;
    for _ in 0..100 {
        let q = random_q(&mut rng, &m, 0.01);
        let j = arm_jacobian(&m.arm, &q);
        for c in 0..ARM_DOF {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let (tp, tm) = (tool_pose(&m.arm, &qp), tool_pose(&m.arm, &qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = rotation_rate(&tp, &tm, h);
            let col = j.column(c);
            let err = (col.fixed_rows::<3>(0) - v)
                .norm()
                .max((col.fixed_rows::<3>(3) - w).norm());
            assert!(err < 1e-6, "column {c} differs by {err} at {q:?}");
        }
    }
}

/// World pose of the tool for chair pose (x, y, heading) and arm angles q.
fn tool_in_world(m: &RobotModel, x: f64, y: f64, th: f64, q: &[f64; 7]) -> Isometry3<f64> {
    let chair = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * th);
    chair * m.arm_base_in_chair * tool_pose(&m.arm, q)
}

#[test]
fn system_jacobian_chair_columns_match_a_finite_difference_of_moving_the_chair() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(3);
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(&mut rng, &m, 0.01);
        let th: f64 = rng.random_range(-3.0..3.0);
        let j = system_jacobian(&m, &q, th);
        // Driving forward at v: the chair origin moves along its heading.
        let (s, c) = th.sin_cos();
        let fwd = |d: f64| tool_in_world(&m, d * c, d * s, th, &q);
        // Turning in place at omega: the heading changes about the axle midpoint.
        let turn = |d: f64| tool_in_world(&m, 0.0, 0.0, th + d, &q);
        for (col, motion) in [(7usize, &fwd as &dyn Fn(f64) -> Isometry3<f64>), (8, &turn)] {
            let (tp, tm) = (motion(h), motion(-h));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = rotation_rate(&tp, &tm, h);
            let expected = j.column(col);
            let err = (expected.fixed_rows::<3>(0) - v)
                .norm()
                .max((expected.fixed_rows::<3>(3) - w).norm());
            assert!(
                err < 1e-6,
                "chair column {col} differs by {err} (heading {th})"
            );
        }
        // The arm columns are J_A rotated by the heading.
        let ja = arm_jacobian(&m.arm, &q);
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), th);
        for c in 0..ARM_DOF {
            let lin = rot * ja.fixed_view::<3, 1>(0, c).into_owned();
            assert!((j.fixed_view::<3, 1>(0, c) - lin).norm() < 1e-12);
        }
    }
}

#[test]
fn wln_reproduces_the_commanded_twist_away_from_singularities() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(5);
    let params = SrParams::default();
    let mut checked = 0;
    for _ in 0..300 {
        let q = random_q(&mut rng, &m, 0.2);
        let twist =
            Twist::from_fn(|i, _| rng.random_range(-0.1..0.1) * if i < 3 { 1.0 } else { 2.0 });
        let weights = UserWeights {
            arm: std::array::from_fn(|_| rng.random_range(0.5..2.0)),
            chair_linear: rng.random_range(0.5..5.0),
            chair_angular: rng.random_range(0.5..5.0),
        };
        let sol = solve_wln(&m, &q, &twist, &weights, &params);
        if sol.damping > 0.0 {
            continue; // near a singularity the S-R inverse trades accuracy for bounded rates
        }
        let j = system_jacobian(&m, &q, 0.0);
        let residual = (j * sol.rates - twist).norm();
        assert!(residual < 1e-9, "residual {residual} at {q:?}");
        checked += 1;
    }
    assert!(
        checked > 150,
        "only {checked} configurations were away from singularities"
    );
}

#[test]
fn wln_stays_bounded_at_a_singular_configuration() {
    let m = model();
    // All joints at zero: the arm is stretched straight out to the left (rank-deficient J_A).
    let q = [0.0; 7];
    let ja = arm_jacobian(&m.arm, &q);
    assert!(manipulability(&ja) < 1e-9, "q = 0 should be singular");
    let locked_chair = UserWeights::arm_only();
    // Ask for motion along the stretched arm: unreachable for the arm alone.
    let twist = Twist::new(0.0, 0.1, 0.0, 0.0, 0.0, 0.0);
    let sol = solve_wln(&m, &q, &twist, &locked_chair, &SrParams::default());
    assert!(sol.damping > 0.0, "the S-R damping must engage");
    assert!(sol.rates.iter().all(|r| r.is_finite()));
    assert!(sol.rates.amax() < 1.0, "rates blow up: {}", sol.rates);
    // And near (not at) the singularity, the rates stay bounded as well.
    let near = [1e-4, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0];
    let sol = solve_wln(&m, &near, &twist, &locked_chair, &SrParams::default());
    assert!(
        sol.rates.amax() < 1.0,
        "rates blow up near singularity: {}",
        sol.rates
    );
}

#[test]
fn a_joint_at_its_limit_gets_an_infinite_weight_and_does_not_move() {
    let m = model();
    let mut q = [90.0f64, 90.0, 0.0, 90.0, 90.0, 60.0, 0.0].map(f64::to_radians);
    q[5] = m.arm_upper()[5];
    let twist = Twist::new(0.05, 0.02, -0.03, 0.0, 0.0, 0.1);
    let sol = solve_wln(
        &m,
        &q,
        &twist,
        &UserWeights::default(),
        &SrParams::default(),
    );
    assert!(sol.weights[5].is_infinite(), "weight {}", sol.weights[5]);
    assert_eq!(sol.rates[5], 0.0);
    assert!(sol.rates.iter().all(|r| r.is_finite()));
    // The other eight variables still deliver the twist.
    let j = system_jacobian(&m, &q, 0.0);
    assert!((j * sol.rates - twist).norm() < 1e-6);
}

#[test]
fn infinite_user_weights_lock_the_chair() {
    let m = model();
    let q = [90.0f64, 90.0, 0.0, 90.0, 90.0, 60.0, 0.0].map(f64::to_radians);
    let twist = Twist::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let arm_only = UserWeights::arm_only();
    let sol = solve_wln(&m, &q, &twist, &arm_only, &SrParams::default());
    assert_eq!((sol.rates[7], sol.rates[8]), (0.0, 0.0));
    // A heavy arm weight moves the work to the chair instead.
    let chair_mostly = UserWeights {
        arm: [1000.0; 7],
        ..UserWeights::default()
    };
    let sol = solve_wln(&m, &q, &twist, &chair_mostly, &SrParams::default());
    assert!(
        (sol.rates[7] - 0.1).abs() < 1e-3,
        "chair v {}",
        sol.rates[7]
    );
}

#[test]
fn wheel_rates_follow_eq_2_6() {
    let m = model();
    let r = m.chair.wheel_radius_m;
    let [l, rr] = wheel_rates(&m.chair, 1.0, 0.0);
    assert!((l - 1.0 / r).abs() < 1e-12 && (rr - 1.0 / r).abs() < 1e-12);
    let [l, rr] = wheel_rates(&m.chair, 0.0, 1.0);
    let expect = m.chair.track_m / (2.0 * r);
    assert!((l + expect).abs() < 1e-12 && (rr - expect).abs() < 1e-12);
}

#[test]
fn joint_limit_criterion_and_gradient_follow_eq_2_14_and_2_15() {
    let (lo, hi) = (-1.0, 2.0);
    assert!((joint_limit_criterion(0.5, lo, hi) - 1.0).abs() < 1e-12);
    assert_eq!(joint_limit_gradient(0.5, lo, hi), 0.0);
    assert_eq!(joint_limit_gradient(hi, lo, hi), f64::INFINITY);
    assert_eq!(joint_limit_gradient(lo, lo, hi), f64::NEG_INFINITY);
    assert_eq!(joint_limit_criterion(2.5, lo, hi), f64::INFINITY);
    let h = 1e-7;
    for q in [-0.9, -0.2, 0.3, 1.1, 1.9] {
        let fd = (joint_limit_criterion(q + h, lo, hi) - joint_limit_criterion(q - h, lo, hi))
            / (2.0 * h);
        let g = joint_limit_gradient(q, lo, hi);
        assert!(
            (fd - g).abs() < 1e-5 * g.abs().max(1.0),
            "q {q}: {fd} vs {g}"
        );
    }
}

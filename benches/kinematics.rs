//! Cost of forward kinematics, the arm Jacobian and one full 9-DoF weighted least-norm solve
//! with the joint-limit weights (target: the whole solve under 5 microseconds).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use wmra::kinematics::{arm_jacobian, solve_wln, tool_pose, SrParams, Twist, UserWeights};
use wmra::model::RobotModel;

fn kinematics(c: &mut Criterion) {
    let model = RobotModel::load_default().expect("bundled model loads");
    let q = [90.0f64, 80.0, 10.0, 90.0, 85.0, 60.0, 5.0].map(f64::to_radians);
    let twist = Twist::new(0.05, -0.02, 0.01, 0.0, 0.05, 0.1);
    let weights = UserWeights {
        chair_linear: 10.0,
        chair_angular: 10.0,
        ..UserWeights::default()
    };
    let params = SrParams::default();
    c.bench_function("fk_tool_pose", |b| {
        b.iter(|| tool_pose(black_box(&model.arm), black_box(&q)))
    });
    c.bench_function("arm_jacobian_6x7", |b| {
        b.iter(|| arm_jacobian(black_box(&model.arm), black_box(&q)))
    });
    c.bench_function("wln_9dof_solve_with_joint_limits", |b| {
        b.iter(|| {
            solve_wln(
                black_box(&model),
                black_box(&q),
                black_box(&twist),
                black_box(&weights),
                &params,
            )
        })
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);

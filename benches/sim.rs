//! Simulator cost in scenes/kitchen.toml (physics + IR, no camera): one control tick (12 physics
//! steps of 1/240 s), and the real-time factor over 20 simulated seconds of driving.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{SimBackend, CONTROL_PERIOD_S, PHYSICS_DT_S};
use wmra::backend::{Backend, Command};
use wmra::model::RobotModel;

fn kitchen() -> SimBackend {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen.toml");
    let scenario = Scenario::load(&path).expect("kitchen scene loads");
    SimBackend::new(RobotModel::load_default().expect("model loads"), &scenario)
        .expect("world builds")
}

fn drive() -> Command {
    Command {
        chair_v_m_s: 0.2,
        chair_omega_rad_s: 0.05,
        arm_rates_rad_s: [0.05, -0.05, 0.0, 0.05, 0.0, 0.0, 0.05],
        ..Command::stop()
    }
}

fn real_time_factor() {
    let mut b = kitchen();
    let ticks = (20.0 / CONTROL_PERIOD_S) as usize;
    let start = Instant::now();
    for _ in 0..ticks {
        b.write(&drive()).expect("tick");
        black_box(b.read().expect("read"));
    }
    let wall = start.elapsed().as_secs_f64();
    let sim = ticks as f64 * CONTROL_PERIOD_S;
    let steps = sim / PHYSICS_DT_S;
    println!(
        "sim kitchen: {sim:.0} simulated s in {wall:.3} wall s: real-time factor {:.1}x, {:.3} ms per physics step",
        sim / wall,
        wall / steps * 1e3
    );
}

fn sim(c: &mut Criterion) {
    real_time_factor();
    let mut b = kitchen();
    c.bench_function("sim_kitchen_control_tick_12_steps", |bench| {
        bench.iter(|| {
            b.write(&drive()).expect("tick");
            black_box(b.read().expect("read"))
        })
    });
}

criterion_group!(benches, sim);
criterion_main!(benches);

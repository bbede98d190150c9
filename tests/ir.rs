//! The Sharp GP2Y0A21YK model (`wmra::backend::ir_model`) and its simulated sampling
//! (`wmra::backend::sim::ir`), against the datasheet numbers in `shared/reference/wmra-facts.md`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wmra::backend::ir_model::{
    datasheet_fit_distance_m, thesis_approach_distance_m, thesis_grasp_distance_m, IrSensorModel,
    ObstacleLatch, OBSTACLE_CLEAR_V, OBSTACLE_ON_V,
};
use wmra::backend::sim::ir::SimulatedIr;
use wmra::model::{IrModelSpec, RobotModel};

fn spec() -> IrModelSpec {
    let model = RobotModel::load_default().expect("bundled model loads");
    model
        .sensors
        .ir_sensor("ir_gripper")
        .expect("ir_gripper sensor")
        .model
        .clone()
}

fn gripper_model() -> IrSensorModel {
    IrSensorModel::new(&spec())
}

#[test]
fn curve_reproduces_datasheet_typical_points() {
    let m = gripper_model();
    for (d, v) in [
        (0.10, 2.25),
        (0.20, 1.30),
        (0.30, 0.90),
        (0.40, 0.75),
        (0.50, 0.60),
        (0.60, 0.50),
        (0.70, 0.45),
        (0.80, 0.40),
    ] {
        let got = m.volts(Some(d));
        assert!((got - v).abs() < 1e-9, "{d} m: {got} V, datasheet {v} V");
    }
    // Between points: linear interpolation (25 cm halfway between 1.30 and 0.90 V).
    assert!((m.volts(Some(0.25)) - 1.10).abs() < 1e-9);
    assert!(m.volts(Some(0.07)) > 3.0, "peak near 3.1 V at 7 cm");
}

#[test]
fn out_of_curve_inputs_give_sensible_volts() {
    let m = gripper_model();
    let far = m.volts(None);
    assert!((far - 0.25).abs() < 1e-9, "nothing in reach: far end {far}");
    assert_eq!(m.volts(Some(f64::NAN)), far);
    assert_eq!(m.volts(Some(10.0)), far);
    assert_eq!(m.volts(Some(f64::INFINITY)), far);
    assert!((m.volts(Some(-1.0)) - 0.20).abs() < 1e-9);
    assert!((m.volts(Some(f64::NEG_INFINITY)) - 0.20).abs() < 1e-9);
}

#[test]
fn fold_back_near_object_reads_like_far_one() {
    let m = gripper_model();
    let v3 = m.volts(Some(0.03));
    assert!(
        v3 < m.volts(Some(0.10)),
        "3 cm {v3} V must be below the 10 cm output"
    );
    let d = m.distance_m(v3).expect("fold-back volts map to a distance");
    assert!(d > 0.10, "3 cm reads as {d} m, expected beyond 10 cm");
    assert!((m.peak_distance_m() - 0.07).abs() < 1e-12);
}

#[test]
fn round_trip_within_range_and_none_beyond() {
    let m = gripper_model();
    for cm in 10..=80 {
        let d = f64::from(cm) / 100.0;
        let back = m.distance_m(m.volts(Some(d))).expect("in range");
        assert!((back - d).abs() < 1e-3, "{d} m -> {back} m");
        assert!(m.in_range(m.volts(Some(d))), "{d} m in range");
    }
    for d in [0.85, 1.0, 1.5, 3.0] {
        assert_eq!(m.distance_m(m.volts(Some(d))), None, "{d} m beyond range");
    }
    assert_eq!(m.distance_m(m.volts(None)), None);
    assert_eq!(m.distance_m(f64::NAN), None);
    assert_eq!(m.distance_m(f64::INFINITY), None);
    assert_eq!(m.distance_m(-1.0), None);
    // Above the peak: the peak distance, which is outside the specified range.
    assert_eq!(m.distance_m(5.0), Some(0.07));
    assert!(!m.in_range(5.0));
}

#[test]
fn simple_conversions_follow_their_formulas() {
    assert_eq!(thesis_approach_distance_m(2.0), Some(0.25));
    assert_eq!(thesis_grasp_distance_m(2.0), Some(0.5));
    let fit = datasheet_fit_distance_m(0.90).expect("positive volts");
    assert!((fit - 0.27726 * 0.9f64.powf(-1.2045)).abs() < 1e-12);
    assert!((fit - 0.30).abs() < 0.02, "fit at 0.9 V near 30 cm: {fit}");
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(thesis_approach_distance_m(bad), None);
        assert_eq!(thesis_grasp_distance_m(bad), None);
        assert_eq!(datasheet_fit_distance_m(bad), None);
    }
}

#[test]
fn noise_statistics_at_30_cm() {
    let sigma = 0.015;
    let mut ir = SimulatedIr::new(gripper_model(), sigma, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 2000;
    let samples: Vec<f64> = (0..n)
        .map(|i| ir.sample(f64::from(i) * 0.04, Some(0.30), &mut rng))
        .collect();
    let mean = samples.iter().sum::<f64>() / f64::from(n);
    let var = samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / f64::from(n - 1);
    let std = var.sqrt();
    assert!((mean - 0.90).abs() < 0.002, "mean {mean} V");
    assert!((std - sigma).abs() < 0.2 * sigma, "std {std} V");
    assert_eq!(ir.volts(), *samples.last().expect("samples"));
}

#[test]
fn output_is_clamped_and_holds_before_first_reading() {
    let mut ir = SimulatedIr::new(gripper_model(), 10.0, 0.5);
    assert!(
        (ir.volts() - 0.25).abs() < 1e-12,
        "before any reading: nothing in range"
    );
    assert!(!ir.due(0.4));
    assert!(!ir.due(f64::NAN));
    assert!(ir.due(0.5));
    assert_eq!(ir.last_reading_s(), None);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for i in 0..200 {
        let v = ir.sample(0.5 + f64::from(i) * 0.04, Some(0.07), &mut rng);
        assert!((0.0..=3.3).contains(&v), "{v} V outside [0, 3.3]");
    }
    // Bad sigma means no noise, never a panic.
    let mut quiet = SimulatedIr::new(gripper_model(), f64::NAN, f64::NAN);
    assert!((quiet.sample(0.0, Some(0.30), &mut rng) - 0.90).abs() < 1e-12);
    assert!((quiet.sample(f64::NAN, Some(-3.0), &mut rng) - 0.20).abs() < 1e-12);
}

#[test]
fn sampling_period_matches_datasheet() {
    let s = spec();
    let mut ir = SimulatedIr::new(IrSensorModel::new(&s), s.noise_sigma_v, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let dt = 1.0 / 240.0;
    let mut times = Vec::new();
    for step in 0..2400 {
        let t = f64::from(step) * dt;
        if ir.due(t) {
            ir.sample(t, Some(0.30), &mut rng);
            times.push(ir.last_reading_s().expect("just sampled"));
        }
    }
    assert!(times.len() > 200, "{} readings in 10 s", times.len());
    let intervals: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = intervals.iter().sum::<f64>() / intervals.len() as f64;
    assert!((mean - 0.0383).abs() < 0.001, "mean interval {mean} s");
    for iv in &intervals {
        assert!(
            *iv >= 0.5 * s.period_s - 1e-12 && *iv <= s.period_s + s.period_jitter_s + 1e-12,
            "interval {iv} s"
        );
    }
    let shortest = intervals.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        shortest < s.period_s - 0.5 * s.period_jitter_s,
        "intervals do jitter"
    );
}

#[test]
fn beam_directions_fill_the_cone() {
    let s = spec();
    let ir = SimulatedIr::new(IrSensorModel::new(&s), 0.0, 0.0);
    let rays = ir.beam_directions();
    assert_eq!(rays.len(), 13);
    let mut max_angle = 0.0f64;
    for r in &rays {
        assert!((r.norm() - 1.0).abs() < 1e-12, "unit ray {r:?}");
        max_angle = max_angle.max(r.x.clamp(-1.0, 1.0).acos());
    }
    assert!(
        (max_angle - 0.5 * s.beam_full_angle_rad).abs() < 1e-9,
        "{max_angle} rad"
    );
    assert!(
        rays.iter().any(|r| (r.x - 1.0).abs() < 1e-15),
        "the axis is cast"
    );
}

#[test]
fn same_seed_same_readings() {
    let run = |seed: u64| -> Vec<(f64, f64)> {
        let s = spec();
        let mut ir = SimulatedIr::new(IrSensorModel::new(&s), s.noise_sigma_v, 0.01);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for step in 0..1200 {
            let t = f64::from(step) / 240.0;
            if ir.due(t) {
                let d = 0.1 + 0.5 * (t / 5.0);
                let v = ir.sample(t, Some(d), &mut rng);
                out.push((ir.last_reading_s().expect("sampled"), v));
            }
        }
        out
    };
    let a = run(3);
    assert!(!a.is_empty());
    assert_eq!(a, run(3));
    assert_ne!(a, run(4));
}

#[test]
fn obstacle_latch_hysteresis() {
    assert_eq!((OBSTACLE_ON_V, OBSTACLE_CLEAR_V), (0.75, 0.525));
    let mut latch = ObstacleLatch::new();
    assert!(!latch.update(0.6), "off until above the on threshold");
    assert!(latch.update(0.76));
    assert!(latch.update(0.6), "stays on inside the band");
    assert!(latch.update(f64::NAN), "NaN keeps the state");
    assert!(!latch.update(0.5));
    assert!(!latch.is_on());
}

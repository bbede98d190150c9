//! The approach weights, the potential field, the distance fusion and the Cartesian move.

use nalgebra::{Isometry3, Translation3, Vector3};
use wmra::control::approach::{approach_step, ApproachInput, ApproachParams};
use wmra::control::cartesian::{move_tool_toward, CartesianGains};
use wmra::control::distance::{distance_from_size, fuse};
use wmra::control::potential_field::{
    steer, zone_heading, zone_repulsions, FieldParams, RangeReading, Steering, ZONES,
};
use wmra::control::weights::{arm_weight, chair_rotation_weight, chair_translation_weight};
use wmra::kinematics::{system_jacobian, tool_pose, SystemRates};
use wmra::model::RobotModel;

use wmra::backend::sim::START_ARM_Q_DEG as START_Q_DEG;

#[test]
fn approach_weights_favour_the_chair_far_away_and_the_arm_near() {
    let (zi, lx, la) = (2.7, 1.0, 4.0);
    let (far_x, far_arm) = (chair_translation_weight(zi, 2.7, lx), arm_weight(2.7, la));
    let (near_x, near_arm) = (chair_translation_weight(zi, 0.5, lx), arm_weight(0.5, la));
    assert!(far_arm > 5.0 * far_x, "far: arm {far_arm} chair {far_x}");
    assert!(
        near_x > 2.0 * near_arm,
        "near: arm {near_arm} chair {near_x}"
    );
    // Eq. 3.3: rotation weight large when centred, small when far off-centre.
    assert!(
        chair_rotation_weight(320.0, 2.0, 1.0) > 50.0 * chair_rotation_weight(320.0, 200.0, 1.0)
    );
}

fn readings(front_left: Option<f64>, front_right: Option<f64>) -> Vec<RangeReading> {
    let r = |deg: f64, d| RangeReading {
        heading_rad: deg.to_radians(),
        distance_m: d,
    };
    vec![
        r(60.0, None),
        r(15.0, front_left),
        r(-15.0, front_right),
        r(-60.0, None),
    ]
}

#[test]
fn with_nothing_near_the_field_heads_for_the_goal() {
    let p = FieldParams::default();
    let rep = zone_repulsions(&readings(None, None), &p);
    assert!(rep.iter().all(|r| *r == 0.0));
    match steer(0.1, &rep, 600.0, 320.0, 1.0, &p) {
        Steering::Heading {
            heading_rad,
            clearance,
        } => {
            assert_eq!(heading_rad, 0.1);
            assert_eq!(clearance, 1.0);
        }
        Steering::Blocked => panic!("nothing is near"),
    }
}

#[test]
fn an_obstacle_ahead_left_steers_the_chair_right() {
    let p = FieldParams::default();
    let rep = zone_repulsions(&readings(Some(0.3), None), &p);
    match steer(0.05, &rep, 600.0, 320.0, 1.0, &p) {
        Steering::Heading { heading_rad, .. } => {
            assert!(
                heading_rad < 0.0,
                "should turn right, heading {heading_rad}"
            );
        }
        Steering::Blocked => panic!("the right is free"),
    }
}

#[test]
fn every_zone_blocked_stops_for_teleoperation() {
    let p = FieldParams::default();
    let all: Vec<RangeReading> = (0..ZONES)
        .map(|i| RangeReading {
            heading_rad: zone_heading(i),
            distance_m: Some(0.12),
        })
        .collect();
    let rep = zone_repulsions(&all, &p);
    assert_eq!(steer(0.0, &rep, 600.0, 320.0, 1.0, &p), Steering::Blocked);
}

#[test]
fn fusion_drops_a_fold_back_reading_trusts_a_nearer_one_and_blends_agreeing_ones() {
    // A 4 cm fold-back reads like ~14 cm; the visual cue says 0.05 m.
    assert_eq!(fuse(Some(0.14), Some(0.05)), Some(0.05));
    let blended = fuse(Some(0.52), Some(0.50)).unwrap();
    assert!(blended > 0.50 && blended < 0.52);
    // An IR reading nearer than the coarse visual cue is believed.
    assert_eq!(fuse(Some(0.5), Some(1.6)), Some(0.5));
    assert_eq!(fuse(None, Some(0.4)), Some(0.4));
    assert_eq!(fuse(Some(0.4), None), Some(0.4));
    assert_eq!(distance_from_size(600.0, 0.19, 114.0), Some(1.0));
}

#[test]
fn far_away_the_chair_does_the_driving_and_near_the_arm_does_more() {
    let m = RobotModel::load_default().unwrap();
    let q = START_Q_DEG.map(f64::to_radians);
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let platform = readings(None, None);
    let run = |z: f64| {
        let input = ApproachInput {
            q: &q,
            centroid_px: [k.cx_px + 40.0, k.cy_px],
            intrinsics: &k,
            distance_m: z,
            initial_distance_m: 2.7,
            platform: &platform,
        };
        approach_step(&m, &input, &ApproachParams::default()).unwrap()
    };
    // The share of the tool's linear velocity the chair's two columns deliver.
    let j = system_jacobian(&m, &q, 0.0);
    let chair_share = |rates: &[f64; 9]| {
        let total = j * SystemRates::from_column_slice(rates);
        let mut chair_only = *rates;
        chair_only[..7].iter_mut().for_each(|r| *r = 0.0);
        let by_chair = j * SystemRates::from_column_slice(&chair_only);
        by_chair.fixed_rows::<3>(0).dot(&total.fixed_rows::<3>(0))
            / total.fixed_rows::<3>(0).norm_squared()
    };
    let far = run(2.7);
    let arm_far: f64 = far.rates[..7].iter().map(|r| r.abs()).sum();
    assert!(far.rates[7] > 0.2, "chair forward {}", far.rates[7]);
    assert!(
        chair_share(&far.rates) > 0.85,
        "chair share far {}",
        chair_share(&far.rates)
    );
    let near = run(0.35);
    let arm_near: f64 = near.rates[..7].iter().map(|r| r.abs()).sum();
    assert!(
        arm_near > 2.0 * arm_far,
        "arm near {arm_near} vs far {arm_far}"
    );
    assert!(
        chair_share(&near.rates) < chair_share(&far.rates) - 0.2,
        "chair share near {}",
        chair_share(&near.rates)
    );
    assert!(
        near.rates[7].abs() < far.rates[7],
        "chair slows near the goal"
    );
    // The goal is right of centre (u > cx): the chair turns right.
    assert!(far.rates[8] < 0.0, "omega {}", far.rates[8]);
}

#[test]
fn cartesian_move_reaches_its_target() {
    let m = RobotModel::load_default().unwrap();
    let mut q = START_Q_DEG.map(f64::to_radians);
    let start = tool_pose(&m.arm, &q);
    let target = Isometry3::from_parts(
        Translation3::from(start.translation.vector + Vector3::new(-0.1, 0.15, 0.1)),
        start.rotation,
    );
    let mut err = f64::INFINITY;
    for _ in 0..400 {
        let step = move_tool_toward(&m, &q, &target, true, &CartesianGains::default());
        err = step.position_error_m;
        for (qi, rate) in q.iter_mut().zip(step.rates) {
            *qi += rate * 0.05;
        }
    }
    assert!(err < 1e-3, "position error {err} m");
}

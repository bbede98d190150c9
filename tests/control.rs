//! The approach weights, the potential field, the distance fusion and the Cartesian move.

use nalgebra::{Isometry3, Translation3, Vector3};
use wmra::control::approach::{
    approach_step, camera_in_tool, centroid_row_for_grasp_height, line_offset, line_up_velocity,
    ApproachInput, ApproachOutput, ApproachParams,
};
use wmra::control::cartesian::{move_tool_toward, CartesianGains};
use wmra::control::distance::{distance_from_size, fuse};
use wmra::control::obstacle_map::{MapParams, ObstacleMap};
use wmra::control::odometry::{Odometry, Pose2};
use wmra::control::potential_field::{
    detour, free_distance, steer, zone_field, FieldParams, Side, Steering,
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

/// The zone field and steering for a goal at `goal` (rad) with `points` mapped (base_link, m).
fn steer_among(points: &[[f64; 2]], goal: f64, commit: Option<Side>) -> Steering {
    let p = FieldParams::default();
    let field = zone_field(points, goal, &p);
    steer(&field, points, 600.0, 320.0, 1.0, commit, &p)
}

#[test]
fn with_nothing_near_the_field_heads_for_the_goal() {
    let p = FieldParams::default();
    let field = zone_field(&[], 0.1, &p);
    assert!(field.repulsion.iter().all(|r| *r == 0.0));
    match steer_among(&[], 0.1, None) {
        Steering::Heading {
            heading_rad,
            clearance,
            side,
        } => {
            assert_eq!(heading_rad, 0.1);
            assert_eq!(clearance, 1.0);
            assert_eq!(side, None);
        }
        Steering::Blocked => panic!("nothing is near"),
    }
}

#[test]
fn an_obstacle_ahead_left_steers_the_chair_right_and_it_keeps_to_that_side() {
    // A box face 0.3 m ahead of the footrest, from the centre line to 0.5 m left.
    let face: Vec<[f64; 2]> = (0..=10).map(|i| [0.95, 0.05 * f64::from(i)]).collect();
    let side = match steer_among(&face, 0.05, None) {
        Steering::Heading {
            heading_rad, side, ..
        } => {
            assert!(
                heading_rad < -0.3,
                "should turn right, heading {heading_rad}"
            );
            side
        }
        Steering::Blocked => panic!("the right is free"),
    };
    assert_eq!(side, Some(Side::Right));
    // An obstacle straight ahead, symmetric: committed to the left it goes left.
    let wall: Vec<[f64; 2]> = (-10..=10).map(|i| [0.95, 0.05 * f64::from(i)]).collect();
    match steer_among(&wall, 0.0, Some(Side::Left)) {
        Steering::Heading { heading_rad, .. } => assert!(heading_rad > 0.3, "{heading_rad}"),
        Steering::Blocked => panic!("the sides are free"),
    }
}

/// Fixed bug: beside the obstacle scene's box (its side 12 cm from the chair's left, from
/// 0.3 m behind the axle to 0.1 m ahead of it), every zone was blocked: any turn in place swept
/// a corner of the chair into the box. The chair halted and the trial failed after three
/// re-selections, though the way straight on was open.
#[test]
fn beside_a_box_with_every_turn_blocked_the_chair_drives_straight_on() {
    let side: Vec<[f64; 2]> = (0..=8)
        .map(|i| [-0.3 + 0.05 * f64::from(i), 0.49])
        .collect();
    let p = FieldParams::default();
    let field = zone_field(&side, 0.38, &p);
    // Every zone within the 80 deg the steering may deviate from the goal is blocked.
    let candidates = (0..field.repulsion.len())
        .filter(|&i| (field.heading_rad[i] - 0.38).abs() <= 80f64.to_radians());
    assert!(
        candidates.clone().count() > 0
            && candidates
                .clone()
                .all(|i| field.repulsion[i] >= p.blocked()),
        "every zone should be blocked: {:?}",
        field.repulsion
    );
    match steer_among(&side, 0.38, Some(Side::Right)) {
        Steering::Heading {
            heading_rad, side, ..
        } => {
            assert_eq!(heading_rad, 0.0);
            assert_eq!(side, Some(Side::Right));
        }
        Steering::Blocked => panic!("straight on is open"),
    }
    // With the way ahead shut too, it is blocked.
    let mut boxed = side.clone();
    boxed.extend((-6..=6).map(|i| [0.75, 0.05 * f64::from(i)]));
    assert_eq!(
        steer_among(&boxed, 0.38, Some(Side::Right)),
        Steering::Blocked
    );
}

#[test]
fn the_side_is_the_shorter_detour_not_the_zone_that_wins_by_a_hair() {
    // The regression: a box seen only left of the centre line (the front-left sensor's hits),
    // the goal 4 mrad to the left. The zones two either side of the goal's were within 1 % of
    // each other and the left one won: the chair went the long way round the box.
    let face: Vec<[f64; 2]> = (0..=6).map(|i| [1.0, 0.1 + 0.05 * f64::from(i)]).collect();
    let p = FieldParams::default();
    let right = detour(&face, 0.004, Side::Right, &p).unwrap();
    let left = detour(&face, 0.004, Side::Left, &p).unwrap();
    assert!(right < left, "right {right} left {left}");
    match steer_among(&face, 0.004, None) {
        Steering::Heading { side, .. } => assert_eq!(side, Some(Side::Right)),
        Steering::Blocked => panic!("the right is free"),
    }
}

#[test]
fn the_line_up_backs_off_and_moves_onto_the_approach_line_before_advancing() {
    let goal = Vector3::new(1.0, 0.0, 0.3);
    // 0.15 m right of the line, 0.1 m before the goal: back off and move left.
    let off = Vector3::new(0.9, -0.15, 0.3);
    assert!((line_offset(&off, &goal, 0.0) + 0.15).abs() < 1e-12);
    let v = line_up_velocity(&off, &goal, 0.0, 0.4, 0.3);
    assert!(v.x < 0.0 && v.y > 0.0, "{v:?}");
    // On the line: straight on toward the goal, nothing sideways.
    let on = Vector3::new(0.7, 0.0, 0.3);
    let v = line_up_velocity(&on, &goal, 0.0, 0.4, 0.3);
    assert!(v.x > 0.0 && v.y.abs() < 1e-12, "{v:?}");
    // The same along a line at 90 deg.
    let v = line_up_velocity(
        &Vector3::new(0.0, -0.3, 0.3),
        &Vector3::zeros(),
        std::f64::consts::FRAC_PI_2,
        0.4,
        0.3,
    );
    assert!(v.y > 0.0 && v.x.abs() < 1e-6, "{v:?}");
}

#[test]
fn free_distance_follows_the_turned_footprint() {
    let p = FieldParams::default();
    let f = p.footprint;
    // Straight ahead 1 m beyond the front: 1 m free; beside the chair, not in the way ahead.
    let ahead = [f.front_m + 1.0, 0.0];
    assert!((free_distance(&[ahead], 0.0, &p).unwrap() - 1.0).abs() < 1e-9);
    let beside = [0.2, f.left_m + p.margin_m + 0.05];
    assert_eq!(free_distance(&[beside], 0.0, &p), None);
    // Turning left onto 90 deg would sweep the chair's front into it.
    assert_eq!(free_distance(&[beside], 1.5, &p), Some(0.0));
}

#[test]
fn every_zone_blocked_stops_for_teleoperation() {
    // A ring 0.15 m outside the footprint's front corners: every heading is blocked.
    let ring: Vec<[f64; 2]> = (0..72)
        .map(|i| {
            let a = f64::from(i) * 5f64.to_radians();
            [0.75 * a.cos(), 0.75 * a.sin()]
        })
        .collect();
    assert_eq!(steer_among(&ring, 0.0, None), Steering::Blocked);
}

#[test]
fn odometry_integrates_the_wheel_encoders() {
    let m = RobotModel::load_default().unwrap();
    let g = &m.chair;
    let mut odo = Odometry::default();
    odo.update(g, [0.0, 0.0]);
    // 1 m straight on: both wheels turn 1 / r rad.
    let turn = 1.0 / g.wheel_radius_m;
    let p = odo.update(g, [turn, turn]);
    assert!((p.x_m - 1.0).abs() < 1e-9 && p.y_m.abs() < 1e-9 && p.yaw_rad.abs() < 1e-9);
    // A quarter turn in place to the left: the right wheel forward, the left back.
    let arc = std::f64::consts::FRAC_PI_4 * g.track_m / g.wheel_radius_m;
    let p = odo.update(g, [turn - arc, turn + arc]);
    assert!(
        (p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
        "{p:?}"
    );
    assert!((p.x_m - 1.0).abs() < 1e-9, "{p:?}");
}

#[test]
fn the_obstacle_map_keeps_a_point_in_place_as_the_chair_moves_and_forgets_it_later() {
    let mut map = ObstacleMap::new(MapParams::default());
    let start = Pose2::default();
    // A sensor at (0.6, 0) looking straight ahead sees something 0.3 m away.
    map.add(0.0, &start, [0.6, 0.0], 0.0, 0.3);
    let moved = Pose2 {
        x_m: 0.5,
        y_m: 0.0,
        yaw_rad: std::f64::consts::FRAC_PI_2,
    };
    let p = map.points_in_chair(1.0, &moved);
    assert_eq!(p.len(), 1);
    // 0.4 m ahead of the chair's new position in the old frame, i.e. on its right now.
    assert!(
        (p[0][0]).abs() < 1e-9 && (p[0][1] + 0.4).abs() < 1e-9,
        "{p:?}"
    );
    assert!(map.points_in_chair(1000.0, &moved).is_empty());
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

/// One approach cycle at arm angles `q` with a 0.27 m tall goal `u_offset_px` right of the
/// image centre, at the row where the approach holds it (the paddles at the grasp height),
/// `z_m` away (first seen `z_initial_m` away), with `obstacles_m` mapped (base_link, m).
fn approach_at(
    m: &RobotModel,
    q: &[f64; 7],
    u_offset_px: f64,
    z_m: f64,
    z_initial_m: f64,
    obstacles_m: &[[f64; 2]],
) -> ApproachOutput {
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let sight_above_tool = -camera_in_tool(m).unwrap().translation.y;
    let input = ApproachInput {
        q,
        centroid_px: [
            k.cx_px + u_offset_px,
            centroid_row_for_grasp_height(&k, sight_above_tool, 0.27, z_m),
        ],
        intrinsics: &k,
        distance_m: z_m,
        initial_distance_m: z_initial_m,
        obstacles_m,
        commit: None,
        goal_height_m: 0.27,
        approach_yaw_rad: None,
        hold_chair: false,
        arm_finish_allowed: true,
        hold_grasp_height: false,
    };
    approach_step(m, &input, &ApproachParams::default()).unwrap()
}

#[test]
fn far_away_the_chair_does_the_driving_and_near_the_arm_does_more() {
    let m = RobotModel::load_default().unwrap();
    let q = START_Q_DEG.map(f64::to_radians);
    // The goal right of centre, at the row where the approach holds it (the paddles at the
    // grasp height), so only the distance changes between the runs.
    let run = |z: f64| approach_at(&m, &q, 40.0, z, 2.7, &[]);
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
fn while_avoiding_near_the_goal_the_arm_draws_the_tool_back() {
    // The regression: passing the box, the chair turned back toward the goal with the tool a
    // metre ahead, and the open paddles swept the bottle beside the goal (7 of 12 obstacle
    // trials). Within 0.8 m of the goal the arm now draws the tool back along the sight line.
    let m = RobotModel::load_default().unwrap();
    let q = START_Q_DEG.map(f64::to_radians);
    // A box face 0.3 m ahead of the footrest across the centre line: the chair steers aside.
    let face: Vec<[f64; 2]> = (-2..=10).map(|i| [0.95, 0.05 * f64::from(i)]).collect();
    let j = system_jacobian(&m, &q, 0.0);
    let forward = tool_pose(&m.arm, &q).rotation * Vector3::z();
    let arm_along_sight = |z: f64| {
        let out = approach_at(&m, &q, 0.0, z, 2.0, &face);
        assert!(
            matches!(out.steering, Steering::Heading { side: Some(_), .. }),
            "{:?}",
            out.steering
        );
        let mut arm = out.rates;
        arm[7] = 0.0;
        arm[8] = 0.0;
        let v = j * SystemRates::from_column_slice(&arm);
        Vector3::new(v[0], v[1], 0.0).dot(&Vector3::new(forward.x, forward.y, 0.0).normalize())
    };
    let near = arm_along_sight(0.5);
    let far = arm_along_sight(1.2);
    assert!(
        near < -0.05,
        "near: the arm moves the tool {near} m/s along the sight"
    );
    assert!(
        far > -0.02,
        "far: the arm moves the tool {far} m/s along the sight"
    );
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

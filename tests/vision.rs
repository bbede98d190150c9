//! Vision tests (thesis 3.1, 4.1, 4.2) on synthetic images drawn with OpenCV and on pure geometry.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3, Vector6};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wmra::backend::CameraFrame;
use wmra::model::CameraIntrinsics;
use wmra::vision::camshift::ERRANT_JUMP_PX;
use wmra::vision::ibvs::{
    normalized_point, point_interaction_matrix, stacked_interaction_matrix, CONVERGED_CYCLES,
    CONVERGED_LINEAR_M_S, STALL_CYCLES, STALL_LINEAR_M_S,
};
use wmra::vision::image::{mat_to_frame, rgb_to_mat};
use wmra::vision::matcher::{apply_homography, cluster_inliers, passes_ratio_test};
use wmra::vision::{
    camera_twist_to_tool, match_goal, match_goal_with, CamShiftTracker, GoalDatabase,
    IbvsController, LostReason, MatchFilter, PixelRect, TrackUpdate, VisionError,
};

// ---------------------------------------------------------------- image helpers

fn rgb(r: f64, g: f64, b: f64) -> Scalar {
    Scalar::new(r, g, b, 0.0)
}

fn blank(width: i32, height: i32, colour: Scalar) -> Mat {
    Mat::new_rows_cols_with_default(height, width, CV_8UC3, colour).unwrap()
}

fn frame(mat: &Mat) -> CameraFrame {
    mat_to_frame(mat, 0.0).unwrap()
}

/// A grey (zero-saturation) random block texture.
fn grey_texture(width: i32, height: i32, seed: u64) -> Mat {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = blank(width, height, rgb(128.0, 128.0, 128.0));
    for _ in 0..300 {
        let g = f64::from(rng.random_range(30..230));
        let r = Rect::new(
            rng.random_range(0..width),
            rng.random_range(0..height),
            rng.random_range(4..40),
            rng.random_range(4..40),
        );
        imgproc::rectangle(&mut m, r, rgb(g, g, g), -1, imgproc::LINE_8, 0).unwrap();
    }
    m
}

fn random_colour(rng: &mut ChaCha8Rng) -> Scalar {
    rgb(
        f64::from(rng.random_range(0..256)),
        f64::from(rng.random_range(0..256)),
        f64::from(rng.random_range(0..256)),
    )
}

/// A colourful random texture of rectangles, circles, lines and words.
fn colour_texture(width: i32, height: i32, seed: u64, words: &[&str]) -> Mat {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bg = random_colour(&mut rng);
    let mut m = blank(width, height, bg);
    for _ in 0..50 {
        let c = random_colour(&mut rng);
        let r = Rect::new(
            rng.random_range(-20..width),
            rng.random_range(-20..height),
            rng.random_range(5..60),
            rng.random_range(5..60),
        );
        imgproc::rectangle(&mut m, r, c, -1, imgproc::LINE_AA, 0).unwrap();
    }
    for _ in 0..40 {
        let c = random_colour(&mut rng);
        let p = Point::new(rng.random_range(0..width), rng.random_range(0..height));
        let rad = rng.random_range(3..25);
        imgproc::circle(&mut m, p, rad, c, -1, imgproc::LINE_AA, 0).unwrap();
    }
    for _ in 0..20 {
        let c = random_colour(&mut rng);
        let p0 = Point::new(rng.random_range(0..width), rng.random_range(0..height));
        let p1 = Point::new(rng.random_range(0..width), rng.random_range(0..height));
        imgproc::line(&mut m, p0, p1, c, 2, imgproc::LINE_AA, 0).unwrap();
    }
    for w in words {
        let c = random_colour(&mut rng);
        let p = Point::new(
            rng.random_range(0..width - 60),
            rng.random_range(20..height),
        );
        let scale = rng.random_range(0.5..1.2);
        imgproc::put_text(
            &mut m,
            w,
            p,
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            c,
            2,
            imgproc::LINE_AA,
            false,
        )
        .unwrap();
    }
    m
}

fn label() -> Mat {
    colour_texture(320, 240, 7, &["CEREAL", "500 g", "Oat", "USF"])
}

fn clutter(seed: u64) -> Mat {
    colour_texture(320, 240, seed, &["milk", "2011"])
}

const LABEL_SCALE: f64 = 0.7;
const LABEL_OFFSET: [f64; 2] = [60.0, 40.0];

/// Clutter with the label resized by LABEL_SCALE pasted at LABEL_OFFSET; returns the scene
/// and the true goal px -> scene px map (pixel centres onto pixel centres).
fn scene_with_label() -> (Mat, impl Fn([f64; 2]) -> [f64; 2]) {
    let mut scene = clutter(99);
    let mut small = Mat::default();
    let size = Size::new((320.0 * LABEL_SCALE) as i32, (240.0 * LABEL_SCALE) as i32);
    imgproc::resize(&label(), &mut small, size, 0.0, 0.0, imgproc::INTER_AREA).unwrap();
    let roi = Rect::new(
        LABEL_OFFSET[0] as i32,
        LABEL_OFFSET[1] as i32,
        size.width,
        size.height,
    );
    let mut dst = Mat::roi_mut(&mut scene, roi).unwrap();
    small.copy_to(&mut dst).unwrap();
    let sx = f64::from(size.width) / 320.0;
    let sy = f64::from(size.height) / 240.0;
    let truth = move |p: [f64; 2]| {
        [
            (p[0] + 0.5) * sx - 0.5 + LABEL_OFFSET[0],
            (p[1] + 0.5) * sy - 0.5 + LABEL_OFFSET[1],
        ]
    };
    (scene, truth)
}

fn max_corner_error(h: &[[f64; 3]; 3], truth: &dyn Fn([f64; 2]) -> [f64; 2]) -> f64 {
    [[0.0, 0.0], [319.0, 0.0], [319.0, 239.0], [0.0, 239.0]]
        .iter()
        .map(|&c| {
            let got = apply_homography(h, c).expect("finite homography");
            let want = truth(c);
            ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------- CamShift (thesis 3.1)

const BLOB_RADIUS: i32 = 40;
const BLOB_V: f64 = 220.0;

fn blob_frame(u: f64, seed: u64) -> CameraFrame {
    let mut m = grey_texture(640, 480, seed);
    // A blue distractor far from the path.
    imgproc::rectangle(
        &mut m,
        Rect::new(500, 380, 60, 60),
        rgb(20.0, 40.0, 230.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    imgproc::circle(
        &mut m,
        Point::new(u.round() as i32, BLOB_V as i32),
        BLOB_RADIUS,
        rgb(230.0, 50.0, 30.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    frame(&m)
}

#[test]
fn camshift_follows_moving_blob_then_flags_errant_jump() {
    let u0 = 150.0;
    let mut tracker = CamShiftTracker::select(&blob_frame(u0, 1), u0, BLOB_V, 15).unwrap();
    let mut u = u0;
    for k in 1..=40u64 {
        u += 5.0;
        match tracker.update(&blob_frame(u, 1 + k)) {
            TrackUpdate::Tracked(t) => {
                let err =
                    ((t.centroid_px[0] - u).powi(2) + (t.centroid_px[1] - BLOB_V).powi(2)).sqrt();
                assert!(
                    err < 3.0,
                    "frame {k}: centroid {:?} vs ({u}, {BLOB_V})",
                    t.centroid_px
                );
                let true_area = std::f64::consts::PI * f64::from(BLOB_RADIUS).powi(2);
                assert!(
                    (t.area_px / true_area - 1.0).abs() < 0.3,
                    "area {} vs {true_area}",
                    t.area_px
                );
            }
            TrackUpdate::Lost(r) => panic!("lost at frame {k}: {r:?}"),
        }
    }
    // A 60 px jump in one frame is the thesis's errant centroid.
    match tracker.update(&blob_frame(u + 60.0, 100)) {
        TrackUpdate::Lost(LostReason::ErrantCentroid { jump_px }) => {
            assert!(jump_px > ERRANT_JUMP_PX && jump_px < 70.0, "jump {jump_px}")
        }
        other => panic!("expected an errant centroid, got {other:?}"),
    }
    // Lost is final until the user re-selects.
    assert!(tracker.is_lost());
    assert!(matches!(
        tracker.update(&blob_frame(u + 60.0, 101)),
        TrackUpdate::Lost(LostReason::ErrantCentroid { .. })
    ));
}

#[test]
fn camshift_reports_no_mass_on_empty_frame_and_rejects_bad_selections() {
    let mut tracker = CamShiftTracker::select(&blob_frame(200.0, 1), 200.0, BLOB_V, 10).unwrap();
    let empty = frame(&grey_texture(640, 480, 5));
    match tracker.update(&empty) {
        TrackUpdate::Lost(LostReason::NoMass | LostReason::WindowCollapsed) => {}
        other => panic!("expected NoMass/WindowCollapsed, got {other:?}"),
    }
    // A grey selection has no hue to track.
    assert_eq!(
        CamShiftTracker::select(&empty, 100.0, 100.0, 10).unwrap_err(),
        VisionError::NoColour
    );
    // Clicks outside the image and malformed buffers are errors, not panics.
    assert!(matches!(
        CamShiftTracker::select(&empty, 700.0, 100.0, 10),
        Err(VisionError::BadSelection { .. })
    ));
    let broken = CameraFrame {
        t_s: 0.0,
        width_px: 640,
        height_px: 480,
        rgb: vec![0; 17],
    };
    assert!(matches!(
        CamShiftTracker::select(&broken, 10.0, 10.0, 5),
        Err(VisionError::BadImage { .. })
    ));
    let mut t2 = CamShiftTracker::select(&blob_frame(200.0, 1), 200.0, BLOB_V, 10).unwrap();
    assert!(matches!(
        t2.update(&broken),
        TrackUpdate::Lost(LostReason::BadFrame(_))
    ));
    assert!(rgb_to_mat(0, 0, &[]).is_err());
}

// ---------------------------------------------------------------- SIFT (thesis 4.1)

#[test]
fn sift_goal_matches_shifted_scaled_label_in_clutter() {
    let mut db = GoalDatabase::new();
    let t0 = Instant::now();
    let n = db
        .enroll("cereal", &frame(&label()))
        .unwrap()
        .keypoint_count();
    let enroll_ms = t0.elapsed().as_secs_f64() * 1e3;
    assert!(n >= 50, "only {n} keypoints in the enrolled 320x240 label");
    let goal = db.get("cereal").unwrap();
    assert_eq!(db.ids().collect::<Vec<_>>(), vec!["cereal"]);

    let (scene, truth) = scene_with_label();
    let scene_frame = frame(&scene);
    let runs = 5;
    let t1 = Instant::now();
    let mut m = match_goal(goal, &scene_frame, None).unwrap();
    for _ in 1..runs {
        m = match_goal(goal, &scene_frame, None).unwrap();
    }
    let match_ms = t1.elapsed().as_secs_f64() * 1e3 / f64::from(runs);
    eprintln!(
        "SIFT enroll (320x240): {enroll_ms:.1} ms; match_goal per 320x240 frame: {match_ms:.1} ms; \
         {n} goal keypoints, {} ratio-test, {} cluster, {} RANSAC inliers",
        m.ratio_test_matches,
        m.cluster_matches,
        m.pairs.len()
    );
    assert!(m.pairs.len() >= 20, "{} inliers", m.pairs.len());
    let h = m.homography.expect("homography");
    let err = max_corner_error(&h, &truth);
    assert!(err < 3.0, "corner error {err} px");
    // Every returned pair is consistent with the truth.
    for (g, f) in &m.pairs {
        let want = truth(*g);
        assert!((f[0] - want[0]).abs() < 4.0 && (f[1] - want[1]).abs() < 4.0);
    }
    // Determinism.
    assert_eq!(m, match_goal(goal, &scene_frame, None).unwrap());
}

#[test]
fn sift_scales_back_from_larger_frames() {
    let mut db = GoalDatabase::new();
    db.enroll("cereal", &frame(&label())).unwrap();
    let goal = db.get("cereal").unwrap();
    let (scene, truth) = scene_with_label();
    let mut big = Mat::default();
    imgproc::resize(
        &scene,
        &mut big,
        Size::new(640, 480),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )
    .unwrap();
    let t = Instant::now();
    let m = match_goal(goal, &frame(&big), None).unwrap();
    eprintln!(
        "match_goal on a 640x480 frame (resized to 320x240): {:.1} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let truth_big = |p: [f64; 2]| {
        let s = truth(p);
        [(s[0] + 0.5) * 2.0 - 0.5, (s[1] + 0.5) * 2.0 - 0.5]
    };
    let err = max_corner_error(&m.homography.expect("homography"), &truth_big);
    assert!(err < 6.0, "corner error {err} px at 640x480");
}

#[test]
fn sift_without_object_gives_no_features() {
    let mut db = GoalDatabase::new();
    db.enroll("cereal", &frame(&label())).unwrap();
    let goal = db.get("cereal").unwrap();
    for seed in [99, 123, 456] {
        let r = match_goal(goal, &frame(&clutter(seed)), None);
        assert!(
            matches!(r, Err(VisionError::NoFeatures { .. })),
            "clutter {seed}: {r:?}"
        );
    }
    let flat = frame(&blank(320, 240, rgb(90.0, 90.0, 90.0)));
    assert!(matches!(
        match_goal(goal, &flat, None),
        Err(VisionError::NoFeatures { .. })
    ));
}

#[test]
fn sift_region_search() {
    let mut db = GoalDatabase::new();
    db.enroll("cereal", &frame(&label())).unwrap();
    let goal = db.get("cereal").unwrap();
    let (scene, truth) = scene_with_label();
    let f = frame(&scene);
    let region = PixelRect {
        u_px: 45,
        v_px: 25,
        width_px: 260,
        height_px: 200,
    };
    let t = Instant::now();
    let m = match_goal(goal, &f, Some(region)).unwrap();
    eprintln!(
        "match_goal in a 260x200 region: {:.1} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let err = max_corner_error(&m.homography.expect("homography"), &truth);
    assert!(err < 3.0, "corner error {err} px");
    for (_, p) in &m.pairs {
        assert!(p[0] >= 45.0 && p[0] < 305.0 && p[1] >= 25.0 && p[1] < 225.0);
    }
    // A region away from the object (right edge strip) or outside the image finds nothing.
    let away = PixelRect {
        u_px: 288,
        v_px: 0,
        width_px: 32,
        height_px: 240,
    };
    assert!(matches!(
        match_goal(goal, &f, Some(away)),
        Err(VisionError::NoFeatures { .. })
    ));
    let outside = PixelRect {
        u_px: 1000,
        v_px: 1000,
        width_px: 10,
        height_px: 10,
    };
    assert!(matches!(
        match_goal(goal, &f, Some(outside)),
        Err(VisionError::NoFeatures { .. })
    ));
}

// ---------------------------------------------------------------- IBVS (thesis 4.2)

fn intrinsics() -> CameraIntrinsics {
    CameraIntrinsics {
        width_px: 640,
        height_px: 480,
        fx_px: 525.0,
        fy_px: 520.0,
        cx_px: 319.5,
        cy_px: 239.5,
        rate_hz: 20.0,
    }
}

/// The camera moved by the twist `xi` applied for "time" `eps` in its own frame.
fn body_motion(xi: &Vector6<f64>, eps: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(eps * xi.fixed_rows::<3>(0).into_owned()),
        UnitQuaternion::from_scaled_axis(eps * xi.fixed_rows::<3>(3).into_owned()),
    )
}

fn project_normalized(p: &Point3<f64>) -> Vector2<f64> {
    Vector2::new(p.x / p.z, p.y / p.z)
}

#[test]
fn interaction_matrix_matches_finite_difference() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let p = Point3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.4..1.5),
        );
        let xi = Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let h = 1e-5;
        let s = |eps: f64| project_normalized(&(body_motion(&xi, eps).inverse() * p));
        let fd = (s(h) - s(-h)) / (2.0 * h);
        let x0 = s(0.0);
        let l = point_interaction_matrix(x0.x, x0.y, p.z);
        let lv = l * xi;
        let tol = 1e-6 * lv.norm().max(1.0);
        assert!((fd - lv).norm() < tol, "fd {fd:?} vs L v {lv:?}");
    }
    // Stacking (eq. 4.7) places each point's rows in order.
    let pts = [
        Vector2::new(0.1, -0.2),
        Vector2::new(-0.3, 0.05),
        Vector2::new(0.0, 0.4),
    ];
    let l = stacked_interaction_matrix(&pts, &[0.5, 0.8, 1.1]).unwrap();
    assert_eq!(l.shape(), (6, 6));
    assert_eq!(
        l.fixed_view::<2, 6>(2, 0).into_owned(),
        point_interaction_matrix(-0.3, 0.05, 0.8)
    );
    assert!(stacked_interaction_matrix(&pts, &[0.5, 0.0, 1.0]).is_err());
    assert!(stacked_interaction_matrix(&pts, &[0.5]).is_err());
}

#[test]
fn ibvs_converges_from_perturbed_pose() {
    let k = intrinsics();
    // Four corners of a planar, fronto-parallel label 0.45 m ahead at the desired pose.
    let world = [
        Point3::new(-0.08, -0.06, 0.45),
        Point3::new(0.09, -0.06, 0.45),
        Point3::new(0.08, 0.07, 0.45),
        Point3::new(-0.07, 0.06, 0.45),
    ];
    let pixels = |cam: &Isometry3<f64>| -> Vec<[f64; 2]> {
        world
            .iter()
            .map(|p| {
                let c = cam.inverse() * p;
                [k.fx_px * c.x / c.z + k.cx_px, k.fy_px * c.y / c.z + k.cy_px]
            })
            .collect()
    };
    let desired = pixels(&Isometry3::identity());
    let axis = Vector3::new(0.3, 0.5, 0.8).normalize();
    let mut cam = Isometry3::from_parts(
        Translation3::new(0.03, -0.03, -0.025),
        UnitQuaternion::from_scaled_axis(axis * 10f64.to_radians()),
    );
    let dt = 0.05;
    let mut ctrl = IbvsController::default();
    let mut errors = Vec::new();
    let mut converged_at = None;
    for step in 0..600 {
        let depth = world.iter().map(|p| (cam.inverse() * p).z).sum::<f64>() / 4.0;
        let out = ctrl.step(&pixels(&cam), &desired, depth, &k).unwrap();
        errors.push(out.error_norm);
        if out.converged {
            converged_at = Some(step);
            break;
        }
        let xi = Vector6::from_column_slice(&out.twist_camera);
        cam *= body_motion(&xi, dt);
    }
    let converged_at = converged_at.expect("IBVS did not converge");
    eprintln!(
        "IBVS converged after {converged_at} steps ({:.2} s), error {:.2e} -> {:.2e}",
        converged_at as f64 * dt,
        errors[0],
        errors[converged_at]
    );
    assert!(converged_at >= CONVERGED_CYCLES);
    // Roughly exponential decay: the error at least halves every 40 steps (2 s) until small.
    let n = 40;
    for i in 0..errors.len().saturating_sub(n) {
        if errors[i] > 2e-3 {
            assert!(
                errors[i + n] < 0.5 * errors[i],
                "step {i}: {} -> {}",
                errors[i],
                errors[i + n]
            );
        }
    }
    assert!(errors[converged_at] < 0.05 * errors[0]);
    // The camera is back at the desired pose.
    assert!(
        cam.translation.vector.norm() < 0.005,
        "{:?}",
        cam.translation
    );
    assert!(
        cam.rotation.angle() < 1f64.to_radians(),
        "{}",
        cam.rotation.angle()
    );
}

#[test]
fn ibvs_rejects_bad_input_and_saturates() {
    let k = intrinsics();
    let mut ctrl = IbvsController::default();
    let pts = [[100.0, 100.0], [500.0, 100.0]];
    assert!(
        ctrl.step(&pts, &pts, 0.5, &k).is_err(),
        "two points are too few"
    );
    let cur = [[100.0, 100.0], [500.0, 100.0], [300.0, 400.0]];
    assert!(ctrl.step(&cur, &cur, 0.0, &k).is_err(), "zero depth");
    assert!(
        ctrl.step(&cur, &cur[..2], 0.5, &k).is_err(),
        "length mismatch"
    );
    assert!(ctrl.step(&cur, &cur, f64::NAN, &k).is_err());
    // A huge error saturates each axis at its limit, vz at half the lateral limit.
    let far = [[600.0, 400.0], [620.0, 420.0], [600.0, 440.0]];
    let out = ctrl.step(&far, &cur, 0.5, &k).unwrap();
    let lim = ctrl.limits;
    for i in 0..3 {
        let l = if i == 2 {
            lim.max_axial_m_s
        } else {
            lim.max_lateral_m_s
        };
        assert!(out.twist_camera[i].abs() <= l + 1e-12);
    }
    for i in 3..6 {
        assert!(out.twist_camera[i].abs() <= lim.max_angular_rad_s + 1e-12);
    }
    assert!(!out.converged);
    // Zero error: zero twist, converged after CONVERGED_CYCLES cycles.
    let mut ctrl = IbvsController::default();
    for i in 1..=CONVERGED_CYCLES {
        let out = ctrl.step(&cur, &cur, 0.5, &k).unwrap();
        assert_eq!(out.twist_camera, [0.0; 6]);
        assert_eq!(out.converged, i == CONVERGED_CYCLES);
    }
    let x = normalized_point(k.cx_px + k.fx_px * 0.1, k.cy_px - k.fy_px * 0.2, &k);
    assert!((x - Vector2::new(0.1, -0.2)).norm() < 1e-12);
}

/// Four points around the principal point and the same points shifted right by `shift_px`.
fn shifted_square(k: &CameraIntrinsics, shift_px: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let desired: Vec<[f64; 2]> = [(-60.0, -40.0), (60.0, -40.0), (60.0, 40.0), (-60.0, 40.0)]
        .iter()
        .map(|(du, dv)| [k.cx_px + du, k.cy_px + dv])
        .collect();
    let current = desired.iter().map(|p| [p[0] + shift_px, p[1]]).collect();
    (current, desired)
}

/// A translation-only controller and the image shift (px) that asks it for `speed_m_s` along x
/// at `depth_m` (v = lambda Z dx / fx).
fn translation_servo(k: &CameraIntrinsics, speed_m_s: f64, depth_m: f64) -> (IbvsController, f64) {
    let ctrl = IbvsController::default().with_axes([true, true, true, false, false, false]);
    let shift = speed_m_s * k.fx_px / (ctrl.gain_per_s * depth_m);
    (ctrl, shift)
}

#[test]
fn a_stalled_error_at_low_speed_converges() {
    // The camera does not move (an axis the servo cannot use holds the error): the same
    // points every cycle, asking for 1.5 mm/s, above the thesis's 1 mm/s.
    let k = intrinsics();
    let (mut ctrl, shift) = translation_servo(&k, 1.5e-3, 0.2);
    let (current, desired) = shifted_square(&k, shift);
    for cycle in 1..=STALL_CYCLES + 1 {
        let out = ctrl.step(&current, &desired, 0.2, &k).unwrap();
        let v = Vector3::new(
            out.twist_camera[0],
            out.twist_camera[1],
            out.twist_camera[2],
        );
        assert!(
            v.norm() > CONVERGED_LINEAR_M_S && v.norm() < STALL_LINEAR_M_S,
            "{v}"
        );
        assert_eq!(out.converged, cycle == STALL_CYCLES + 1, "cycle {cycle}");
    }
    // Faster than the stall speed, it never converges.
    let (mut ctrl, shift) = translation_servo(&k, 3e-3, 0.2);
    let (current, desired) = shifted_square(&k, shift);
    for _ in 0..3 * STALL_CYCLES {
        assert!(!ctrl.step(&current, &desired, 0.2, &k).unwrap().converged);
    }
}

#[test]
fn a_slowly_shrinking_error_is_progress_not_a_stall() {
    // The error shrinks 3 % a cycle (more than the 2 % of a stall) from 1.9 mm/s: no
    // convergence until the thesis's test holds (5 cycles below 1 mm/s).
    let k = intrinsics();
    let (mut ctrl, mut shift) = translation_servo(&k, 1.9e-3, 0.2);
    let mut slow_cycles = 0;
    for cycle in 0..200 {
        let (current, desired) = shifted_square(&k, shift);
        let out = ctrl.step(&current, &desired, 0.2, &k).unwrap();
        let v = Vector3::new(
            out.twist_camera[0],
            out.twist_camera[1],
            out.twist_camera[2],
        );
        slow_cycles = if v.norm() < CONVERGED_LINEAR_M_S {
            slow_cycles + 1
        } else {
            0
        };
        if out.converged {
            assert_eq!(slow_cycles, CONVERGED_CYCLES, "cycle {cycle}");
            return;
        }
        shift *= 0.97;
    }
    panic!("never converged");
}

#[test]
fn camera_twist_maps_to_tool_twist() {
    // Camera mounted off the tool axis and rotated: check against finite motion of the rig.
    let mount = Isometry3::from_parts(
        Translation3::new(0.02, 0.06, 0.09),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    );
    let xi_c = Vector6::new(0.02, -0.01, 0.05, 0.2, -0.3, 0.1);
    let got = Vector6::from_column_slice(&camera_twist_to_tool(xi_c.into(), &mount));
    let h = 1e-6;
    // Tool motion when the camera moves by its body twist: M * dC * M^-1.
    let tool_delta = |eps: f64| mount * body_motion(&xi_c, eps) * mount.inverse();
    let (p, m) = (tool_delta(h), tool_delta(-h));
    let v = (p.translation.vector - m.translation.vector) / (2.0 * h);
    let w = (p.rotation.scaled_axis() - m.rotation.scaled_axis()) / (2.0 * h);
    let want = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
    assert!((got - want).norm() < 1e-6, "{got:?} vs {want:?}");
    // Pure rotation of a camera at the tool origin leaves no tool translation.
    let at_origin = Isometry3::from_parts(Translation3::identity(), mount.rotation);
    let r = camera_twist_to_tool([0.0, 0.0, 0.0, 0.0, 0.0, 0.5], &at_origin);
    assert!(r[..3].iter().all(|x| x.abs() < 1e-12));
}

#[test]
fn rgb_round_trip() {
    let m = clutter(1);
    let f = frame(&m);
    assert_eq!(
        (f.width_px, f.height_px, f.rgb.len()),
        (320, 240, 320 * 240 * 3)
    );
    let back = rgb_to_mat(f.width_px, f.height_px, &f.rgb).unwrap();
    let mut diff = Mat::default();
    core::absdiff(&m, &back, &mut diff).unwrap();
    assert_eq!(core::sum_elems(&diff).unwrap()[0], 0.0);
}

#[test]
fn ratio_test_and_cluster_rejection_follow_appendix_a() {
    // d0^2 < 0.49 d1^2, i.e. d0 < 0.7 d1.
    assert!(passes_ratio_test(0.69, 1.0));
    assert!(!passes_ratio_test(0.71, 1.0));
    assert!(!passes_ratio_test(0.0, 0.0));
    // A chain of matches 15 px apart is kept; points more than 20 px from every kept match go.
    let pts = [
        [100.0, 100.0],
        [115.0, 100.0],
        [130.0, 110.0],
        [145.0, 120.0],
        [300.0, 20.0],
        [f64::NAN, 3.0],
        [160.0, 141.0],
    ];
    assert_eq!(cluster_inliers(&pts), vec![0, 1, 2, 3]);
    assert!(cluster_inliers(&[]).is_empty());
}

#[test]
fn matches_far_off_do_not_pull_the_cluster_anchor_off_the_object() {
    // Regression (shelf seed 14072917602864530048): 12 matches on the object, 3 on the paddle's
    // corner in the image's bottom right and a stray one where the centre of their bounding box
    // falls. Anchored there, the cluster was that one match.
    let mut pts: Vec<[f64; 2]> = (0..12)
        .map(|k| [140.0 + 5.0 * f64::from(k), 60.0 + 4.0 * f64::from(k)])
        .collect();
    pts.extend([[262.0, 228.0]; 3]);
    pts.push([201.0, 144.0]);
    assert_eq!(cluster_inliers(&pts), (0..12).collect::<Vec<_>>());
}

/// A label whose texture is nine 16 x 16 px patches of `label()` on a plain ground, 100 px
/// apart: a face seen from near, where SIFT's matches lie far apart.
fn sparse_label() -> Mat {
    let full = label();
    let mut m = blank(320, 240, rgb(200.0, 190.0, 170.0));
    for (i, j) in (0..3).flat_map(|i| (0..3).map(move |j| (i, j))) {
        let (u, v) = (40 + 100 * i, 30 + 80 * j);
        let patch = Mat::roi(&full, Rect::new(u, v, 16, 16)).unwrap();
        let mut dst = Mat::roi_mut(&mut m, Rect::new(u, v, 16, 16)).unwrap();
        patch.copy_to(&mut dst).unwrap();
    }
    m
}

/// Generated seed 5: at the grasp's start the goal's matches lay 20-100 px apart, the thesis's
/// 20 px cluster kept 2-7 of them and the grasp fell back to the region servo; RANSAC over all
/// of Lowe's ratio-test matches found the face.
#[test]
fn ransac_over_all_matches_finds_a_face_whose_matches_lie_far_apart() {
    let mut db = GoalDatabase::new();
    db.enroll("sparse", &frame(&sparse_label())).unwrap();
    let goal = db.get("sparse").unwrap();
    // The same face a little nearer: 1.1 x, shifted.
    let mut scene = blank(320, 240, rgb(90.0, 90.0, 90.0));
    let mut big = Mat::default();
    imgproc::resize(
        &sparse_label(),
        &mut big,
        Size::new(352, 264),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )
    .unwrap();
    let part = Mat::roi(&big, Rect::new(20, 14, 320, 240)).unwrap();
    part.copy_to(&mut scene).unwrap();
    let truth = |p: [f64; 2]| {
        [
            (p[0] + 0.5) * 1.1 - 0.5 - 20.0,
            (p[1] + 0.5) * 1.1 - 0.5 - 14.0,
        ]
    };
    let f = frame(&scene);
    let thesis = match_goal_with(goal, &f, None, MatchFilter::Thesis);
    let ransac = match_goal_with(goal, &f, None, MatchFilter::Ransac);
    eprintln!("thesis {thesis:?}\nransac {ransac:?}");
    let m = ransac.expect("RANSAC over all matches");
    assert!(m.pairs.len() >= 6, "{} inliers", m.pairs.len());
    let err = max_corner_error(&m.homography.expect("homography"), &truth);
    assert!(err < 4.0, "corner error {err} px");
    assert!(
        thesis
            .as_ref()
            .map_or(true, |t| t.pairs.len() < m.pairs.len() / 2),
        "the thesis's cluster kept {:?} of {} matches",
        thesis.map(|t| t.pairs.len()),
        m.pairs.len()
    );
}

//! The Bumblebee2 stereo pair and the cameras' exposure and motion blur: disparity equals
//! f B / Z, the pair arrives in observations at its rate, +1 EV doubles unsaturated values,
//! motion blur smears a moving view and leaves a still one alone, the disparity zones read
//! a box's distance, and the zones' obstacle points keep what stands at the chair's height.
//!
//! These tests need a wgpu adapter (Mesa's lavapipe or llvmpipe on a machine without a GPU).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use wmra::backend::sim::render::{CameraView, RenderScene, RenderedFrame, Renderer};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{CameraConfig, SimBackend, STEREO_LEFT_OPTICAL, STEREO_RIGHT_OPTICAL};
use wmra::backend::{Backend, CameraFrame, Command, StereoFrame};
use wmra::control::stereo_obstacles::StereoObstacles;
use wmra::model::{CameraIntrinsics, RobotModel};
use wmra::vision::{disparity_map, stereo_zone_distances, StereoRig, ZoneConfig};

fn model() -> RobotModel {
    RobotModel::load_default().expect("bundled model loads")
}

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// The kitchen scene with `extra` TOML appended (e.g. a `[camera]` table).
fn kitchen(extra: &str) -> Scenario {
    let path = scenes_dir().join("kitchen.toml");
    let text = std::fs::read_to_string(&path).expect("kitchen.toml reads");
    Scenario::from_toml_str(&path, &format!("{text}\n{extra}\n")).expect("kitchen variant is valid")
}

/// The optical frame at `eye` looking along `forward` with image rows going down along `down`.
fn look(eye: [f64; 3], forward: Vector3<f64>, down: Vector3<f64>) -> Isometry3<f64> {
    let z = forward.normalize();
    let y = down.normalize();
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::new(eye[0], eye[1], eye[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Centroid (u, v) in pixel coordinates (pixel centres at +0.5) of the pixels where `pick` holds.
fn centroid(f: &RenderedFrame, pick: impl Fn(usize) -> bool) -> Option<(f64, f64, usize)> {
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0usize);
    for i in 0..(f.width_px * f.height_px) as usize {
        if pick(i) {
            su += (i % f.width_px as usize) as f64 + 0.5;
            sv += (i / f.width_px as usize) as f64 + 0.5;
            n += 1;
        }
    }
    (n > 0).then(|| (su / n as f64, sv / n as f64, n))
}

#[test]
fn disparity_is_f_b_over_z_on_the_same_row() {
    let m = model();
    let left = m.mount(STEREO_LEFT_OPTICAL).expect("left mount");
    let right = m.mount(STEREO_RIGHT_OPTICAL).expect("right mount");
    let k = left_intrinsics(&m);
    assert_eq!(
        k,
        m.sensors
            .camera(STEREO_RIGHT_OPTICAL)
            .expect("right camera")
            .intrinsics,
        "a rectified pair has identical intrinsics"
    );
    let right_in_left = left.offset.inverse() * right.offset;
    let baseline = right_in_left.translation.vector;
    assert!(
        (baseline - Vector3::new(0.12, 0.0, 0.0)).norm() < 1e-9,
        "right camera at {baseline} in the left optical frame"
    );
    assert!(right_in_left.rotation.angle() < 1e-9, "axes not parallel");

    // The pair looking straight down at a puck on the floor: the top cap of a flat cylinder is
    // a disc parallel to the image planes, so its image is a disc centred on the projection of
    // the cap's centre (edges at every sub-pixel phase, unlike a square's).
    let mut r = Renderer::new().expect("renderer");
    for (z, lateral, ahead) in [(0.6, 0.0, 0.0), (1.0, -0.1, 0.05), (2.5, 0.2, -0.1)] {
        let (radius, height) = (0.05, 0.02);
        let left_pose = look([3.0, 2.0, z + height], -Vector3::z(), -Vector3::x());
        let right_pose = left_pose * right_in_left;
        // Optical x is world -y: the pair's midpoint is 0.06 m towards world -y of the left camera.
        let face = [3.0 + ahead, 2.0 - 0.06 - lateral, height];
        let text = format!(
            r#"
name = "stereo fixture"
seed = 1
goal_object = "puck"
[[objects]]
id = "puck"
shape = {{ kind = "cylinder", radius_m = {radius}, height_m = {height} }}
mass_kg = 0.1
texture = {{ pattern = 5 }}
position_m = [{}, {}, 0.0]
"#,
            face[0], face[1]
        );
        let s = Scenario::from_toml_str(Path::new("stereo.toml"), &text).expect("fixture");
        let scene = RenderScene::new(&r, &m, &s, Path::new(".")).expect("scene");
        let mut image = |pose: Isometry3<f64>| {
            let view = CameraView {
                pose_in_world: pose,
                intrinsics: k,
                width_px: k.width_px,
                height_px: k.height_px,
            };
            let objects = |id: &str| s.objects.iter().find(|o| o.id == id).map(|o| o.pose());
            r.render(&scene, &|_| None, &objects, &view, &s.lights)
                .expect("renders")
        };
        let (fl, fr) = (image(left_pose), image(right_pose));
        let on_face = |f: &RenderedFrame| {
            let zf = (left_pose.inverse() * nalgebra::Point3::from(face)).z as f32;
            centroid(f, |i| (f.depth_m[i] - zf).abs() < 1e-4)
                .unwrap_or_else(|| panic!("the puck at {z} m is not in view"))
        };
        let ((ul, vl, nl), (ur, vr, nr)) = (on_face(&fl), on_face(&fr));
        assert!(nl > 200 && nr > 200, "cap covers {nl} and {nr} px");
        let expected = k.fx_px * 0.12 / z;
        let disparity = ul - ur;
        println!(
            "Z {z} m: disparity {disparity:.3} px (f B / Z {expected:.3}), rows {vl:.3} / {vr:.3}"
        );
        assert!(
            (disparity - expected).abs() < 0.5,
            "Z {z} m: disparity {disparity:.3} px, f B / Z = {expected:.3} px"
        );
        assert!(ur < ul, "the right image's point must lie further left");
        assert!((vl - vr).abs() < 0.5, "rows differ: {vl:.3} vs {vr:.3}");
    }
}

/// The left stereo camera's native intrinsics.
fn left_intrinsics(m: &RobotModel) -> CameraIntrinsics {
    m.sensors
        .camera(STEREO_LEFT_OPTICAL)
        .expect("left camera")
        .intrinsics
}

/// The pair at half its native size (324x244) and its native rate.
fn half_size_pair(k: &CameraIntrinsics) -> CameraConfig {
    CameraConfig {
        width_px: 324,
        height_px: 244,
        rate_hz: k.rate_hz,
    }
}

fn size(c: &CameraFrame) -> (u32, u32) {
    (c.width_px, c.height_px)
}

#[test]
fn the_pair_arrives_together_at_its_rate_and_only_when_fitted() {
    let m = model();
    let k = left_intrinsics(&m);
    let s = kitchen("");
    let eye = CameraConfig::thesis(&k);
    let stereo = half_size_pair(&k);
    let mut b = SimBackend::with_stereo(m.clone(), &s, &scenes_dir(), eye, stereo).expect("sim");
    let mut plain = SimBackend::with_camera(m, &s, &scenes_dir(), eye).expect("sim");
    let (mut pairs, mut eyes) = (0, 0);
    let mut first = None;
    for _ in 0..20 {
        let o = b.read().expect("read");
        let p = plain.read().expect("read");
        assert!(p.stereo.is_none(), "a pair without the stereo camera");
        assert_eq!(
            o.camera, p.camera,
            "the stereo pair changed the eye's frames"
        );
        eyes += usize::from(o.camera.is_some());
        if let Some(pair) = o.stereo {
            assert_eq!(size(&pair.left), (324, 244));
            assert_eq!(size(&pair.right), (324, 244));
            assert_eq!(pair.left.t_s, pair.right.t_s, "not the same instant");
            assert!((pair.left.t_s - o.t_s).abs() < 1e-9);
            assert_ne!(
                pair.left.rgb, pair.right.rgb,
                "left and right look the same"
            );
            first.get_or_insert(pair);
            pairs += 1;
        }
        b.write(&Command::stop()).expect("write");
        plain.write(&Command::stop()).expect("write");
    }
    // 20 ticks at 20 Hz = 1 s: 15 pairs and 15 eye frames at 15 Hz.
    assert_eq!(pairs, 15, "{pairs} pairs in 1 s");
    assert_eq!(eyes, 15, "{eyes} eye frames in 1 s");
    assert_eq!(first.map(|p| p.left.t_s), Some(0.0), "no pair at t = 0");
}

/// The eye camera's frame at t = 0 (320x240) in `s`.
fn first_frame(s: &Scenario) -> CameraFrame {
    let m = model();
    let k = m.sensors.camera("camera_optical").expect("eye").intrinsics;
    let mut b =
        SimBackend::with_camera(m, s, &scenes_dir(), CameraConfig::thesis(&k)).expect("sim");
    b.read().expect("read").camera.expect("a frame at t = 0")
}

#[test]
fn one_stop_of_exposure_doubles_unsaturated_values() {
    let base = first_frame(&kitchen(""));
    let bright = first_frame(&kitchen("[camera]\nexposure_ev = 1.0"));
    let dark = first_frame(&kitchen("[camera]\nexposure_ev = -1.0"));
    let (mut sb, mut sx, mut sd) = (0.0, 0.0, 0.0);
    let mut n = 0usize;
    for i in 0..base.rgb.len() {
        let b = f64::from(base.rgb[i]);
        if (8.0..120.0).contains(&b) {
            sb += b;
            sx += f64::from(bright.rgb[i]);
            sd += f64::from(dark.rgb[i]);
            n += 1;
        }
    }
    assert!(n > 1000, "only {n} unsaturated values");
    let (up, down) = (sx / sb, sd / sb);
    println!("+1 EV: x{up:.3}, -1 EV: x{down:.3} over {n} values");
    assert!((up - 2.0).abs() < 0.05, "+1 EV scaled the mean by {up}");
    assert!((down - 0.5).abs() < 0.05, "-1 EV scaled the mean by {down}");
    let saturated = bright.rgb.iter().filter(|&&v| v == 255).count();
    assert!(saturated > 0, "nothing saturated at +1 EV");
}

/// Mean absolute difference of two frames (0..255).
fn mean_abs_diff(a: &CameraFrame, b: &CameraFrame) -> f64 {
    assert_eq!(size(a), size(b));
    a.rgb
        .iter()
        .zip(&b.rgb)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.rgb.len() as f64
}

/// The eye frames of a sharp and a blurred run under the same commands, after `ticks` ticks.
fn sharp_and_blurred(command: Command, ticks: usize) -> (CameraFrame, CameraFrame) {
    let m = model();
    let k = m.sensors.camera("camera_optical").expect("eye").intrinsics;
    let config = CameraConfig::thesis(&k);
    let run = |s: &Scenario| {
        let mut b = SimBackend::with_camera(m.clone(), s, &scenes_dir(), config).expect("sim");
        let mut last = None;
        for _ in 0..ticks {
            b.write(&command).expect("write");
            if let Some(f) = b.read().expect("read").camera {
                last = Some(f);
            }
        }
        last.expect("frames")
    };
    let sharp = run(&kitchen(""));
    let blurred = run(&kitchen(
        "[camera]\nmotion_blur_s = 0.05\nmotion_blur_samples = 6",
    ));
    assert_eq!(sharp.t_s, blurred.t_s, "frames at different times");
    (sharp, blurred)
}

#[test]
fn motion_blur_smears_a_moving_view_and_leaves_a_still_one_alone() {
    // Joint 1 swings the whole arm, and the camera with it, at 0.25 rad/s: about 4 px of
    // image motion during a 50 ms shutter at 320x240.
    let mut swing = Command::stop();
    swing.arm_rates_rad_s[0] = 0.25;
    let (sharp, blurred) = sharp_and_blurred(swing, 8);
    let moving = mean_abs_diff(&sharp, &blurred);
    // Still: 3 s after the start the chair has settled on its suspension.
    let (sharp, blurred) = sharp_and_blurred(Command::stop(), 60);
    let still = mean_abs_diff(&sharp, &blurred);
    // The settled chair still creeps by micrometres: a few edge pixels may change.
    let off = sharp
        .rgb
        .iter()
        .zip(&blurred.rgb)
        .filter(|(a, b)| a.abs_diff(**b) > 2)
        .count();
    let frac = off as f64 / sharp.rgb.len() as f64;
    println!(
        "mean |blurred - sharp|: moving {moving:.3}, still {still:.4} ({:.3}% of values off by > 2)",
        frac * 100.0
    );
    assert!(
        moving > 1.0,
        "a moving view blurred by only {moving:.3}/255"
    );
    assert!(still < 0.05, "a still view changed by {still:.4}/255");
    assert!(frac < 0.001, "a still view changed {off} values by > 2");
}

#[test]
fn disparity_zones_read_a_box_at_its_distance() {
    let m = model();
    let k = left_intrinsics(&m);
    let right_in_left = m.mount(STEREO_LEFT_OPTICAL).expect("left").offset.inverse()
        * m.mount(STEREO_RIGHT_OPTICAL).expect("right").offset;
    let (w, h) = (324, 244);
    let rig = StereoRig {
        focal_px: k.fx_px * f64::from(w) / f64::from(k.width_px),
        baseline_m: right_in_left.translation.vector.norm(),
    };
    let config = ZoneConfig::default();
    // The pair 1 m up looking along world +x; a tall textured box on the floor whose front face
    // is `z` ahead, spanning world y 0..0.6 m: the image's left half (optical x is world -y).
    let left_pose = look([0.0, 0.0, 1.0], Vector3::x(), -Vector3::z());
    let right_pose = left_pose * right_in_left;
    let mut r = Renderer::new().expect("renderer");
    for z in [0.7, 1.0, 1.5] {
        let text = format!(
            r#"
name = "zones fixture"
seed = 1
goal_object = "board"
[start]
x_m = -3.0
[[objects]]
id = "board"
shape = {{ kind = "box", size_m = [0.1, 0.6, 1.2] }}
mass_kg = 1.0
texture = {{ pattern = 11 }}
position_m = [{}, 0.3, 0.0]
"#,
            z + 0.05
        );
        let s = Scenario::from_toml_str(Path::new("zones.toml"), &text).expect("fixture");
        let scene = RenderScene::new(&r, &m, &s, Path::new(".")).expect("scene");
        let mut image = |pose: Isometry3<f64>| {
            let view = CameraView {
                pose_in_world: pose,
                intrinsics: k,
                width_px: w,
                height_px: h,
            };
            let objects = |id: &str| s.objects.iter().find(|o| o.id == id).map(|o| o.pose());
            let f = r
                .render(&scene, &|_| None, &objects, &view, &s.lights)
                .expect("renders");
            CameraFrame {
                t_s: 0.0,
                width_px: f.width_px,
                height_px: f.height_px,
                rgb: f.rgb,
            }
        };
        let pair = StereoFrame {
            left: image(left_pose),
            right: image(right_pose),
        };
        let start = std::time::Instant::now();
        let zones = stereo_zone_distances(&pair, &rig, &config).expect("zones");
        let ms = start.elapsed().as_secs_f64() * 1e3;
        println!("box at {z} m: zones {zones:.3?} ({ms:.1} ms)");
        assert_eq!(zones.len(), 8);
        // Zone 2 (columns 81..121) lies on the box's face at every distance.
        let d = zones[2].unwrap_or_else(|| panic!("box at {z} m: zone 2 has no distance"));
        assert!(
            (d - z).abs() < 0.05 * z,
            "box at {z} m: zone 2 reads {d:.3} m"
        );
        // The right-most zone sees only the far floor (3 m and beyond) and empty space.
        assert!(
            zones[7].is_none_or(|far| far > 2.0),
            "box at {z} m: zone 7 reads {:?}",
            zones[7]
        );
    }
    let bad = ZoneConfig {
        num_disparities: 40,
        ..config
    };
    let flat = CameraFrame {
        t_s: 0.0,
        width_px: 64,
        height_px: 8,
        rgb: vec![0; 64 * 8 * 3],
    };
    let err = disparity_map(&flat, &flat, &bad).unwrap_err().to_string();
    assert!(
        err.contains("num_disparities") && err.contains("40"),
        "{err}"
    );
}

#[test]
fn stereo_obstacle_points_keep_a_box_on_the_floor_and_drop_a_box_on_a_shelf_above_the_chair() {
    let m = model();
    let k = left_intrinsics(&m);
    // The chair at the origin (base_link = world in x, y); a textured crate 0.75 m high on the
    // floor ahead and to the left, its front face at x = 1.85 m, y 0.1..0.6 m (nearer, the
    // level camera would see only its top below the rows used); a textured box ahead and to
    // the right on a wall shelf, its bottom at 0.95 m (above a table top).
    let text = r#"
name = "stereo obstacles fixture"
seed = 1
goal_object = "crate"
[[obstacles]]
id = "shelf_board"
center_m = [2.0, -0.35, 0.925]
size_m = [0.4, 0.6, 0.05]
[[objects]]
id = "crate"
shape = { kind = "box", size_m = [0.3, 0.5, 0.75] }
mass_kg = 1.0
texture = { pattern = 11 }
position_m = [2.0, 0.35, 0.0]
[[objects]]
id = "high"
shape = { kind = "box", size_m = [0.3, 0.5, 0.5] }
mass_kg = 1.0
texture = { pattern = 5 }
position_m = [2.0, -0.35, 0.95]
"#;
    let s = Scenario::from_toml_str(Path::new("stereo_obstacles.toml"), text).expect("fixture");
    let stereo = half_size_pair(&k);
    let eye = CameraConfig::thesis(&m.sensors.camera("camera_optical").unwrap().intrinsics);
    let mut b = SimBackend::with_stereo(m.clone(), &s, Path::new("."), eye, stereo).expect("sim");
    let o = b.read().expect("read");
    let pair = o.stereo.expect("a pair at t = 0");
    let footprint = wmra::control::potential_field::Footprint::default();
    let sensor = StereoObstacles::new(&m, footprint).expect("the model has a stereo pair");
    let points = sensor.points(&m, &o.arm_q_rad, &pair).expect("points");
    println!("stereo obstacle points (base_link): {points:.3?}");
    let on_crate = |p: &[f64; 2]| (1.8..2.0).contains(&p[0]) && (0.05..0.65).contains(&p[1]);
    assert!(
        points.iter().any(on_crate),
        "no point on the crate's front face: {points:.3?}"
    );
    for p in &points {
        assert!(
            on_crate(p) || p[1] > 0.05 || p[0] > 2.5,
            "a point under the shelf (or on the floor) at {p:.3?}"
        );
        assert!(
            p[0] > footprint.front_m || p[1].abs() > footprint.right_m,
            "a point on the chair itself at {p:.3?}"
        );
    }
}

//! The simulated camera (wgpu, headless): pinhole projection, depth, image orientation, row
//! padding, determinism, golden images of the shipped scenes, and label texture richness.
//!
//! These tests need a wgpu adapter; on a machine without a GPU, Mesa's lavapipe or llvmpipe
//! (`scripts/setup.sh`). A missing adapter fails the tests with the install hint.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use wmra::backend::sim::render::{
    label_texture, render_world, save_depth_png, save_png, CameraView, RenderScene, RenderedFrame,
    Renderer,
};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::SimWorld;
use wmra::model::{CameraIntrinsics, RobotModel};

fn renderer() -> Renderer {
    Renderer::new().unwrap_or_else(|e| panic!("Renderer::new failed: {e}"))
}

fn model() -> RobotModel {
    RobotModel::load_default().expect("bundled model loads")
}

/// An empty floor with a small object far behind everything (a scenario needs a goal), plus `extra`.
fn scenario(extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "render fixture"
seed = 3
goal_object = "far_box"
[[objects]]
id = "far_box"
shape = {{ kind = "box", size_m = [0.06, 0.06, 0.06] }}
mass_kg = 0.2
texture = {{ pattern = 1 }}
position_m = [-5.0, 5.0, 0.0]
{extra}
"#
    );
    Scenario::from_toml_str(Path::new("fixture.toml"), &text).expect("fixture scenario is valid")
}

fn intrinsics(w: u32, h: u32, f: f64, cx: f64, cy: f64) -> CameraIntrinsics {
    CameraIntrinsics {
        width_px: w,
        height_px: h,
        fx_px: f,
        fy_px: f,
        cx_px: cx,
        cy_px: cy,
        rate_hz: 15.0,
    }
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

/// Renders the scenario's static world and objects (at their scenario poses), no robot.
fn render(r: &mut Renderer, s: &Scenario, view: &CameraView) -> RenderedFrame {
    let scene = RenderScene::new(r, &model(), s, Path::new(".")).expect("scene builds");
    let objects = |id: &str| s.objects.iter().find(|o| o.id == id).map(|o| o.pose());
    r.render(&scene, &|_| None, &objects, view, &s.lights)
        .expect("renders")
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

fn rgb(f: &RenderedFrame, i: usize) -> [i32; 3] {
    [0, 1, 2].map(|c| i32::from(f.rgb[3 * i + c]))
}

#[test]
fn a_point_lands_at_its_pinhole_projection() {
    let mut r = renderer();
    // Looking straight down from 2 m; the top cap of a flat cylinder is a disc parallel to the
    // image plane, so its image is a disc centred on the projection of the cap's centre.
    let pose = look([3.0, 2.0, 2.0], -Vector3::z(), -Vector3::x());
    for (dx, dy) in [(0.3, 0.2), (-0.55, -0.4), (0.05, -0.02)] {
        let (x, y) = (3.0 + dx, 2.0 + dy);
        let s = scenario(&format!(
            r#"[[objects]]
id = "puck"
shape = {{ kind = "cylinder", radius_m = 0.06, height_m = 0.02 }}
mass_kg = 0.1
texture = {{ pattern = 5 }}
position_m = [{x}, {y}, 0.0]"#
        ));
        let k = intrinsics(640, 480, 600.0, 317.3, 243.9);
        let view = CameraView {
            pose_in_world: pose,
            intrinsics: k,
            width_px: 640,
            height_px: 480,
        };
        let f = render(&mut r, &s, &view);
        let cap = pose.inverse() * Point3::new(x, y, 0.02);
        let (u, v) = (
            k.fx_px * cap.x / cap.z + k.cx_px,
            k.fy_px * cap.y / cap.z + k.cy_px,
        );
        let cap_z = cap.z as f32;
        let (cu, cv, n) = centroid(&f, |i| (f.depth_m[i] - cap_z).abs() < 1e-4)
            .unwrap_or_else(|| panic!("the cap at ({x}, {y}) is not in the image"));
        assert!(n > 500, "cap covers only {n} px");
        assert!(
            (cu - u).abs() < 0.5 && (cv - v).abs() < 0.5,
            "cap at ({x}, {y}): centroid ({cu:.3}, {cv:.3}) px, pinhole ({u:.3}, {v:.3}) px"
        );
        println!(
            "cap at ({x}, {y}): centroid - pinhole = ({:.3}, {:.3}) px",
            cu - u,
            cv - v
        );
    }
}

#[test]
fn nothing_behind_the_camera_is_drawn() {
    let mut r = renderer();
    // Camera 1 m up looking along +x; a bright red box 1.5 m behind it at the same height.
    let s = scenario(
        r#"[[obstacles]]
id = "behind"
center_m = [-1.5, 0.0, 1.0]
size_m = [0.5, 0.5, 0.5]
color = [1.0, 0.0, 0.0]"#,
    );
    let view = CameraView {
        pose_in_world: look([0.0, 0.0, 1.0], Vector3::x(), -Vector3::z()),
        intrinsics: intrinsics(320, 240, 300.0, 160.0, 120.0),
        width_px: 320,
        height_px: 240,
    };
    let f = render(&mut r, &s, &view);
    // The nearest floor in view is 1 m / (120 / 300) = 2.5 m ahead; a mirrored box would be nearer.
    let nearest = f.depth_m.iter().copied().fold(f32::INFINITY, f32::min);
    assert!(nearest > 2.4, "something drawn at {nearest} m");
    let red = (0..f.depth_m.len())
        .filter(|&i| {
            let [r, g, b] = rgb(&f, i);
            r > 60 && r > 2 * g && r > 2 * b
        })
        .count();
    assert_eq!(red, 0, "{red} red pixels from a box behind the camera");
}

#[test]
fn a_plane_at_one_metre_reads_one_metre_everywhere() {
    let mut r = renderer();
    let s = scenario(
        r#"[[walls]]
id = "wall"
center_m = [1.05, 0.0, 1.5]
size_m = [0.1, 6.0, 3.0]"#,
    );
    let view = CameraView {
        pose_in_world: look([0.0, 0.0, 1.5], Vector3::x(), -Vector3::z()),
        intrinsics: model()
            .sensors
            .camera("camera_optical")
            .expect("camera")
            .intrinsics,
        width_px: 640,
        height_px: 480,
    };
    let f = render(&mut r, &s, &view);
    assert_eq!(f.depth_m.len(), 640 * 480);
    let worst = f
        .depth_m
        .iter()
        .map(|d| (d - 1.0).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "depth off by up to {worst} m");
    let dir = std::env::temp_dir().join(format!("wmra-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let depth_png = dir.join("depth.png");
    save_depth_png(&f, &depth_png).expect("depth png written");
    save_png(&f, &dir.join("rgb.png")).expect("rgb png written");
    let mm = image::open(&depth_png)
        .expect("depth png reads")
        .into_luma16();
    assert_eq!(mm.dimensions(), (640, 480));
    assert!(
        mm.pixels().all(|p| p.0[0] == 1000),
        "depth png is not 1000 mm"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn left_is_left_and_up_is_up() {
    let mut r = renderer();
    // Camera 1 m up looking along +x: world +y (left) must be image left, world +z image up.
    let s = scenario(
        r#"[[obstacles]]
id = "left_red"
center_m = [2.0, 0.5, 1.0]
size_m = [0.1, 0.1, 0.1]
color = [1.0, 0.0, 0.0]
[[obstacles]]
id = "up_green"
center_m = [2.0, 0.0, 1.5]
size_m = [0.1, 0.1, 0.1]
color = [0.0, 1.0, 0.0]"#,
    );
    let view = CameraView {
        pose_in_world: look([0.0, 0.0, 1.0], Vector3::x(), -Vector3::z()),
        intrinsics: intrinsics(320, 240, 300.0, 160.0, 120.0),
        width_px: 320,
        height_px: 240,
    };
    let f = render(&mut r, &s, &view);
    let is = |c: usize| {
        let f = &f;
        move |i: usize| {
            let p = rgb(f, i);
            let others = (0..3).filter(|&k| k != c).map(|k| p[k]).max().unwrap_or(0);
            p[c] > 60 && p[c] > 2 * others
        }
    };
    let (ru, rv, _) = centroid(&f, is(0)).expect("red box visible");
    let (gu, gv, _) = centroid(&f, is(1)).expect("green box visible");
    // Pinhole: red at u = 160 - 300 * 0.5 / 1.95 ~ 83, v = 120; green at u = 160, v ~ 43.
    assert!(
        ru < 120.0 && (rv - 120.0).abs() < 5.0,
        "red (left) at ({ru}, {rv})"
    );
    assert!(
        gv < 80.0 && (gu - 160.0).abs() < 5.0,
        "green (up) at ({gu}, {gv})"
    );
}

/// A textured box and cylinder on a counter in front of a wall: something with detail.
fn detailed_scene() -> Scenario {
    scenario(
        r#"[[walls]]
id = "wall"
center_m = [2.5, 0.0, 1.2]
size_m = [0.1, 4.0, 2.4]
color = [0.8, 0.75, 0.7]
[[furniture]]
id = "counter"
kind = "counter"
position_m = [1.5, 0.0]
size_m = [0.6, 1.5, 0.8]
[[objects]]
id = "cereal"
shape = { kind = "box", size_m = [0.07, 0.19, 0.27] }
mass_kg = 0.4
texture = { pattern = 11 }
position_m = [1.3, 0.1, 0.8]
yaw_rad = 0.3
[[objects]]
id = "can"
shape = { kind = "cylinder", radius_m = 0.04, height_m = 0.12 }
mass_kg = 0.3
texture = { pattern = 12 }
position_m = [1.35, -0.2, 0.8]"#,
    )
}

#[test]
fn padded_rows_are_removed_correctly() {
    let mut r = renderer();
    let s = detailed_scene();
    let pose = look([0.4, 0.0, 1.1], Vector3::new(1.0, 0.0, -0.3), -Vector3::z());
    let view = |w| CameraView {
        pose_in_world: pose,
        intrinsics: intrinsics(w, 180, 200.0, 125.0, 90.0),
        width_px: w,
        height_px: 180,
    };
    let narrow = render(&mut r, &s, &view(250));
    let wide = render(&mut r, &s, &view(256));
    assert_eq!(narrow.rgb.len(), 250 * 180 * 3);
    assert_eq!(narrow.depth_m.len(), 250 * 180);
    let (mut differing, mut depth_off) = (0, 0);
    for y in 0..180 {
        for x in 0..250 {
            let (i, j) = (y * 250 + x, y * 256 + x);
            let d = (0..3)
                .map(|c| (i32::from(narrow.rgb[3 * i + c]) - i32::from(wide.rgb[3 * j + c])).abs())
                .max()
                .unwrap_or(0);
            differing += usize::from(d > 8);
            let (a, b) = (narrow.depth_m[i], wide.depth_m[j]);
            depth_off += usize::from(!(a == b || (a - b).abs() < 1e-4));
        }
    }
    let n = 250 * 180;
    assert!(
        differing * 200 < n,
        "{differing} of {n} colour pixels differ"
    );
    assert!(
        depth_off * 200 < n,
        "{depth_off} of {n} depth pixels differ"
    );
}

#[test]
fn the_same_scene_renders_the_same_bytes() {
    let mut r = renderer();
    let model = model();
    let s = detailed_scene();
    let world = SimWorld::new(&model, &s).expect("world builds");
    let view = CameraView {
        pose_in_world: look([0.4, 0.0, 1.1], Vector3::new(1.0, 0.1, -0.3), -Vector3::z()),
        intrinsics: model
            .sensors
            .camera("camera_optical")
            .expect("camera")
            .intrinsics,
        width_px: 320,
        height_px: 240,
    };
    let scene = RenderScene::new(&r, &model, &s, Path::new(".")).expect("scene");
    let a = render_world(&mut r, &scene, &world, &model, &s, &view).expect("render");
    let b = render_world(&mut r, &scene, &world, &model, &s, &view).expect("render");
    let scene2 = RenderScene::new(&r, &model, &s, Path::new(".")).expect("scene");
    let c = render_world(&mut r, &scene2, &world, &model, &s, &view).expect("render");
    for other in [&b, &c] {
        assert!(a.rgb == other.rgb, "colour differs between renders");
        let bits = |f: &RenderedFrame| f.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert!(bits(&a) == bits(other), "depth differs between renders");
    }
}

#[test]
fn colour_only_renders_the_same_colour_without_depth() {
    let mut r = renderer();
    let s = detailed_scene();
    let view = CameraView {
        pose_in_world: look([0.4, 0.0, 1.1], Vector3::new(1.0, 0.1, -0.3), -Vector3::z()),
        intrinsics: intrinsics(320, 240, 260.0, 160.0, 120.0),
        width_px: 320,
        height_px: 240,
    };
    let scene = RenderScene::new(&r, &model(), &s, Path::new(".")).expect("scene builds");
    let objects = |id: &str| s.objects.iter().find(|o| o.id == id).map(|o| o.pose());
    let full = r
        .render(&scene, &|_| None, &objects, &view, &s.lights)
        .expect("renders");
    let colour = r
        .render_colour(&scene, &|_| None, &objects, &view, &s.lights)
        .expect("renders");
    // Colour-only after colour-and-depth at one size, and again after a depth render: the
    // targets are shared, so a stale depth buffer must not leak in either way.
    let again = r
        .render(&scene, &|_| None, &objects, &view, &s.lights)
        .expect("renders");
    assert!(colour.depth_m.is_empty());
    assert!(
        colour.rgb == full.rgb,
        "colour-only differs from the colour of a full render"
    );
    assert!(again.rgb == full.rgb && again.depth_m == full.depth_m);
    let drawn = full.depth_m.iter().filter(|d| d.is_finite()).count();
    assert!(
        drawn > 320 * 240 / 2,
        "the fixture fills the view: {drawn} px drawn"
    );
}

#[test]
fn bad_views_are_errors_not_panics() {
    let mut r = renderer();
    let s = scenario("");
    let scene = RenderScene::new(&r, &model(), &s, Path::new(".")).expect("scene");
    let good = CameraView {
        pose_in_world: Isometry3::identity(),
        intrinsics: intrinsics(64, 48, 60.0, 32.0, 24.0),
        width_px: 64,
        height_px: 48,
    };
    let bad = [
        CameraView {
            width_px: 0,
            ..good
        },
        CameraView {
            height_px: 1 << 20,
            ..good
        },
        CameraView {
            intrinsics: intrinsics(64, 48, f64::NAN, 32.0, 24.0),
            ..good
        },
        CameraView {
            intrinsics: intrinsics(0, 48, 60.0, 32.0, 24.0),
            ..good
        },
    ];
    for view in bad {
        let err = r.render(&scene, &|_| None, &|_| None, &view, &s.lights);
        assert!(err.is_err(), "{view:?} rendered");
    }
    let missing = Scenario {
        objects: vec![wmra::backend::sim::scene::GraspableObject {
            texture: wmra::backend::sim::scene::Texture::File {
                path: "no/such/label.png".into(),
            },
            ..s.objects[0].clone()
        }],
        ..s.clone()
    };
    let err = RenderScene::new(&r, &model(), &missing, Path::new("/nonexistent")).unwrap_err();
    assert!(err.to_string().contains("label.png"), "{err}");
    assert!(r
        .render(&scene, &|_| None, &|_| None, &good, &s.lights)
        .is_ok());
}

/// Colour difference between a render and its golden image.
fn compare(actual: &image::RgbImage, golden: &image::RgbImage) -> (f64, f64, image::RgbImage) {
    let mut sum = 0u64;
    let mut big = 0usize;
    let diff = image::RgbImage::from_fn(actual.width(), actual.height(), |x, y| {
        let (a, g) = (actual.get_pixel(x, y).0, golden.get_pixel(x, y).0);
        let d: [u8; 3] = std::array::from_fn(|c| a[c].abs_diff(g[c]));
        sum += d.iter().map(|&v| u64::from(v)).sum::<u64>();
        big += usize::from(d.iter().any(|&v| v > 32));
        image::Rgb(d.map(|v| v.saturating_mul(4)))
    });
    let n = f64::from(actual.width() * actual.height());
    (sum as f64 / (3.0 * n) / 255.0, big as f64 / n, diff)
}

/// Renders `scene_name` at its start from the optical frame `camera` at `size` and compares
/// with `tests/golden/<golden_name>.png`.
fn golden_of(scene_name: &str, camera: &str, size: (u32, u32), golden_name: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene_path = root.join("scenes").join(format!("{scene_name}.toml"));
    let s = Scenario::load(&scene_path).expect("scene loads");
    let model = model();
    let world = SimWorld::new(&model, &s).expect("world builds");
    let mut r = renderer();
    let scene = RenderScene::new(&r, &model, &s, &root.join("scenes")).expect("scene builds");
    let view = CameraView {
        pose_in_world: world.frame_pose(&model, camera).expect("camera pose"),
        intrinsics: model.sensors.camera(camera).expect("camera").intrinsics,
        width_px: size.0,
        height_px: size.1,
    };
    let f = render_world(&mut r, &scene, &world, &model, &s, &view).expect("renders");
    let dir = root.join("tests/golden");
    let golden_path = dir.join(format!("{golden_name}.png"));
    if std::env::var("WMRA_UPDATE_GOLDEN").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(&dir).expect("golden dir");
        save_png(&f, &golden_path).expect("golden written");
        return;
    }
    let actual = image::RgbImage::from_raw(size.0, size.1, f.rgb.clone()).expect("frame size");
    let expected = image::open(&golden_path)
        .unwrap_or_else(|e| {
            panic!(
                "golden {} unreadable ({e}); set WMRA_UPDATE_GOLDEN=1 to create it",
                golden_path.display()
            )
        })
        .into_rgb8();
    assert_eq!(expected.dimensions(), size, "golden size");
    let (mean, frac, diff) = compare(&actual, &expected);
    if mean >= 2.0 / 255.0 || frac >= 0.01 {
        let out = |kind: &str| -> PathBuf { dir.join(format!("{golden_name}.{kind}.png")) };
        save_png(&f, &out("actual")).expect("actual written");
        diff.save(out("diff")).expect("diff written");
        panic!(
            "{golden_name}: mean difference {:.2}/255, {:.2}% of pixels off by > 32 \
             (limits 2/255, 1%); see {} and {} (adapter: {})",
            mean * 255.0,
            frac * 100.0,
            out("actual").display(),
            out("diff").display(),
            r.adapter_info()
        );
    }
}

/// The eye-in-hand camera's view of `scene_name` at 320x240, as the thesis processed it.
fn golden(scene_name: &str) {
    golden_of(scene_name, "camera_optical", (320, 240), scene_name);
}

#[test]
fn golden_kitchen_stereo_left() {
    golden_of(
        "kitchen",
        "stereo_left_optical",
        (324, 244),
        "kitchen-stereo-left",
    );
}

#[test]
fn golden_kitchen() {
    golden("kitchen");
}

#[test]
fn golden_obstacle() {
    golden("obstacle");
}

#[test]
fn golden_shelf() {
    golden("shelf");
}

#[test]
fn labels_are_rich_and_reproducible() {
    let label = label_texture(11);
    assert_eq!(label, label_texture(11), "same seed, same label");
    assert_ne!(label, label_texture(12), "another seed, another label");
    let lum: Vec<f64> = label
        .pixels()
        .map(|p| 0.299 * f64::from(p.0[0]) + 0.587 * f64::from(p.0[1]) + 0.114 * f64::from(p.0[2]))
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let sd = (lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lum.len() as f64).sqrt();
    assert!(sd > 40.0, "luminance standard deviation {sd:.1}");
    let colours: HashSet<[u8; 3]> = label.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect();
    assert!(
        colours.len() > 1000,
        "only {} distinct colours",
        colours.len()
    );
    // Many sharp edges: fraction of horizontally adjacent pixels with a big luminance step.
    let w = label.width() as usize;
    let edges = (0..lum.len())
        .filter(|&i| i % w + 1 < w && (lum[i] - lum[i + 1]).abs() > 60.0)
        .count();
    assert!(edges * 100 > lum.len(), "only {edges} sharp edges");
}

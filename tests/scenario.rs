//! Scenario files: the shipped scenes, save/load round trips, validation messages, the static
//! boxes furniture decomposes into, and per-trial randomization.

use std::path::{Path, PathBuf};

use wmra::backend::sim::scene::{ObjectShape, Scenario, Texture};

/// The name every fixture's errors must carry.
const FIXTURE_FILE: &str = "scenes/fixture.toml";

/// A small valid scenario: a 0.7 m table with a cup on it, a bin, a block on the floor.
const FIXTURE: &str = r#"
name = "fixture"
seed = 5
goal_object = "cup"

[[furniture]]
id = "table"
kind = "table"
position_m = [2.0, 0.0]
size_m = [1.0, 0.6, 0.7]

[[obstacles]]
id = "bin"
center_m = [1.0, 1.5, 0.3]
size_m = [0.4, 0.4, 0.6]

[[objects]]
id = "cup"
shape = { kind = "cylinder", radius_m = 0.04, height_m = 0.1 }
mass_kg = 0.25
texture = { pattern = 3 }
position_m = [1.8, 0.0, 0.7]

[[objects]]
id = "block"
shape = { kind = "box", size_m = [0.05, 0.05, 0.05] }
mass_kg = 0.1
texture = { file = "textures/block.png" }
position_m = [1.0, -1.0, 0.0]
"#;

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::from_toml_str(Path::new(FIXTURE_FILE), text).map_err(|e| e.to_string())
}

/// The fixture with `from` replaced by `to` (which must occur exactly once).
fn fixture_with(from: &str, to: &str) -> String {
    assert_eq!(
        FIXTURE.matches(from).count(),
        1,
        "fixture must contain {from:?} once"
    );
    FIXTURE.replacen(from, to, 1)
}

/// Parses a broken fixture and checks the error names the file and every `needle`.
fn assert_error(text: &str, needles: &[&str]) {
    let msg = match parse(text) {
        Ok(_) => panic!("expected an error containing {needles:?}, but it parsed"),
        Err(m) => m,
    };
    assert!(msg.starts_with(FIXTURE_FILE), "no file name in: {msg}");
    for n in needles {
        assert!(msg.contains(n), "{n:?} missing from: {msg}");
    }
}

#[test]
fn fixture_is_valid() {
    let s = parse(FIXTURE).unwrap();
    assert_eq!(s.goal().unwrap().id, "cup");
    assert_eq!(s.floor.friction, 0.8);
    assert_eq!(s.lights.len(), 1);
    assert_eq!(s.lights[0].position_m, [0.0, 0.0, 3.0]);
    assert_eq!(s.delivery.position_m, [0.55, 0.15, 0.70]);
    assert_eq!(
        s.objects[1].texture,
        Texture::File {
            path: "textures/block.png".into()
        }
    );
    assert_eq!(s.objects[0].texture, Texture::Pattern { seed: 3 });
}

#[test]
fn shipped_scenes_load() {
    for name in ["kitchen.toml", "obstacle.toml", "shelf.toml"] {
        let s = Scenario::load(&scene_path(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(format!("{}.toml", s.name), name);
    }
}

#[test]
fn kitchen_goal_is_far_ahead_on_the_table() {
    let s = Scenario::load(&scene_path("kitchen.toml")).unwrap();
    assert_eq!(s.goal_object, "cereal");
    let (sy, cy) = s.start.yaw_rad.sin_cos();
    let g = s.goal().unwrap().position_m;
    let (dx, dy) = (g[0] - s.start.x_m, g[1] - s.start.y_m);
    let ahead = cy * dx + sy * dy;
    let left = -sy * dx + cy * dy;
    assert!((2.5..=3.5).contains(&ahead), "goal {ahead} m ahead");
    assert!(left.abs() < 0.5, "goal {left} m to the side");
    assert!(
        (g[2] - 0.75).abs() < 1e-9,
        "goal on the 0.75 m table, z {}",
        g[2]
    );
    assert_eq!(s.walls.len(), 4);
    assert_eq!(s.lights.len(), 2);
}

#[test]
fn obstacle_blocks_the_straight_path() {
    let s = Scenario::load(&scene_path("obstacle.toml")).unwrap();
    let o = &s.obstacles[0];
    let goal_x = s.goal().unwrap().position_m[0];
    assert!(o.center_m[0] > s.start.x_m && o.center_m[0] < goal_x);
    // The box stands in the chair's footprint swept along the straight line, off to the left
    // so that the way round on the right is the shorter.
    let fp = wmra::control::potential_field::Footprint::default();
    let (right, left) = (
        o.center_m[1] - o.size_m[1] / 2.0,
        o.center_m[1] + o.size_m[1] / 2.0,
    );
    assert!(right < fp.left_m && left > -fp.right_m);
    assert!(o.center_m[1] > 0.05);
    // The chair has passed it when it parks: its rear (base_link parks about 1.1 m before the
    // goal) is beyond the box's far side.
    assert!(o.center_m[0] + o.size_m[0] / 2.0 < goal_x - 1.1 - fp.rear_m);
}

#[test]
fn shelf_goal_is_on_the_middle_board_to_the_left() {
    let s = Scenario::load(&scene_path("shelf.toml")).unwrap();
    let g = s.goal().unwrap().position_m;
    assert!((g[2] - 0.8).abs() < 1e-9);
    let bearing = g[1].atan2(g[0]);
    assert!(
        bearing > 0.8,
        "goal bearing {bearing} rad: needs a left turn"
    );
    let dist = (g[0] * g[0] + g[1] * g[1]).sqrt();
    assert!((2.3..=3.0).contains(&dist), "shelf at {dist} m");
    let board = s
        .static_boxes()
        .into_iter()
        .find(|b| b.id == "shelf/board2")
        .unwrap();
    assert!((board.top_z_m() - 0.8).abs() < 1e-9);
}

#[test]
fn save_load_round_trip_writes_defaults() {
    let s = parse(FIXTURE).unwrap();
    let path = std::env::temp_dir().join(format!("wmra-scenario-{}.toml", std::process::id()));
    s.save(&path).unwrap();
    let back = Scenario::load(&path);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(back.unwrap(), s);
    for field in [
        "friction = 0.8",
        "size_m = [12.0, 12.0]",
        "ir_sigma_v = 0.015",
        "camera_sigma = 0.0",
        "[camera]",
        "exposure_ev = 0.0",
        "motion_blur_s = 0.0",
        "motion_blur_samples = 6",
        "position_m = [0.55, 0.15, 0.7]",
        "start_xy_m = 0.0",
        "intensity = 1.0",
        "color = [",
        "yaw_rad = 0.0",
        "friction = 0.9",
        "shelf_heights_m = []",
    ] {
        assert!(
            text.contains(field),
            "{field:?} missing from saved text:\n{text}"
        );
    }
}

#[test]
fn shipped_and_randomized_scenes_round_trip() {
    for name in ["kitchen.toml", "obstacle.toml", "shelf.toml"] {
        let s = Scenario::load(&scene_path(name)).unwrap();
        let p = Path::new(name);
        assert_eq!(Scenario::from_toml_str(p, &s.to_toml_string()).unwrap(), s);
        // A seed above i64::MAX survives TOML's signed integers.
        let r = s.randomized(u64::MAX - 3);
        let back = Scenario::from_toml_str(p, &r.to_toml_string()).unwrap();
        assert_eq!(back.seed, u64::MAX - 3);
        assert_eq!(back, r);
    }
}

#[test]
fn unknown_fields_are_rejected() {
    assert_error(
        &fixture_with(
            "size_m = [0.4, 0.4, 0.6]",
            "size_m = [0.4, 0.4, 0.6]\ncolour = [1, 0, 0]",
        ),
        &["cannot parse", "colour"],
    );
    assert_error(
        &fixture_with("radius_m = 0.04,", "radius_m = 0.04, radius = 0.04,"),
        &["cannot parse", "radius"],
    );
    assert_error(
        &format!("wheels = 4\n{FIXTURE}"),
        &["cannot parse", "wheels"],
    );
    assert_error(
        &fixture_with("texture = { pattern = 3 }", "texture = { stripes = 3 }"),
        &["cannot parse", "stripes"],
    );
}

#[test]
fn camera_effects_are_bounded() {
    let with = |table: &str| format!("{FIXTURE}\n[camera]\n{table}\n");
    assert_error(
        &with("motion_blur_s = -0.01"),
        &["camera.motion_blur_s", "must not be negative", "-0.01"],
    );
    assert_error(
        &with("motion_blur_s = 0.2"),
        &["camera.motion_blur_s", "at most 0.05", "0.2"],
    );
    assert_error(
        &with("exposure_ev = nan"),
        &["camera.exposure_ev", "finite", "NaN"],
    );
    assert_error(&with("exposure_ev = -9.5"), &["camera.exposure_ev", "-9.5"]);
    assert_error(
        &with("motion_blur_s = 0.03\nmotion_blur_samples = 1"),
        &["camera.motion_blur_samples", "2..=32", "got 1"],
    );
    assert_error(&with("shutter_s = 0.01"), &["cannot parse", "shutter_s"]);
    let ok = parse(&with("exposure_ev = 1.5\nmotion_blur_s = 0.02")).unwrap();
    assert_eq!(ok.camera.exposure_ev, 1.5);
    assert_eq!(ok.camera.motion_blur_s, 0.02);
    assert_eq!(ok.camera.motion_blur_samples, 6);
}

#[test]
fn missing_field_names_the_key() {
    assert_error(
        &fixture_with("mass_kg = 0.25\n", ""),
        &["cannot parse", "mass_kg"],
    );
}

#[test]
fn mass_must_be_positive() {
    assert_error(
        &fixture_with("mass_kg = 0.1", "mass_kg = -0.2"),
        &["objects[1].mass_kg", "must be positive", "-0.2"],
    );
    assert_error(
        &fixture_with("mass_kg = 0.25", "mass_kg = 0.0"),
        &["objects[0].mass_kg", "got 0"],
    );
}

#[test]
fn sizes_must_be_positive() {
    assert_error(
        &fixture_with("size_m = [0.4, 0.4, 0.6]", "size_m = [0.4, 0.4, 0.0]"),
        &["obstacles[0].size_m[2]", "must be positive", "got 0"],
    );
    assert_error(
        &fixture_with("radius_m = 0.04", "radius_m = -0.04"),
        &["objects[0].shape.radius_m", "-0.04"],
    );
    assert_error(
        &fixture_with("size_m = [0.05, 0.05, 0.05]", "size_m = [0.05, -0.5, 0.05]"),
        &["objects[1].shape.size_m[1]", "-0.5"],
    );
    assert_error(
        &fixture_with("size_m = [1.0, 0.6, 0.7]", "size_m = [1.0, 0.6, -0.7]"),
        &["furniture[0].size_m[2]", "-0.7"],
    );
}

#[test]
fn friction_must_not_be_negative() {
    assert_error(
        &fixture_with("mass_kg = 0.25", "mass_kg = 0.25\nfriction = -0.1"),
        &["objects[0].friction", "-0.1"],
    );
    assert_error(
        &format!("{FIXTURE}\n[floor]\nfriction = -0.5\n"),
        &["floor.friction", "must not be negative", "-0.5"],
    );
}

#[test]
fn numbers_must_be_finite() {
    assert_error(
        &fixture_with(
            "position_m = [1.8, 0.0, 0.7]",
            "position_m = [nan, 0.0, 0.7]",
        ),
        &["objects[0].position_m[0]", "finite", "NaN"],
    );
    assert_error(
        &fixture_with(
            "goal_object = \"cup\"",
            "goal_object = \"cup\"\n[start]\nyaw_rad = inf",
        ),
        &["start.yaw_rad", "finite", "inf"],
    );
    assert_error(
        &fixture_with("center_m = [1.0, 1.5, 0.3]", "center_m = [1.0, -inf, 0.3]"),
        &["obstacles[0].center_m[1]", "-inf"],
    );
}

#[test]
fn ids_must_be_unique() {
    assert_error(
        &fixture_with("id = \"bin\"", "id = \"table\""),
        &[
            "furniture[0].id",
            "duplicate id \"table\"",
            "obstacles[0].id",
        ],
    );
    assert_error(
        &fixture_with("id = \"block\"", "id = \"cup\""),
        &["objects[1].id", "duplicate id \"cup\""],
    );
}

#[test]
fn goal_must_be_an_object() {
    assert_error(
        &fixture_with("goal_object = \"cup\"", "goal_object = \"mug\""),
        &[
            "goal_object",
            "no object with id \"mug\"",
            "(ids: cup, block)",
        ],
    );
    // Furniture ids are not objects.
    assert_error(
        &fixture_with("goal_object = \"cup\"", "goal_object = \"table\""),
        &["goal_object", "\"table\""],
    );
}

fn with_start(x: f64, y: f64, yaw: f64) -> String {
    fixture_with(
        "goal_object = \"cup\"",
        &format!("goal_object = \"cup\"\n[start]\nx_m = {x:?}\ny_m = {y:?}\nyaw_rad = {yaw:?}"),
    )
}

#[test]
fn start_footprint_must_be_clear() {
    // Facing +x at (0.3, 1.5) the footrest (0.7 m ahead) reaches the bin at x 0.8..1.2.
    assert_error(
        &with_start(0.3, 1.5, 0.0),
        &["start", "overlaps static box \"bin\"", "x 0.3 m"],
    );
    // Facing -x, only the 0.45 m behind the axle points at the bin: clear.
    parse(&with_start(0.3, 1.5, std::f64::consts::PI)).unwrap();
    // Rotated 90 degrees, the chair's 0.32 m half-width decides.
    parse(&with_start(0.3, 1.5, std::f64::consts::FRAC_PI_2)).unwrap();
    assert_error(
        &with_start(0.55, 1.5, std::f64::consts::FRAC_PI_2),
        &["\"bin\""],
    );
    // The table's top and legs are static boxes too.
    assert_error(
        &with_start(1.0, 0.0, 0.0),
        &["overlaps static box \"table/"],
    );
    // Objects count: the block sits at (1, -1) on the floor.
    assert_error(
        &with_start(0.5, -1.0, 0.0),
        &["start", "overlaps object \"block\""],
    );
}

#[test]
fn objects_must_rest_on_something() {
    assert_error(
        &fixture_with(
            "position_m = [1.8, 0.0, 0.7]",
            "position_m = [1.8, 0.0, 0.8]",
        ),
        &["objects[0].position_m[2]", "\"cup\"", "0.8", "table/top"],
    );
    // At table height but not over the table.
    assert_error(
        &fixture_with(
            "position_m = [1.8, 0.0, 0.7]",
            "position_m = [1.3, 0.0, 0.7]",
        ),
        &["objects[0].position_m[2]", "\"cup\"", "nothing under it"],
    );
    assert_error(
        &fixture_with(
            "position_m = [1.0, -1.0, 0.0]",
            "position_m = [1.0, -1.0, 0.01]",
        ),
        &["objects[1].position_m[2]", "\"block\"", "0.01"],
    );
    // Within 5 mm is resting.
    parse(&fixture_with(
        "position_m = [1.8, 0.0, 0.7]",
        "position_m = [1.8, 0.0, 0.704]",
    ))
    .unwrap();
    // On top of the bin (0.6 m) is resting too.
    parse(&fixture_with(
        "position_m = [1.0, -1.0, 0.0]",
        "position_m = [1.0, 1.5, 0.6]",
    ))
    .unwrap();
}

#[test]
fn table_decomposes_into_top_and_four_legs() {
    let s = parse(FIXTURE).unwrap();
    let boxes: Vec<_> = s
        .static_boxes()
        .into_iter()
        .filter(|b| b.id.starts_with("table/"))
        .collect();
    assert_eq!(boxes.len(), 5);
    let top = boxes.iter().find(|b| b.id == "table/top").unwrap();
    assert!(
        (top.top_z_m() - 0.7).abs() < 1e-12,
        "top at {}",
        top.top_z_m()
    );
    assert!((top.half_extents_m.z - 0.015).abs() < 1e-12);
    assert!((top.pose.translation.x - 2.0).abs() < 1e-12);
    for leg in boxes.iter().filter(|b| b.id != "table/top") {
        let bottom = leg.pose.translation.z - leg.half_extents_m.z;
        assert!(bottom.abs() < 1e-12, "{} bottom at {bottom}", leg.id);
        assert!(
            (leg.top_z_m() - 0.67).abs() < 1e-12,
            "{} top at {}",
            leg.id,
            leg.top_z_m()
        );
        assert!((leg.half_extents_m.x - 0.025).abs() < 1e-12);
        let (dx, dy) = (leg.pose.translation.x - 2.0, leg.pose.translation.y);
        assert!((dx.abs() - 0.475).abs() < 1e-12 && (dy.abs() - 0.275).abs() < 1e-12);
    }
    // The obstacle is the sixth box.
    assert_eq!(s.static_boxes().len(), 6);
}

#[test]
fn object_pose_is_volume_centre() {
    let s = parse(FIXTURE).unwrap();
    let cup = s.goal().unwrap();
    assert!(matches!(cup.shape, ObjectShape::Cylinder { .. }));
    assert!((cup.height_m() - 0.1).abs() < 1e-12);
    let p = cup.pose().translation;
    assert!((p.z - 0.75).abs() < 1e-12 && (p.x - 1.8).abs() < 1e-12);
}

#[test]
fn randomized_is_reproducible_and_within_ranges() {
    let s = Scenario::load(&scene_path("kitchen.toml")).unwrap();
    assert_eq!(s.randomized(42), s.randomized(42));
    assert_ne!(s.randomized(42), s.randomized(43));
    assert_eq!(s.randomized(42).seed, 42);
    let r = s.randomize;
    let within = |got: f64, nominal: f64, range: f64| (got - nominal).abs() <= range + 1e-12;
    let mut moved = 0.0_f64;
    for seed in 0..200 {
        let t = s.randomized(seed);
        assert!(within(t.start.x_m, s.start.x_m, r.start_xy_m));
        assert!(within(t.start.y_m, s.start.y_m, r.start_xy_m));
        assert!(within(t.start.yaw_rad, s.start.yaw_rad, r.start_yaw_rad));
        for (a, b) in t.objects.iter().zip(&s.objects) {
            assert!(within(a.position_m[0], b.position_m[0], r.object_xy_m));
            assert!(within(a.position_m[1], b.position_m[1], r.object_xy_m));
            assert_eq!(a.position_m[2], b.position_m[2]);
            assert!(within(a.yaw_rad, b.yaw_rad, r.object_yaw_rad));
        }
        for (a, b) in t.lights.iter().zip(&s.lights) {
            assert!(within(a.intensity, b.intensity, r.light_intensity) && a.intensity >= 0.0);
        }
        assert!(within(t.noise.ir_sigma_v, s.noise.ir_sigma_v, r.ir_sigma_v));
        moved = moved.max((t.start.x_m - s.start.x_m).abs() / r.start_xy_m);
    }
    // The draws use the range, not just a sliver of it.
    assert!(
        moved > 0.9,
        "largest start x draw only {moved} of the range"
    );
}

#[test]
fn zero_ranges_change_only_the_seed() {
    let s = parse(FIXTURE).unwrap();
    let mut t = s.randomized(9);
    assert_eq!(t.seed, 9);
    t.seed = s.seed;
    assert_eq!(t, s);
}

#[test]
fn missing_file_names_the_file() {
    let e = Scenario::load(Path::new("scenes/no_such_scene.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("scenes/no_such_scene.toml") && e.contains("cannot read"),
        "{e}"
    );
}

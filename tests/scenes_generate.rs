//! The scene generator: deterministic per seed, every scene valid and within the declared
//! distribution, files that load back identical, and bad distributions named by field and value.

use std::path::{Path, PathBuf};

use wmra::backend::sim::scene::{Distribution, ObjectShape, Scenario, ScenarioError, Texture};

fn shipped() -> (Distribution, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/distribution.toml");
    (Distribution::load(&path).unwrap(), path)
}

#[test]
fn the_same_seed_gives_the_same_scene_file_and_neighbouring_seeds_differ() {
    let (d, _) = shipped();
    let a = d.generate(42).unwrap().to_toml_string();
    assert_eq!(a, d.generate(42).unwrap().to_toml_string());
    assert_ne!(a, d.generate(43).unwrap().to_toml_string());
}

#[test]
fn every_generated_scene_loads_back_identical_and_stays_within_the_distribution() {
    let (d, path) = shipped();
    let labels = path.parent().unwrap().join(&d.labels.dir);
    let (mut photos, mut shelves, mut obstacles) = (0, 0, 0);
    for seed in 0..60 {
        let s = d.generate(seed).unwrap();
        let text = s.to_toml_string();
        let back = Scenario::from_toml_str(Path::new("generated.toml"), &text).unwrap();
        assert_eq!(back, s, "seed {seed} did not round-trip");
        let goal = s.goal().unwrap();
        let across = match goal.shape {
            ObjectShape::Box { size_m } => size_m[1],
            ObjectShape::Cylinder { radius_m, .. } => 2.0 * radius_m,
        };
        assert!(
            (0.04..=0.08).contains(&across),
            "seed {seed}: goal {across} m across"
        );
        assert!((0.10..=0.30).contains(&goal.height_m()), "seed {seed}");
        let top = goal.position_m[2];
        assert!(
            (0.45..=1.0).contains(&top),
            "seed {seed}: support top {top} m"
        );
        let (dx, dy) = (
            goal.position_m[0] - s.start.x_m,
            goal.position_m[1] - s.start.y_m,
        );
        let distance = dx.hypot(dy);
        assert!(
            (0.99..=4.01).contains(&distance),
            "seed {seed}: start {distance} m away"
        );
        let bearing = dy.atan2(dx) - s.start.yaw_rad;
        let bearing = bearing.sin().atan2(bearing.cos()).to_degrees();
        assert!(bearing.abs() <= 40.01, "seed {seed}: bearing {bearing} deg");
        for o in &s.objects {
            if let Texture::File { path } = &o.texture {
                let file = path.strip_prefix(&format!("{}/", d.labels.dir)).unwrap();
                assert!(labels.join(file).is_file(), "seed {seed}: {path} missing");
                photos += usize::from(file.starts_with("photo_"));
            }
        }
        shelves +=
            usize::from(s.furniture[0].kind == wmra::backend::sim::scene::FurnitureKind::Shelf);
        obstacles += s.obstacles.len();
        assert!(
            s.objects.len() <= 7 && s.obstacles.len() <= 2,
            "seed {seed}"
        );
    }
    // Sixty scenes reach every part of the distribution.
    assert!(
        photos > 10 && shelves > 5 && obstacles > 10,
        "{photos} photos, {shelves} shelves, {obstacles} obstacles"
    );
}

#[test]
fn every_label_file_the_distribution_lists_exists_and_has_its_source_in_licenses() {
    let (d, path) = shipped();
    let dir = path.parent().unwrap().join(&d.labels.dir);
    let licenses = std::fs::read_to_string(dir.join("LICENSES")).unwrap();
    for name in d.labels.photos.iter().chain(&d.labels.logos) {
        assert!(dir.join(name).is_file(), "{name} missing");
        assert!(
            licenses.contains(name.as_str()),
            "{name} has no line in LICENSES"
        );
    }
}

#[test]
fn a_bad_distribution_is_refused_naming_the_file_the_field_and_the_value() {
    let file = Path::new("my-distribution.toml");
    let err = Distribution::from_toml_str(file, "[goal]\nacross_m = [0.08, 0.04]\n").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ScenarioError::Invalid { .. }), "{msg}");
    for part in ["my-distribution.toml", "goal.across_m", "0.08", "0.04"] {
        assert!(msg.contains(part), "{msg:?} lacks {part:?}");
    }
    let err = Distribution::from_toml_str(file, "[goal]\nacross = 1\n").unwrap_err();
    assert!(err.to_string().contains("across"), "{err}");
    let err = Distribution::from_toml_str(file, "[labels]\nphoto_fraction = 0.5\n").unwrap_err();
    assert!(err.to_string().contains("labels.photos"), "{err}");
}

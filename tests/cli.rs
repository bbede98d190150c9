//! The command-line forms other tools rely on.

use std::process::Command;

fn wmra(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wmra"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_prints_the_joint_table() {
    let (code, out, _) = wmra(&["check"]);
    assert_eq!(code, 0);
    for name in [
        "arm_joint_1",
        "arm_joint_7",
        "wheel_left_joint",
        "gripper_right_joint",
        "ir_front_left",
        "camera_optical",
        "stereo_left_optical",
        "stereo_right_optical",
    ] {
        assert!(out.contains(name), "{name} missing from:\n{out}");
    }
}

#[test]
fn check_on_a_bad_urdf_exits_1_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("wmra-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"r\"><link name=\"base_link\"/></robot>").unwrap();
    std::fs::write(dir.join("sensors.toml"), "").unwrap();
    let (code, _, err) = wmra(&["check", "--urdf", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.urdf") && err.contains("joint arm_joint_1"),
        "{err}"
    );
}

#[test]
fn fk_json_has_the_documented_shape() {
    let (code, out, err) = wmra(&[
        "kinematics",
        "fk",
        "--joints-deg",
        "90,90,0,90,90,90,0",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let p: Vec<f64> = serde_json::from_value(v["position_m"].clone()).unwrap();
    let r: Vec<Vec<f64>> = serde_json::from_value(v["rotation"].clone()).unwrap();
    assert!(
        (p[0] - 0.527).abs() < 1e-9 && (p[1] + 0.273).abs() < 1e-9 && (p[2] - 0.502).abs() < 1e-9
    );
    assert_eq!((r.len(), r[0].len()), (3, 3));
    assert!((r[0][2] - 1.0).abs() < 1e-9, "approach along +x: {r:?}");
}

#[test]
fn jacobian_json_is_6_by_7() {
    let (code, out, _) = wmra(&[
        "kinematics",
        "jacobian",
        "--joints-deg",
        "10,20,30,40,50,60,70",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let j: Vec<Vec<f64>> = serde_json::from_value(v["jacobian"].clone()).unwrap();
    assert_eq!(j.len(), 6);
    assert!(j.iter().all(|row| row.len() == 7));
}

#[test]
fn wln_json_locks_infinite_weights() {
    let (code, out, err) = wmra(&[
        "kinematics",
        "wln",
        "--joints-deg",
        "90,90,0,90,90,60,0",
        "--twist",
        "0.1,0,-0.05,0,0,0",
        "--weights",
        "1,1,1,1,1,1,1,inf,inf",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rates: Vec<f64> = serde_json::from_value(v["rates"].clone()).unwrap();
    assert_eq!(rates.len(), 9);
    assert_eq!((rates[7], rates[8]), (0.0, 0.0));
    assert!(v["manipulability"].as_f64().unwrap() > 0.0);
}

#[test]
fn malformed_flags_are_named() {
    let (code, _, err) = wmra(&["kinematics", "fk", "--joints-deg", "1,2,3"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--joints-deg") && err.contains("expected 7"),
        "{err}"
    );
    let (code, _, err) = wmra(&[
        "kinematics",
        "wln",
        "--joints-deg",
        "0,0,0,0,0,0,0",
        "--twist",
        "0,0,0,0,0,x",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("--twist") && err.contains("`x`"), "{err}");
    let (code, _, err) = wmra(&[
        "kinematics",
        "wln",
        "--joints-deg",
        "0,0,0,0,0,0,0",
        "--twist",
        "0,0,0,0,0,0",
        "--weights",
        "1,1,1,1,1,1,1,0,1",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--weights") && err.contains("positive"),
        "{err}"
    );
}

#[test]
fn sim_json_has_the_documented_shape() {
    let (code, out, err) = wmra(&[
        "sim",
        "--scene",
        "scenes/kitchen.toml",
        "--seconds",
        "1",
        "--chair",
        "0.2,0",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["t"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    let pose: Vec<f64> = serde_json::from_value(v["chair_pose"].clone()).unwrap();
    assert_eq!(pose.len(), 3);
    assert!(pose[0] > 0.1 && pose[0] < 0.25, "drove to {pose:?}");
    let joints: Vec<f64> = serde_json::from_value(v["joints"].clone()).unwrap();
    assert_eq!(joints.len(), 7);
    for name in [
        "ir_left",
        "ir_front_left",
        "ir_front_right",
        "ir_right",
        "ir_gripper",
    ] {
        assert!(
            v["ir_volts"][name].as_f64().is_some(),
            "{name} missing: {out}"
        );
    }
}

#[test]
fn sim_on_a_bad_scene_exits_1_naming_the_file_and_field() {
    let dir = std::env::temp_dir().join(format!("wmra-cli-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = r#"
name = "x"
seed = 1
goal_object = "nothing"
[[objects]]
id = "cup"
shape = { kind = "cylinder", radius_m = 0.04, height_m = 0.1 }
mass_kg = 0.25
texture = { pattern = 3 }
position_m = [2.0, 0.0, 0.0]
"#;
    std::fs::write(&bad, text).unwrap();
    let (code, _, err) = wmra(&["sim", "--scene", bad.to_str().unwrap(), "--seconds", "1"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.toml") && err.contains("goal_object") && err.contains("nothing"),
        "{err}"
    );
}

#[test]
fn render_without_xdg_runtime_dir_prints_no_window_system_error() {
    // Fixed bug: without XDG_RUNTIME_DIR (CI, containers) every render printed Mesa's
    // "XDG_RUNTIME_DIR is invalid or not set" twice, which read like a renderer failure.
    let dir = std::env::temp_dir().join(format!("wmra-cli-xdg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_wmra"))
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "render",
            "--width",
            "64",
            "--height",
            "48",
            "--out",
            dir.join("frame.png").to_str().unwrap(),
        ])
        .output()
        .expect("binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn render_writes_a_colour_and_a_depth_png_of_the_requested_size() {
    let dir = std::env::temp_dir().join(format!("wmra-cli-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (rgb, depth) = (dir.join("frame.png"), dir.join("depth.png"));
    let (code, _, err) = wmra(&[
        "render",
        "--scene",
        "scenes/kitchen.toml",
        "--out",
        rgb.to_str().unwrap(),
        "--width",
        "250",
        "--height",
        "180",
        "--depth",
        depth.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let img = image::open(&rgb).unwrap();
    assert_eq!((img.width(), img.height()), (250, 180));
    let d = image::open(&depth).unwrap().into_luma16();
    assert!(d.pixels().any(|p| p.0[0] > 0), "depth image is empty");
}

#[test]
fn render_from_the_stereo_pair_at_its_native_or_requested_size() {
    let dir = std::env::temp_dir().join(format!("wmra-cli-stereo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (rgb, depth) = (dir.join("right.png"), dir.join("right-depth.png"));
    let (code, out, err) = wmra(&[
        "render",
        "--camera",
        "stereo_right",
        "--out",
        rgb.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("stereo_right_optical"), "{out}");
    let img = image::open(&rgb).unwrap();
    assert_eq!((img.width(), img.height()), (648, 488));
    let d = image::open(&depth).unwrap().into_luma16();
    assert_eq!(d.dimensions(), (648, 488));
    assert!(d.pixels().any(|p| p.0[0] > 0), "depth image is empty");
    let left = dir.join("left.png");
    let (code, _, err) = wmra(&[
        "render",
        "--camera",
        "stereo_left",
        "--width",
        "324",
        "--height",
        "244",
        "--out",
        left.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let img = image::open(&left).unwrap();
    assert_eq!((img.width(), img.height()), (324, 244));
    let (code, _, err) = wmra(&["render", "--camera", "stereo", "--out", "x.png"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("stereo_left"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn enroll_renders_a_goal_image_and_names_an_unknown_object() {
    let dir = std::env::temp_dir().join(format!("wmra-cli-enroll-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("cereal.png");
    let (code, stdout, err) = wmra(&[
        "enroll",
        "--object",
        "cereal",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.exists() && stdout.contains("SIFT keypoints"),
        "{stdout}"
    );
    let (code, _, err) = wmra(&["enroll", "--object", "mug", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--object") && err.contains("mug") && err.contains("cereal"),
        "{err}"
    );
}

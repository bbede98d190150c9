//! Loading and validating the robot description: the bundled files, and bad input that must be
//! refused with an error naming the file, the element and the problem.

use std::path::Path;

use nalgebra::Vector3;
use wmra::kinematics::tool_pose;
use wmra::model::{default_urdf_path, ModelError, RobotModel, ARM_JOINTS};

const SENSORS: &str = r#"
[cameras.camera_optical]
width_px = 640
height_px = 480
fx_px = 600.0
fy_px = 600.0
cx_px = 320.0
cy_px = 240.0
rate_hz = 15.0

[ir_models.sharp]
curve_m_v = [[0.1, 2.25], [0.8, 0.4]]
min_range_m = 0.1
max_range_m = 0.8
period_s = 0.0383
period_jitter_s = 0.0
beam_full_angle_rad = 0.15
noise_sigma_v = 0.0

[ir.ir_gripper]
model = "sharp"
"#;

fn bundled_urdf() -> String {
    std::fs::read_to_string(default_urdf_path()).unwrap()
}

fn load(urdf: &str, sensors: &str) -> Result<RobotModel, ModelError> {
    RobotModel::from_strs(
        Path::new("fixture.urdf"),
        urdf,
        Path::new("fixture_sensors.toml"),
        sensors,
    )
}

fn err(urdf: &str, sensors: &str) -> String {
    load(urdf, sensors)
        .expect_err("must be refused")
        .to_string()
}

#[test]
fn bundled_model_loads_with_the_facts_geometry() {
    let m = RobotModel::load_default().unwrap();
    let names: Vec<&str> = m.arm.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ARM_JOINTS);
    assert!((m.chair.track_m - 0.56).abs() < 1e-12);
    assert!((m.chair.wheel_radius_m - 0.168).abs() < 1e-12);
    assert!((m.chair.arm_base_m - Vector3::new(0.44, 0.23, 0.182)).norm() < 1e-12);
    assert!((m.gripper.max_opening_m() - 0.09).abs() < 1e-12);
    let deg: Vec<(f64, f64)> = m
        .arm
        .joints
        .iter()
        .map(|j| (j.limits.lower.to_degrees(), j.limits.upper.to_degrees()))
        .collect();
    let facts = [
        (-170.0, 170.0),
        (-45.0, 170.0),
        (-170.0, 170.0),
        (-170.0, 270.0),
        (-170.0, 170.0),
        (-79.0, 79.0),
        (-200.0, 200.0),
    ];
    for (got, want) in deg.iter().zip(facts) {
        assert!((got.0 - want.0).abs() < 1e-9 && (got.1 - want.1).abs() < 1e-9);
    }
    assert!(m
        .arm
        .joints
        .iter()
        .all(|j| (j.limits.velocity - 0.2618).abs() < 1e-12));
    let arm_mass: f64 = m
        .urdf
        .links
        .iter()
        .filter(|l| l.name.starts_with("arm_link_"))
        .map(|l| l.inertial.mass.value)
        .sum();
    assert!((arm_mass - 14.0).abs() < 0.5, "arm mass {arm_mass} kg");
}

#[test]
fn camera_optical_frame_looks_along_the_approach_axis() {
    let m = RobotModel::load_default().unwrap();
    let cam = m.mount("camera_optical").unwrap();
    assert_eq!(cam.body, "arm_link_7");
    let ir = m.mount("ir_gripper").unwrap();
    let q = [90.0f64, 90.0, 0.0, 90.0, 90.0, 60.0, 0.0].map(f64::to_radians);
    let tool = tool_pose(&m.arm, &q);
    let link7 = tool * m.arm.tool_in_last.inverse();
    let cam_pose = link7 * cam.offset;
    let ir_pose = link7 * ir.offset;
    let approach = tool.rotation * Vector3::z();
    // Optical z forward along the approach axis; the IR beam (+x) too.
    assert!((cam_pose.rotation * Vector3::z() - approach).norm() < 1e-9);
    assert!((ir_pose.rotation * Vector3::x() - approach).norm() < 1e-9);
    // The camera sits behind the tool point, on the side opposite the optical +y (above the image).
    let rel = tool.inverse_transform_point(&nalgebra::Point3::from(cam_pose.translation.vector));
    assert!(
        rel.z < 0.0 && rel.y < 0.0,
        "camera at {rel} in the tool frame"
    );
    for name in ["ir_left", "ir_front_left", "ir_front_right", "ir_right"] {
        assert_eq!(m.mount(name).unwrap().body, "base_link", "{name}");
    }
}

#[test]
fn stereo_pair_looks_along_the_approach_axis_with_a_12_cm_baseline() {
    let m = RobotModel::load_default().unwrap();
    let q = [90.0f64, 90.0, 0.0, 90.0, 90.0, 60.0, 0.0].map(f64::to_radians);
    let tool = tool_pose(&m.arm, &q);
    let link7 = tool * m.arm.tool_in_last.inverse();
    let approach = tool.rotation * Vector3::z();
    let pose = |name: &str| {
        let mount = m.mount(name).unwrap();
        assert_eq!(mount.body, "arm_link_7", "{name}");
        link7 * mount.offset
    };
    let (left, right, eye) = (
        pose("stereo_left_optical"),
        pose("stereo_right_optical"),
        pose("camera_optical"),
    );
    for (name, p) in [("left", left), ("right", right)] {
        assert!(
            p.rotation.angle_to(&eye.rotation) < 1e-9,
            "{name} optical frame not parallel to camera_optical"
        );
        assert!((p.rotation * Vector3::z() - approach).norm() < 1e-9);
    }
    let right_in_left = left.inverse() * right;
    assert!(
        (right_in_left.translation.vector - Vector3::new(0.12, 0.0, 0.0)).norm() < 1e-9,
        "right at {} in the left optical frame",
        right_in_left.translation.vector
    );
    // Above the eye camera (optical -y is up) and not in front of it.
    let mid = eye.inverse_transform_point(&nalgebra::Point3::from(
        (left.translation.vector + right.translation.vector) / 2.0,
    ));
    assert!(
        mid.y < -0.02 && mid.z <= 0.015,
        "stereo midpoint at {mid} in camera_optical"
    );
    let k = m.sensors.camera("stereo_left_optical").unwrap().intrinsics;
    assert_eq!((k.width_px, k.height_px), (648, 488));
    assert_eq!(
        Some(k),
        m.sensors
            .camera("stereo_right_optical")
            .map(|c| c.intrinsics)
    );
}

#[test]
fn inline_sensor_fixture_loads() {
    let m = load(&bundled_urdf(), SENSORS).unwrap();
    assert_eq!(m.sensors.ir.len(), 1);
    assert_eq!(
        m.sensors.camera("camera_optical").unwrap().intrinsics.fx_px,
        600.0
    );
}

#[test]
fn missing_arm_joint_is_named() {
    let urdf = bundled_urdf().replace("\"arm_joint_3\"", "\"elbow\"");
    let e = err(&urdf, SENSORS);
    assert!(
        e.contains("fixture.urdf") && e.contains("joint arm_joint_3") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn limit_min_not_below_max_is_refused() {
    let urdf = bundled_urdf().replacen(
        "lower=\"-1.3788101090755203\" upper=\"1.3788101090755203\"",
        "lower=\"1.5\" upper=\"1.0\"",
        1,
    );
    assert!(urdf != bundled_urdf(), "fixture edit must apply");
    let e = err(&urdf, SENSORS);
    assert!(
        e.contains("fixture.urdf") && e.contains("joint arm_joint_6 limit"),
        "{e}"
    );
    assert!(e.contains("lower 1.5 must be below upper 1"), "{e}");
}

#[test]
fn malformed_xml_names_the_file() {
    let e = err("<robot name=\"x\"><link name=\"a\"></robot>", SENSORS);
    assert!(e.starts_with("fixture.urdf: cannot parse"), "{e}");
}

#[test]
fn unknown_link_in_sensors_toml_is_named() {
    let sensors = SENSORS.replace("[ir.ir_gripper]", "[ir.ir_elbow]");
    let e = err(&bundled_urdf(), &sensors);
    assert!(
        e.contains("fixture_sensors.toml")
            && e.contains("ir.ir_elbow")
            && e.contains("unknown link `ir_elbow`"),
        "{e}"
    );
}

#[test]
fn unknown_ir_model_and_unknown_field_are_refused() {
    let e = err(
        &bundled_urdf(),
        &SENSORS.replace("model = \"sharp\"", "model = \"gp2\""),
    );
    assert!(
        e.contains("ir.ir_gripper.model") && e.contains("`gp2`"),
        "{e}"
    );
    let e = err(
        &bundled_urdf(),
        &SENSORS.replace("rate_hz = 15.0", "rate_hz = 15.0\nfps = 3"),
    );
    assert!(
        e.contains("fixture_sensors.toml: cannot parse") && e.contains("fps"),
        "{e}"
    );
}

#[test]
fn bad_sensor_values_are_named_with_their_value() {
    let e = err(
        &bundled_urdf(),
        &SENSORS.replace("fx_px = 600.0", "fx_px = -1.0"),
    );
    assert!(
        e.contains("cameras.camera_optical.fx_px") && e.contains("-1"),
        "{e}"
    );
    let e = err(
        &bundled_urdf(),
        &SENSORS.replace("[[0.1, 2.25], [0.8, 0.4]]", "[[0.1, 2.25], [0.05, 0.4]]"),
    );
    assert!(e.contains("ir_models.sharp.curve_m_v[1]"), "{e}");
}

#[test]
fn tool_must_be_fixed_to_the_last_arm_link() {
    let urdf = bundled_urdf()
        .replace("<child link=\"tool\"/>", "<child link=\"tool_x\"/>")
        .replace("<link name=\"tool\">", "<link name=\"tool_x\">");
    let e = err(&urdf, SENSORS);
    assert!(e.contains("link tool") && e.contains("arm_link_7"), "{e}");
}

#[test]
fn a_missing_file_is_named() {
    let e = RobotModel::load(Path::new("/nonexistent/wmra.urdf"), Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/wmra.urdf: cannot read"), "{e}");
}

//! The grasp phase alone against the simulator and its renderer: IBVS on SIFT features from a
//! perturbed pose converges to the enrolled goal view, the paddles close, the object is lifted.

use std::path::Path;

use nalgebra::Vector3;
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::{CameraConfig, SimBackend};
use wmra::backend::{Backend, Command};
use wmra::control::approach::ApproachParams;
use wmra::control::distance::DistanceMode;
use wmra::control::task::{Phase, TaskConfig, TaskMachine};
use wmra::model::RobotModel;
use wmra::trial::grasp_plan::grasp_plan;
use wmra::vision::GoalImage;

/// Holds the robot still for `ticks` control periods (the chair settles in 10).
fn stand_still(b: &mut SimBackend, ticks: usize) {
    for _ in 0..ticks {
        b.write(&Command::stop()).unwrap();
        b.read().unwrap();
    }
}

/// A 7 x 7 x 12 cm box on a pedestal, placed so that the robot's pose once it has settled at
/// the start is its grasp pose displaced by `offset` (m, world) and turned by `yaw` (rad).
fn scene(m: &RobotModel, offset: Vector3<f64>, yaw: f64) -> Scenario {
    let probe = Scenario::from_toml_str(Path::new("probe.toml"), PROBE).unwrap();
    let mut b = SimBackend::new(m.clone(), &probe).unwrap();
    // The chair settles onto its front casters in the first half second, lowering the tool
    // 1.6 cm: a box placed from the unsettled pose is struck by the settling gripper.
    stand_still(&mut b, 10);
    let tool = b.world().frame_pose(m, "tool").unwrap();
    let approach = tool.rotation * Vector3::z();
    // Grasp geometry: the near face sits 0.083 m behind the tool point.
    let face = tool.translation.vector - approach * 0.083;
    let centre = face + approach * 0.035 + offset;
    let heading = approach.y.atan2(approach.x) + yaw;
    let bottom = centre.z - 0.06;
    let text = format!(
        r#"
name = "grasp"
seed = 3
goal_object = "box"
[[obstacles]]
id = "pedestal"
center_m = [{x}, {y}, {hz}]
size_m = [0.06, 0.06, {h}]
[[objects]]
id = "box"
shape = {{ kind = "box", size_m = [0.07, 0.07, 0.12] }}
mass_kg = 0.2
friction = 0.9
texture = {{ pattern = 20 }}
position_m = [{x}, {y}, {bottom}]
yaw_rad = {heading}
"#,
        x = centre.x,
        y = centre.y,
        hz = bottom / 2.0,
        h = bottom,
    );
    Scenario::from_toml_str(Path::new("grasp.toml"), &text).unwrap()
}

const PROBE: &str = r#"
name = "probe"
seed = 3
goal_object = "far"
[[objects]]
id = "far"
shape = { kind = "box", size_m = [0.06, 0.06, 0.06] }
mass_kg = 0.2
texture = { pattern = 1 }
position_m = [-4.0, 4.0, 0.0]
"#;

#[test]
fn ibvs_from_a_perturbed_pose_converges_closes_and_lifts() {
    let m = RobotModel::load_default().unwrap();
    // The goal view: the box exactly at its grasp pose relative to the start.
    let s = scene(&m, Vector3::new(0.03, -0.03, 0.02), 0.12);
    let camera = CameraConfig {
        width_px: 320,
        height_px: 240,
        rate_hz: 15.0,
    };
    let mut b = SimBackend::with_camera(m.clone(), &s, Path::new("."), camera).unwrap();
    let goal = s.goal().unwrap().clone();
    let pose = b.world().object_pose("box").unwrap();
    // The goal image is taken from the grasp pose of the object as it actually stands.
    let plan = grasp_plan(
        &m,
        &goal,
        &pose,
        [pose.translation.x - 1.0, pose.translation.y],
    )
    .unwrap();
    let goal_frame = b.render_at(&plan.camera_in_world).unwrap().unwrap();
    let goal_image = GoalImage::from_frame(&goal_frame).unwrap();
    let config = TaskConfig {
        goal: goal_image,
        goal_width_m: plan.width_m,
        goal_height_m: goal.height_m(),
        grasp_depth_m: plan.face_depth_m,
        delivery_in_chair_m: Vector3::new(0.75, 0.0, 0.75),
        distance_mode: DistanceMode::Fused,
        approach: ApproachParams::default(),
        method: wmra::control::method::Method::Generalized,
    };
    let mut task = TaskMachine::new(&m, config).unwrap();
    stand_still(&mut b, 9);
    b.write(&Command::stop()).unwrap();
    task.begin_grasp(b.read().unwrap().t_s);
    // (stage, error) of every matched frame, with the stage it was servoed in: the standoff
    // behind the grasp pose first, then the final approach.
    let mut errors: Vec<(bool, f64)> = Vec::new();
    for _ in 0..600 {
        let obs = b.read().unwrap();
        let standoff = task.ibvs_at_standoff_stage();
        let c = task.update(&m, &obs);
        b.write(&c).unwrap();
        if let Some(e) = task.ibvs_error() {
            if errors.last().map(|(_, l)| *l) != Some(e) {
                errors.push((standoff, e));
            }
        }
        if !matches!(task.phase(), Phase::Grasp) {
            break;
        }
    }
    assert!(
        matches!(task.phase(), Phase::Close),
        "ended in {:?}",
        task.phase()
    );
    // Each stage servos to its own view, so the error starts afresh at the switch (regression:
    // one window across the switch read the standoff's residual and the new stage's first
    // error as no decay). Per stage it ends below a tenth of where it began and decays roughly
    // exponentially while well above its residual: every fifth matched frame by a tenth.
    for standoff in [true, false] {
        let e: Vec<f64> = errors
            .iter()
            .filter(|(s, _)| *s == standoff)
            .map(|(_, e)| *e)
            .collect();
        assert!(e.len() >= 6, "standoff stage {standoff}: {e:?}");
        let (first, last) = (e[0], *e.last().unwrap());
        assert!(
            last < 0.1 * first,
            "standoff stage {standoff}: error {first} -> {last}"
        );
        for w in e.windows(6).filter(|w| w[0] > 3.0 * last) {
            assert!(
                w[5] < 0.9 * w[0],
                "standoff stage {standoff}: error did not decay: {w:?}"
            );
        }
    }
    // Close, lift and deliver: the box leaves its pedestal with the gripper.
    let z0 = pose.translation.z;
    for _ in 0..800 {
        let obs = b.read().unwrap();
        let c = task.update(&m, &obs);
        b.write(&c).unwrap();
        if matches!(
            task.phase(),
            Phase::Deliver | Phase::Done | Phase::Halted(_)
        ) {
            break;
        }
    }
    assert!(
        matches!(task.phase(), Phase::Deliver | Phase::Done),
        "ended in {:?}",
        task.phase()
    );
    let lifted = b.world().object_pose("box").unwrap().translation.z - z0;
    assert!(lifted > 0.08, "the box rose {lifted} m");
}

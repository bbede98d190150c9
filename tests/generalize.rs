//! The generalized controller's departures from the thesis, each shown failing under the
//! thesis's rule: the background-weighted CamShift histogram, the two-cue grasp switch, the
//! delivery that ends where it stalls, the damped delivery, the held object kept clear as the
//! keep-out monitor sees it and the region grasp's halt when its IR reads nothing.

use wmra::backend::ir_model::IrSensorModel;
use wmra::backend::CameraFrame;
use wmra::control::distance::{DistanceEstimator, DistanceMode};
use wmra::model::RobotModel;
use wmra::vision::{CamShiftTracker, ColourModel, TrackUpdate};

const W: u32 = 320;
const H: u32 = 240;

/// A 320 x 240 frame: the left half a wooden "table" brown, the rest grey, and a 16 x 24 px
/// "label" at `(u, v)` whose left half is the table's brown and right half a saturated blue.
fn table_and_label(u: u32, v: u32) -> CameraFrame {
    let mut rgb = vec![0u8; (W * H * 3) as usize];
    for y in 0..H {
        for x in 0..W {
            let i = ((y * W + x) * 3) as usize;
            let on_label = (u..u + 16).contains(&x) && (v..v + 24).contains(&y);
            let c = if on_label && x >= u + 8 {
                [30, 60, 220]
            } else if on_label || x < W / 2 {
                [140, 97, 56]
            } else {
                [128, 128, 128]
            };
            rgb[i..i + 3].copy_from_slice(&c);
        }
    }
    CameraFrame {
        t_s: 0.0,
        width_px: W,
        height_px: H,
        rgb,
    }
}

/// The tracked ellipse's larger axis (px) after a few updates, selecting the label's centre,
/// or why the track was lost.
fn tracked_extent(colour: ColourModel) -> Result<f64, wmra::vision::LostReason> {
    // The label stands at the table's edge: its brown half touches the table.
    let frame = table_and_label(156, 100);
    let mut tracker = CamShiftTracker::select_with(&frame, 164.0, 112.0, 5, colour).unwrap();
    let mut extent = 0.0;
    for k in 0..5 {
        // The label moves right, a pixel per frame.
        match tracker.update(&table_and_label(156 + k, 100)) {
            TrackUpdate::Tracked(t) => extent = t.ellipse.size_px[0].max(t.ellipse.size_px[1]),
            TrackUpdate::Lost(r) => return Err(r),
        }
    }
    Ok(extent)
}

#[test]
fn a_label_sharing_the_tables_hue_is_tracked_without_spreading_onto_the_table() {
    // The thesis's hue histogram holds the table's brown: the track leaves the label (it
    // grows over the table, or CamShift's window runs off onto it and collapses).
    let thesis = tracked_extent(ColourModel::Hue);
    assert!(
        thesis.as_ref().map_or(true, |&e| e > 60.0),
        "the hue-only track stayed on the label: {thesis:?}"
    );
    // Background weighting keeps the blue and barely any brown: the window stays on the label.
    let generalized = tracked_extent(ColourModel::HueSaturationBackground);
    assert!(
        generalized.as_ref().is_ok_and(|&e| e < 40.0),
        "the background-weighted track left the 16 x 24 px label: {generalized:?}"
    );
}

fn gripper_ir() -> IrSensorModel {
    let model = RobotModel::load(
        &wmra::model::default_urdf_path(),
        &wmra::model::default_sensors_path(&wmra::model::default_urdf_path()),
    )
    .unwrap();
    let spec = model
        .sensors
        .ir
        .iter()
        .find(|s| s.link == "ir_gripper")
        .unwrap();
    IrSensorModel::new(&spec.model)
}

#[test]
fn an_overgrown_window_with_the_ir_reading_nothing_does_not_start_the_grasp() {
    let ir = gripper_ir();
    let mut fused = DistanceEstimator::new(DistanceMode::Fused, ir.clone());
    // The IR reads nothing in range (the goal 3 m away); CamShift's window says 0.25 m.
    for _ in 0..20 {
        fused.update(0.0, Some(0.25));
    }
    assert!(
        fused.estimate_m().unwrap() < 0.3,
        "the fused estimate follows the visual cue"
    );
    // The thesis's rule (the estimate below 0.3 m) would have started the grasp here.
    assert!(!fused.near(0.3), "one cue alone started the grasp");
    // With the IR agreeing (0.25 m), it may.
    let volts = ir.volts(Some(0.25));
    for _ in 0..20 {
        fused.update(volts, Some(0.28));
    }
    assert!(fused.near(0.3));
}

#[test]
fn a_visual_cue_beyond_the_trusted_range_blocks_the_grasp_even_with_a_near_ir_reading() {
    let ir = gripper_ir();
    let mut fused = DistanceEstimator::new(DistanceMode::Fused, ir.clone());
    let volts = ir.volts(Some(0.25));
    // The IR sees something near (a distractor in the beam); the goal's apparent size says 2 m.
    for _ in 0..20 {
        fused.update(volts, Some(2.0));
    }
    assert!(!fused.near(0.3));
}

/// The open gripper's regions from the URDF cover the paddles the renderer draws at the bottom
/// of the kitchen's start frame (the golden), and leave the table and its objects alone.
#[test]
fn the_gripper_regions_cover_the_paddles_seen_by_the_eye_in_hand_camera() {
    use wmra::control::self_view::SelfView;
    use wmra::vision::excluded::ExcludedRegions;
    let urdf = wmra::model::default_urdf_path();
    let model = RobotModel::load(&urdf, &wmra::model::default_sensors_path(&urdf)).unwrap();
    let golden = image::open(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/kitchen.png"
    ))
    .unwrap()
    .into_rgb8();
    let (w, h) = golden.dimensions();
    let native = model.sensors.camera("camera_optical").unwrap().intrinsics;
    let k = wmra::model::scaled_intrinsics(&native, w, h);
    let view = SelfView::new(&model).expect("eye-in-hand camera on the last link");
    let regions = view.regions(model.gripper.max_opening_m(), &k);
    let excluded = ExcludedRegions::from_pixels(&regions, w, h)
        .pixels(w, h)
        .unwrap();
    // The paddles' pad material (0.6, 0.1, 0.1), lit: red well above green and blue.
    let mut pads = 0;
    let mut pads_excluded = 0;
    for (x, y, p) in golden.enumerate_pixels() {
        let [r, g, b] = p.0.map(i32::from);
        if r > 60 && r > 2 * g && r > 2 * b {
            pads += 1;
            pads_excluded += usize::from(excluded[(y * w + x) as usize]);
        }
    }
    assert!(pads > 300, "the golden shows {pads} pad pixels");
    assert!(
        pads_excluded as f64 >= 0.97 * pads as f64,
        "{pads_excluded} of {pads} pad pixels excluded"
    );
    let fraction = excluded.iter().filter(|&&e| e).count() as f64 / f64::from(w * h);
    assert!(
        fraction < 0.2,
        "{:.1}% of the frame excluded",
        fraction * 100.0
    );
    // The table top and the cereal box (the frame's middle) stay trackable.
    for (u, v) in [(160, 130), (160, 150), (120, 150), (200, 140)] {
        assert!(!excluded[(v * w + u) as usize], "({u}, {v}) excluded");
    }
    if std::env::var("WMRA_WRITE_SELF_MASK").is_ok() {
        let mut img = golden.clone();
        for (i, e) in excluded.iter().enumerate() {
            if *e {
                let p = img.get_pixel_mut(i as u32 % w, i as u32 / w);
                p.0[1] = 255;
            }
        }
        img.save("/tmp/self_mask.png").unwrap();
    }
}

/// The trial of generated tuning scene `seed` (scenes/distribution.toml), generalized method.
fn generated_trial(seed: u64) -> wmra::trial::report::TrialReport {
    use std::path::Path;
    use wmra::backend::sim::scene::Distribution;
    use wmra::backend::sim::CameraConfig;
    use wmra::trial::runner::{run_trial_on, TrialOptions};

    let m = RobotModel::load_default().unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let scene = Distribution::load(&dir.join("distribution.toml"))
        .unwrap()
        .generate(seed)
        .unwrap();
    let k = m.sensors.camera("camera_optical").unwrap().intrinsics;
    let opts = TrialOptions::standard(scene.seed, CameraConfig::thesis(&k));
    let report = run_trial_on(&m, &scene, &dir, &opts, &mut None)
        .unwrap()
        .report;
    println!("{report:?}");
    report
}

/// Generated tuning scene 7: the delivery stalled 4 cm short of the pose with a joint at its
/// limit, and over the next 87 s the 0.67 kg cylinder slid out of the paddles and fell against
/// the user (`user_link hit goal`). A generalized delivery that comes no nearer for 3 s within
/// 8 cm of the pose ends where it is; the thesis's method presses on as before.
#[test]
fn a_delivery_stalled_short_of_the_pose_ends_there_instead_of_dropping_the_goal_on_the_user() {
    let report = generated_trial(7);
    assert!(report.success, "{}: {}", report.scene, report.detail);
    let delivered = report.phases.iter().position(|p| p.phase == "deliver");
    let done = report.phases.iter().position(|p| p.phase == "done");
    assert!(
        delivered.is_some() && done > delivered,
        "{:?}",
        report.phases
    );
}

/// Generated tuning scene 6: as the held object came back toward the chair the elbow
/// (arm_link_3) closed on the user's lap, and the keep-out monitor stopped the arm 1 s into the
/// delivery (`arm_link_3 would come within 0.049 m of user_lap`). The generalized delivery is
/// damped like the reach (no arm-user pair closes faster than the damper allows within
/// 0.15 m): it slows by the lap instead, stalls 5 cm from the pose and is delivered there.
#[test]
fn a_delivery_that_drove_the_elbow_at_the_lap_is_damped_and_arrives() {
    let report = generated_trial(6);
    assert!(report.success, "{}: {}", report.scene, report.detail);
}

/// Generated tuning scene 21: the controller kept the held cylinder clear of the user as a box
/// its own size, while the keep-out monitor, which does not trust the task, guards the envelope
/// of every object the measured opening could hold (up to 0.30 m tall, held anywhere along the
/// pads). Carried toward the user, that envelope came within 5 cm of the lap and the monitor
/// stopped the delivery (`payload would come within 0.049 m of user_lap`). The controller now
/// keeps the monitor's envelope clear, and the cylinder is delivered.
#[test]
fn a_held_object_is_kept_clear_of_the_user_as_the_keep_out_monitor_sees_it() {
    let report = generated_trial(21);
    assert!(report.success, "{}: {}", report.scene, report.detail);
}

/// The region grasp (the fallback without SIFT matches) held still while the gripper IR read
/// nothing within its range: on generated tuning scene 9 from 77 s until the trial's 300 s
/// limit. It now halts after 2 s, as the SIFT servo does without features, and the operator
/// selects the goal again. Generated tuning scene 36's region grasp loses its IR reading 20 s
/// in: the grasp halts, and the trial ends in a named cause, not the time limit.
#[test]
fn a_region_grasp_whose_ir_reads_nothing_halts_instead_of_waiting_out_the_trial() {
    let report = generated_trial(36);
    assert_ne!(
        report.cause,
        Some(wmra::trial::report::FailureCause::Timeout),
        "{}",
        report.detail
    );
    let blind = report.phases.iter().find(|p| {
        p.reason
            .as_deref()
            .is_some_and(|r| r.contains("gripper IR read nothing"))
    });
    assert!(
        blind.is_some(),
        "no halt of a blind region grasp: {:?}",
        report.phases
    );
}

//! Validation of a parsed scenario: every number finite and in range, ids unique, the goal
//! present, the chair's start footprint clear, every object resting on a support.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Vector2;

use super::faults::{Fault, ScheduledFault, FAULT_PHASES};
use super::geometry::{Rect, SHELF_PANEL_THICKNESS_M, TABLE_LEG_SIDE_M, TABLE_TOP_THICKNESS_M};
use super::{
    CameraEffects, Furniture, FurnitureKind, GraspableObject, ObjectShape, Scenario, ScenarioError,
    StaticBox, Texture, MAX_EXPOSURE_EV, MAX_MOTION_BLUR_S, MOTION_BLUR_SAMPLES_RANGE,
};

/// How far an object's base may be from its support's top surface (m).
const REST_TOLERANCE_M: f64 = 0.005;

/// Builds errors that name the file.
struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn err(&self, field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_path_buf(),
            field: field.into(),
            problem: problem.into(),
        }
    }

    fn finite(&self, field: &str, v: f64) -> Result<(), ScenarioError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.err(field, format!("must be finite, got {v}")))
        }
    }

    fn finite_all(&self, field: &str, v: &[f64]) -> Result<(), ScenarioError> {
        for (i, &x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), x)?;
        }
        Ok(())
    }

    fn positive(&self, field: &str, v: f64) -> Result<(), ScenarioError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.err(field, format!("must be positive, got {v}")))
        }
    }

    fn positive_all(&self, field: &str, v: &[f64]) -> Result<(), ScenarioError> {
        for (i, &x) in v.iter().enumerate() {
            self.positive(&format!("{field}[{i}]"), x)?;
        }
        Ok(())
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<(), ScenarioError> {
        self.finite(field, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(field, format!("must not be negative, got {v}")))
        }
    }

    fn color(&self, field: &str, c: &[f64; 3]) -> Result<(), ScenarioError> {
        for (i, &x) in c.iter().enumerate() {
            let f = format!("{field}[{i}]");
            self.finite(&f, x)?;
            if !(0.0..=1.0).contains(&x) {
                return Err(self.err(f, format!("must be within 0..1, got {x}")));
            }
        }
        Ok(())
    }

    fn id(&self, field: &str, id: &str) -> Result<(), ScenarioError> {
        if id.trim().is_empty() {
            Err(self.err(field, format!("must not be empty, got {id:?}")))
        } else {
            Ok(())
        }
    }

    fn static_box(&self, field: &str, b: &StaticBox) -> Result<(), ScenarioError> {
        self.id(&format!("{field}.id"), &b.id)?;
        self.finite_all(&format!("{field}.center_m"), &b.center_m)?;
        self.positive_all(&format!("{field}.size_m"), &b.size_m)?;
        self.finite(&format!("{field}.yaw_rad"), b.yaw_rad)?;
        self.color(&format!("{field}.color"), &b.color)
    }

    fn furniture(&self, field: &str, f: &Furniture) -> Result<(), ScenarioError> {
        self.id(&format!("{field}.id"), &f.id)?;
        self.finite_all(&format!("{field}.position_m"), &f.position_m)?;
        self.finite(&format!("{field}.yaw_rad"), f.yaw_rad)?;
        let size = format!("{field}.size_m");
        self.positive_all(&size, &f.size_m)?;
        self.color(&format!("{field}.color"), &f.color)?;
        let heights = format!("{field}.shelf_heights_m");
        self.finite_all(&heights, &f.shelf_heights_m)?;
        let [w, d, h] = f.size_m;
        let at_least = |i: usize, v: f64, min: f64, why: &str| {
            if v > min {
                Ok(())
            } else {
                Err(self.err(
                    format!("{size}[{i}]"),
                    format!("must be more than {min} m ({why}), got {v}"),
                ))
            }
        };
        match f.kind {
            FurnitureKind::Table | FurnitureKind::Counter => {
                if let Some(z) = f.shelf_heights_m.first() {
                    return Err(self.err(
                        format!("{heights}[0]"),
                        format!("only a shelf has boards, this is a {:?}, got {z}", f.kind),
                    ));
                }
                if f.kind == FurnitureKind::Table {
                    at_least(0, w, 2.0 * TABLE_LEG_SIDE_M, "two table legs")?;
                    at_least(1, d, 2.0 * TABLE_LEG_SIDE_M, "two table legs")?;
                    at_least(2, h, TABLE_TOP_THICKNESS_M, "the table top")?;
                }
            }
            FurnitureKind::Shelf => {
                let t = SHELF_PANEL_THICKNESS_M;
                at_least(0, w, 2.0 * t, "two side panels")?;
                at_least(1, d, t, "the back panel")?;
                at_least(2, h, 2.0 * t, "a board and the top")?;
                for (i, &z) in f.shelf_heights_m.iter().enumerate() {
                    if z < t || z > h - t {
                        return Err(self.err(
                            format!("{heights}[{i}]"),
                            format!("must be within {t}..{} m (board thickness to below the top), got {z}", h - t),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    fn object(&self, field: &str, o: &GraspableObject) -> Result<(), ScenarioError> {
        self.id(&format!("{field}.id"), &o.id)?;
        match o.shape {
            ObjectShape::Box { size_m } => {
                self.positive_all(&format!("{field}.shape.size_m"), &size_m)?
            }
            ObjectShape::Cylinder { radius_m, height_m } => {
                self.positive(&format!("{field}.shape.radius_m"), radius_m)?;
                self.positive(&format!("{field}.shape.height_m"), height_m)?;
            }
        }
        self.positive(&format!("{field}.mass_kg"), o.mass_kg)?;
        self.non_negative(&format!("{field}.friction"), o.friction)?;
        if let Texture::File { path } = &o.texture {
            if path.trim().is_empty() {
                return Err(self.err(
                    format!("{field}.texture.file"),
                    format!("must not be empty, got {path:?}"),
                ));
            }
        }
        self.finite_all(&format!("{field}.position_m"), &o.position_m)?;
        self.finite(&format!("{field}.yaw_rad"), o.yaw_rad)
    }
}

/// Checks a parsed scenario; the first problem found is returned, naming `file`.
pub(super) fn validate(s: &Scenario, file: &Path) -> Result<(), ScenarioError> {
    let c = Check { file };
    c.id("name", &s.name)?;
    c.non_negative("floor.friction", s.floor.friction)?;
    c.positive_all("floor.size_m", &s.floor.size_m)?;
    for (i, b) in s.walls.iter().enumerate() {
        c.static_box(&format!("walls[{i}]"), b)?;
    }
    for (i, b) in s.obstacles.iter().enumerate() {
        c.static_box(&format!("obstacles[{i}]"), b)?;
    }
    for (i, f) in s.furniture.iter().enumerate() {
        c.furniture(&format!("furniture[{i}]"), f)?;
    }
    for (i, o) in s.objects.iter().enumerate() {
        c.object(&format!("objects[{i}]"), o)?;
    }
    c.finite("start.x_m", s.start.x_m)?;
    c.finite("start.y_m", s.start.y_m)?;
    c.finite("start.yaw_rad", s.start.yaw_rad)?;
    for (i, l) in s.lights.iter().enumerate() {
        c.finite_all(&format!("lights[{i}].position_m"), &l.position_m)?;
        c.non_negative(&format!("lights[{i}].intensity"), l.intensity)?;
        c.color(&format!("lights[{i}].color"), &l.color)?;
    }
    c.non_negative("noise.ir_sigma_v", s.noise.ir_sigma_v)?;
    c.non_negative("noise.camera_sigma", s.noise.camera_sigma)?;
    camera_effects(&c, &s.camera)?;
    c.finite_all("delivery.position_m", &s.delivery.position_m)?;
    let r = &s.randomize;
    c.non_negative("randomize.start_xy_m", r.start_xy_m)?;
    c.non_negative("randomize.start_yaw_rad", r.start_yaw_rad)?;
    c.non_negative("randomize.object_xy_m", r.object_xy_m)?;
    c.non_negative("randomize.object_yaw_rad", r.object_yaw_rad)?;
    c.non_negative("randomize.light_intensity", r.light_intensity)?;
    c.non_negative("randomize.ir_sigma_v", r.ir_sigma_v)?;
    for (i, f) in s.faults.inject.iter().enumerate() {
        fault(&c, &format!("faults.inject[{i}]"), f)?;
    }
    unique_ids(&c, s)?;
    goal_exists(&c, s)?;
    start_clear(&c, s)?;
    objects_rest(&c, s)
}

/// Exposure within ±[`MAX_EXPOSURE_EV`], shutter within 0..=[`MAX_MOTION_BLUR_S`], sample
/// count within [`MOTION_BLUR_SAMPLES_RANGE`].
fn camera_effects(c: &Check, e: &CameraEffects) -> Result<(), ScenarioError> {
    c.finite("camera.exposure_ev", e.exposure_ev)?;
    if e.exposure_ev.abs() > MAX_EXPOSURE_EV {
        return Err(c.err(
            "camera.exposure_ev",
            format!(
                "must be within -{MAX_EXPOSURE_EV}..={MAX_EXPOSURE_EV} stops, got {}",
                e.exposure_ev
            ),
        ));
    }
    c.non_negative("camera.motion_blur_s", e.motion_blur_s)?;
    if e.motion_blur_s > MAX_MOTION_BLUR_S {
        return Err(c.err(
            "camera.motion_blur_s",
            format!(
                "must be at most {MAX_MOTION_BLUR_S} s (one control period), got {}",
                e.motion_blur_s
            ),
        ));
    }
    if !MOTION_BLUR_SAMPLES_RANGE.contains(&e.motion_blur_samples) {
        return Err(c.err(
            "camera.motion_blur_samples",
            format!(
                "must be within {}..={}, got {}",
                MOTION_BLUR_SAMPLES_RANGE.start(),
                MOTION_BLUR_SAMPLES_RANGE.end(),
                e.motion_blur_samples
            ),
        ));
    }
    Ok(())
}

/// No id appears twice across walls, obstacles, furniture and objects.
fn unique_ids(c: &Check, s: &Scenario) -> Result<(), ScenarioError> {
    let ids = s
        .walls
        .iter()
        .enumerate()
        .map(|(i, b)| (format!("walls[{i}].id"), &b.id))
        .chain(
            s.obstacles
                .iter()
                .enumerate()
                .map(|(i, b)| (format!("obstacles[{i}].id"), &b.id)),
        )
        .chain(
            s.furniture
                .iter()
                .enumerate()
                .map(|(i, f)| (format!("furniture[{i}].id"), &f.id)),
        )
        .chain(
            s.objects
                .iter()
                .enumerate()
                .map(|(i, o)| (format!("objects[{i}].id"), &o.id)),
        );
    let mut seen: HashMap<&str, String> = HashMap::new();
    for (field, id) in ids {
        if let Some(first) = seen.get(id.as_str()) {
            return Err(c.err(field, format!("duplicate id {id:?} (also {first})")));
        }
        seen.insert(id, field);
    }
    Ok(())
}

/// `goal_object` names an object.
fn goal_exists(c: &Check, s: &Scenario) -> Result<(), ScenarioError> {
    if s.objects.iter().any(|o| o.id == s.goal_object) {
        return Ok(());
    }
    let ids: Vec<&str> = s.objects.iter().map(|o| o.id.as_str()).collect();
    Err(c.err(
        "goal_object",
        format!(
            "no object with id {:?} (ids: {})",
            s.goal_object,
            ids.join(", ")
        ),
    ))
}

/// The chair's footprint at the start pose overlaps no static box and no object.
fn start_clear(c: &Check, s: &Scenario) -> Result<(), ScenarioError> {
    let chair = Rect::chair(&s.start);
    let at = format!(
        "chair footprint at x {} m, y {} m, yaw {} rad",
        s.start.x_m, s.start.y_m, s.start.yaw_rad
    );
    for b in s.static_boxes() {
        if chair.overlaps(&b.footprint()) {
            return Err(c.err("start", format!("{at} overlaps static box {:?}", b.id)));
        }
    }
    for o in &s.objects {
        if chair.overlaps(&Rect::object(o)) {
            return Err(c.err("start", format!("{at} overlaps object {:?}", o.id)));
        }
    }
    Ok(())
}

/// Every object's base is on the floor or on the top of a static box under its base centre.
fn objects_rest(c: &Check, s: &Scenario) -> Result<(), ScenarioError> {
    let boxes = s.static_boxes();
    for (i, o) in s.objects.iter().enumerate() {
        let [x, y, z] = o.position_m;
        if z.abs() <= REST_TOLERANCE_M {
            continue;
        }
        let under: Vec<_> = boxes
            .iter()
            .filter(|b| b.footprint().contains(Vector2::new(x, y)))
            .collect();
        if under
            .iter()
            .any(|b| (b.top_z_m() - z).abs() <= REST_TOLERANCE_M)
        {
            continue;
        }
        let tops: Vec<String> = under
            .iter()
            .map(|b| format!("{} top at {:.3} m", b.id, b.top_z_m()))
            .collect();
        let tops = if tops.is_empty() {
            "nothing under it but the floor".to_string()
        } else {
            format!("under it: {}", tops.join(", "))
        };
        return Err(c.err(
            format!("objects[{i}].position_m[2]"),
            format!(
                "object {:?} does not rest on the floor or a static box (within {} m), got z {z} m; {tops}",
                o.id, REST_TOLERANCE_M
            ),
        ));
    }
    Ok(())
}

/// One scheduled fault: a known phase, a delay >= 0, a duration > 0 (may be infinite), and
/// its kind's parameters in range. IR sensor names are checked against the robot model when
/// the faults are injected (`FaultySim::new`).
fn fault(c: &Check<'_>, field: &str, f: &ScheduledFault) -> Result<(), ScenarioError> {
    if !FAULT_PHASES.contains(&f.phase.as_str()) {
        return Err(c.err(
            format!("{field}.phase"),
            format!(
                "must be one of {}, got {:?}",
                FAULT_PHASES.join(", "),
                f.phase
            ),
        ));
    }
    c.non_negative(&format!("{field}.after_s"), f.after_s)?;
    if f.duration_s.is_nan() || f.duration_s <= 0.0 {
        return Err(c.err(
            format!("{field}.duration_s"),
            format!(
                "must be positive (inf for the rest of the trial), got {}",
                f.duration_s
            ),
        ));
    }
    let within = |name: &str, v: f64, lo: f64, hi: f64| {
        let f = format!("{field}.fault.{name}");
        c.finite(&f, v)?;
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(c.err(f, format!("must be within {lo}..{hi}, got {v}")))
        }
    };
    match &f.fault {
        Fault::IrStuck { .. } | Fault::IrDropout { .. } => Ok(()),
        Fault::CameraFrozen | Fault::CameraBlack => Ok(()),
        Fault::EncoderGlitch { joint, offset_rad } => {
            if !crate::model::ARM_JOINTS.contains(&joint.as_str()) {
                return Err(c.err(
                    format!("{field}.fault.joint"),
                    format!("must name an arm joint (arm_joint_1 .. arm_joint_7), got {joint:?}"),
                ));
            }
            c.finite(&format!("{field}.fault.offset_rad"), *offset_rad)?;
            if *offset_rad == 0.0 {
                return Err(c.err(format!("{field}.fault.offset_rad"), "must not be 0, got 0"));
            }
            Ok(())
        }
        Fault::WheelSlip {
            center_m,
            radius_m,
            traction,
        } => {
            c.finite_all(&format!("{field}.fault.center_m"), center_m)?;
            c.positive(&format!("{field}.fault.radius_m"), *radius_m)?;
            within("traction", *traction, 0.0, 1.0)
        }
        Fault::LatencySpike { spike_s, every_s } => {
            c.positive(&format!("{field}.fault.spike_s"), *spike_s)?;
            c.finite(&format!("{field}.fault.every_s"), *every_s)?;
            if *every_s <= *spike_s {
                return Err(c.err(
                    format!("{field}.fault.every_s"),
                    format!("must be longer than spike_s ({spike_s}), got {every_s}"),
                ));
            }
            Ok(())
        }
        Fault::PaddleWeak { effort_fraction } => {
            within("effort_fraction", *effort_fraction, 0.0, 1.0)
        }
    }
}

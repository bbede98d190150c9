//! `wmra check`: validate the robot description and print what it holds.

use std::path::PathBuf;

use super::CliError;
use crate::model::{data, JointKind, RobotModel};

/// Prints where the URDF and sensors.toml of `paths` were read from, then the joint table and
/// the sensors of the validated model they gave.
pub fn run(model: &RobotModel, paths: &(PathBuf, PathBuf)) -> Result<(), CliError> {
    println!(
        "{}: robot `{}` is valid: {} links, {} joints",
        model.urdf_path.display(),
        model.urdf.name,
        model.urdf.links.len(),
        model.joints.len()
    );
    for (what, path) in [("urdf", &paths.0), ("sensors", &paths.1)] {
        match data::locate(path) {
            Some(origin) => println!("{what} read from: {origin}"),
            None => println!("{what} read from: {}", path.display()),
        }
    }
    println!(
        "chair: track L1 {:.3} m, arm base (L2, L3, L4) ({:.3}, {:.3}, {:.3}) m, wheel radius L5 {:.3} m",
        model.chair.track_m,
        model.chair.arm_base_m.x,
        model.chair.arm_base_m.y,
        model.chair.arm_base_m.z,
        model.chair.wheel_radius_m
    );
    println!();
    println!(
        "{:<30} {:<11} {:>12} {:>12} {:>10} {:>9}",
        "joint", "type", "lower", "upper", "velocity", "effort"
    );
    for j in model.joints.iter().filter(|j| j.kind != JointKind::Fixed) {
        let (unit, vunit, scale) = match j.kind {
            JointKind::Prismatic => ("m", "m/s", 1.0),
            _ => ("deg", "rad/s", 1.0f64.to_degrees()),
        };
        let fmt = |v: f64| {
            if v.is_finite() {
                format!("{:.3} {unit}", v * scale)
            } else {
                "-".to_string()
            }
        };
        let vel = if j.limits.velocity.is_finite() {
            format!("{:.4} {vunit}", j.limits.velocity)
        } else {
            "-".to_string()
        };
        let effort = if j.limits.effort.is_finite() {
            format!("{:.1}", j.limits.effort)
        } else {
            "-".to_string()
        };
        println!(
            "{:<30} {:<11} {:>12} {:>12} {:>10} {:>9}",
            j.name,
            j.kind.as_str(),
            fmt(j.limits.lower),
            fmt(j.limits.upper),
            vel,
            effort
        );
    }
    println!();
    println!(
        "{:<22} {:<12} {:<14} details",
        "sensor", "kind", "mounted on"
    );
    for c in &model.sensors.cameras {
        let i = &c.intrinsics;
        println!(
            "{:<22} {:<12} {:<14} {}x{} px, fx {} fy {} cx {} cy {}, {} Hz",
            c.link,
            "camera",
            mount_body(model, &c.link),
            i.width_px,
            i.height_px,
            i.fx_px,
            i.fy_px,
            i.cx_px,
            i.cy_px,
            i.rate_hz
        );
    }
    for s in &model.sensors.ir {
        println!(
            "{:<22} {:<12} {:<14} {}: {:.2}-{:.2} m, every {:.4} s, beam {:.1} deg, noise {:.3} V",
            s.link,
            "infrared",
            mount_body(model, &s.link),
            s.model_name,
            s.model.min_range_m,
            s.model.max_range_m,
            s.model.period_s,
            s.model.beam_full_angle_rad.to_degrees(),
            s.model.noise_sigma_v
        );
    }
    Ok(())
}

fn mount_body<'a>(model: &'a RobotModel, link: &str) -> &'a str {
    model.mount(link).map(|m| m.body.as_str()).unwrap_or("?")
}

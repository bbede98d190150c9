//! Sensor parameters from `urdf/sensors.toml`, keyed by the URDF link each sensor is mounted on.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::ModelError;

/// Pinhole intrinsics and frame rate of a camera (optical frame: z forward, x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraIntrinsics {
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Focal length along x (px).
    pub fx_px: f64,
    /// Focal length along y (px).
    pub fy_px: f64,
    /// Principal point x (px).
    pub cx_px: f64,
    /// Principal point y (px).
    pub cy_px: f64,
    /// Frame rate (Hz).
    pub rate_hz: f64,
}

/// Intrinsics scaled from the native resolution to a frame's.
pub fn scaled_intrinsics(
    native: &CameraIntrinsics,
    width_px: u32,
    height_px: u32,
) -> CameraIntrinsics {
    let sx = f64::from(width_px) / f64::from(native.width_px);
    let sy = f64::from(height_px) / f64::from(native.height_px);
    CameraIntrinsics {
        width_px,
        height_px,
        fx_px: native.fx_px * sx,
        fy_px: native.fy_px * sy,
        cx_px: native.cx_px * sx,
        cy_px: native.cy_px * sy,
        rate_hz: native.rate_hz,
    }
}

/// The physical model of one kind of infrared range sensor (e.g. Sharp GP2Y0A21YK).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IrModelSpec {
    /// Output curve: pairs of (distance m, output V), distances strictly increasing.
    pub curve_m_v: Vec<[f64; 2]>,
    /// Shortest distance the datasheet specifies (m); below it the curve folds back.
    pub min_range_m: f64,
    /// Longest distance the datasheet specifies (m).
    pub max_range_m: f64,
    /// Mean time between readings (s).
    pub period_s: f64,
    /// Spread of the time between readings (s).
    pub period_jitter_s: f64,
    /// Full cone angle of the beam (rad).
    pub beam_full_angle_rad: f64,
    /// Standard deviation of the output noise (V).
    pub noise_sigma_v: f64,
}

/// One infrared sensor mount in sensors.toml.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct IrMountFile {
    model: String,
}

/// The raw sensors.toml layout.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    #[serde(default)]
    cameras: BTreeMap<String, CameraIntrinsics>,
    #[serde(default)]
    ir_models: BTreeMap<String, IrModelSpec>,
    #[serde(default)]
    ir: BTreeMap<String, IrMountFile>,
}

/// A camera mounted on a URDF link (its optical frame).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// URDF link of the optical frame (z forward, x right, y down).
    pub link: String,
    /// Intrinsics at the native resolution.
    pub intrinsics: CameraIntrinsics,
}

/// An infrared range sensor mounted on a URDF link (beam along the link's +x).
#[derive(Debug, Clone, PartialEq)]
pub struct IrSensorSpec {
    /// URDF link of the sensor frame; the beam points along its +x axis.
    pub link: String,
    /// Name of the sensor model (a key of `[ir_models]`).
    pub model_name: String,
    /// The sensor model.
    pub model: IrModelSpec,
}

/// All sensors of the robot, validated against the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSet {
    /// Cameras, sorted by link name.
    pub cameras: Vec<CameraSpec>,
    /// Infrared sensors, sorted by link name.
    pub ir: Vec<IrSensorSpec>,
}

impl SensorSet {
    /// Parses and validates sensors.toml text; `links` are the URDF's link names.
    pub fn parse(file: &Path, text: &str, links: &[&str]) -> Result<SensorSet, ModelError> {
        let raw: SensorFile = toml::from_str(text).map_err(|e| ModelError::Parse {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        let known = |element: &str, link: &str| -> Result<(), ModelError> {
            if links.contains(&link) {
                Ok(())
            } else {
                Err(ModelError::invalid(
                    file,
                    element,
                    format!("unknown link `{link}`: the URDF has no such link"),
                ))
            }
        };
        let mut cameras = Vec::new();
        for (link, intr) in &raw.cameras {
            let element = format!("cameras.{link}");
            known(&element, link)?;
            validate_camera(file, &element, intr)?;
            cameras.push(CameraSpec {
                link: link.clone(),
                intrinsics: *intr,
            });
        }
        for (name, model) in &raw.ir_models {
            validate_ir_model(file, &format!("ir_models.{name}"), model)?;
        }
        let mut ir = Vec::new();
        for (link, mount) in &raw.ir {
            let element = format!("ir.{link}");
            known(&element, link)?;
            let model = raw.ir_models.get(&mount.model).ok_or_else(|| {
                ModelError::invalid(
                    file,
                    format!("{element}.model"),
                    format!(
                        "unknown IR model `{}`: no [ir_models.{}]",
                        mount.model, mount.model
                    ),
                )
            })?;
            ir.push(IrSensorSpec {
                link: link.clone(),
                model_name: mount.model.clone(),
                model: model.clone(),
            });
        }
        Ok(SensorSet { cameras, ir })
    }

    /// The camera mounted on `link`, if any.
    pub fn camera(&self, link: &str) -> Option<&CameraSpec> {
        self.cameras.iter().find(|c| c.link == link)
    }

    /// The infrared sensor mounted on `link`, if any.
    pub fn ir_sensor(&self, link: &str) -> Option<&IrSensorSpec> {
        self.ir.iter().find(|s| s.link == link)
    }
}

fn positive(file: &Path, element: &str, field: &str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::invalid(
            file,
            format!("{element}.{field}"),
            format!("must be a positive number, got {value}"),
        ))
    }
}

fn validate_camera(file: &Path, element: &str, c: &CameraIntrinsics) -> Result<(), ModelError> {
    positive(file, element, "width_px", f64::from(c.width_px))?;
    positive(file, element, "height_px", f64::from(c.height_px))?;
    positive(file, element, "fx_px", c.fx_px)?;
    positive(file, element, "fy_px", c.fy_px)?;
    positive(file, element, "rate_hz", c.rate_hz)?;
    for (field, v, max) in [
        ("cx_px", c.cx_px, f64::from(c.width_px)),
        ("cy_px", c.cy_px, f64::from(c.height_px)),
    ] {
        if !(v.is_finite() && (0.0..=max).contains(&v)) {
            return Err(ModelError::invalid(
                file,
                format!("{element}.{field}"),
                format!("must lie inside the image (0..{max}), got {v}"),
            ));
        }
    }
    Ok(())
}

fn validate_ir_model(file: &Path, element: &str, m: &IrModelSpec) -> Result<(), ModelError> {
    positive(file, element, "period_s", m.period_s)?;
    positive(file, element, "max_range_m", m.max_range_m)?;
    positive(file, element, "beam_full_angle_rad", m.beam_full_angle_rad)?;
    for (field, v) in [
        ("min_range_m", m.min_range_m),
        ("period_jitter_s", m.period_jitter_s),
        ("noise_sigma_v", m.noise_sigma_v),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ModelError::invalid(
                file,
                format!("{element}.{field}"),
                format!("must be a non-negative number, got {v}"),
            ));
        }
    }
    if m.min_range_m >= m.max_range_m {
        return Err(ModelError::invalid(
            file,
            format!("{element}.min_range_m"),
            format!(
                "min_range_m {} must be below max_range_m {}",
                m.min_range_m, m.max_range_m
            ),
        ));
    }
    if m.curve_m_v.len() < 2 {
        return Err(ModelError::invalid(
            file,
            format!("{element}.curve_m_v"),
            format!("needs at least 2 points, got {}", m.curve_m_v.len()),
        ));
    }
    for (i, pair) in m.curve_m_v.windows(2).enumerate() {
        let ([d0, _], [d1, v1]) = (pair[0], pair[1]);
        if d1.is_nan() || d1 <= d0 || !v1.is_finite() || v1 < 0.0 {
            return Err(ModelError::invalid(
                file,
                format!("{element}.curve_m_v[{}]", i + 1),
                format!(
                    "distances must increase and volts be >= 0: got [{d1}, {v1}] after distance {d0}"
                ),
            ));
        }
    }
    Ok(())
}

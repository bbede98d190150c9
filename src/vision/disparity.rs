//! Disparity zones of the end-effector stereo pair (thesis section 3.3, figure 3.3): a
//! disparity map from the Bumblebee2's left and right images, turned into depth and grouped
//! into zones like the thesis's infrared sensor zones, one distance per zone.
//!
//! The pair is rectified by construction (identical intrinsics, parallel optical axes, the
//! right camera `baseline_m` along the left's optical +x), so a point's disparity is
//! d = u_left - u_right > 0 px on the same row, and OpenCV's semi-global block matcher
//! (StereoSGBM) runs on the two grey images directly. The disparity map is in the left image's
//! pixels.
//!
//! Zone layout: the rows `rows` (fractions of the height from the top; by default the top 85 %,
//! leaving out the bottom rows where the gripper's paddle tips appear) are split into `zones`
//! vertical strips of equal width, zone 0 at the image's left (the scene's left) to zone
//! `zones - 1` at its right. A zone's distance is a low percentile of the depths of its valid
//! pixels (robust to the odd false match, yet the nearest surface in the zone, as an obstacle
//! sensor wants); a zone with too few valid pixels has no distance.

use nalgebra::{Isometry3, Point3};
use opencv::calib3d::{StereoMatcherTrait, StereoSGBM, StereoSGBM_MODE_SGBM};
use opencv::core::{self, Mat, MatExprTraitConst, MatTraitConst, MatTraitConstManual, Scalar};
use opencv::imgproc;

use super::image::frame_to_mat;
use super::VisionError;
use crate::backend::{CameraFrame, StereoFrame};

/// Fixed-point scale of StereoSGBM's 16-bit disparities (1/16 px).
const SGBM_SCALE: f64 = 16.0;

/// The stereo pair's geometry at the resolution of its images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    /// Focal length of both (rectified) cameras at the images' resolution (px).
    pub focal_px: f64,
    /// Distance between the optical centres along the left camera's optical +x (m).
    pub baseline_m: f64,
}

/// How the disparity map is computed and grouped into zones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneConfig {
    /// Number of vertical strips (>= 1, at most the image width); default 8.
    pub zones: usize,
    /// Disparity search range (px, a positive multiple of 16): the nearest measurable depth is
    /// focal_px * baseline_m / (num_disparities - 1); default 64 (0.49 m for the Bumblebee2 at
    /// 324x244).
    pub num_disparities: u32,
    /// Matching block side (px, odd, 1..=11); default 5.
    pub block_size: u32,
    /// Rows used, as fractions of the height from the top `[start, end)`, 0 <= start < end
    /// <= 1; default [0, 0.85].
    pub rows: [f64; 2],
    /// Percentile of a zone's depths reported as its distance (0..=1); default 0.1.
    pub depth_percentile: f64,
    /// Texture validation (as Point Grey's stereo library does): a disparity counts only where
    /// the left image's mean |dI/du| over the matching block is at least this (grey levels per
    /// px, >= 0). Block matching fills flat regions with the disparity of their edges; default 1.
    pub min_texture: f64,
    /// Smallest fraction of a zone's pixels with a valid disparity for it to report a
    /// distance (0..=1); default 0.05.
    pub min_valid_fraction: f64,
}

impl Default for ZoneConfig {
    fn default() -> Self {
        ZoneConfig {
            zones: 8,
            num_disparities: 64,
            block_size: 5,
            rows: [0.0, 0.85],
            depth_percentile: 0.1,
            min_texture: 1.0,
            min_valid_fraction: 0.05,
        }
    }
}

/// A disparity map in the left image's pixels, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    /// Width (px).
    pub width_px: u32,
    /// Height (px).
    pub height_px: u32,
    /// Disparity u_left - u_right per pixel (px, > 0), `None` where no match was found.
    pub disparity_px: Vec<Option<f32>>,
}

fn bad(message: String) -> VisionError {
    VisionError::BadStereoInput(message)
}

impl ZoneConfig {
    /// Checks every field, naming the one at fault and its value.
    pub fn validate(&self, width_px: u32) -> Result<(), VisionError> {
        if self.zones == 0 || self.zones > width_px as usize {
            return Err(bad(format!(
                "zones must be within 1..={width_px} (the image width), got {}",
                self.zones
            )));
        }
        if self.num_disparities == 0 || self.num_disparities % 16 != 0 {
            return Err(bad(format!(
                "num_disparities must be a positive multiple of 16, got {}",
                self.num_disparities
            )));
        }
        if self.block_size % 2 == 0 || !(1..=11).contains(&self.block_size) {
            return Err(bad(format!(
                "block_size must be odd and within 1..=11, got {}",
                self.block_size
            )));
        }
        let [start, end] = self.rows;
        if !(start.is_finite() && end.is_finite() && 0.0 <= start && start < end && end <= 1.0) {
            return Err(bad(format!(
                "rows must satisfy 0 <= start < end <= 1, got [{start}, {end}]"
            )));
        }
        if !(self.min_texture.is_finite() && self.min_texture >= 0.0) {
            return Err(bad(format!(
                "min_texture must be a non-negative number, got {}",
                self.min_texture
            )));
        }
        for (field, v) in [
            ("depth_percentile", self.depth_percentile),
            ("min_valid_fraction", self.min_valid_fraction),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(bad(format!("{field} must be within 0..=1, got {v}")));
            }
        }
        Ok(())
    }
}

impl StereoRig {
    fn validate(&self) -> Result<(), VisionError> {
        for (field, v) in [("focal_px", self.focal_px), ("baseline_m", self.baseline_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("{field} must be a positive number, got {v}")));
            }
        }
        Ok(())
    }
}

/// Depth along the optical axis of a point seen with disparity `disparity_px` by a rectified
/// pair (thesis section 3.3): Z = f B / d (m); `None` for a disparity that is not positive.
pub fn depth_from_disparity(focal_px: f64, baseline_m: f64, disparity_px: f64) -> Option<f64> {
    (disparity_px > 0.0 && disparity_px.is_finite()).then(|| focal_px * baseline_m / disparity_px)
}

/// The grey image of a frame as an 8-bit `Mat`, padded on the left by `pad` black columns.
fn padded_gray(frame: &CameraFrame, pad: i32) -> Result<Mat, VisionError> {
    let rgb = frame_to_mat(frame)?;
    let mut gray = Mat::default();
    imgproc::cvt_color(&rgb, &mut gray, imgproc::COLOR_RGB2GRAY, 0)?;
    let mut padded = Mat::default();
    core::copy_make_border(
        &gray,
        &mut padded,
        0,
        0,
        pad,
        0,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(padded)
}

/// Mean |dI/du| (grey levels per px) over a `block` x `block` window around every pixel.
fn texture(gray: &Mat, block: i32) -> Result<Mat, VisionError> {
    let mut gx = Mat::default();
    // The 3x3 Sobel kernel weighs a unit slope 8: scale 1/8 gives grey levels per px.
    imgproc::sobel(
        gray,
        &mut gx,
        core::CV_32F,
        1,
        0,
        3,
        0.125,
        0.0,
        core::BORDER_REPLICATE,
    )?;
    let magnitude = core::abs(&gx)?.to_mat()?;
    let mut mean = Mat::default();
    imgproc::box_filter(
        &magnitude,
        &mut mean,
        core::CV_32F,
        core::Size::new(block, block),
        core::Point::new(-1, -1),
        true,
        core::BORDER_REPLICATE,
    )?;
    Ok(mean)
}

/// The disparity map of a rectified pair by StereoSGBM (P1 = 8 b^2, P2 = 32 b^2 for block side
/// b, uniqueness 10 %, left-right check 1 px, speckle filter 100 px / 2 px), then texture
/// validation (`min_texture`). Both images are padded on the left by `num_disparities` black
/// columns first, so the left image's every column has the full search range; a match that
/// falls into the padding (outside the right image) is dropped.
pub fn disparity_map(
    left: &CameraFrame,
    right: &CameraFrame,
    config: &ZoneConfig,
) -> Result<DisparityMap, VisionError> {
    if (left.width_px, left.height_px) != (right.width_px, right.height_px) {
        return Err(bad(format!(
            "left image {}x{} px and right image {}x{} px differ in size",
            left.width_px, left.height_px, right.width_px, right.height_px
        )));
    }
    config.validate(left.width_px)?;
    let pad = i32::try_from(config.num_disparities).map_err(|_| {
        bad(format!(
            "num_disparities {} too large",
            config.num_disparities
        ))
    })?;
    let block = config.block_size as i32;
    let (l, r) = (padded_gray(left, pad)?, padded_gray(right, pad)?);
    let mut sgbm = StereoSGBM::create(
        0,
        pad,
        block,
        8 * block * block,
        32 * block * block,
        1,
        63,
        10,
        100,
        2,
        StereoSGBM_MODE_SGBM,
    )?;
    let mut fixed = Mat::default();
    sgbm.compute(&l, &r, &mut fixed)?;
    let textured = texture(&l, block)?;
    if fixed.typ() != core::CV_16SC1 {
        return Err(VisionError::OpenCv {
            code: core::StsUnsupportedFormat,
            message: format!(
                "StereoSGBM returned Mat type {}, expected CV_16SC1",
                fixed.typ()
            ),
        });
    }
    let (w, h) = (left.width_px as usize, left.height_px as usize);
    let mut disparity_px = Vec::with_capacity(w * h);
    let pad = pad as usize;
    for row in 0..h {
        let values = &fixed.at_row::<i16>(row as i32)?[pad..];
        let texture = &textured.at_row::<f32>(row as i32)?[pad..];
        disparity_px.extend(
            values
                .iter()
                .zip(texture)
                .enumerate()
                .map(|(col, (&v, &t))| {
                    let d = f64::from(v) / SGBM_SCALE;
                    // Pixel centres are at col + 0.5; the match lies at col + 0.5 - d in the right image.
                    let inside = col as f64 + 0.5 - d >= 0.0;
                    (d > 0.0 && inside && f64::from(t) >= config.min_texture).then_some(d as f32)
                }),
        );
    }
    Ok(DisparityMap {
        width_px: left.width_px,
        height_px: left.height_px,
        disparity_px,
    })
}

/// One zone's valid pixels as `(u, v, Z)`: column, row (px) and depth Z = f B / d (m); and
/// the zone's pixel count.
struct ZoneDepths {
    depths: Vec<(usize, usize, f64)>,
    total: usize,
}

/// The valid pixels of each zone of `map` (layout in the module documentation).
fn zone_depths(
    map: &DisparityMap,
    rig: &StereoRig,
    config: &ZoneConfig,
) -> Result<Vec<ZoneDepths>, VisionError> {
    config.validate(map.width_px)?;
    rig.validate()?;
    let (w, h) = (map.width_px as usize, map.height_px as usize);
    if map.disparity_px.len() != w * h {
        return Err(bad(format!(
            "disparity map of {} values does not fit {w}x{h} px",
            map.disparity_px.len()
        )));
    }
    let row_start = (config.rows[0] * h as f64).floor() as usize;
    let row_end = ((config.rows[1] * h as f64).ceil() as usize).clamp(row_start, h);
    let zones = config.zones;
    Ok((0..zones)
        .map(|z| {
            let (c0, c1) = (z * w / zones, (z + 1) * w / zones);
            let depths = (row_start..row_end)
                .flat_map(|r| (c0..c1).map(move |c| (c, r)))
                .filter_map(|(c, r)| {
                    let d = map.disparity_px[r * w + c]?;
                    let depth = depth_from_disparity(rig.focal_px, rig.baseline_m, f64::from(d))?;
                    Some((c, r, depth))
                })
                .collect();
            ZoneDepths {
                depths,
                total: (row_end - row_start) * (c1 - c0),
            }
        })
        .collect())
}

/// The entry at `percentile` (0..=1) of `items` ordered by `key`, `None` unless they are at
/// least `min_fraction` of `total`.
fn percentile_of<T: Copy>(
    mut items: Vec<T>,
    total: usize,
    min_fraction: f64,
    percentile: f64,
    key: impl Fn(&T) -> f64,
) -> Option<T> {
    let enough =
        total > 0 && !items.is_empty() && items.len() as f64 >= min_fraction * total as f64;
    if !enough {
        return None;
    }
    items.sort_by(|a, b| key(a).total_cmp(&key(b)));
    let k = ((items.len() - 1) as f64 * percentile).round() as usize;
    items.get(k).copied()
}

/// The distance (m) per zone of a disparity map (layout in the module documentation): the
/// `depth_percentile` of the zone's depths Z = f B / d, `None` where under
/// `min_valid_fraction` of its pixels have a disparity.
pub fn zone_distances(
    map: &DisparityMap,
    rig: &StereoRig,
    config: &ZoneConfig,
) -> Result<Vec<Option<f64>>, VisionError> {
    Ok(zone_depths(map, rig, config)?
        .into_iter()
        .map(|ZoneDepths { depths, total }| {
            let depths = depths.into_iter().map(|(_, _, z)| z).collect();
            percentile_of(
                depths,
                total,
                config.min_valid_fraction,
                config.depth_percentile,
                |z| *z,
            )
        })
        .collect())
}

/// The nearest surface per zone among the points `keep` accepts: each valid pixel (u, v) with
/// depth Z becomes the left optical frame's point X = (u - cx) Z / f, Y = (v - cy) Z / f, Z,
/// mapped into a frame of the caller's by `left_in_frame`; of the points `keep` accepts there,
/// the one at the zone's `depth_percentile` of depth, `None` where they are under
/// `min_valid_fraction` of the zone's pixels. `principal_px` is (cx, cy) at the map's
/// resolution. Used to keep only what stands at the chair's height (thesis section 3.3: the
/// disparity zones as obstacle sensors).
pub fn zone_points(
    map: &DisparityMap,
    rig: &StereoRig,
    principal_px: [f64; 2],
    left_in_frame: &Isometry3<f64>,
    keep: &dyn Fn(&Point3<f64>) -> bool,
    config: &ZoneConfig,
) -> Result<Vec<Option<Point3<f64>>>, VisionError> {
    let [cx, cy] = principal_px;
    if !(cx.is_finite() && cy.is_finite()) {
        return Err(bad(format!(
            "principal point must be finite, got {principal_px:?}"
        )));
    }
    Ok(zone_depths(map, rig, config)?
        .into_iter()
        .map(|ZoneDepths { depths, total }| {
            let kept = depths
                .into_iter()
                .filter_map(|(u, v, z)| {
                    let optical = Point3::new(
                        (u as f64 - cx) * z / rig.focal_px,
                        (v as f64 - cy) * z / rig.focal_px,
                        z,
                    );
                    let p = left_in_frame * optical;
                    keep(&p).then_some((z, p))
                })
                .collect();
            percentile_of(
                kept,
                total,
                config.min_valid_fraction,
                config.depth_percentile,
                |(z, _)| *z,
            )
            .map(|(_, p)| p)
        })
        .collect())
}

/// The distance (m) per zone seen by a stereo pair: [`disparity_map`] then [`zone_distances`].
pub fn stereo_zone_distances(
    pair: &StereoFrame,
    rig: &StereoRig,
    config: &ZoneConfig,
) -> Result<Vec<Option<f64>>, VisionError> {
    rig.validate()?;
    let map = disparity_map(&pair.left, &pair.right, config)?;
    zone_distances(&map, rig, config)
}

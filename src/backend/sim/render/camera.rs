//! The pinhole projection: intrinsics in pixels to a wgpu clip-space matrix.
//!
//! wgpu's framebuffer has pixel centres at half-integers, y down from the top row, and
//! normalized device coordinates x right, y up, depth 0..1. With the optical frame (z forward,
//! x right, y down) the matrix below maps (x, y, z) to u = fx x / z + cx, v = fy y / z + cy in
//! framebuffer pixels: exactly the pinhole model with pixel (c, r) centred at (c + 0.5, r + 0.5).

use nalgebra::Isometry3;

use super::{CameraView, RenderError};

/// Near clipping plane: closer surfaces are not drawn (m, optical z).
pub const NEAR_M: f64 = 0.02;
/// Far clipping plane: farther surfaces are not drawn (m, optical z).
pub const FAR_M: f64 = 50.0;

/// Intrinsics scaled to the rendered size (all in pixels of the rendered image).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PixelIntrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// Checks a view and scales its intrinsics to its render size; `max_side_px` is the device's
/// largest texture side.
pub(super) fn pixel_intrinsics(
    view: &CameraView,
    max_side_px: u32,
) -> Result<PixelIntrinsics, RenderError> {
    let (w, h) = (view.width_px, view.height_px);
    if w == 0 || h == 0 || w > max_side_px || h > max_side_px {
        return Err(RenderError::InvalidView(format!(
            "render size {w}x{h} px: each side must be 1..={max_side_px} px"
        )));
    }
    let k = &view.intrinsics;
    if k.width_px == 0 || k.height_px == 0 {
        return Err(RenderError::InvalidView(format!(
            "intrinsics size {}x{} px must be non-zero",
            k.width_px, k.height_px
        )));
    }
    let ok = [k.fx_px, k.fy_px, k.cx_px, k.cy_px]
        .iter()
        .all(|v| v.is_finite())
        && k.fx_px > 0.0
        && k.fy_px > 0.0;
    if !ok {
        return Err(RenderError::InvalidView(format!(
            "intrinsics fx {} fy {} cx {} cy {} px: need finite values, fx and fy > 0",
            k.fx_px, k.fy_px, k.cx_px, k.cy_px
        )));
    }
    if !finite_pose(&view.pose_in_world) {
        return Err(RenderError::InvalidView(format!(
            "camera pose is not finite: {}",
            view.pose_in_world
        )));
    }
    let sx = f64::from(w) / f64::from(k.width_px);
    let sy = f64::from(h) / f64::from(k.height_px);
    Ok(PixelIntrinsics {
        fx: k.fx_px * sx,
        fy: k.fy_px * sy,
        cx: k.cx_px * sx,
        cy: k.cy_px * sy,
    })
}

/// The clip-space matrix (column-major) for an image `w` x `h` px with intrinsics `k`.
pub(super) fn projection(k: &PixelIntrinsics, w: u32, h: u32) -> [f32; 16] {
    let (w, h) = (f64::from(w), f64::from(h));
    let (n, f) = (NEAR_M, FAR_M);
    // Rows of the matrix; clip w = z.
    let rows = [
        [2.0 * k.fx / w, 0.0, 2.0 * k.cx / w - 1.0, 0.0],
        [0.0, -2.0 * k.fy / h, 1.0 - 2.0 * k.cy / h, 0.0],
        [0.0, 0.0, f / (f - n), -f * n / (f - n)],
        [0.0, 0.0, 1.0, 0.0],
    ];
    column_major(&rows)
}

/// A rigid transform as a column-major 4x4 f32 matrix.
pub(super) fn isometry_matrix(t: &Isometry3<f64>) -> [f32; 16] {
    let m = t.to_homogeneous();
    let rows: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
    column_major(&rows)
}

/// Whether every component of a pose is finite.
pub(super) fn finite_pose(t: &Isometry3<f64>) -> bool {
    t.translation.vector.iter().all(|v| v.is_finite())
        && t.rotation.coords.iter().all(|v| v.is_finite())
}

fn column_major(rows: &[[f64; 4]; 4]) -> [f32; 16] {
    std::array::from_fn(|i| rows[i % 4][i / 4] as f32)
}

//! The pinhole projection: intrinsics in pixels to a wgpu clip-space matrix.
//!
//! wgpu's framebuffer has pixel centres at half-integers, y down from the top row, and
//! normalized device coordinates x right, y up, depth 0..1. With the optical frame (z forward,
//! x right, y down) the matrix below maps (x, y, z) to u = fx x / z + cx, v = fy y / z + cy in
//! framebuffer pixels: exactly the pinhole model with pixel (c, r) centred at (c + 0.5, r + 0.5).

use nalgebra::{Isometry3, Point3};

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

/// Whether a mesh with bounds `lo`, `hi` (mesh frame, m), posed by `model_view` (mesh frame ->
/// optical frame), lies wholly outside the view of a `w` x `h` px image with intrinsics `k`:
/// all 8 corners of its bounds beyond one side of the view pyramid (the near and far planes, or
/// the planes through the camera centre and an image edge). Conservative: a mesh it keeps may
/// still be out of view, one it culls is not in it.
pub(super) fn outside_view(
    model_view: &Isometry3<f64>,
    (lo, hi): ([f32; 3], [f32; 3]),
    k: &PixelIntrinsics,
    w: u32,
    h: u32,
) -> bool {
    let (w, h) = (f64::from(w), f64::from(h));
    let corners: [Point3<f64>; 8] = std::array::from_fn(|i| {
        let pick = |axis: usize| {
            f64::from(if i >> axis & 1 == 0 {
                lo[axis]
            } else {
                hi[axis]
            })
        };
        model_view * Point3::new(pick(0), pick(1), pick(2))
    });
    // The six sides at a point: each negative outside it.
    let sides = |p: &Point3<f64>| {
        [
            p.z - NEAR_M,
            FAR_M - p.z,
            k.fx * p.x + k.cx * p.z,
            -(k.fx * p.x + (k.cx - w) * p.z),
            k.fy * p.y + k.cy * p.z,
            -(k.fy * p.y + (k.cy - h) * p.z),
        ]
    };
    let at_corners = corners.map(|c| sides(&c));
    (0..6).any(|side| at_corners.iter().all(|c| c[side] < 0.0))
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

#[cfg(test)]
mod tests {
    use nalgebra::Isometry3;

    use super::{outside_view, PixelIntrinsics};

    /// 320 x 240 px, 60 deg across.
    const K: PixelIntrinsics = PixelIntrinsics {
        fx: 277.0,
        fy: 277.0,
        cx: 160.0,
        cy: 120.0,
    };
    const CUBE: ([f32; 3], [f32; 3]) = ([-0.1; 3], [0.1; 3]);

    fn at(x: f64, y: f64, z: f64) -> bool {
        outside_view(&Isometry3::translation(x, y, z), CUBE, &K, 320, 240)
    }

    #[test]
    fn meshes_in_or_across_the_view_are_kept() {
        assert!(!at(0.0, 0.0, 2.0), "straight ahead");
        assert!(
            !at(1.2, 0.0, 2.0),
            "across the right edge (its nearest left edge at u = 305 px)"
        );
        assert!(!at(0.0, 0.0, 0.0), "around the camera");
        assert!(!at(0.0, 0.0, -0.05), "reaching past the near plane");
    }

    #[test]
    fn meshes_wholly_beside_behind_or_beyond_the_view_are_culled() {
        assert!(at(0.0, 0.0, -1.0), "behind");
        assert!(at(-2.0, 0.0, 2.0), "left");
        assert!(at(2.0, 0.0, 2.0), "right");
        assert!(at(0.0, -2.0, 2.0), "above");
        assert!(at(0.0, 2.0, 2.0), "below");
        assert!(at(0.0, 0.0, 60.0), "beyond the far plane");
    }
}

//! What a render is asked for and what it gives back: the camera's view and the rendered
//! frame (their own module, so that the renderer's parts share them without importing each
//! other).

use nalgebra::Isometry3;

use crate::model::CameraIntrinsics;

/// Where the camera is and how it images: the pose of its optical frame and its intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Pose of the optical frame (z forward, x right, y down) in the world frame (m, rad).
    pub pose_in_world: Isometry3<f64>,
    /// Pinhole intrinsics at their native size (`intrinsics.width_px` x `intrinsics.height_px`).
    pub intrinsics: CameraIntrinsics,
    /// Width of the rendered image (px); fx and cx are scaled by `width_px / intrinsics.width_px`.
    pub width_px: u32,
    /// Height of the rendered image (px); fy and cy are scaled by `height_px / intrinsics.height_px`.
    pub height_px: u32,
}

/// One rendered camera image: colour and optical-frame depth, both row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedFrame {
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Colour, 3 bytes (sRGB-encoded R, G, B) per pixel, `width_px * height_px * 3` bytes.
    pub rgb: Vec<u8>,
    /// Depth per pixel: z of the surface in the optical frame (m); `f32::INFINITY` where nothing
    /// was drawn. Empty from [`Renderer::render_colour`](super::Renderer::render_colour).
    pub depth_m: Vec<f32>,
}

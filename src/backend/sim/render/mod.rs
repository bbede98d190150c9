//! The simulated eye-in-hand camera: a headless wgpu renderer producing colour and depth images.
//!
//! [`Renderer`] owns the GPU (a real one where there is one, else Mesa's lavapipe or llvmpipe);
//! [`RenderScene`] holds the meshes and textures of a scenario plus the robot's URDF visuals;
//! [`Renderer::render`] draws them from a [`CameraView`] and reads back a [`RenderedFrame`];
//! [`Renderer::render_colour`] does the same without the depth image, as the cameras need.
//!
//! Camera model: the exact pinhole. A point (x, y, z) in the optical frame (z forward, x right,
//! y down, m) lands at pixel coordinates u = fx x / z + cx, v = fy y / z + cy, where the pixel in
//! column `c` and row `r` covers u in [c, c + 1) and v in [r, r + 1): its centre is at
//! (c + 0.5, r + 0.5). (OpenCV places pixel centres at integers: subtract 0.5 to convert.)
//! Only points with z between [`NEAR_M`] and [`FAR_M`] are drawn; nothing behind the camera is.
//!
//! Output is deterministic: the same scene, poses and view give the same bytes on one machine.

mod camera;
mod error;
mod gpu;
mod mesh;
mod readback;
mod scene;
mod texture;

use nalgebra::Isometry3;

use super::scene::{Light, Scenario};
use super::SimWorld;
use crate::model::{CameraIntrinsics, RobotModel};

pub use camera::{FAR_M, NEAR_M};
pub use error::RenderError;
pub use gpu::{Renderer, MAX_LIGHTS};
pub use readback::{save_depth_png, save_png};
pub use scene::RenderScene;
pub use texture::label_texture;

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
    /// was drawn. Empty from [`Renderer::render_colour`].
    pub depth_m: Vec<f32>,
}

/// Renders `scene` as the simulator sees it: every URDF link posed with
/// [`SimWorld::frame_pose`], every graspable object with [`SimWorld::object_pose`], lit by the
/// scenario's lights.
pub fn render_world(
    renderer: &mut Renderer,
    scene: &RenderScene,
    world: &SimWorld,
    model: &RobotModel,
    scenario: &Scenario,
    view: &CameraView,
) -> Result<RenderedFrame, RenderError> {
    let link_pose = |link: &str| world.frame_pose(model, link);
    let object_pose = |id: &str| world.object_pose(id);
    let lights: &[Light] = &scenario.lights;
    renderer.render(scene, &link_pose, &object_pose, view, lights)
}

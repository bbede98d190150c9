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
mod drawable;
mod error;
mod gpu;
mod mesh;
mod readback;
mod scene;
mod texture;
mod view;
mod wgpu_util;

use super::scene::{Light, Scenario};
use super::SimWorld;
use crate::model::RobotModel;

pub use camera::{FAR_M, NEAR_M};
pub use drawable::RenderScene;
pub use error::RenderError;
pub use gpu::{Renderer, MAX_LIGHTS};
pub use readback::{save_depth_png, save_png};
pub use texture::label_texture;
pub use view::{CameraView, RenderedFrame};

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

//! The simulated eye-in-hand camera: renders the world from `camera_optical` at the camera's
//! frame rate and hands each new frame to the next observation.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::render::{render_world, CameraView, RenderScene, Renderer};
use super::scene::Scenario;
use super::world::SimWorld;
use crate::backend::{BackendError, CameraFrame};
use crate::model::{CameraIntrinsics, RobotModel};

/// Mixed into the scenario seed for the camera's noise stream.
const CAMERA_NOISE_STREAM: u64 = 0xC4_3E_5A_11;

/// Resolution and rate of the simulated camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraConfig {
    /// Rendered width (px); the intrinsics are scaled from the native resolution.
    pub width_px: u32,
    /// Rendered height (px).
    pub height_px: u32,
    /// Frames per second (Hz).
    pub rate_hz: f64,
}

impl CameraConfig {
    /// The thesis processed frames at 320x240; 15 Hz is the C910's rate in sensors.toml.
    pub fn thesis(intrinsics: &CameraIntrinsics) -> CameraConfig {
        CameraConfig {
            width_px: 320,
            height_px: 240,
            rate_hz: intrinsics.rate_hz,
        }
    }
}

/// The camera and its renderer.
pub struct SimCamera {
    renderer: Renderer,
    scene: RenderScene,
    scenario: Scenario,
    intrinsics: CameraIntrinsics,
    config: CameraConfig,
    next_frame_t: f64,
    pending: Option<CameraFrame>,
    /// Sensor noise: per-pixel Gaussian, sigma on a 0..1 intensity scale (scenario `noise`).
    noise_sigma: f64,
    rng: ChaCha8Rng,
}

fn camera_error(message: impl std::fmt::Display) -> BackendError {
    BackendError::Device {
        device: "camera".into(),
        message: message.to_string(),
    }
}

impl SimCamera {
    /// A camera for `scenario` (textures resolved against `base_dir`).
    pub fn new(
        model: &RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
        config: CameraConfig,
    ) -> Result<SimCamera, BackendError> {
        let intrinsics = model
            .sensors
            .camera("camera_optical")
            .ok_or_else(|| camera_error("sensors.toml has no camera on camera_optical"))?
            .intrinsics;
        let renderer = Renderer::new().map_err(camera_error)?;
        let scene = RenderScene::new(&renderer, model, scenario, base_dir).map_err(camera_error)?;
        Ok(SimCamera {
            renderer,
            scene,
            scenario: scenario.clone(),
            intrinsics,
            config,
            next_frame_t: 0.0,
            pending: None,
            noise_sigma: scenario.noise.camera_sigma,
            // Its own stream, so camera noise does not shift the IR noise of the same seed.
            rng: ChaCha8Rng::seed_from_u64(scenario.seed ^ CAMERA_NOISE_STREAM),
        })
    }

    /// Renders a frame if one is due at `t_s`.
    pub fn tick(&mut self, model: &RobotModel, world: &SimWorld) -> Result<(), BackendError> {
        let t = world.time_s();
        if t + 1e-9 < self.next_frame_t {
            return Ok(());
        }
        self.next_frame_t += 1.0 / self.config.rate_hz;
        let mut frame = self.render(model, world)?;
        self.add_noise(&mut frame);
        self.pending = Some(frame);
        Ok(())
    }

    /// Adds the scenario's per-pixel Gaussian sensor noise (none when sigma is 0).
    fn add_noise(&mut self, frame: &mut CameraFrame) {
        if self.noise_sigma <= 0.0 {
            return;
        }
        let Ok(normal) = Normal::new(0.0, self.noise_sigma * 255.0) else {
            return;
        };
        for byte in &mut frame.rgb {
            let v = f64::from(*byte) + normal.sample(&mut self.rng);
            *byte = v.round().clamp(0.0, 255.0) as u8;
        }
    }

    /// Renders the camera's view of `world` now.
    pub fn render(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
    ) -> Result<CameraFrame, BackendError> {
        let pose = world
            .frame_pose(model, "camera_optical")
            .ok_or_else(|| camera_error("camera_optical has no pose"))?;
        self.render_at(model, world, &pose)
    }

    /// Renders `world` from an optical-frame pose of the caller's choosing (world frame), e.g.
    /// the grasp pose for enrolling a goal image.
    pub fn render_at(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        pose: &nalgebra::Isometry3<f64>,
    ) -> Result<CameraFrame, BackendError> {
        let pose = *pose;
        let view = CameraView {
            pose_in_world: pose,
            intrinsics: self.intrinsics,
            width_px: self.config.width_px,
            height_px: self.config.height_px,
        };
        let out = render_world(
            &mut self.renderer,
            &self.scene,
            world,
            model,
            &self.scenario,
            &view,
        )
        .map_err(camera_error)?;
        Ok(CameraFrame {
            t_s: world.time_s(),
            width_px: out.width_px,
            height_px: out.height_px,
            rgb: out.rgb,
        })
    }

    /// The newest frame since the last call, if any.
    pub fn take(&mut self) -> Option<CameraFrame> {
        self.pending.take()
    }
}

//! The simulated cameras on the end effector: the eye-in-hand C910 (`camera_optical`) and,
//! when fitted, the Bumblebee2 stereo pair (`stereo_left_optical`, `stereo_right_optical`).
//! Each renders the world at its own frame rate and hands each new frame to the next
//! observation, with the scenario's motion blur, exposure and sensor noise in that order.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::exposure::apply_exposure;
use super::motion_blur::{shutter_fractions, LinearAverage, PoseSnapshot};
use super::render::{render_world, CameraView, RenderScene, Renderer};
use super::scene::{CameraEffects, Scenario};
use super::world::SimWorld;
use crate::backend::{BackendError, CameraFrame, StereoFrame};
use crate::model::{CameraIntrinsics, RobotModel};

/// Mixed into the scenario seed for the camera's noise stream.
const CAMERA_NOISE_STREAM: u64 = 0xC4_3E_5A_11;

/// Optical frame of the eye-in-hand camera.
pub const EYE_OPTICAL: &str = "camera_optical";
/// Optical frame of the stereo pair's left camera.
pub const STEREO_LEFT_OPTICAL: &str = "stereo_left_optical";
/// Optical frame of the stereo pair's right camera (0.12 m along the left's optical +x).
pub const STEREO_RIGHT_OPTICAL: &str = "stereo_right_optical";

/// Resolution and rate of a simulated camera.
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

    /// The camera's native size and rate from sensors.toml (648x488 at 15 Hz for the
    /// Bumblebee2).
    pub fn native(intrinsics: &CameraIntrinsics) -> CameraConfig {
        CameraConfig {
            width_px: intrinsics.width_px,
            height_px: intrinsics.height_px,
            rate_hz: intrinsics.rate_hz,
        }
    }
}

/// One optical frame and its native intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Optic {
    link: &'static str,
    intrinsics: CameraIntrinsics,
}

/// The stereo pair: both images of a frame are rendered from the same world state.
struct StereoHead {
    left: Optic,
    right: Optic,
    config: CameraConfig,
    next_frame_t: f64,
    pending: Option<StereoFrame>,
}

/// The cameras and their renderer.
pub struct SimCamera {
    renderer: Renderer,
    scene: RenderScene,
    scenario: Scenario,
    intrinsics: CameraIntrinsics,
    config: CameraConfig,
    next_frame_t: f64,
    pending: Option<CameraFrame>,
    stereo: Option<StereoHead>,
    /// Exposure and motion blur (scenario `camera`).
    effects: CameraEffects,
    /// The poses at the previous tick, kept only while motion blur is on.
    previous: Option<PoseSnapshot>,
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

/// The intrinsics of the camera on `link` from sensors.toml.
fn optic(model: &RobotModel, link: &'static str) -> Result<Optic, BackendError> {
    let intrinsics = model
        .sensors
        .camera(link)
        .ok_or_else(|| camera_error(format!("sensors.toml has no camera on {link}")))?
        .intrinsics;
    Ok(Optic { link, intrinsics })
}

/// Checks a configuration's rate (the renderer checks the size).
fn check_config(what: &str, c: &CameraConfig) -> Result<(), BackendError> {
    if c.rate_hz.is_finite() && c.rate_hz > 0.0 {
        Ok(())
    } else {
        Err(camera_error(format!(
            "{what} rate_hz must be a positive number, got {}",
            c.rate_hz
        )))
    }
}

impl SimCamera {
    /// The eye-in-hand camera for `scenario` (textures resolved against `base_dir`).
    pub fn new(
        model: &RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
        config: CameraConfig,
    ) -> Result<SimCamera, BackendError> {
        check_config("eye camera", &config)?;
        let intrinsics = optic(model, EYE_OPTICAL)?.intrinsics;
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
            stereo: None,
            effects: scenario.camera,
            previous: None,
            noise_sigma: scenario.noise.camera_sigma,
            // Its own stream, so camera noise does not shift the IR noise of the same seed.
            rng: ChaCha8Rng::seed_from_u64(scenario.seed ^ CAMERA_NOISE_STREAM),
        })
    }

    /// Fits the Bumblebee2 stereo pair, rendering at `config`'s size and rate from the next
    /// [`SimCamera::tick`] on. It shares the renderer, effects and noise stream of the eye.
    pub fn fit_stereo(
        &mut self,
        model: &RobotModel,
        config: CameraConfig,
    ) -> Result<(), BackendError> {
        check_config("stereo camera", &config)?;
        self.stereo = Some(StereoHead {
            left: optic(model, STEREO_LEFT_OPTICAL)?,
            right: optic(model, STEREO_RIGHT_OPTICAL)?,
            config,
            next_frame_t: 0.0,
            pending: None,
        });
        Ok(())
    }

    /// Renders the frames due at the world's time: the eye's, and the stereo pair's when fitted.
    pub fn tick(&mut self, model: &RobotModel, world: &SimWorld) -> Result<(), BackendError> {
        let t = world.time_s();
        let now = (self.effects.motion_blur_s > 0.0)
            .then(|| PoseSnapshot::capture(model, world, &self.scenario));
        if t + 1e-9 >= self.next_frame_t {
            self.next_frame_t += 1.0 / self.config.rate_hz;
            let eye = Optic {
                link: EYE_OPTICAL,
                intrinsics: self.intrinsics,
            };
            let frame = self.capture(model, world, eye, self.config, now.as_ref())?;
            self.pending = Some(frame);
        }
        let stereo_due = self
            .stereo
            .as_ref()
            .map(|s| (s.left, s.right, s.config, t + 1e-9 >= s.next_frame_t));
        if let Some((left, right, config, true)) = stereo_due {
            let left = self.capture(model, world, left, config, now.as_ref())?;
            let right = self.capture(model, world, right, config, now.as_ref())?;
            if let Some(s) = self.stereo.as_mut() {
                s.next_frame_t += 1.0 / s.config.rate_hz;
                s.pending = Some(StereoFrame { left, right });
            }
        }
        self.previous = now;
        Ok(())
    }

    /// One frame of `optic` now: averaged over the shutter when motion blur is on (`now` holds
    /// this tick's poses) and there was a previous tick, else rendered sharp; then exposure and
    /// noise.
    fn capture(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        optic: Optic,
        config: CameraConfig,
        now: Option<&PoseSnapshot>,
    ) -> Result<CameraFrame, BackendError> {
        let mut frame = match now {
            Some(now) if self.previous.is_some() => self.render_blurred(optic, config, now)?,
            _ => {
                let pose = world
                    .frame_pose(model, optic.link)
                    .ok_or_else(|| camera_error(format!("{} has no pose", optic.link)))?;
                self.render_view(model, world, &view(optic, config, pose))?
            }
        };
        apply_exposure(&mut frame.rgb, self.effects.exposure_ev);
        self.add_noise(&mut frame);
        Ok(frame)
    }

    /// The mean, in linear light, of `motion_blur_samples` renders at the poses interpolated
    /// between the previous tick and `now` over the shutter [t - motion_blur_s, t] (all at `now`
    /// without a previous tick).
    fn render_blurred(
        &mut self,
        optic: Optic,
        config: CameraConfig,
        now: &PoseSnapshot,
    ) -> Result<CameraFrame, BackendError> {
        let fractions = shutter_fractions(
            self.previous.as_ref().map(|p| p.t_s),
            now.t_s,
            self.effects.motion_blur_s,
            self.effects.motion_blur_samples,
        );
        let len = config.width_px as usize * config.height_px as usize * 3;
        let mut average = LinearAverage::new(len);
        let (mut width_px, mut height_px) = (config.width_px, config.height_px);
        for s in fractions {
            let at = match &self.previous {
                Some(prev) => prev.interpolate(now, s),
                None => now.clone(),
            };
            let pose = at
                .link(optic.link)
                .ok_or_else(|| camera_error(format!("{} has no pose", optic.link)))?;
            let out = self
                .renderer
                .render(
                    &self.scene,
                    &|link| at.link(link),
                    &|id| at.object(id),
                    &view(optic, config, pose),
                    &self.scenario.lights,
                )
                .map_err(camera_error)?;
            (width_px, height_px) = (out.width_px, out.height_px);
            if !average.add(&out.rgb) {
                return Err(camera_error(format!(
                    "motion blur: a {}x{} px render does not match {}x{} px",
                    out.width_px, out.height_px, config.width_px, config.height_px
                )));
            }
        }
        Ok(CameraFrame {
            t_s: now.t_s,
            width_px,
            height_px,
            rgb: average.mean(),
        })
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

    /// Renders the eye camera's view of `world` now (sharp, without exposure or noise).
    pub fn render(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
    ) -> Result<CameraFrame, BackendError> {
        let pose = world
            .frame_pose(model, EYE_OPTICAL)
            .ok_or_else(|| camera_error(format!("{EYE_OPTICAL} has no pose")))?;
        self.render_at(model, world, &pose)
    }

    /// Renders `world` with the eye camera from an optical-frame pose of the caller's choosing
    /// (world frame), e.g. the grasp pose for enrolling a goal image.
    pub fn render_at(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        pose: &nalgebra::Isometry3<f64>,
    ) -> Result<CameraFrame, BackendError> {
        let eye = Optic {
            link: EYE_OPTICAL,
            intrinsics: self.intrinsics,
        };
        self.render_view(model, world, &view(eye, self.config, *pose))
    }

    fn render_view(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        view: &CameraView,
    ) -> Result<CameraFrame, BackendError> {
        let out = render_world(
            &mut self.renderer,
            &self.scene,
            world,
            model,
            &self.scenario,
            view,
        )
        .map_err(camera_error)?;
        Ok(CameraFrame {
            t_s: world.time_s(),
            width_px: out.width_px,
            height_px: out.height_px,
            rgb: out.rgb,
        })
    }

    /// The newest eye-camera frame since the last call, if any.
    pub fn take(&mut self) -> Option<CameraFrame> {
        self.pending.take()
    }

    /// The newest stereo pair since the last call, if the pair is fitted and one was rendered.
    pub fn take_stereo(&mut self) -> Option<StereoFrame> {
        self.stereo.as_mut().and_then(|s| s.pending.take())
    }
}

/// The view of `optic` at `config`'s size from an optical-frame pose (world frame).
fn view(optic: Optic, config: CameraConfig, pose: nalgebra::Isometry3<f64>) -> CameraView {
    CameraView {
        pose_in_world: pose,
        intrinsics: optic.intrinsics,
        width_px: config.width_px,
        height_px: config.height_px,
    }
}

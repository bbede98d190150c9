//! The simulated cameras on the end effector: the eye-in-hand C910 (`camera_optical`) and,
//! when fitted, the Bumblebee2 stereo pair (`stereo_left_optical`, `stereo_right_optical`).
//! Each renders the world at its own frame rate and hands each new frame to the next
//! observation, with the scenario's motion blur, exposure and sensor noise in that order. A frame
//! that falls due while the command wants none is not rendered; the eye camera keeps the poses of
//! the newest such frame, so it can still be rendered on request (for a trial report).

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::exposure::apply_exposure;
use super::motion_blur::{shutter_fractions, LinearAverage, PoseSnapshot};
use super::render::{CameraView, RenderScene, RenderedFrame, Renderer};
use super::scene::{CameraEffects, Scenario};
use super::world::SimWorld;
use crate::backend::{BackendError, CameraFrame, StereoFrame};
use crate::model::{CameraIntrinsics, RobotModel};

/// Mixed into the scenario seed for the cameras' noise.
const CAMERA_NOISE_STREAM: u64 = 0xC4_3E_5A_11;
/// Cameras whose images get their own noise streams: image `n` of camera `c` draws from stream
/// `n * NOISE_CHANNELS + c`, so the noise of an image does not depend on which were rendered.
const NOISE_CHANNELS: u64 = 3;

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

/// When a camera's frames fall due: every `1 / rate_hz` from t = 0, each at the first tick at or
/// after its instant.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FrameClock {
    /// Time between frames (s).
    period_s: f64,
    /// When the next frame falls due (s).
    next_t_s: f64,
    /// Index of the next frame (0 at t = 0).
    next_index: u64,
}

impl FrameClock {
    /// A clock whose first frame falls due at t = 0.
    fn new(rate_hz: f64) -> FrameClock {
        FrameClock {
            period_s: 1.0 / rate_hz,
            next_t_s: 0.0,
            next_index: 0,
        }
    }

    /// The index of the frame due at a tick at `t_s` (s), if one is, and the clock moves past it.
    fn tick(&mut self, t_s: f64) -> Option<u64> {
        if t_s + 1e-9 < self.next_t_s {
            return None;
        }
        self.next_t_s += self.period_s;
        self.next_index += 1;
        Some(self.next_index - 1)
    }
}

/// One optical frame, its native intrinsics and its noise channel (0 the eye, 1 and 2 the stereo
/// pair's left and right; below `NOISE_CHANNELS`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Optic {
    link: &'static str,
    intrinsics: CameraIntrinsics,
    noise_channel: u64,
}

/// What one frame is rendered from: the poses at its tick and, while motion blur is on, at the
/// tick before.
#[derive(Debug, Clone, PartialEq)]
struct Exposure {
    /// The frame's index on its camera's clock.
    index: u64,
    /// The poses at the frame's tick.
    at: PoseSnapshot,
    /// The poses at the previous tick (motion blur on and a previous tick).
    before: Option<PoseSnapshot>,
}

/// The stereo pair: both images of a frame are rendered from the same world state.
struct StereoHead {
    left: Optic,
    right: Optic,
    config: CameraConfig,
    clock: FrameClock,
    pending: Option<StereoFrame>,
}

/// A renderer and the drawables of one scenario file: what all the randomized trials of that
/// file can render with, one after another (randomization moves the objects and the chair and
/// changes the lights and noise; the drawables stay). A batch keeps one per worker, so each trial
/// after the first skips creating the device, compiling the pipeline and drawing the labels.
pub struct CameraRig {
    renderer: Renderer,
    scene: RenderScene,
}

impl CameraRig {
    /// The renderer and the drawables of `scenario` (textures resolved against `base_dir`).
    pub fn new(
        model: &RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
    ) -> Result<CameraRig, BackendError> {
        let renderer = Renderer::new().map_err(camera_error)?;
        let scene = RenderScene::new(&renderer, model, scenario, base_dir).map_err(camera_error)?;
        Ok(CameraRig { renderer, scene })
    }
}

/// The cameras and their renderer.
pub struct SimCamera {
    renderer: Renderer,
    scene: RenderScene,
    scenario: Scenario,
    intrinsics: CameraIntrinsics,
    config: CameraConfig,
    clock: FrameClock,
    pending: Option<CameraFrame>,
    /// The newest eye frame that fell due unwanted since the last [`SimCamera::take`].
    skipped: Option<Exposure>,
    /// The newest eye frame due up to the last `take`, when it was skipped (none once a newer
    /// frame was delivered): what [`SimCamera::render_skipped`] renders.
    last_skipped: Option<Exposure>,
    stereo: Option<StereoHead>,
    /// Exposure and motion blur (scenario `camera`).
    effects: CameraEffects,
    /// The poses at the previous tick, kept only while motion blur is on.
    previous: Option<PoseSnapshot>,
    /// Sensor noise: per-pixel Gaussian, sigma on a 0..1 intensity scale (scenario `noise`).
    noise_sigma: f64,
    /// Seed of the noise streams (scenario seed mixed with `CAMERA_NOISE_STREAM`).
    noise_seed: u64,
    /// Camera images rendered so far (eye frames and stereo images).
    rendered: u64,
}

fn camera_error(message: impl std::fmt::Display) -> BackendError {
    BackendError::Device {
        device: "camera".into(),
        message: message.to_string(),
    }
}

/// The intrinsics of the camera on `link` from sensors.toml, with its noise channel.
fn optic(
    model: &RobotModel,
    link: &'static str,
    noise_channel: u64,
) -> Result<Optic, BackendError> {
    let intrinsics = model
        .sensors
        .camera(link)
        .ok_or_else(|| camera_error(format!("sensors.toml has no camera on {link}")))?
        .intrinsics;
    Ok(Optic {
        link,
        intrinsics,
        noise_channel,
    })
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
    /// The eye-in-hand camera for `scenario`, rendering with `rig`, which must have been built
    /// from `scenario` or from the scenario it was randomized from.
    pub fn new(
        model: &RobotModel,
        scenario: &Scenario,
        rig: CameraRig,
        config: CameraConfig,
    ) -> Result<SimCamera, BackendError> {
        check_config("eye camera", &config)?;
        let intrinsics = optic(model, EYE_OPTICAL, 0)?.intrinsics;
        let CameraRig { renderer, scene } = rig;
        Ok(SimCamera {
            renderer,
            scene,
            scenario: scenario.clone(),
            intrinsics,
            config,
            clock: FrameClock::new(config.rate_hz),
            pending: None,
            skipped: None,
            last_skipped: None,
            stereo: None,
            effects: scenario.camera,
            previous: None,
            noise_sigma: scenario.noise.camera_sigma,
            // Its own seed, so camera noise does not shift the IR noise of the same seed.
            noise_seed: scenario.seed ^ CAMERA_NOISE_STREAM,
            rendered: 0,
        })
    }

    /// The renderer and drawables back, for the next trial of the same scenario file.
    pub fn into_rig(self) -> CameraRig {
        CameraRig {
            renderer: self.renderer,
            scene: self.scene,
        }
    }

    /// Fits the Bumblebee2 stereo pair, rendering at `config`'s size and rate from the next
    /// [`SimCamera::tick`] on. It shares the renderer, effects and noise seed of the eye.
    pub fn fit_stereo(
        &mut self,
        model: &RobotModel,
        config: CameraConfig,
    ) -> Result<(), BackendError> {
        check_config("stereo camera", &config)?;
        self.stereo = Some(StereoHead {
            left: optic(model, STEREO_LEFT_OPTICAL, 1)?,
            right: optic(model, STEREO_RIGHT_OPTICAL, 2)?,
            config,
            clock: FrameClock::new(config.rate_hz),
            pending: None,
        });
        Ok(())
    }

    /// Renders the frames due at the world's time when `wanted` (the eye's, and the stereo
    /// pair's when fitted). An unwanted frame is skipped: its clock moves on, nothing is rendered
    /// and nothing is handed to the next observation; the eye keeps its poses for
    /// [`SimCamera::render_skipped`].
    pub fn tick(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        wanted: bool,
    ) -> Result<(), BackendError> {
        let t = world.time_s();
        let eye = self.clock.tick(t);
        let stereo = self.stereo.as_mut().and_then(|s| s.clock.tick(t));
        let blur = self.effects.motion_blur_s > 0.0;
        let now = (blur || eye.is_some() || stereo.is_some())
            .then(|| PoseSnapshot::capture(model, world, &self.scenario));
        let before = std::mem::replace(&mut self.previous, now.clone().filter(|_| blur));
        let Some(at) = now else {
            return Ok(());
        };
        let exposure = |index| Exposure {
            index,
            at: at.clone(),
            before: before.clone(),
        };
        if let Some(index) = eye {
            self.eye_frame(exposure(index), wanted)?;
        }
        if let Some(index) = stereo.filter(|_| wanted) {
            self.stereo_frame(&exposure(index))?;
        }
        Ok(())
    }

    /// The eye camera's optic.
    fn eye(&self) -> Optic {
        Optic {
            link: EYE_OPTICAL,
            intrinsics: self.intrinsics,
            noise_channel: 0,
        }
    }

    /// A due eye frame: rendered and pending when `wanted`, else kept as the newest skipped.
    fn eye_frame(&mut self, exposure: Exposure, wanted: bool) -> Result<(), BackendError> {
        if wanted {
            self.pending = Some(self.capture(self.eye(), self.config, &exposure)?);
            self.skipped = None;
        } else {
            self.skipped = Some(exposure);
        }
        Ok(())
    }

    /// Both images of a due stereo frame, pending together.
    fn stereo_frame(&mut self, exposure: &Exposure) -> Result<(), BackendError> {
        let Some((left, right, config)) = self.stereo.as_ref().map(|s| (s.left, s.right, s.config))
        else {
            return Ok(());
        };
        let left = self.capture(left, config, exposure)?;
        let right = self.capture(right, config, exposure)?;
        if let Some(s) = self.stereo.as_mut() {
            s.pending = Some(StereoFrame { left, right });
        }
        Ok(())
    }

    /// One frame of `optic` from `exposure`: averaged over the shutter when it holds the previous
    /// tick's poses (motion blur), else rendered sharp; then exposure and noise.
    fn capture(
        &mut self,
        optic: Optic,
        config: CameraConfig,
        exposure: &Exposure,
    ) -> Result<CameraFrame, BackendError> {
        let at = &exposure.at;
        let mut frame = match &exposure.before {
            Some(before) => self.render_blurred(optic, config, before, at)?,
            None => {
                let out = self.render_poses(optic, config, at)?;
                CameraFrame {
                    t_s: at.t_s,
                    width_px: out.width_px,
                    height_px: out.height_px,
                    rgb: out.rgb,
                }
            }
        };
        apply_exposure(&mut frame.rgb, self.effects.exposure_ev);
        self.add_noise(
            &mut frame,
            exposure.index * NOISE_CHANNELS + optic.noise_channel,
        );
        self.rendered += 1;
        Ok(frame)
    }

    /// The mean, in linear light, of `motion_blur_samples` renders at the poses interpolated
    /// between `before` (the previous tick) and `now` over the shutter [t - motion_blur_s, t].
    fn render_blurred(
        &mut self,
        optic: Optic,
        config: CameraConfig,
        before: &PoseSnapshot,
        now: &PoseSnapshot,
    ) -> Result<CameraFrame, BackendError> {
        let fractions = shutter_fractions(
            Some(before.t_s),
            now.t_s,
            self.effects.motion_blur_s,
            self.effects.motion_blur_samples,
        );
        let len = config.width_px as usize * config.height_px as usize * 3;
        let mut average = LinearAverage::new(len);
        let (mut width_px, mut height_px) = (config.width_px, config.height_px);
        for s in fractions {
            let out = self.render_poses(optic, config, &before.interpolate(now, s))?;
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

    /// One sharp render of `optic` with every link and object at its pose in `at`.
    fn render_poses(
        &mut self,
        optic: Optic,
        config: CameraConfig,
        at: &PoseSnapshot,
    ) -> Result<RenderedFrame, BackendError> {
        let pose = at
            .link(optic.link)
            .ok_or_else(|| camera_error(format!("{} has no pose", optic.link)))?;
        self.renderer
            .render_colour(
                &self.scene,
                &|link| at.link(link),
                &|id| at.object(id),
                &view(optic, config, pose),
                &self.scenario.lights,
            )
            .map_err(camera_error)
    }

    /// Adds the scenario's per-pixel Gaussian sensor noise (none when sigma is 0), drawn from
    /// the image's own noise stream.
    fn add_noise(&self, frame: &mut CameraFrame, stream: u64) {
        if self.noise_sigma <= 0.0 {
            return;
        }
        let Ok(normal) = Normal::new(0.0, self.noise_sigma * 255.0) else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.noise_seed);
        rng.set_stream(stream);
        for byte in &mut frame.rgb {
            let v = f64::from(*byte) + normal.sample(&mut rng);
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
        let eye = self.eye();
        self.render_view(model, world, &view(eye, self.config, *pose))
    }

    fn render_view(
        &mut self,
        model: &RobotModel,
        world: &SimWorld,
        view: &CameraView,
    ) -> Result<CameraFrame, BackendError> {
        let out = self
            .renderer
            .render_colour(
                &self.scene,
                &|link| world.frame_pose(model, link),
                &|id| world.object_pose(id),
                view,
                &self.scenario.lights,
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
        if let Some(skipped) = self.skipped.take() {
            // Newer than any frame rendered since the last call: rendering clears it.
            self.last_skipped = Some(skipped);
        } else if self.pending.is_some() {
            self.last_skipped = None;
        }
        self.pending.take()
    }

    /// The newest eye frame due up to the last [`SimCamera::take`], when it was skipped and is
    /// stamped at or after `since_t_s` (s): rendered now as it would have been at its tick
    /// (same poses, effects and noise), e.g. for a trial report. `None` when that frame was
    /// delivered (it is newer than every frame delivered).
    pub fn render_skipped(&mut self, since_t_s: f64) -> Result<Option<CameraFrame>, BackendError> {
        let Some(exposure) = self.last_skipped.clone().filter(|e| e.at.t_s >= since_t_s) else {
            return Ok(None);
        };
        self.capture(self.eye(), self.config, &exposure).map(Some)
    }

    /// Camera images rendered so far by [`SimCamera::tick`] and [`SimCamera::render_skipped`]
    /// (eye frames and stereo images; not those of `render` and `render_at`).
    pub fn rendered(&self) -> u64 {
        self.rendered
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

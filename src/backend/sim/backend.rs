//! `SimBackend`: the simulator behind the `Backend` trait, reporting only what the real devices do.

use std::path::Path;

use super::camera::{CameraConfig, CameraRig, SimCamera};
use super::scene::Scenario;
use super::world::SimWorld;
use crate::backend::{Backend, BackendError, Command, Observation};
use crate::model::RobotModel;

/// The simulator as a backend.
pub struct SimBackend {
    model: RobotModel,
    world: SimWorld,
    camera: Option<SimCamera>,
}

impl SimBackend {
    /// A simulator of `model` in `scenario`, at the scenario's start.
    pub fn new(model: RobotModel, scenario: &Scenario) -> Result<SimBackend, BackendError> {
        let world = SimWorld::new(&model, scenario)?;
        Ok(SimBackend {
            model,
            world,
            camera: None,
        })
    }

    /// A simulator with the eye-in-hand camera rendering at `camera`'s size and rate
    /// (textures resolved against `base_dir`, the scenario file's directory).
    pub fn with_camera(
        model: RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
        camera: CameraConfig,
    ) -> Result<SimBackend, BackendError> {
        let rig = CameraRig::new(&model, scenario, base_dir)?;
        SimBackend::with_rig(model, scenario, rig, camera, None)
    }

    /// A simulator with the eye-in-hand camera at `camera`'s size and rate and the Bumblebee2
    /// stereo pair at `stereo`'s: every observation with a new pair carries it in
    /// [`Observation::stereo`], both images rendered from the same instant (textures resolved
    /// against `base_dir`, the scenario file's directory).
    pub fn with_stereo(
        model: RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
        camera: CameraConfig,
        stereo: CameraConfig,
    ) -> Result<SimBackend, BackendError> {
        let rig = CameraRig::new(&model, scenario, base_dir)?;
        SimBackend::with_rig(model, scenario, rig, camera, Some(stereo))
    }

    /// A simulator with the eye-in-hand camera (and the stereo pair when `stereo` is given)
    /// rendering with `rig`, built from `scenario` or from the scenario it was randomized from.
    pub fn with_rig(
        model: RobotModel,
        scenario: &Scenario,
        rig: CameraRig,
        camera: CameraConfig,
        stereo: Option<CameraConfig>,
    ) -> Result<SimBackend, BackendError> {
        let world = SimWorld::new(&model, scenario)?;
        let mut camera = SimCamera::new(&model, scenario, rig, camera)?;
        if let Some(stereo) = stereo {
            camera.fit_stereo(&model, stereo)?;
        }
        camera.tick(&model, &world, true)?;
        Ok(SimBackend {
            model,
            world,
            camera: Some(camera),
        })
    }

    /// The camera's renderer and drawables, for the next trial of the same scenario file;
    /// `None` without a camera.
    pub fn into_rig(self) -> Option<CameraRig> {
        self.camera.map(SimCamera::into_rig)
    }

    /// Renders the world now from an optical-frame pose of the caller's choosing (world
    /// frame), e.g. the grasp pose when enrolling a goal image; `None` without a camera.
    pub fn render_at(
        &mut self,
        pose: &nalgebra::Isometry3<f64>,
    ) -> Option<Result<crate::backend::CameraFrame, BackendError>> {
        let camera = self.camera.as_mut()?;
        Some(camera.render_at(&self.model, &self.world, pose))
    }

    /// The newest eye-camera frame due up to the latest observation that was skipped because
    /// no frame was wanted ([`Command::camera_wanted`]), when stamped at or after `since_t_s`
    /// (s): rendered now exactly as it would have been delivered (for trial reports). `None`
    /// without a camera, or when that frame was delivered.
    pub fn render_skipped(
        &mut self,
        since_t_s: f64,
    ) -> Result<Option<crate::backend::CameraFrame>, BackendError> {
        match self.camera.as_mut() {
            Some(camera) => camera.render_skipped(since_t_s),
            None => Ok(None),
        }
    }

    /// Camera images rendered so far for observations and [`SimBackend::render_skipped`] (eye
    /// frames and stereo images; 0 without a camera).
    pub fn frames_rendered(&self) -> u64 {
        self.camera.as_ref().map_or(0, SimCamera::rendered)
    }

    /// The world, for ground truth in harnesses and tests (the controller never sees it).
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// The simulated world, mutably: for the fault injector's hooks (`FaultySim`).
    pub(super) fn world_mut(&mut self) -> &mut SimWorld {
        &mut self.world
    }
}

impl Backend for SimBackend {
    fn model(&self) -> &RobotModel {
        &self.model
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        Ok(Observation {
            t_s: self.world.time_s(),
            arm_q_rad: self.world.arm_q(),
            wheel_angles_rad: self.world.wheel_angles(),
            gripper_opening_m: self.world.gripper_opening_m(),
            ir_volts: self.world.ir_volts(),
            camera: self.camera.as_mut().and_then(SimCamera::take),
            stereo: self.camera.as_mut().and_then(SimCamera::take_stereo),
        })
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.world.apply(command)?;
        if let Some(camera) = self.camera.as_mut() {
            camera.tick(&self.model, &self.world, command.camera_wanted)?;
        }
        Ok(())
    }
}

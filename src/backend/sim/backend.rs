//! `SimBackend`: the simulator behind the `Backend` trait, reporting only what the real devices do.

use super::scene::Scenario;
use super::world::SimWorld;
use crate::backend::{Backend, BackendError, Command, Observation};
use crate::model::RobotModel;

/// The simulator as a backend.
pub struct SimBackend {
    model: RobotModel,
    world: SimWorld,
}

impl SimBackend {
    /// A simulator of `model` in `scenario`, at the scenario's start.
    pub fn new(model: RobotModel, scenario: &Scenario) -> Result<SimBackend, BackendError> {
        let world = SimWorld::new(&model, scenario)?;
        Ok(SimBackend { model, world })
    }

    /// The world, for ground truth in harnesses and tests (the controller never sees it).
    pub fn world(&self) -> &SimWorld {
        &self.world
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
            camera: None,
        })
    }

    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.world.apply(&self.model, command)
    }
}

//! The `Backend` trait: the one interface the controller drives.

use super::{BackendError, Command, Observation};
use crate::model::RobotModel;

/// A robot the controller can drive: the simulator or the real WMRA.
///
/// The runner calls `read`, then the controller's update, then `write`, once per control period.
pub trait Backend {
    /// The robot description this backend runs.
    fn model(&self) -> &RobotModel;
    /// The devices' latest readings.
    fn read(&mut self) -> Result<Observation, BackendError>;
    /// Applies a command for the next control period (the simulator advances time here).
    fn write(&mut self, command: &Command) -> Result<(), BackendError>;
}

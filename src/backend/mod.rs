//! Backends: what the controller drives. `Backend` is implemented by the simulator and the
//! hardware; a `Limiter` and the keep-out monitor (`safety::KeepOut`) wrap either. Only what
//! the real robot's devices report crosses it.

mod error;
pub mod hw;
pub mod ir_model;
pub mod joystick;
mod limiter;
pub mod safety;
pub mod sim;
mod traits;
mod types;

pub use error::BackendError;
pub use limiter::{Limiter, LimiterConfig, LimiterReport};
pub use traits::Backend;
pub use types::{CameraFrame, Command, GripperCommand, Observation, StereoFrame};

//! Backends: what the controller drives. `Backend` is implemented by the simulator and the
//! hardware; a `Limiter` wraps either. Only what the real robot's devices report crosses it.

mod error;
pub mod hw;
pub mod ir_model;
pub mod joystick;
mod limiter;
pub mod sim;
mod traits;
mod types;

pub use error::BackendError;
pub use limiter::{Limiter, LimiterConfig, LimiterReport};
pub use traits::Backend;
pub use types::{CameraFrame, Command, GripperCommand, Observation, StereoFrame};

//! The simulator backend: rapier physics from the URDF, scenes, simulated sensors.

mod backend;
mod camera;
mod chair_drive;
mod convert;
mod exposure;
mod faults;
mod fold;
pub mod ir;
mod kinematic_arm;
mod motion_blur;
pub mod render;
pub mod scene;
mod world;

pub use backend::SimBackend;
pub use camera::{
    CameraConfig, CameraRig, SimCamera, EYE_OPTICAL, STEREO_LEFT_OPTICAL, STEREO_RIGHT_OPTICAL,
};
pub use chair_drive::{ChairDrive, ChairDriveLimits};
pub use faults::{FaultySim, DEVICE_WATCHDOG_S};
pub use world::{PlantInputs, SimWorld, CONTROL_PERIOD_S, PHYSICS_DT_S, START_ARM_Q_DEG};

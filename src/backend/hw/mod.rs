//! The hardware backend: the real WMRA's devices behind the `Backend` trait.
//!
//! A LabJack T7/T4 over Modbus TCP emulates the wheelchair joystick and reads the IR sensors and
//! wheel encoders; the arm's Galil motion controller is driven over its ASCII TCP protocol; the
//! eye-in-hand webcam is read over V4L2 or as an MJPEG stream. Pin plan and device facts:
//! wmra-facts.md.

mod backend;
pub mod config;
pub mod failsafe;
pub mod galil;
pub mod galil_failsafe;
pub mod galil_reply;
pub mod labjack;
mod labjack_error;
mod mjpeg_client;
pub mod modbus_reply;
pub mod multipart;
mod pixel_format;
pub mod product;
pub mod t7_map;
mod v4l2_camera;
pub mod webcam;

pub use backend::{HardwareBackend, LoopTiming};
pub use config::{HwConfig, HwConfigError};
pub use product::LabJackModel;

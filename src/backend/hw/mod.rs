//! The hardware backend: the real WMRA's devices behind the `Backend` trait.
//!
//! A LabJack T7/T4 over Modbus TCP emulates the wheelchair joystick and reads the IR sensors and
//! wheel encoders; the arm's Galil motion controller is driven over its ASCII TCP protocol; the
//! eye-in-hand webcam is read through OpenCV. Pin plan and device facts: wmra-facts.md.

mod backend;
pub mod config;
pub mod failsafe;
pub mod galil;
pub mod labjack;
pub mod t7_map;
pub mod webcam;

pub use backend::{HardwareBackend, LoopTiming};
pub use config::{HwConfig, HwConfigError};

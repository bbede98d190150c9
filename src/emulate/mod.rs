//! Protocol-level emulators of the WMRA's devices, backed by the simulator, for tests on loopback
//! and for `wmra emulate`.

pub mod camera;
pub mod dmc;
pub mod galil;
pub mod galil_commands;
pub mod labjack;
pub mod rig;
pub mod t7_lua;
pub mod t7_registers;

//! Automated go-to-and-pick-up trials: the runner, the scripted operator, reports.

pub mod batch;
pub mod classes;
pub mod grasp_plan;
pub mod hil;
pub mod operator;
pub mod plots;
pub mod report;
pub mod runner;

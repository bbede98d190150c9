//! Automated go-to-and-pick-up trials: the runner, the scripted operator, the observers and
//! the ground-truth judge of the control loop, reports.

pub mod batch;
pub mod classes;
pub mod deterministic;
pub mod faults;
pub mod fingerprints;
pub mod grasp_plan;
pub mod ground_truth;
pub mod hil;
pub mod judge;
pub mod manifest;
pub mod merge;
pub mod operator;
pub mod plant;
pub mod plots;
pub mod recorders;
pub mod report;
pub mod runner;
pub mod shard;
pub mod summary;

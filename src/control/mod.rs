//! The controller: approach (thesis ch. 3), potential fields, grasp by IBVS (ch. 4), delivery,
//! and the task machine that sequences them. It reads observations and writes commands; it never
//! knows which backend it drives.

pub mod approach;
pub mod cartesian;
pub mod distance;
pub mod elbow;
pub mod heading_watch;
pub mod log;
pub mod method;
pub mod obstacle_map;
pub mod odometry;
pub mod operator;
pub mod potential_field;
pub mod self_view;
pub mod session;
pub mod stereo_obstacles;
pub mod task;
pub mod user_clearance;
pub mod user_damper;
pub mod weights;

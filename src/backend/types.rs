//! What crosses the `Backend` trait: observations in the robot's own units, and commands.

use crate::model::ARM_DOF;

/// One camera image as the camera delivers it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Capture time (s, backend clock).
    pub t_s: f64,
    /// Width (px).
    pub width_px: u32,
    /// Height (px).
    pub height_px: u32,
    /// Row-major RGB8 pixels, `width_px * height_px * 3` bytes.
    pub rgb: Vec<u8>,
}

/// One frame of the end-effector stereo pair (Bumblebee2), captured together.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoFrame {
    /// The left camera's image (its optical frame `stereo_left_optical`).
    pub left: CameraFrame,
    /// The right camera's image (`stereo_right_optical`).
    pub right: CameraFrame,
}

/// What the robot's devices report at one control tick. No ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time of the reading (s, backend clock: simulated time in the simulator).
    pub t_s: f64,
    /// Arm joint angles from the encoders (rad), chain order.
    pub arm_q_rad: [f64; ARM_DOF],
    /// Drive-wheel encoder angles, left then right (rad, + drives the chair forward).
    pub wheel_angles_rad: [f64; 2],
    /// Opening between the gripper paddles (m).
    pub gripper_opening_m: f64,
    /// Infrared sensor outputs as the LabJack reads them (V), in the order of `model.sensors.ir`.
    pub ir_volts: Vec<f64>,
    /// The newest camera frame, when one arrived since the previous observation (the simulator
    /// renders none while the commands say no frame is wanted: [`Command::camera_wanted`]).
    pub camera: Option<CameraFrame>,
    /// The newest stereo pair, when the stereo camera is fitted and a pair arrived.
    pub stereo: Option<StereoFrame>,
}

/// What the gripper should do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GripperCommand {
    /// Drive the paddles apart.
    Open,
    /// Drive the paddles together (force-limited).
    Close,
    /// Stay where they are.
    #[default]
    Hold,
}

/// A velocity command for one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Arm joint rates (rad/s), chain order.
    pub arm_rates_rad_s: [f64; ARM_DOF],
    /// Chair linear velocity along base_link +x (m/s).
    pub chair_v_m_s: f64,
    /// Chair angular velocity about base_link +z (rad/s).
    pub chair_omega_rad_s: f64,
    /// Gripper action.
    pub gripper: GripperCommand,
    /// Whether the controller will use the camera frames (eye and stereo) that arrive before
    /// the next command. A backend may skip capturing frames nobody asked for: the simulator
    /// does not render them; the hardware backend streams anyway and ignores this.
    pub camera_wanted: bool,
}

impl Default for Command {
    /// Everything at rest, frames wanted (see [`Command::stop`]).
    fn default() -> Self {
        Command {
            arm_rates_rad_s: [0.0; ARM_DOF],
            chair_v_m_s: 0.0,
            chair_omega_rad_s: 0.0,
            gripper: GripperCommand::Hold,
            camera_wanted: true,
        }
    }
}

impl Command {
    /// Everything at rest: zero rates, gripper holding. Camera frames stay wanted: whoever
    /// stops the robot (a halt awaiting the operator's click, the watchdog) may need to see.
    pub fn stop() -> Command {
        Command::default()
    }

    /// The first non-finite value, named by its field, if any.
    pub fn first_non_finite(&self) -> Option<(String, f64)> {
        let arm = self
            .arm_rates_rad_s
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("arm_rates_rad_s[{i}]"), *v));
        arm.chain([
            ("chair_v_m_s".to_string(), self.chair_v_m_s),
            ("chair_omega_rad_s".to_string(), self.chair_omega_rad_s),
        ])
        .find(|(_, v)| !v.is_finite())
    }
}

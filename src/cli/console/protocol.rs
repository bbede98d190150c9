//! What the console's page and server say over the WebSocket. The page sends JSON text
//! messages ([`ClientMessage`]); the server sends JSON text (the session's state every control
//! cycle, replies, the outcome) and binary camera frames: a 4-byte big-endian header length,
//! a JSON [`FrameHeader`], then the JPEG.

use serde::{Deserialize, Serialize};

use crate::control::operator::Jog;

/// Largest tool speed a jog may ask for (m/s): ESTIMATE, a slow teleoperation speed.
pub const JOG_MAX_TOOL_M_S: f64 = 0.1;
/// Largest tool turn rate a jog may ask for (rad/s): ESTIMATE.
pub const JOG_MAX_TOOL_RAD_S: f64 = 0.5;
/// Largest chair speed a jog may ask for (m/s): the `Limiter`'s chair limit.
pub const JOG_MAX_CHAIR_M_S: f64 = 0.5;
/// Largest chair turn rate a jog may ask for (rad/s): the `Limiter`'s chair limit.
pub const JOG_MAX_CHAIR_RAD_S: f64 = 0.6;

/// A message from the page. (Variants without fields are written `V {}` so that a message
/// with fields they do not have is refused too.)
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// The page is alive (every 0.1 s): the dead-man.
    Heartbeat {},
    /// Ask for control of the robot.
    TakeControl {},
    /// Give control up (the robot stops until the next holder releases it).
    LetGo {},
    /// The goal is at this pixel of the latest frame.
    Click {
        /// Column (px, frame pixels).
        u_px: f64,
        /// Row (px, frame pixels).
        v_px: f64,
    },
    /// Halt the robot and hold it at rest (latched).
    Stop {},
    /// Release the latched STOP.
    Release {},
    /// Teleoperate while the pad is held (repeated every 0.1 s).
    Jog {
        /// Tool twist `[vx, vy, vz, wx, wy, wz]` in the arm-base frame (m/s, rad/s).
        tool_twist: [f64; 6],
        /// Chair speed along base_link +x (m/s).
        chair_v_m_s: f64,
        /// Chair turn rate about base_link +z (rad/s).
        chair_omega_rad_s: f64,
    },
    /// The jog pad was let go.
    JogEnd {},
    /// Start the task again (a new run of the scene).
    Restart {},
}

/// Parses one text message from the page; the error says what is wrong with it.
pub fn parse(text: &str) -> Result<ClientMessage, String> {
    serde_json::from_str(text).map_err(|e| format!("not a console message ({e}): {text:.120}"))
}

/// The jog a `Jog` message asks for, when every value is finite and within the jog limits.
pub fn checked_jog(
    tool_twist: [f64; 6],
    chair_v_m_s: f64,
    chair_omega_rad_s: f64,
) -> Result<Jog, String> {
    let named = [
        ("tool_twist[0]", tool_twist[0], JOG_MAX_TOOL_M_S),
        ("tool_twist[1]", tool_twist[1], JOG_MAX_TOOL_M_S),
        ("tool_twist[2]", tool_twist[2], JOG_MAX_TOOL_M_S),
        ("tool_twist[3]", tool_twist[3], JOG_MAX_TOOL_RAD_S),
        ("tool_twist[4]", tool_twist[4], JOG_MAX_TOOL_RAD_S),
        ("tool_twist[5]", tool_twist[5], JOG_MAX_TOOL_RAD_S),
        ("chair_v_m_s", chair_v_m_s, JOG_MAX_CHAIR_M_S),
        ("chair_omega_rad_s", chair_omega_rad_s, JOG_MAX_CHAIR_RAD_S),
    ];
    for (name, value, max) in named {
        if !value.is_finite() || value.abs() > max {
            return Err(format!("jog {name} = {value} is not within +/-{max}"));
        }
    }
    Ok(Jog {
        tool_twist,
        chair_v_m_s,
        chair_omega_rad_s,
    })
}

/// The header of a binary camera-frame message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameHeader {
    /// `frame` (the live eye-in-hand image) or `goal` (the enrolled goal image).
    pub kind: &'static str,
    /// Capture time (s, backend clock).
    pub t_s: f64,
    /// Width (px).
    pub width_px: u32,
    /// Height (px).
    pub height_px: u32,
    /// CamShift's ellipse on this frame, in the approach.
    pub ellipse: Option<Ellipse>,
    /// SIFT's matched pairs `(goal image px, frame px)` on this frame, in the grasp.
    pub matches: Option<Vec<([f64; 2], [f64; 2])>>,
}

/// CamShift's ellipse (frame px).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ellipse {
    /// Centre `[u, v]` (px).
    pub center_px: [f64; 2],
    /// Full width and height (px).
    pub size_px: [f64; 2],
    /// Rotation of the width axis from +u towards +v (deg).
    pub angle_deg: f64,
}

/// One infrared sensor's reading.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IrReading {
    /// The sensor's link.
    pub name: String,
    /// Its output (V).
    pub volts: f64,
    /// The range its model gives (m), `None` out of range.
    pub range_m: Option<f64>,
}

/// The command written this cycle (before the `Limiter`'s clamps).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandView {
    /// Arm joint rates (rad/s), chain order.
    pub arm_rates_rad_s: Vec<f64>,
    /// Chair speed along base_link +x (m/s).
    pub chair_v_m_s: f64,
    /// Chair turn rate about base_link +z (rad/s).
    pub chair_omega_rad_s: f64,
    /// `open`, `close` or `hold`.
    pub gripper: &'static str,
}

/// The thesis's weights of this cycle (approach phase).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeightsView {
    /// Chair translation weight w_x.
    pub w_x: f64,
    /// Chair rotation weight w_phi.
    pub w_phi: f64,
    /// Arm weight w_arm.
    pub w_arm: f64,
}

/// The session's state after one control cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateView {
    /// The observation's time (s, backend clock).
    pub t_s: f64,
    /// The task's phase (`await_selection`, `approach`, ...).
    pub phase: &'static str,
    /// The halt's cause while halted.
    pub halt: Option<String>,
    /// The prompt in words while a selection is awaited.
    pub prompt: Option<String>,
    /// What the session did this cycle (`updated`, `held`, `selected`, ...).
    pub step: &'static str,
    /// Why the robot is held at rest, while it is.
    pub hold: Option<String>,
    /// The latched STOP's reason, while latched.
    pub stop: Option<String>,
    /// The page in control.
    pub holder: Option<u64>,
    /// The controller's distance estimate to the goal (m).
    pub distance_m: Option<f64>,
    /// The gripper IR's range (m).
    pub gripper_ir_m: Option<f64>,
    /// Every IR sensor.
    pub ir: Vec<IrReading>,
    /// Arm joint angles from the encoders (rad).
    pub arm_q_rad: Vec<f64>,
    /// Drive-wheel encoder angles, left then right (rad).
    pub wheel_angles_rad: [f64; 2],
    /// Paddle opening (m).
    pub gripper_opening_m: f64,
    /// Arm joint rates measured from the encoders over the last cycle (rad/s).
    pub arm_rates_rad_s: Vec<f64>,
    /// Chair speed measured from the wheel encoders over the last cycle (m/s).
    pub chair_v_m_s: f64,
    /// Chair turn rate measured from the wheel encoders over the last cycle (rad/s).
    pub chair_omega_rad_s: f64,
    /// The command written.
    pub command: CommandView,
    /// This cycle's weights, in the approach.
    pub weights: Option<WeightsView>,
    /// This cycle's commanded tool twist `[vx, vy, vz, wx, wy, wz]` (m/s, rad/s, arm-base
    /// frame), when the task logged one.
    pub twist: Option<[f64; 6]>,
    /// Simulated seconds per wall second over the latest second (the `--speed` achieved).
    pub speed: Option<f64>,
}

/// A message from the server (text).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// On connecting: the page's id and what it runs.
    Welcome {
        /// This page's id.
        id: u64,
        /// The run, in words (scene or hardware configuration).
        run: String,
        /// The pacing asked for (simulated seconds per wall second), in the simulator.
        speed: Option<f64>,
    },
    /// The state after a control cycle.
    State(Box<StateView>),
    /// The page's message was refused, and nothing moved.
    Refused {
        /// Why.
        reason: String,
    },
    /// Something the person should know (the task refused a selection, control changed).
    Notice {
        /// What.
        text: String,
    },
    /// The run ended.
    Outcome {
        /// Whether the task succeeded.
        success: bool,
        /// How it ended, in words.
        text: String,
    },
    /// A new run is starting (the world is being built).
    Starting,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_parse_and_unknown_ones_are_refused() {
        assert_eq!(parse(r#"{"type":"stop"}"#), Ok(ClientMessage::Stop {}));
        assert_eq!(
            parse(r#"{"type":"click","u_px":10.5,"v_px":20}"#),
            Ok(ClientMessage::Click {
                u_px: 10.5,
                v_px: 20.0
            })
        );
        assert!(parse(r#"{"type":"fly"}"#).is_err());
        assert!(parse(r#"{"type":"stop","speed":1}"#).is_err());
        assert!(parse(r#"{"type":"click","u_px":NaN,"v_px":1}"#).is_err());
        assert!(parse(r#"{"type":"click","u_px":1e999,"v_px":1}"#).is_err());
        assert!(parse("not json").is_err());
    }

    #[test]
    fn jogs_outside_the_limits_are_refused() {
        assert!(checked_jog([0.05, 0.0, 0.0, 0.0, 0.0, 0.0], 0.2, -0.3).is_ok());
        assert!(checked_jog([0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0, 0.0).is_err());
        assert!(checked_jog([0.0; 6], f64::NAN, 0.0).is_err());
        assert!(checked_jog([0.0; 6], 0.0, 5.0).is_err());
        assert!(checked_jog([0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0], 0.0, 0.0).is_err());
    }
}

//! The recording's own messages: what the controller received and answered, exactly (every
//! `f64` as its 8 bytes), on `/observation`, `/command` and `/operator`, plus the views
//! `/ir` and `/controller` for Foxglove's plots.
//!
//! Each message is written with the `foxglove` crate's derived protobuf encoding (field `i` of
//! the struct is protobuf field `i + 1`, every value written, repeated values unpacked) and read
//! back with `prost`, whose tags below follow that numbering; the round-trip tests pin it.

use crate::backend::{CameraFrame, Command, GripperCommand, Observation, StereoFrame};
use crate::control::operator::{Answer, Jog, Prompt};
use crate::control::session::Step;
use crate::model::ARM_DOF;

/// Capture time and size of a camera image; its pixels are the image message of the same tick
/// on the camera's topic.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message)]
pub struct FrameStamp {
    /// Capture time (s, backend clock), exactly as the observation carried it.
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// Width (px).
    #[prost(uint32, tag = "2")]
    pub width_px: u32,
    /// Height (px).
    #[prost(uint32, tag = "3")]
    pub height_px: u32,
}

impl FrameStamp {
    /// The stamp of `frame`.
    pub fn of(frame: &CameraFrame) -> FrameStamp {
        FrameStamp {
            t_s: frame.t_s,
            width_px: frame.width_px,
            height_px: frame.height_px,
        }
    }
}

/// `/observation`: one control tick's [`Observation`] without the images' pixels.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message)]
pub struct ObservationRecord {
    /// Index of the control tick in the run (0 for the first read).
    #[prost(uint64, tag = "1")]
    pub tick: u64,
    /// Time of the reading (s, backend clock).
    #[prost(double, tag = "2")]
    pub t_s: f64,
    /// Arm joint angles (rad), chain order.
    #[prost(double, repeated, packed = "false", tag = "3")]
    pub arm_q_rad: Vec<f64>,
    /// Drive-wheel encoder angles, left then right (rad).
    #[prost(double, repeated, packed = "false", tag = "4")]
    pub wheel_angles_rad: Vec<f64>,
    /// Opening between the gripper paddles (m).
    #[prost(double, tag = "5")]
    pub gripper_opening_m: f64,
    /// Infrared sensor outputs (V), in the order of the model's IR sensors.
    #[prost(double, repeated, packed = "false", tag = "6")]
    pub ir_volts: Vec<f64>,
    /// The eye-in-hand frame of this tick, when one came in.
    #[prost(message, optional, tag = "7")]
    pub camera: Option<FrameStamp>,
    /// The stereo pair's left frame, when a pair came in.
    #[prost(message, optional, tag = "8")]
    pub stereo_left: Option<FrameStamp>,
    /// The stereo pair's right frame, when a pair came in.
    #[prost(message, optional, tag = "9")]
    pub stereo_right: Option<FrameStamp>,
}

impl ObservationRecord {
    /// The record of tick `tick`'s observation `obs`.
    pub fn of(tick: u64, obs: &Observation) -> ObservationRecord {
        ObservationRecord {
            tick,
            t_s: obs.t_s,
            arm_q_rad: obs.arm_q_rad.to_vec(),
            wheel_angles_rad: obs.wheel_angles_rad.to_vec(),
            gripper_opening_m: obs.gripper_opening_m,
            ir_volts: obs.ir_volts.clone(),
            camera: obs.camera.as_ref().map(FrameStamp::of),
            stereo_left: obs.stereo.as_ref().map(|s| FrameStamp::of(&s.left)),
            stereo_right: obs.stereo.as_ref().map(|s| FrameStamp::of(&s.right)),
        }
    }

    /// The observation again, with the images' pixels (`camera`, then the stereo pair) as
    /// recorded on their topics; `None` for a field of the wrong length (its name).
    pub fn observation(
        &self,
        camera: Option<Vec<u8>>,
        stereo: Option<(Vec<u8>, Vec<u8>)>,
    ) -> Result<Observation, &'static str> {
        let frame = |stamp: &FrameStamp, rgb: Vec<u8>| CameraFrame {
            t_s: stamp.t_s,
            width_px: stamp.width_px,
            height_px: stamp.height_px,
            rgb,
        };
        let arm_q_rad: [f64; ARM_DOF] = self
            .arm_q_rad
            .as_slice()
            .try_into()
            .map_err(|_| "arm_q_rad")?;
        let wheel_angles_rad: [f64; 2] = self
            .wheel_angles_rad
            .as_slice()
            .try_into()
            .map_err(|_| "wheel_angles_rad")?;
        let camera = match (&self.camera, camera) {
            (Some(s), Some(rgb)) => Some(frame(s, rgb)),
            (None, _) => None,
            (Some(_), None) => return Err("camera"),
        };
        let stereo = match (&self.stereo_left, &self.stereo_right, stereo) {
            (Some(l), Some(r), Some((lp, rp))) => Some(StereoFrame {
                left: frame(l, lp),
                right: frame(r, rp),
            }),
            (None, None, _) => None,
            _ => return Err("stereo"),
        };
        Ok(Observation {
            t_s: self.t_s,
            arm_q_rad,
            wheel_angles_rad,
            gripper_opening_m: self.gripper_opening_m,
            ir_volts: self.ir_volts.clone(),
            camera,
            stereo,
        })
    }
}

/// The name of a session step, as `/command` records it.
pub fn step_name(step: &Step) -> &'static str {
    match step {
        Step::Updated => "updated",
        Step::Selected(_) => "selected",
        Step::Refused(_) => "refused",
        Step::Jogged(_) => "jogged",
        Step::Waited => "waited",
        Step::NoFrame => "no_frame",
        Step::Held(_) => "held",
    }
}

/// The name of a gripper command, as `/command` records it.
pub fn gripper_name(g: GripperCommand) -> &'static str {
    match g {
        GripperCommand::Open => "open",
        GripperCommand::Close => "close",
        GripperCommand::Hold => "hold",
    }
}

/// `/command`: the controller's command of one tick, before the `Limiter`'s clamps.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message)]
pub struct CommandRecord {
    /// Index of the control tick (that of its observation).
    #[prost(uint64, tag = "1")]
    pub tick: u64,
    /// Time of the tick's observation (s, backend clock).
    #[prost(double, tag = "2")]
    pub t_s: f64,
    /// What the session did: `updated`, `selected`, `refused`, `jogged`, `waited`, `no_frame`.
    #[prost(string, tag = "3")]
    pub step: String,
    /// Arm joint rates (rad/s), chain order.
    #[prost(double, repeated, packed = "false", tag = "4")]
    pub arm_rates_rad_s: Vec<f64>,
    /// Chair linear velocity along base_link +x (m/s).
    #[prost(double, tag = "5")]
    pub chair_v_m_s: f64,
    /// Chair angular velocity about base_link +z (rad/s).
    #[prost(double, tag = "6")]
    pub chair_omega_rad_s: f64,
    /// Gripper action: `open`, `close` or `hold`.
    #[prost(string, tag = "7")]
    pub gripper: String,
    /// Whether the controller wants the next camera frames.
    #[prost(bool, tag = "8")]
    pub camera_wanted: bool,
}

impl CommandRecord {
    /// The record of tick `tick` (observed at `t_s`): what the session did and commanded.
    pub fn of(tick: u64, t_s: f64, step: &Step, c: &Command) -> CommandRecord {
        CommandRecord {
            tick,
            t_s,
            step: step_name(step).to_string(),
            arm_rates_rad_s: c.arm_rates_rad_s.to_vec(),
            chair_v_m_s: c.chair_v_m_s,
            chair_omega_rad_s: c.chair_omega_rad_s,
            gripper: gripper_name(c.gripper).to_string(),
            camera_wanted: c.camera_wanted,
        }
    }

    /// Each compared field of the record, named as in [`Command`], with its value in a form
    /// that tells every bit apart (`f64` through its `{:?}`, which round-trips exactly).
    pub fn fields(&self) -> Vec<(String, String)> {
        let mut out = vec![("step".to_string(), self.step.clone())];
        for (i, r) in self.arm_rates_rad_s.iter().enumerate() {
            out.push((format!("arm_rates_rad_s[{i}]"), exact(*r)));
        }
        out.push(("chair_v_m_s".into(), exact(self.chair_v_m_s)));
        out.push(("chair_omega_rad_s".into(), exact(self.chair_omega_rad_s)));
        out.push(("gripper".into(), self.gripper.clone()));
        out.push(("camera_wanted".into(), self.camera_wanted.to_string()));
        out
    }
}

/// An `f64` as text that tells every bit pattern apart: `{:?}` round-trips finite values
/// exactly; a NaN also shows its bits.
pub fn exact(v: f64) -> String {
    if v.is_nan() {
        format!("NaN(0x{:016x})", v.to_bits())
    } else if v == 0.0 && v.is_sign_negative() {
        "-0.0".to_string()
    } else {
        format!("{v:?}")
    }
}

/// `/operator`: the operator's answer to a prompt, in the tick it was asked.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message)]
pub struct OperatorRecord {
    /// Time of the tick's observation (s, backend clock).
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// The prompt: `select_goal`, or `reselect: <the halt's cause>`.
    #[prost(string, tag = "2")]
    pub prompt: String,
    /// The answer: `select`, `jog`, `wait` or `give_up`.
    #[prost(string, tag = "3")]
    pub answer: String,
    /// The selected pixel's column (px), for `select`.
    #[prost(double, tag = "4")]
    pub u_px: f64,
    /// The selected pixel's row (px), for `select`.
    #[prost(double, tag = "5")]
    pub v_px: f64,
    /// The jog's tool twist in the arm-base frame (m/s, rad/s), for `jog`.
    #[prost(double, repeated, packed = "false", tag = "6")]
    pub tool_twist: Vec<f64>,
    /// The jog's chair linear velocity (m/s), for `jog`.
    #[prost(double, tag = "7")]
    pub chair_v_m_s: f64,
    /// The jog's chair angular velocity (rad/s), for `jog`.
    #[prost(double, tag = "8")]
    pub chair_omega_rad_s: f64,
    /// Why the operator gave up, for `give_up`.
    #[prost(string, tag = "9")]
    pub reason: String,
}

/// The text of a prompt, as `/operator` and `/log` record it.
pub fn prompt_text(p: &Prompt) -> String {
    match p {
        Prompt::SelectGoal => "select_goal".to_string(),
        Prompt::Reselect { reason } => format!("reselect: {reason}"),
    }
}

impl OperatorRecord {
    /// The record of `answer` to `prompt` in the tick observed at `t_s`.
    pub fn of(t_s: f64, prompt: &Prompt, answer: &Answer) -> OperatorRecord {
        let mut r = OperatorRecord {
            t_s,
            prompt: prompt_text(prompt),
            ..OperatorRecord::default()
        };
        match answer {
            Answer::Select((u, v)) => {
                r.answer = "select".into();
                (r.u_px, r.v_px) = (*u, *v);
            }
            Answer::Jog(j) => {
                r.answer = "jog".into();
                r.tool_twist = j.tool_twist.to_vec();
                r.chair_v_m_s = j.chair_v_m_s;
                r.chair_omega_rad_s = j.chair_omega_rad_s;
            }
            Answer::Wait => r.answer = "wait".into(),
            Answer::GiveUp(reason) => {
                r.answer = "give_up".into();
                r.reason = reason.clone();
            }
        }
        r
    }

    /// The answer again; `Err` names the field that does not read back (the answer's name or
    /// the twist's length).
    pub fn answer(&self) -> Result<Answer, &'static str> {
        Ok(match self.answer.as_str() {
            "select" => Answer::Select((self.u_px, self.v_px)),
            "jog" => Answer::Jog(Jog {
                tool_twist: self
                    .tool_twist
                    .as_slice()
                    .try_into()
                    .map_err(|_| "tool_twist")?,
                chair_v_m_s: self.chair_v_m_s,
                chair_omega_rad_s: self.chair_omega_rad_s,
            }),
            "wait" => Answer::Wait,
            "give_up" => Answer::GiveUp(self.reason.clone()),
            _ => return Err("answer"),
        })
    }
}

/// `/ir`: the infrared sensors' outputs and the ranges read from them through each sensor's
/// model (NaN where the output reads no range).
#[derive(Clone, PartialEq, foxglove::Encode)]
pub struct IrRecord {
    /// Time of the reading (s, backend clock).
    pub t_s: f64,
    /// The sensors' links, in the order of the model's IR sensors.
    pub sensors: Vec<String>,
    /// Outputs (V).
    pub volts: Vec<f64>,
    /// Ranges along each beam (m), NaN when none.
    pub range_m: Vec<f64>,
}

/// `/controller`: the task's state after a tick, for plots.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message)]
pub struct ControllerRecord {
    /// Time of the tick's observation (s, backend clock).
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// The phase's name.
    #[prost(string, tag = "2")]
    pub phase: String,
    /// The halt's cause while halted, else empty.
    #[prost(string, tag = "3")]
    pub halt: String,
    /// The approach weight w_x of this tick (eq. 3.1), NaN outside the approach.
    #[prost(double, tag = "4")]
    pub w_x: f64,
    /// The approach weight w_phi of this tick (eq. 3.3), NaN outside the approach.
    #[prost(double, tag = "5")]
    pub w_phi: f64,
    /// The arm weight of this tick (eq. 3.4), NaN outside the approach.
    #[prost(double, tag = "6")]
    pub w_arm: f64,
    /// The commanded tool twist of this tick `[vx, vy, vz, wx, wy, wz]` (m/s, rad/s), empty
    /// when the task logged none.
    #[prost(double, repeated, packed = "false", tag = "7")]
    pub tool_twist: Vec<f64>,
    /// The IBVS feature error norm of the latest matched frame (normalized image units), NaN
    /// before the grasp's first match.
    #[prost(double, tag = "8")]
    pub ibvs_error: f64,
    /// True while IBVS servos to the pre-grasp standoff.
    #[prost(bool, tag = "9")]
    pub ibvs_standoff: bool,
    /// The controller's distance estimate (m, camera to goal face), NaN before a cue.
    #[prost(double, tag = "10")]
    pub distance_m: f64,
    /// The IR cue of this tick's tracked approach frame: the gripper sensor's output through
    /// its model (m), NaN beyond its range or on a tick without one.
    #[prost(double, tag = "11")]
    pub cue_ir_m: f64,
    /// The visual cue of this tick's tracked approach frame: the distance from the goal's
    /// apparent size (m), NaN when it gave none or on a tick without one.
    #[prost(double, tag = "12")]
    pub cue_visual_m: f64,
    /// The potential field's zone headings this approach tick (rad, base_link; the goal's
    /// own heading for its zone), empty outside the approach.
    #[prost(double, repeated, packed = "false", tag = "13")]
    pub zone_heading_rad: Vec<f64>,
    /// Each zone's free distance (m), NaN with nothing in the way.
    #[prost(double, repeated, packed = "false", tag = "14")]
    pub zone_free_m: Vec<f64>,
    /// Each zone's repulsion (dimensionless).
    #[prost(double, repeated, packed = "false", tag = "15")]
    pub zone_repulsion: Vec<f64>,
    /// The zone the goal lies in, -1 outside the approach.
    #[prost(sint32, tag = "16")]
    pub goal_zone: i32,
    /// The goal's bearing from the chair (rad, base_link), NaN outside the approach.
    #[prost(double, tag = "17")]
    pub goal_heading_rad: f64,
    /// The field's decision: `heading`, `blocked`, or empty outside the approach.
    #[prost(string, tag = "18")]
    pub steering: String,
    /// The chosen heading (rad, base_link), NaN unless `heading`.
    #[prost(double, tag = "19")]
    pub steering_heading_rad: f64,
    /// The side of the goal kept to while avoiding: `left`, `right`, or empty.
    #[prost(string, tag = "20")]
    pub side: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Encode;
    use prost::Message;

    fn round_trip<T: Encode + Message + Default + PartialEq + std::fmt::Debug>(m: &T) {
        let mut buf = Vec::new();
        Encode::encode(m, &mut buf).expect("encodes");
        let back = T::decode(buf.as_slice()).expect("decodes");
        assert_eq!(&back, m);
    }

    fn observation() -> Observation {
        let frame = |t_s| CameraFrame {
            t_s,
            width_px: 2,
            height_px: 1,
            rgb: vec![1, 2, 3, 4, 5, 6],
        };
        Observation {
            t_s: 0.1 + 0.2,
            arm_q_rad: [-0.0, 1e-300, f64::MIN_POSITIVE, -1.5, 2.0, 3.25, 0.1],
            wheel_angles_rad: [0.3, -0.7],
            gripper_opening_m: 0.09,
            ir_volts: vec![0.4, 2.9, 1.0 / 3.0],
            camera: Some(frame(0.25)),
            stereo: Some(StereoFrame {
                left: frame(0.2),
                right: frame(0.2),
            }),
        }
    }

    #[test]
    fn observation_round_trips_bit_for_bit() {
        let obs = observation();
        let rec = ObservationRecord::of(7, &obs);
        round_trip(&rec);
        let mut buf = Vec::new();
        Encode::encode(&rec, &mut buf).expect("encodes");
        let back = ObservationRecord::decode(buf.as_slice()).expect("decodes");
        let px = vec![1, 2, 3, 4, 5, 6];
        let again = back
            .observation(Some(px.clone()), Some((px.clone(), px)))
            .expect("complete");
        assert_eq!(again, obs);
        // -0.0 == 0.0, so compare the bits as well.
        let bits = |o: &Observation| o.arm_q_rad.map(f64::to_bits);
        assert_eq!(bits(&again), bits(&obs));
    }

    #[test]
    fn observation_without_its_pixels_names_the_camera() {
        let rec = ObservationRecord::of(0, &observation());
        assert_eq!(rec.observation(None, None), Err("camera"));
    }

    #[test]
    fn command_and_answers_round_trip() {
        let c = Command {
            arm_rates_rad_s: [0.1, -0.0, 0.3, 0.4, 0.5, 0.6, 0.7],
            chair_v_m_s: 0.25,
            chair_omega_rad_s: -0.1,
            gripper: GripperCommand::Close,
            camera_wanted: false,
        };
        round_trip(&CommandRecord::of(3, 0.15, &Step::Updated, &c));
        let prompt = Prompt::Reselect {
            reason: "Blocked".into(),
        };
        for a in [
            Answer::Select((160.5, 120.25)),
            Answer::Jog(Jog {
                tool_twist: [0.1, 0.0, -0.1, 0.0, 0.2, 0.0],
                chair_v_m_s: 0.1,
                chair_omega_rad_s: 0.05,
            }),
            Answer::Wait,
            Answer::GiveUp("out of selections".into()),
        ] {
            let r = OperatorRecord::of(1.0, &prompt, &a);
            round_trip(&r);
            assert_eq!(r.answer(), Ok(a));
        }
    }

    #[test]
    fn controller_state_round_trips() {
        let nan = f64::NAN;
        let r = ControllerRecord {
            t_s: 2.5,
            phase: "approach".into(),
            halt: String::new(),
            w_x: 0.7,
            w_phi: 0.2,
            w_arm: 0.1,
            tool_twist: vec![0.1, 0.0, -0.0, 0.0, 0.0, 0.3],
            ibvs_error: 0.5,
            ibvs_standoff: true,
            distance_m: 1.25,
            cue_ir_m: 0.8,
            cue_visual_m: 1.5,
            zone_heading_rad: vec![-1.0, -0.5, 0.1, 0.5],
            zone_free_m: vec![0.5, 1.0, 2.0, 0.25],
            zone_repulsion: vec![0.0, 1.0, 2.0, 3.0],
            goal_zone: 2,
            goal_heading_rad: 0.1,
            steering: "heading".into(),
            steering_heading_rad: -0.5,
            side: "right".into(),
        };
        round_trip(&r);
        // NaN (none) and -1 (no zone) survive too, bit for bit.
        let none = ControllerRecord {
            cue_ir_m: nan,
            goal_zone: -1,
            ..r
        };
        let mut buf = Vec::new();
        Encode::encode(&none, &mut buf).expect("encodes");
        let back = ControllerRecord::decode(buf.as_slice()).expect("decodes");
        assert_eq!(back.cue_ir_m.to_bits(), nan.to_bits());
        assert_eq!(back.goal_zone, -1);
    }

    #[test]
    fn exact_text_tells_every_bit_apart() {
        assert_ne!(exact(0.0), exact(-0.0));
        assert_ne!(exact(0.1 + 0.2), exact(0.3));
        assert_eq!(exact(0.3).parse::<f64>(), Ok(0.3));
    }
}

//! The console's live view, an [`Observer`] of the session: after every cycle it sends the
//! pages the state (phase, prompt, hold, distance cues, IR, measured velocities, weights, tool
//! twist) and, at most [`MAX_FRAME_HZ`] times a wall second, the camera frame as JPEG (encoded
//! on a thread of its own) with CamShift's ellipse or SIFT's matches when the task computed
//! them on that frame. And the
//! [`Pacer`], which holds the simulator to the wall clock at `--speed`.

use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::hub::Hub;
use super::protocol::{
    CommandView, Ellipse, FrameHeader, IrReading, ServerMessage, StateView, WeightsView,
};
use crate::backend::ir_model::IrSensorModel;
use crate::backend::{CameraFrame, Observation};
use crate::control::odometry::wheel_increment_motion;
use crate::control::operator::Prompt;
use crate::control::session::{Cycle, Observer, Step};
use crate::control::task::{Phase, TaskMachine};
use crate::model::RobotModel;
use crate::record::messages::{gripper_name, step_name};
use crate::trial::plant::TrialPlant;

/// Most camera frames sent per wall second (the thesis processed 320x240 at 15 Hz).
pub const MAX_FRAME_HZ: f64 = 20.0;
/// With no frame from the camera for this long (s, wall clock), the live view renders the
/// simulator's latest skipped frame (the task wants none from the close on).
const LIVE_FRAME_S: f64 = 0.1;
/// JPEG quality of the frames sent (0-100).
const JPEG_QUALITY: u8 = 80;

/// `frame` as JPEG.
pub fn jpeg(frame: &CameraFrame) -> Result<Vec<u8>, image::ImageError> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, JPEG_QUALITY).encode(
        &frame.rgb,
        frame.width_px,
        frame.height_px,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// The prompt in words.
pub fn prompt_text(prompt: &Prompt) -> String {
    match prompt {
        Prompt::SelectGoal => "Click the goal object in the video.".into(),
        Prompt::Reselect { reason } => format!(
            "TARGET LOST, PLEASE RE-SELECT TARGET ({reason}). Teleoperate with the pad if the \
             goal is out of view, then click it."
        ),
    }
}

/// Encodes frames to JPEG and sends them, on a thread of its own (off the control loop): the
/// live view hands it a frame and goes on; a frame that comes while the previous one is still
/// being encoded is dropped.
struct Encoder {
    tx: SyncSender<(FrameHeader, CameraFrame)>,
}

impl Encoder {
    fn start(hub: Arc<Hub>) -> Encoder {
        let (tx, rx) = sync_channel::<(FrameHeader, CameraFrame)>(1);
        std::thread::spawn(move || {
            for (header, frame) in rx {
                match jpeg(&frame) {
                    Ok(bytes) => hub.send_frame(&header, bytes),
                    Err(e) => tracing::warn!(error = %e, "console: a frame did not encode"),
                }
            }
        });
        Encoder { tx }
    }

    /// Whether the frame was taken (not dropped).
    fn send(&self, header: FrameHeader, frame: &CameraFrame) -> bool {
        match self.tx.try_send((header, frame.clone())) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }
}

/// The live view of one run.
pub struct LiveView<'h> {
    hub: &'h Hub,
    encoder: Encoder,
    model: RobotModel,
    ir_models: Vec<IrSensorModel>,
    gripper_ir: Option<usize>,
    /// The previous observation's time, joint angles and wheel angles.
    prev: Option<(f64, Vec<f64>, [f64; 2])>,
    /// When the latest frame was sent (wall) and its capture time (s, backend clock).
    sent: Option<(Instant, f64)>,
    /// A recent (wall, simulated time) pair, for the speed achieved.
    speed_mark: Option<(Instant, f64)>,
    speed: Option<f64>,
}

impl<'h> LiveView<'h> {
    /// The live view of `model`'s robot on the pages of `hub`.
    pub fn new(hub: &'h Arc<Hub>, model: &RobotModel) -> LiveView<'h> {
        LiveView {
            hub,
            encoder: Encoder::start(hub.clone()),
            model: model.clone(),
            ir_models: model
                .sensors
                .ir
                .iter()
                .map(|s| IrSensorModel::new(&s.model))
                .collect(),
            gripper_ir: model.sensors.ir.iter().position(|s| s.link == "ir_gripper"),
            prev: None,
            sent: None,
            speed_mark: None,
            speed: None,
        }
    }

    /// Sends `frame` with the overlays the task computed on it, unless one was sent less than
    /// 1 / [`MAX_FRAME_HZ`] ago (frames SIFT matched are always sent).
    fn frame(&mut self, frame: &CameraFrame, task: &TaskMachine) {
        let now = Instant::now();
        let ellipse = task
            .latest_track()
            .filter(|(t, _)| *t == frame.t_s && *task.phase() != Phase::Done)
            .map(|(_, track)| Ellipse {
                center_px: track.ellipse.center_px,
                size_px: track.ellipse.size_px,
                angle_deg: track.ellipse.angle_deg,
            });
        let matches = task
            .latest_matches()
            .filter(|(t, _)| *t == frame.t_s && *task.phase() == Phase::Grasp)
            .map(|(_, pairs)| pairs.to_vec());
        let due = self.sent.is_none_or(|(wall, _)| {
            now.duration_since(wall) >= Duration::from_secs_f64(1.0 / MAX_FRAME_HZ)
        });
        if !due && matches.is_none() {
            return;
        }
        let header = FrameHeader {
            kind: "frame",
            t_s: frame.t_s,
            width_px: frame.width_px,
            height_px: frame.height_px,
            ellipse,
            matches,
        };
        if self.encoder.send(header, frame) {
            self.sent = Some((now, frame.t_s));
        }
    }

    /// The state after `cycle`.
    fn state(&mut self, cycle: &Cycle<'_>) -> StateView {
        let obs = cycle.obs;
        let task = cycle.task;
        let (arm_rates, chair_v, chair_omega) = self.measured(obs);
        let same = |t: f64| t.to_bits() == obs.t_s.to_bits();
        let control = self.hub.control();
        StateView {
            t_s: obs.t_s,
            phase: task.phase().name(),
            halt: match task.phase() {
                Phase::Halted(h) => Some(format!("{h:?}")),
                _ => None,
            },
            prompt: task.wants_selection().then(|| prompt_text(&task.prompt())),
            step: step_name(cycle.step),
            hold: match cycle.step {
                Step::Held(why) => Some(why.clone()),
                _ => None,
            },
            stop: control.stopped().map(str::to_string),
            holder: control.holder(),
            distance_m: task.distance_estimate_m(),
            gripper_ir_m: self.gripper_ir.and_then(|i| {
                let v = *obs.ir_volts.get(i)?;
                self.ir_models.get(i)?.distance_m(v)
            }),
            ir: self
                .model
                .sensors
                .ir
                .iter()
                .zip(&obs.ir_volts)
                .zip(&self.ir_models)
                .map(|((s, v), m)| IrReading {
                    name: s.link.clone(),
                    volts: *v,
                    range_m: m.distance_m(*v),
                })
                .collect(),
            arm_q_rad: obs.arm_q_rad.to_vec(),
            wheel_angles_rad: obs.wheel_angles_rad,
            gripper_opening_m: obs.gripper_opening_m,
            arm_rates_rad_s: arm_rates,
            chair_v_m_s: chair_v,
            chair_omega_rad_s: chair_omega,
            command: CommandView {
                arm_rates_rad_s: cycle.command.arm_rates_rad_s.to_vec(),
                chair_v_m_s: cycle.command.chair_v_m_s,
                chair_omega_rad_s: cycle.command.chair_omega_rad_s,
                gripper: gripper_name(cycle.command.gripper),
            },
            weights: task
                .weights_log()
                .last()
                .filter(|w| same(w.t_s))
                .map(|w| WeightsView {
                    w_x: w.wx,
                    w_phi: w.wphi,
                    w_arm: w.warm,
                }),
            twist: task
                .velocities_log()
                .last()
                .filter(|v| same(v.t_s))
                .map(|v| v.twist),
            speed: self.speed,
        }
    }

    /// Joint rates, chair speed and turn rate measured from the encoders since the previous
    /// observation (zero on the first).
    fn measured(&mut self, obs: &Observation) -> (Vec<f64>, f64, f64) {
        let q = obs.arm_q_rad.to_vec();
        let out = match &self.prev {
            Some((t, pq, pw)) if obs.t_s > *t => {
                let dt = obs.t_s - t;
                let rates = q.iter().zip(pq).map(|(a, b)| (a - b) / dt).collect();
                let d = [
                    obs.wheel_angles_rad[0] - pw[0],
                    obs.wheel_angles_rad[1] - pw[1],
                ];
                let (ds, dphi) = wheel_increment_motion(&self.model.chair, d);
                (rates, ds / dt, dphi / dt)
            }
            _ => (vec![0.0; q.len()], 0.0, 0.0),
        };
        self.prev = Some((obs.t_s, q, obs.wheel_angles_rad));
        out
    }

    fn track_speed(&mut self, t_s: f64) {
        let now = Instant::now();
        match self.speed_mark {
            Some((wall, t0)) if now.duration_since(wall) >= Duration::from_secs(1) => {
                self.speed = Some((t_s - t0) / now.duration_since(wall).as_secs_f64());
                self.speed_mark = Some((now, t_s));
            }
            Some(_) => {}
            None => self.speed_mark = Some((now, t_s)),
        }
    }
}

impl<P: TrialPlant> Observer<P> for LiveView<'_> {
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        self.hub.observed(cycle.obs.t_s);
        self.track_speed(cycle.obs.t_s);
        let frame_px = cycle.obs.camera.as_ref().map(|f| (f.width_px, f.height_px));
        self.hub
            .control()
            .set_view(cycle.task.wants_selection(), frame_px);
        let state = self.state(cycle);
        self.hub.send(&ServerMessage::State(Box::new(state)));
        match &cycle.obs.camera {
            Some(frame) => self.frame(frame, cycle.task),
            None => {
                let stale = self.sent.is_none_or(|(wall, _)| {
                    wall.elapsed() >= Duration::from_secs_f64(LIVE_FRAME_S)
                });
                if stale {
                    let since = self.sent.map_or(0.0, |(_, t)| t + 1e-9);
                    if let Some(frame) = plant.skipped_frame(since) {
                        self.frame(&frame, cycle.task);
                    }
                }
            }
        }
    }
}

/// Holds the simulated time to the wall clock: after each cycle it sleeps until the wall clock
/// has caught up with `speed` times the simulated time (from the first cycle). When the
/// simulator falls behind by more than a quarter of a second, it starts counting again rather
/// than rushing to catch up.
pub struct Pacer {
    speed: f64,
    period_s: f64,
    anchor: Option<(Instant, f64)>,
}

impl Pacer {
    /// Paced at `speed` simulated seconds per wall second, with the control period `period_s`.
    pub fn new(speed: f64, period_s: f64) -> Pacer {
        Pacer {
            speed,
            period_s,
            anchor: None,
        }
    }
}

impl<P: ?Sized> Observer<P> for Pacer {
    fn written(&mut self, cycle: &Cycle<'_>, _plant: &mut P) {
        let next_t = cycle.obs.t_s + self.period_s;
        let now = Instant::now();
        let (wall0, t0) = *self.anchor.get_or_insert((now, cycle.obs.t_s));
        let due = wall0 + Duration::from_secs_f64(((next_t - t0) / self.speed).max(0.0));
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > Duration::from_millis(250) {
            self.anchor = Some((now, next_t));
        }
    }
}

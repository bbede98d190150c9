//! The Limiter stops runaway commands, joints at their limits, NaNs and silent controllers.

use wmra::backend::{Backend, BackendError, Command, Limiter, LimiterConfig, Observation};
use wmra::model::RobotModel;

/// A backend whose clock advances one period per read, like hardware on the wall clock.
struct Recorder {
    model: RobotModel,
    t: f64,
    q: [f64; 7],
    written: Vec<Command>,
}

impl Recorder {
    fn new(q: [f64; 7]) -> Self {
        Recorder {
            model: RobotModel::load_default().unwrap(),
            t: 0.0,
            q,
            written: Vec::new(),
        }
    }
}

impl Backend for Recorder {
    fn model(&self) -> &RobotModel {
        &self.model
    }
    fn read(&mut self) -> Result<Observation, BackendError> {
        self.t += 0.05;
        Ok(Observation {
            t_s: self.t,
            arm_q_rad: self.q,
            wheel_angles_rad: [0.0; 2],
            gripper_opening_m: 0.0,
            ir_volts: vec![],
            camera: None,
            stereo: None,
        })
    }
    fn write(&mut self, command: &Command) -> Result<(), BackendError> {
        self.written.push(*command);
        Ok(())
    }
}

fn limiter(q: [f64; 7]) -> Limiter<Recorder> {
    Limiter::new(Recorder::new(q), LimiterConfig::default())
}

#[test]
fn runaway_command_is_clamped_to_the_urdf_and_chair_limits() {
    let mut l = limiter([0.5; 7]);
    l.read().unwrap();
    let mut c = Command::stop();
    c.arm_rates_rad_s = [10.0, -10.0, 0.1, 0.0, 0.0, 0.0, 0.0];
    c.chair_v_m_s = 5.0;
    c.chair_omega_rad_s = -3.0;
    l.write(&c).unwrap();
    let sent = l.inner().written.last().unwrap();
    assert_eq!(sent.arm_rates_rad_s[0], 0.2618);
    assert_eq!(sent.arm_rates_rad_s[1], -0.2618);
    assert_eq!(sent.arm_rates_rad_s[2], 0.1);
    assert_eq!((sent.chair_v_m_s, sent.chair_omega_rad_s), (0.5, -0.6));
    assert!(l.report().clamped);
}

#[test]
fn a_joint_at_its_limit_is_stopped_but_may_back_away() {
    let m = RobotModel::load_default().unwrap();
    let mut q = [0.5; 7];
    q[5] = m.arm.joints[5].limits.upper;
    let mut l = limiter(q);
    l.read().unwrap();
    let mut c = Command::stop();
    c.arm_rates_rad_s[5] = 0.2;
    c.arm_rates_rad_s[0] = 0.2;
    l.write(&c).unwrap();
    let sent = *l.inner().written.last().unwrap();
    assert_eq!(sent.arm_rates_rad_s[5], 0.0);
    assert_eq!(sent.arm_rates_rad_s[0], 0.2);
    assert!(l.report().joint_stopped);
    c.arm_rates_rad_s[5] = -0.2;
    l.write(&c).unwrap();
    assert_eq!(l.inner().written.last().unwrap().arm_rates_rad_s[5], -0.2);
}

#[test]
fn a_joint_near_its_limit_stops_exactly_at_it() {
    let m = RobotModel::load_default().unwrap();
    let mut q = [0.5; 7];
    let upper = m.arm.joints[2].limits.upper;
    q[2] = upper - 0.005;
    let mut l = limiter(q);
    l.read().unwrap();
    let mut c = Command::stop();
    c.arm_rates_rad_s[2] = 0.2;
    l.write(&c).unwrap();
    let rate = l.inner().written.last().unwrap().arm_rates_rad_s[2];
    assert!((q[2] + rate * 0.05 - upper).abs() < 1e-12, "rate {rate}");
}

#[test]
fn a_nan_is_rejected_and_the_robot_stopped() {
    let mut l = limiter([0.5; 7]);
    l.read().unwrap();
    let mut c = Command::stop();
    c.chair_v_m_s = 0.3;
    c.arm_rates_rad_s[3] = f64::NAN;
    let err = l.write(&c).unwrap_err();
    assert!(
        matches!(&err, BackendError::NonFinite { field, .. } if field == "arm_rates_rad_s[3]"),
        "{err}"
    );
    assert_eq!(*l.inner().written.last().unwrap(), Command::stop());
}

#[test]
fn a_silent_controller_trips_the_watchdog() {
    let mut l = limiter([0.5; 7]);
    l.read().unwrap();
    let mut c = Command::stop();
    c.chair_v_m_s = 0.4;
    l.write(&c).unwrap();
    assert_eq!(l.inner().written.len(), 1);
    // One period of silence is tolerated, the second is not.
    l.read().unwrap();
    l.read().unwrap();
    assert_eq!(l.inner().written.len(), 1, "tripped too early");
    assert!(!l.report().watchdog);
    l.read().unwrap();
    assert_eq!(l.inner().written.len(), 2);
    assert_eq!(*l.inner().written.last().unwrap(), Command::stop());
    assert!(l.report().watchdog);
}

#[test]
fn the_camera_flag_passes_through_and_a_stop_wants_frames() {
    let mut l = limiter([0.5; 7]);
    l.read().unwrap();
    let mut c = Command::stop();
    assert!(c.camera_wanted, "a stop must keep frames coming");
    c.camera_wanted = false;
    c.chair_v_m_s = 5.0;
    l.write(&c).unwrap();
    let sent = l.inner().written.last().unwrap();
    assert!(!sent.camera_wanted, "the limiter dropped the camera flag");
    assert_eq!(sent.chair_v_m_s, 0.5);
}

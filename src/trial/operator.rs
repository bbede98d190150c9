//! The scripted operator of automated trials: it clicks where the goal object's centre projects
//! in the camera image, read from the simulated world's ground truth through the trial's plant
//! (the controller never sees it). When the goal is out of view it first turns the chair
//! toward it with the joystick (assisted teleoperation); it gives up when out of selections.

use nalgebra::{Isometry3, Point3, Vector3};

use super::plant::TrialPlant;
use crate::backend::{CameraFrame, Observation};
use crate::control::operator::{Answer, Jog, Operator, Prompt};
use crate::model::{scaled_intrinsics, CameraIntrinsics, RobotModel};

/// Turn rate of the scripted operator's joystick when looking for the goal (rad/s).
const LOOK_TURN_RAD_S: f64 = 0.3;
/// How long the scripted operator may teleoperate in all to bring the goal into view (s).
const MAX_TELEOP_S: f64 = 30.0;

/// A scripted operator that clicks the goal's projected centre.
#[derive(Debug)]
pub struct ScriptedOperator<'m> {
    model: &'m RobotModel,
    goal_id: String,
    /// The eye-in-hand camera's native intrinsics.
    native: Option<CameraIntrinsics>,
    max_selections: u32,
    /// The control period (s): how long each jog lasts.
    period_s: f64,
    /// Time spent teleoperating so far (s).
    teleop_s: f64,
    /// How many selections it has made.
    pub selections: u32,
}

impl<'m> ScriptedOperator<'m> {
    /// An operator who selects the object `goal_id` at most `max_selections` times and jogs
    /// for one control period of `period_s` at a time.
    pub fn new(
        model: &'m RobotModel,
        goal_id: &str,
        max_selections: u32,
        period_s: f64,
    ) -> ScriptedOperator<'m> {
        ScriptedOperator {
            model,
            goal_id: goal_id.to_string(),
            native: model.sensors.camera("camera_optical").map(|c| c.intrinsics),
            max_selections,
            period_s,
            teleop_s: 0.0,
            selections: 0,
        }
    }

    /// Whether it has made all the selections it may.
    pub fn out_of_selections(&self) -> bool {
        self.selections >= self.max_selections
    }
}

/// The jog that turns the chair toward a goal whose bearing from the camera's optical axis is
/// `bearing_rad` (counter-clockwise, seen from above).
pub fn look_toward(bearing_rad: f64) -> Jog {
    Jog {
        chair_omega_rad_s: LOOK_TURN_RAD_S * bearing_rad.signum(),
        ..Jog::default()
    }
}

impl<P: TrialPlant> Operator<P> for ScriptedOperator<'_> {
    fn answer(
        &mut self,
        _prompt: &Prompt,
        _obs: &Observation,
        frame: &CameraFrame,
        plant: &P,
    ) -> Answer {
        if self.out_of_selections() {
            return Answer::GiveUp("out of selections".into());
        }
        let (camera, center) = plant.with_world(|world| {
            (
                world.frame_pose(self.model, "camera_optical"),
                world
                    .object_pose(&self.goal_id)
                    .map(|p| Point3::from(p.translation.vector)),
            )
        });
        let k = self
            .native
            .map(|n| scaled_intrinsics(&n, frame.width_px, frame.height_px));
        let click = camera
            .zip(center)
            .zip(k)
            .and_then(|((c, p), k)| project(&c, &k, &p));
        if click.is_none() {
            // Out of view: turn the chair toward it first.
            if let Some((cam, p)) = camera.zip(center) {
                if self.teleop_s < MAX_TELEOP_S {
                    let d = p - Point3::from(cam.translation.vector);
                    let axis = cam.rotation * Vector3::z();
                    let bearing = d.y.atan2(d.x) - axis.y.atan2(axis.x);
                    self.teleop_s += self.period_s;
                    return Answer::Jog(look_toward(bearing.sin().atan2(bearing.cos())));
                }
            }
        }
        match click {
            Some(click) => {
                self.selections += 1;
                Answer::Select(click)
            }
            None => Answer::GiveUp("goal out of the camera's view".into()),
        }
    }
}

/// Pinhole projection of a world point into a camera at `camera_in_world` (optical frame):
/// the pixel, or `None` when the point is behind the camera or outside the image.
pub fn project(
    camera_in_world: &Isometry3<f64>,
    k: &CameraIntrinsics,
    point_world: &Point3<f64>,
) -> Option<(f64, f64)> {
    let p = camera_in_world.inverse_transform_point(point_world);
    if p.z <= 0.05 {
        return None;
    }
    let u = k.fx_px * p.x / p.z + k.cx_px;
    let v = k.fy_px * p.y / p.z + k.cy_px;
    let inside =
        (0.0..f64::from(k.width_px)).contains(&u) && (0.0..f64::from(k.height_px)).contains(&v);
    inside.then_some((u, v))
}

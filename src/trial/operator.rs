//! The scripted operator of automated trials: it clicks where the goal object's centre projects
//! in the camera image. The trial harness computes that point from the simulator's ground truth
//! (the controller never sees it) and hands it over before each prompt.

use nalgebra::{Isometry3, Point3};

use crate::backend::CameraFrame;
use crate::control::operator::{Jog, Operator, Prompt};
use crate::model::CameraIntrinsics;

/// A scripted operator that clicks the point it was given, or, when the goal is out of view,
/// turns the chair toward it with the joystick (assisted teleoperation) first.
#[derive(Debug, Default)]
pub struct ScriptedOperator {
    click: Option<(f64, f64)>,
    jog: Option<Jog>,
    /// How many selections it has made.
    pub selections: u32,
}

/// Turn rate of the scripted operator's joystick when looking for the goal (rad/s).
const LOOK_TURN_RAD_S: f64 = 0.3;

impl ScriptedOperator {
    /// Sets the pixel to click at the next prompt (`None` when the goal is out of view).
    pub fn aim(&mut self, click: Option<(f64, f64)>) {
        self.click = click;
    }

    /// Sets the jog of the next teleoperation cycle: turn the chair toward a goal whose bearing
    /// from the camera's optical axis is `bearing_rad` (counter-clockwise, seen from above).
    pub fn look_toward(&mut self, bearing_rad: f64) {
        self.jog = Some(Jog {
            chair_omega_rad_s: LOOK_TURN_RAD_S * bearing_rad.signum(),
            ..Jog::default()
        });
    }
}

impl Operator for ScriptedOperator {
    fn select(&mut self, _prompt: &Prompt, _frame: &CameraFrame) -> Option<(f64, f64)> {
        let click = self.click.take();
        if click.is_some() {
            self.selections += 1;
        }
        click
    }

    fn teleoperate(&mut self) -> Option<Jog> {
        self.jog.take()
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

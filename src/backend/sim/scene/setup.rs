//! The trial's set-up: the chair's start pose, lights, sensor noise, camera exposure and motion
//! blur, delivery point and the ranges a trial batch may randomize within.

use serde::{Deserialize, Serialize};

/// Pose of the chair's `base_link` (drive-axle midpoint) on the floor at the start of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChairStart {
    /// Position along world x (m); default 0.
    pub x_m: f64,
    /// Position along world y (m); default 0.
    pub y_m: f64,
    /// Heading about world z, 0 facing +x (rad); default 0.
    pub yaw_rad: f64,
}

/// Default light intensity (dimensionless).
fn default_intensity() -> f64 {
    1.0
}

/// Default light colour: white (linear RGB).
fn default_white() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// The default lighting: one white light of intensity 1 at 3 m above the world origin.
pub(super) fn default_lights() -> Vec<Light> {
    vec![Light {
        position_m: [0.0, 0.0, 3.0],
        intensity: default_intensity(),
        color: default_white(),
    }]
}

/// A point light.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Position (m, world frame).
    pub position_m: [f64; 3],
    /// Intensity (dimensionless, >= 0, 1 = nominal room light); default 1.
    #[serde(default = "default_intensity")]
    pub intensity: f64,
    /// Colour (linear RGB, each 0..1); default white.
    #[serde(default = "default_white")]
    pub color: [f64; 3],
}

/// Sensor noise of the simulated devices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Noise {
    /// Standard deviation of the Gaussian noise on each IR sensor's output (V, >= 0); default 0.015.
    pub ir_sigma_v: f64,
    /// Standard deviation of per-pixel camera noise (intensity on a 0..1 scale, >= 0); default 0.
    pub camera_sigma: f64,
}

impl Default for Noise {
    fn default() -> Self {
        Noise {
            ir_sigma_v: 0.015,
            camera_sigma: 0.0,
        }
    }
}

/// Largest exposure gain either way (stops): beyond 8 stops an 8-bit image is all black or white.
pub const MAX_EXPOSURE_EV: f64 = 8.0;
/// Longest shutter time (s): one control period, the furthest back the simulated cameras keep
/// the world's poses (see [`CameraEffects::motion_blur_s`]).
pub const MAX_MOTION_BLUR_S: f64 = 0.05;
/// Fewest and most renders averaged for one motion-blurred frame.
pub const MOTION_BLUR_SAMPLES_RANGE: std::ops::RangeInclusive<u32> = 2..=32;

/// Exposure and motion blur of the simulated cameras (eye-in-hand and stereo pair); the
/// defaults leave the rendered image untouched.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraEffects {
    /// Exposure gain in stops (EV, within ±[`MAX_EXPOSURE_EV`]): every 8-bit sRGB-encoded
    /// value is multiplied by 2^ev and saturates at 255, as a digital gain after the camera's
    /// tone curve; default 0 (no gain).
    pub exposure_ev: f64,
    /// Shutter time (s, 0..=[`MAX_MOTION_BLUR_S`]): a frame taken at t integrates the scene
    /// over [t - shutter, t]; default 0 (an instantaneous, sharp frame).
    pub motion_blur_s: f64,
    /// Renders averaged over the shutter when `motion_blur_s` > 0 (within
    /// [`MOTION_BLUR_SAMPLES_RANGE`]); default 6.
    pub motion_blur_samples: u32,
}

impl Default for CameraEffects {
    fn default() -> Self {
        CameraEffects {
            exposure_ev: 0.0,
            motion_blur_s: 0.0,
            motion_blur_samples: 6,
        }
    }
}

/// Where the gripper delivers the fetched object to the user.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Delivery {
    /// Tool position for delivery (m, in the chair's `base_link` frame); default
    /// [0.55, 0.15, 0.70]: in front of the user at chest height, on the arm's side, high enough
    /// that a held object clears the lap. (On the centre line, [0.5, 0.0, 0.75], the arm's
    /// elbow swept through the user's torso volume in 12 of 30 kitchen trials.)
    pub position_m: [f64; 3],
}

impl Default for Delivery {
    fn default() -> Self {
        Delivery {
            position_m: [0.55, 0.15, 0.70],
        }
    }
}

/// Half-widths of the uniform ranges a trial batch draws around the nominal scenario
/// (see [`Scenario::randomized`](super::Scenario::randomized)). All default to 0 (no change).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Randomize {
    /// Start position: x and y each drawn within ± this (m, >= 0).
    pub start_xy_m: f64,
    /// Start heading drawn within ± this (rad, >= 0).
    pub start_yaw_rad: f64,
    /// Each object's x and y each drawn within ± this (m, >= 0); z is kept.
    pub object_xy_m: f64,
    /// Each object's yaw drawn within ± this (rad, >= 0).
    pub object_yaw_rad: f64,
    /// Each light's intensity drawn within ± this (dimensionless, >= 0), never below 0.
    pub light_intensity: f64,
    /// IR noise sigma drawn within ± this (V, >= 0), never below 0.
    pub ir_sigma_v: f64,
}

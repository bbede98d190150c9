//! Scenario files (scenes/*.toml): world, objects, start pose, lights, noise, camera effects, task.
//!
//! A [`Scenario`] is everything a trial needs besides the robot: the static world (floor,
//! walls, furniture, obstacles), the graspable objects, the chair's start pose, the lights, the
//! sensor noise, the cameras' exposure and motion blur, the goal object, the delivery point and the ranges a trial batch randomizes
//! within, with the seed, and the faults a trial injects (`[faults]`). Units are SI, frames REP-103 (world: x forward, y left, z up, floor at
//! z = 0). [`Scenario::load`] parses and validates; [`Scenario::save`] writes every field,
//! defaults included, so a saved scenario documents itself.
//!
//! A minimal file:
//!
//! ```toml
//! name = "demo"
//! seed = 1
//! goal_object = "cup"
//!
//! [[objects]]
//! id = "cup"
//! shape = { kind = "cylinder", radius_m = 0.04, height_m = 0.10 }
//! mass_kg = 0.25
//! texture = { pattern = 3 }
//! position_m = [2.0, 0.0, 0.0]
//! ```

mod distribution;
mod error;
mod faults;
mod generate;
mod geometry;
mod object;
mod randomize;
mod seed;
mod setup;
mod validate;
mod world;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model::data;

pub use distribution::{
    DistractorDist, Distribution, GoalDist, LabelDist, LightingDist, NoiseDist, ObstacleDist,
    Range, RoomDist, StartDist, SupportDist,
};
pub use error::ScenarioError;
pub use faults::{Fault, Faults, ScheduledFault, FAULT_PHASES};
pub use generate::{GOAL_ID, SUPPORT_ID};
pub use geometry::{
    SolidBox, CHAIR_FOOTPRINT_X_M, CHAIR_FOOTPRINT_Y_M, SHELF_PANEL_THICKNESS_M, TABLE_LEG_SIDE_M,
    TABLE_TOP_THICKNESS_M,
};
pub use object::{GraspableObject, ObjectShape, Texture};
pub use setup::{
    CameraEffects, ChairStart, Delivery, Light, Noise, Randomize, MAX_EXPOSURE_EV,
    MAX_MOTION_BLUR_S, MOTION_BLUR_SAMPLES_RANGE,
};
pub use world::{Floor, Furniture, FurnitureKind, StaticBox};

/// Everything a trial needs besides the robot. Plain values, freely cloned and compared;
/// obtained valid from [`Scenario::load`] / [`Scenario::from_toml_str`].
///
/// Scalars come first and tables last so that the TOML written by [`Scenario::to_toml_string`]
/// reads top-down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the scenario, e.g. `"kitchen"`.
    pub name: String,
    /// Seed of every random draw in a trial (sensor noise, randomization).
    #[serde(with = "seed")]
    pub seed: u64,
    /// Id of the object to fetch; must name one of `objects`.
    pub goal_object: String,
    /// The floor plane (z = 0); default friction 0.8, 12 x 12 m.
    #[serde(default)]
    pub floor: Floor,
    /// Pose of the chair's `base_link` on the floor at the start (world frame); default origin, facing +x.
    #[serde(default)]
    pub start: ChairStart,
    /// Sensor noise; default IR 0.015 V, camera 0.
    #[serde(default)]
    pub noise: Noise,
    /// Exposure and motion blur of the simulated cameras; default none (0 EV, 0 s shutter).
    #[serde(default)]
    pub camera: CameraEffects,
    /// Where the object is handed to the user (chair `base_link` frame).
    #[serde(default)]
    pub delivery: Delivery,
    /// Ranges a trial batch may randomize within; default all 0.
    #[serde(default)]
    pub randomize: Randomize,
    /// Point lights (world frame); default one white light 3 m above the origin.
    #[serde(default = "setup::default_lights")]
    pub lights: Vec<Light>,
    /// Walls of the room (world frame); default none.
    #[serde(default)]
    pub walls: Vec<StaticBox>,
    /// Furniture on the floor (world frame); default none.
    #[serde(default)]
    pub furniture: Vec<Furniture>,
    /// Other fixed boxes in the way (world frame); default none.
    #[serde(default)]
    pub obstacles: Vec<StaticBox>,
    /// Objects that can be grasped (world frame).
    pub objects: Vec<GraspableObject>,
    /// Faults the simulator injects during a trial (docs/scenes.md); default none.
    #[serde(default)]
    pub faults: Faults,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let (text, origin) = data::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Scenario::from_toml_str(&origin.path_for_messages(path), &text)
    }

    /// Parses and validates scenario TOML; `path_for_messages` names the file in errors.
    pub fn from_toml_str(path_for_messages: &Path, text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: path_for_messages.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.validate(path_for_messages)?;
        Ok(s)
    }

    /// Checks a scenario (as [`Scenario::load`] does): numbers finite and in range, ids unique,
    /// the goal present, the chair's start footprint clear of static boxes and objects, every
    /// object resting on the floor or on a static box. `path_for_messages` names the file in errors.
    pub fn validate(&self, path_for_messages: &Path) -> Result<(), ScenarioError> {
        validate::validate(self, path_for_messages)
    }

    /// The scenario as TOML, every field written out including defaults.
    pub fn to_toml_string(&self) -> String {
        // Every field is a string, a float, a bool-free struct or a seed the `seed` helper
        // writes as an integer or a string, all of which TOML represents.
        let body = toml::to_string(self).expect("a Scenario is always representable in TOML");
        format!("# wmra scenario; every field written out, defaults included.\n\n{body}")
    }

    /// Writes [`Scenario::to_toml_string`] to `path`.
    pub fn save(&self, path: &Path) -> Result<(), ScenarioError> {
        std::fs::write(path, self.to_toml_string()).map_err(|source| ScenarioError::Write {
            file: path.to_path_buf(),
            source,
        })
    }

    /// The goal object, `None` only for a hand-built scenario that was never validated
    /// ([`Scenario::load`] and [`Scenario::validate`] check that it exists).
    pub fn goal(&self) -> Option<&GraspableObject> {
        self.objects.iter().find(|o| o.id == self.goal_object)
    }
}

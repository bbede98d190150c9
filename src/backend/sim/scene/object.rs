//! Objects the arm can grasp.

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

/// Default friction of an object's surface (dimensionless).
fn default_object_friction() -> f64 {
    0.9
}

/// A rigid object resting on the floor or on a static box, free to be picked up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspableObject {
    /// Unique id among all walls, obstacles, furniture and objects.
    pub id: String,
    /// Its geometry, in its own frame (z up through the centre of its base).
    pub shape: ObjectShape,
    /// Mass (kg, > 0).
    pub mass_kg: f64,
    /// Coulomb friction coefficient of its surface (dimensionless, >= 0); default 0.9.
    #[serde(default = "default_object_friction")]
    pub friction: f64,
    /// What the camera sees on its faces.
    pub texture: Texture,
    /// Centre of the object's base, where it touches its support (m, world frame).
    pub position_m: [f64; 3],
    /// Rotation about world z (rad); default 0.
    #[serde(default)]
    pub yaw_rad: f64,
}

impl GraspableObject {
    /// Height of the object along its z axis (m).
    pub fn height_m(&self) -> f64 {
        match self.shape {
            ObjectShape::Box { size_m } => size_m[2],
            ObjectShape::Cylinder { height_m, .. } => height_m,
        }
    }

    /// Pose of the centre of the object's volume in the world frame: the base position raised
    /// by half the height, rotated by `yaw_rad` about z.
    pub fn pose(&self) -> Isometry3<f64> {
        let [x, y, z] = self.position_m;
        Isometry3::new(
            Vector3::new(x, y, z + 0.5 * self.height_m()),
            Vector3::z() * self.yaw_rad,
        )
    }
}

/// Geometry of a graspable object. In TOML an inline table tagged by `kind`:
/// `shape = { kind = "box", size_m = [0.07, 0.19, 0.27] }` or
/// `shape = { kind = "cylinder", radius_m = 0.04, height_m = 0.10 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObjectShape {
    /// A rectangular box.
    Box {
        /// Full edge lengths along the object's x, y, z (m, > 0).
        size_m: [f64; 3],
    },
    /// An upright cylinder, its axis along the object's z.
    Cylinder {
        /// Radius (m, > 0).
        radius_m: f64,
        /// Height along z (m, > 0).
        height_m: f64,
    },
}

/// What the camera sees on an object. In TOML a one-key inline table:
/// `texture = { pattern = 7 }` (a procedural pattern from that seed) or
/// `texture = { file = "textures/cereal.png" }` (an image, path relative to the scenario file's directory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "TextureToml", into = "TextureToml")]
pub enum Texture {
    /// A procedural pattern, reproducible from its seed.
    Pattern {
        /// Seed of the pattern generator.
        seed: u64,
    },
    /// An image file.
    File {
        /// Path of the image, relative to the scenario file's directory.
        path: String,
    },
}

/// The TOML shape of [`Texture`].
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum TextureToml {
    Pattern(#[serde(with = "super::seed")] u64),
    File(String),
}

impl From<TextureToml> for Texture {
    fn from(t: TextureToml) -> Self {
        match t {
            TextureToml::Pattern(seed) => Texture::Pattern { seed },
            TextureToml::File(path) => Texture::File { path },
        }
    }
}

impl From<Texture> for TextureToml {
    fn from(t: Texture) -> Self {
        match t {
            Texture::Pattern { seed } => TextureToml::Pattern(seed),
            Texture::File { path } => TextureToml::File(path),
        }
    }
}

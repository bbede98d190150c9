//! The static world: floor, walls, obstacles and furniture.

use serde::{Deserialize, Serialize};

/// The floor: a horizontal plane at z = 0, a rectangle centred on the world origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Floor {
    /// Coulomb friction coefficient of the floor (dimensionless, >= 0); default 0.8.
    pub friction: f64,
    /// Floor extent along world x and y (m), centred on the world origin; default [12, 12].
    pub size_m: [f64; 2],
}

impl Default for Floor {
    fn default() -> Self {
        Floor {
            friction: 0.8,
            size_m: [12.0, 12.0],
        }
    }
}

/// Default colour of walls and obstacles: light grey (linear RGB, 0..1).
fn default_box_color() -> [f64; 3] {
    [0.7, 0.7, 0.7]
}

/// Default colour of furniture: a mid wood brown (linear RGB, 0..1).
fn default_furniture_color() -> [f64; 3] {
    [0.55, 0.38, 0.22]
}

/// A fixed box standing in the world: a wall or an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticBox {
    /// Unique id among all walls, obstacles, furniture and objects.
    pub id: String,
    /// Centre of the box's volume (m, world frame).
    pub center_m: [f64; 3],
    /// Full edge lengths along the box's own x, y, z (m, > 0).
    pub size_m: [f64; 3],
    /// Rotation about world z (rad, counter-clockwise seen from above); default 0.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Colour (linear RGB, each 0..1); default light grey.
    #[serde(default = "default_box_color")]
    pub color: [f64; 3],
}

/// What a piece of furniture is; decides how it is decomposed into boxes
/// (see [`Scenario::static_boxes`](super::Scenario::static_boxes)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FurnitureKind {
    /// A table: a top 0.03 m thick on four 0.05 m square legs at its corners.
    Table,
    /// An open shelf unit: two side panels, a back panel at its local +y side, one board at each
    /// of `shelf_heights_m` and a top board. The open front faces the unit's local -y.
    Shelf,
    /// A kitchen counter: one solid box.
    Counter,
}

/// A piece of furniture standing on the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Furniture {
    /// Unique id among all walls, obstacles, furniture and objects.
    pub id: String,
    /// What it is: `"table"`, `"shelf"` or `"counter"`.
    pub kind: FurnitureKind,
    /// Centre of its footprint on the floor (m, world x and y).
    pub position_m: [f64; 2],
    /// Rotation about world z (rad); default 0.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Overall width along its own x, depth along its own y, height along z (m, > 0).
    pub size_m: [f64; 3],
    /// Colour (linear RGB, each 0..1); default wood brown.
    #[serde(default = "default_furniture_color")]
    pub color: [f64; 3],
    /// Shelves only: the heights of the boards' top surfaces above the floor (m); the top board
    /// at `size_m[2]` is always there and is not listed. Default empty.
    #[serde(default)]
    pub shelf_heights_m: Vec<f64>,
}

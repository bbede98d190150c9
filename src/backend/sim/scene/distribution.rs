//! The declared distribution of generated scenes (`scenes/distribution.toml`): every range the
//! scene generator ([`Distribution::generate`](super::Distribution::generate)) samples from.
//!
//! Ranges are `[min, max]` pairs, drawn uniformly; counts are `[min, max]` integers, inclusive;
//! fractions are probabilities (0..1). Units SI; angles in rad. Every field has a default, so a
//! file lists only what it changes; [`Distribution::load`] validates and names the file, field
//! and value of anything out of range.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FurnitureKind, ScenarioError};
use crate::model::data;

/// A uniform range `[min, max]` (units as the field says).
pub type Range = [f64; 2];

/// Everything the generator samples from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Distribution {
    /// The room around the support.
    pub room: RoomDist,
    /// The piece of furniture the goal stands on.
    pub support: SupportDist,
    /// The goal object.
    pub goal: GoalDist,
    /// The goal's and distractors' labels.
    pub labels: LabelDist,
    /// The chair's start pose relative to the goal.
    pub start: StartDist,
    /// Other objects on the support.
    pub distractors: DistractorDist,
    /// Boxes on the floor in or beside the chair's path.
    pub obstacles: ObstacleDist,
    /// Lights.
    pub lighting: LightingDist,
    /// Sensor noise and camera effects.
    pub noise: NoiseDist,
}

/// The room: four walls around everything, rotated with the support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoomDist {
    /// Free floor kept around the chair's start and the path (m) on the sides with no support.
    pub margin_m: Range,
    /// Wall height (m).
    pub wall_height_m: f64,
    /// Probability that the support stands with its back against a wall (else free-standing,
    /// `free_gap_m` from the wall).
    pub against_wall_fraction: f64,
    /// Gap between a free-standing support's back and the wall behind it (m).
    pub free_gap_m: Range,
}

impl Default for RoomDist {
    fn default() -> Self {
        RoomDist {
            margin_m: [0.8, 2.0],
            wall_height_m: 2.4,
            against_wall_fraction: 0.5,
            free_gap_m: [0.3, 1.2],
        }
    }
}

/// The support: a table, counter or shelf unit; its front (local -y) faces the chair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupportDist {
    /// Kinds drawn from, each equally likely.
    pub kinds: Vec<FurnitureKind>,
    /// Height of the surface the goal stands on (m): the top of a table or counter, a board
    /// of a shelf.
    pub top_height_m: Range,
    /// Width along the front edge (m).
    pub width_m: Range,
    /// Depth front to back (m) of a table or counter.
    pub depth_m: Range,
    /// Depth of a shelf unit (m).
    pub shelf_depth_m: Range,
    /// Clear height above a shelf board the goal stands on, to the board above (m).
    pub shelf_clearance_m: Range,
    /// The support's yaw in the world (rad); the whole room turns with it.
    pub yaw_rad: Range,
    /// Colours drawn from (linear RGB, each 0..1), each equally likely.
    pub colors: Vec<[f64; 3]>,
}

impl Default for SupportDist {
    fn default() -> Self {
        SupportDist {
            kinds: vec![
                FurnitureKind::Table,
                FurnitureKind::Counter,
                FurnitureKind::Shelf,
            ],
            top_height_m: [0.45, 1.0],
            width_m: [0.8, 1.6],
            depth_m: [0.5, 0.9],
            shelf_depth_m: [0.3, 0.45],
            shelf_clearance_m: [0.4, 0.55],
            yaw_rad: [-std::f64::consts::PI, std::f64::consts::PI],
            colors: vec![
                [0.55, 0.38, 0.22],
                [0.62, 0.45, 0.30],
                [0.85, 0.82, 0.75],
                [0.30, 0.30, 0.32],
                [0.75, 0.75, 0.78],
                [0.35, 0.45, 0.55],
            ],
        }
    }
}

/// The goal object: a box or an upright cylinder that fits the gripper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalDist {
    /// Probability that the goal is a box (else a cylinder).
    pub box_fraction: f64,
    /// Width across the paddles (m): a box's face toward the chair, a cylinder's diameter.
    pub across_m: Range,
    /// A box's depth along the approach (m).
    pub depth_m: Range,
    /// Height (m).
    pub height_m: Range,
    /// Mass (kg).
    pub mass_kg: Range,
    /// Yaw of the goal's face away from facing the chair's start (rad).
    pub yaw_from_facing_rad: Range,
    /// Distance of the goal's centre behind the support's front edge (m), beyond half its depth.
    pub setback_m: Range,
    /// Offset of the goal along the front edge from its middle, as a fraction of the usable
    /// half-width (-1..1).
    pub along_fraction: Range,
}

impl Default for GoalDist {
    fn default() -> Self {
        GoalDist {
            box_fraction: 0.6,
            across_m: [0.04, 0.08],
            depth_m: [0.04, 0.20],
            height_m: [0.10, 0.30],
            mass_kg: [0.1, 0.8],
            yaw_from_facing_rad: [-35f64.to_radians(), 35f64.to_radians()],
            setback_m: [0.03, 0.10],
            along_fraction: [-0.6, 0.6],
        }
    }
}

/// Labels: the procedural patterns and photographs (image files).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabelDist {
    /// Folder of the label images, relative to the distribution file's folder.
    pub dir: String,
    /// Photographs in `dir` (file names).
    pub photos: Vec<String>,
    /// Low-texture faces in `dir`: a plain field with a logo (file names).
    pub logos: Vec<String>,
    /// Probability of a photograph.
    pub photo_fraction: f64,
    /// Probability of a logo (the rest are procedural patterns).
    pub logo_fraction: f64,
}

impl Default for LabelDist {
    fn default() -> Self {
        LabelDist {
            dir: "labels".into(),
            photos: Vec::new(),
            logos: Vec::new(),
            photo_fraction: 0.0,
            logo_fraction: 0.0,
        }
    }
}

/// The chair's start: where it stands and where it looks, relative to the goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StartDist {
    /// Distance from the chair's `base_link` to the goal (m).
    pub distance_m: Range,
    /// Angle of the chair's position off the support's front normal, seen from the goal (rad).
    pub approach_angle_rad: Range,
    /// The goal's bearing from the chair's heading (rad); beyond the camera's half-angle the
    /// scripted operator turns the chair first.
    pub bearing_rad: Range,
}

impl Default for StartDist {
    fn default() -> Self {
        StartDist {
            distance_m: [1.0, 4.0],
            approach_angle_rad: [-30f64.to_radians(), 30f64.to_radians()],
            bearing_rad: [-40f64.to_radians(), 40f64.to_radians()],
        }
    }
}

/// Distractors: other objects on the goal's support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistractorDist {
    /// How many (inclusive).
    pub count: [u32; 2],
    /// Probability that a distractor wears the goal's own label (a look-alike: same hue).
    pub same_label_fraction: f64,
    /// Probability that a distractor stands beside the goal at `beside_m` (else anywhere free).
    pub beside_fraction: f64,
    /// Centre-to-centre distance of a distractor beside the goal, along the front edge (m).
    pub beside_m: Range,
}

impl Default for DistractorDist {
    fn default() -> Self {
        DistractorDist {
            count: [0, 6],
            same_label_fraction: 0.25,
            beside_fraction: 0.3,
            beside_m: [0.10, 0.15],
        }
    }
}

/// Obstacles: boxes on the floor in or beside the chair's path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleDist {
    /// How many (inclusive).
    pub count: [u32; 2],
    /// Where along the start-to-goal line (fraction, 0 at the start).
    pub along_fraction: Range,
    /// Offset sideways from that line (m, either side).
    pub lateral_m: Range,
    /// Edge length of its footprint (m).
    pub size_m: Range,
    /// Height (m).
    pub height_m: Range,
}

impl Default for ObstacleDist {
    fn default() -> Self {
        ObstacleDist {
            count: [0, 2],
            along_fraction: [0.3, 0.6],
            lateral_m: [0.0, 0.8],
            size_m: [0.25, 0.5],
            height_m: [0.3, 1.0],
        }
    }
}

/// Lights: one to three ceiling lights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingDist {
    /// How many lights (inclusive).
    pub count: [u32; 2],
    /// Each light's intensity (1 = the shipped scenes' nominal light).
    pub intensity: Range,
    /// Height of the lights (m).
    pub height_m: Range,
    /// Probability that a light is coloured (each channel drawn within `tint`), else white.
    pub colored_fraction: f64,
    /// Channel range of a coloured light (0..1).
    pub tint: Range,
}

impl Default for LightingDist {
    fn default() -> Self {
        LightingDist {
            count: [1, 3],
            intensity: [0.3, 1.5],
            height_m: [2.2, 2.6],
            colored_fraction: 0.3,
            tint: [0.6, 1.0],
        }
    }
}

/// Sensor noise and camera effects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseDist {
    /// Gaussian noise on each IR output (V).
    pub ir_sigma_v: Range,
    /// Per-pixel camera noise (0..1 intensity).
    pub camera_sigma: Range,
    /// Exposure gain (EV).
    pub exposure_ev: Range,
    /// Probability of motion blur.
    pub motion_blur_fraction: f64,
    /// Shutter time when blurred (s).
    pub motion_blur_s: Range,
    /// Renders averaged per blurred frame.
    pub motion_blur_samples: u32,
}

impl Default for NoiseDist {
    fn default() -> Self {
        NoiseDist {
            ir_sigma_v: [0.005, 0.040],
            camera_sigma: [0.0, 0.03],
            exposure_ev: [-1.0, 1.0],
            motion_blur_fraction: 0.3,
            motion_blur_s: [0.0, 0.05],
            motion_blur_samples: 4,
        }
    }
}

/// Builds errors that name the distribution file.
struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn err(&self, field: &str, problem: String) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            problem,
        }
    }

    /// `[min, max]` finite, ordered and within `lo..=hi`.
    fn range(&self, field: &str, r: Range, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        if !(r[0].is_finite() && r[1].is_finite()) || r[0] > r[1] || r[0] < lo || r[1] > hi {
            return Err(self.err(
                field,
                format!(
                    "must be [min, max] with {lo} <= min <= max <= {hi}, got [{}, {}]",
                    r[0], r[1]
                ),
            ));
        }
        Ok(())
    }

    fn count(&self, field: &str, c: [u32; 2], hi: u32) -> Result<(), ScenarioError> {
        if c[0] > c[1] || c[1] > hi {
            return Err(self.err(
                field,
                format!(
                    "must be [min, max] with min <= max <= {hi}, got [{}, {}]",
                    c[0], c[1]
                ),
            ));
        }
        Ok(())
    }

    fn fraction(&self, field: &str, p: f64) -> Result<(), ScenarioError> {
        self.range(field, [p, p], 0.0, 1.0)
    }
}

impl Distribution {
    /// Reads, parses and validates a distribution file.
    pub fn load(path: &Path) -> Result<Distribution, ScenarioError> {
        let (text, origin) = data::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Distribution::from_toml_str(&origin.path_for_messages(path), &text)
    }

    /// Parses and validates distribution TOML; `path_for_messages` names the file in errors.
    pub fn from_toml_str(
        path_for_messages: &Path,
        text: &str,
    ) -> Result<Distribution, ScenarioError> {
        let d: Distribution = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: path_for_messages.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        d.validate(path_for_messages)?;
        Ok(d)
    }

    /// Checks every range is ordered and physically sensible; names the field and value.
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let c = Check { file };
        let big = 100.0;
        c.range("room.margin_m", self.room.margin_m, 0.5, big)?;
        c.range("room.wall_height_m", [self.room.wall_height_m; 2], 0.5, big)?;
        c.fraction(
            "room.against_wall_fraction",
            self.room.against_wall_fraction,
        )?;
        c.range("room.free_gap_m", self.room.free_gap_m, 0.0, big)?;
        let s = &self.support;
        if s.kinds.is_empty() {
            return Err(c.err(
                "support.kinds",
                "must name at least one kind, got []".into(),
            ));
        }
        c.range("support.top_height_m", s.top_height_m, 0.05, 2.0)?;
        c.range("support.width_m", s.width_m, 0.3, big)?;
        c.range("support.depth_m", s.depth_m, 0.3, big)?;
        c.range("support.shelf_depth_m", s.shelf_depth_m, 0.2, big)?;
        c.range("support.shelf_clearance_m", s.shelf_clearance_m, 0.2, big)?;
        c.range("support.yaw_rad", s.yaw_rad, -big, big)?;
        if s.colors.is_empty() {
            return Err(c.err(
                "support.colors",
                "must list at least one colour, got []".into(),
            ));
        }
        for (i, col) in s.colors.iter().enumerate() {
            for (k, &x) in col.iter().enumerate() {
                c.fraction(&format!("support.colors[{i}][{k}]"), x)?;
            }
        }
        let g = &self.goal;
        c.fraction("goal.box_fraction", g.box_fraction)?;
        c.range("goal.across_m", g.across_m, 0.01, 0.2)?;
        c.range("goal.depth_m", g.depth_m, 0.01, 0.5)?;
        c.range("goal.height_m", g.height_m, 0.02, 0.6)?;
        c.range("goal.mass_kg", g.mass_kg, 0.01, 5.0)?;
        c.range(
            "goal.yaw_from_facing_rad",
            g.yaw_from_facing_rad,
            -std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_4,
        )?;
        c.range("goal.setback_m", g.setback_m, 0.0, 1.0)?;
        c.range("goal.along_fraction", g.along_fraction, -1.0, 1.0)?;
        let l = &self.labels;
        c.fraction("labels.photo_fraction", l.photo_fraction)?;
        c.fraction("labels.logo_fraction", l.logo_fraction)?;
        c.fraction(
            "labels.photo_fraction + labels.logo_fraction",
            l.photo_fraction + l.logo_fraction,
        )?;
        if l.photo_fraction > 0.0 && l.photos.is_empty() {
            return Err(c.err(
                "labels.photos",
                format!(
                    "must list files when labels.photo_fraction is {}, got []",
                    l.photo_fraction
                ),
            ));
        }
        if l.logo_fraction > 0.0 && l.logos.is_empty() {
            return Err(c.err(
                "labels.logos",
                format!(
                    "must list files when labels.logo_fraction is {}, got []",
                    l.logo_fraction
                ),
            ));
        }
        c.range("start.distance_m", self.start.distance_m, 0.5, 20.0)?;
        c.range(
            "start.approach_angle_rad",
            self.start.approach_angle_rad,
            -1.4,
            1.4,
        )?;
        c.range(
            "start.bearing_rad",
            self.start.bearing_rad,
            -std::f64::consts::PI,
            std::f64::consts::PI,
        )?;
        let d = &self.distractors;
        c.count("distractors.count", d.count, 20)?;
        c.fraction("distractors.same_label_fraction", d.same_label_fraction)?;
        c.fraction("distractors.beside_fraction", d.beside_fraction)?;
        c.range("distractors.beside_m", d.beside_m, 0.0, 1.0)?;
        let o = &self.obstacles;
        c.count("obstacles.count", o.count, 10)?;
        c.range("obstacles.along_fraction", o.along_fraction, 0.0, 1.0)?;
        c.range("obstacles.lateral_m", o.lateral_m, 0.0, big)?;
        c.range("obstacles.size_m", o.size_m, 0.05, 3.0)?;
        c.range("obstacles.height_m", o.height_m, 0.05, 3.0)?;
        let li = &self.lighting;
        c.count("lighting.count", li.count, 8)?;
        if li.count[0] == 0 {
            return Err(c.err(
                "lighting.count",
                format!(
                    "must have at least one light, got [{}, {}]",
                    li.count[0], li.count[1]
                ),
            ));
        }
        c.range("lighting.intensity", li.intensity, 0.0, 10.0)?;
        c.range("lighting.height_m", li.height_m, 0.5, 10.0)?;
        c.fraction("lighting.colored_fraction", li.colored_fraction)?;
        c.range("lighting.tint", li.tint, 0.0, 1.0)?;
        let n = &self.noise;
        c.range("noise.ir_sigma_v", n.ir_sigma_v, 0.0, 1.0)?;
        c.range("noise.camera_sigma", n.camera_sigma, 0.0, 1.0)?;
        c.range(
            "noise.exposure_ev",
            n.exposure_ev,
            -super::MAX_EXPOSURE_EV,
            super::MAX_EXPOSURE_EV,
        )?;
        c.fraction("noise.motion_blur_fraction", n.motion_blur_fraction)?;
        c.range(
            "noise.motion_blur_s",
            n.motion_blur_s,
            0.0,
            super::MAX_MOTION_BLUR_S,
        )?;
        if !super::MOTION_BLUR_SAMPLES_RANGE.contains(&n.motion_blur_samples) {
            return Err(c.err(
                "noise.motion_blur_samples",
                format!(
                    "must be within {}..={}, got {}",
                    super::MOTION_BLUR_SAMPLES_RANGE.start(),
                    super::MOTION_BLUR_SAMPLES_RANGE.end(),
                    n.motion_blur_samples
                ),
            ));
        }
        Ok(())
    }
}

//! The scenario's solid geometry: static boxes for colliders and rendering, and the 2-D
//! footprints used to check the chair's start pose.

use nalgebra::{Isometry3, Vector2, Vector3};

use super::{ChairStart, Furniture, FurnitureKind, GraspableObject, ObjectShape, Scenario};

/// Thickness of a table top (m).
pub const TABLE_TOP_THICKNESS_M: f64 = 0.03;
/// Side of a table leg's square cross-section (m).
pub const TABLE_LEG_SIDE_M: f64 = 0.05;
/// Thickness of a shelf unit's panels and boards (m).
pub const SHELF_PANEL_THICKNESS_M: f64 = 0.02;
/// The chair's floor footprint along its `base_link` x: from behind the axle to the footrest (m).
pub const CHAIR_FOOTPRINT_X_M: [f64; 2] = [-0.45, 0.70];
/// The chair's floor footprint along its `base_link` y: right side to left side (m).
pub const CHAIR_FOOTPRINT_Y_M: [f64; 2] = [-0.32, 0.32];

/// One fixed box of the world, as the simulator and renderer build it.
#[derive(Debug, Clone, PartialEq)]
pub struct SolidBox {
    /// The wall's or obstacle's id, or `<furniture id>/<part>` for a piece of furniture
    /// (parts: `top`, `leg1`..`leg4`, `side_left`, `side_right`, `back`, `board1`.., `body`).
    pub id: String,
    /// Pose of the box's centre (world frame); rotations are about z only.
    pub pose: Isometry3<f64>,
    /// Half the edge lengths along the box's own axes (m).
    pub half_extents_m: Vector3<f64>,
    /// Colour (linear RGB, each 0..1).
    pub color: [f64; 3],
}

impl SolidBox {
    /// World height of the box's top face (m).
    pub fn top_z_m(&self) -> f64 {
        self.pose.translation.z + self.half_extents_m.z
    }

    /// The box's footprint on the floor.
    pub(super) fn footprint(&self) -> Rect {
        let r = self.pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        Rect {
            center: self.pose.translation.vector.xy(),
            axis_x: Vector2::new(m[(0, 0)], m[(1, 0)]),
            axis_y: Vector2::new(m[(0, 1)], m[(1, 1)]),
            half: self.half_extents_m.xy(),
        }
    }
}

impl Scenario {
    /// Every fixed box of the world: walls, then obstacles, then furniture decomposed into boxes
    /// (a table into its top and four legs, a shelf into side panels, back panel, boards and
    /// top, a counter into one box). The simulator and the renderer build colliders from this.
    pub fn static_boxes(&self) -> Vec<SolidBox> {
        let mut out = Vec::new();
        for b in self.walls.iter().chain(&self.obstacles) {
            let [x, y, z] = b.center_m;
            out.push(SolidBox {
                id: b.id.clone(),
                pose: Isometry3::new(Vector3::new(x, y, z), Vector3::z() * b.yaw_rad),
                half_extents_m: Vector3::from(b.size_m) * 0.5,
                color: b.color,
            });
        }
        for f in &self.furniture {
            furniture_boxes(f, &mut out);
        }
        out
    }
}

/// Appends the boxes of one piece of furniture.
fn furniture_boxes(f: &Furniture, out: &mut Vec<SolidBox>) {
    let [w, d, h] = f.size_m;
    let base = Isometry3::new(
        Vector3::new(f.position_m[0], f.position_m[1], 0.0),
        Vector3::z() * f.yaw_rad,
    );
    let mut part = |name: String, center: [f64; 3], size: [f64; 3]| {
        out.push(SolidBox {
            id: format!("{}/{}", f.id, name),
            pose: base * Isometry3::translation(center[0], center[1], center[2]),
            half_extents_m: Vector3::from(size) * 0.5,
            color: f.color,
        });
    };
    match f.kind {
        FurnitureKind::Table => {
            let t = TABLE_TOP_THICKNESS_M;
            let leg = TABLE_LEG_SIDE_M;
            part("top".into(), [0.0, 0.0, h - 0.5 * t], [w, d, t]);
            let (lx, ly, lh) = (0.5 * (w - leg), 0.5 * (d - leg), h - t);
            let corners = [(lx, ly), (-lx, ly), (-lx, -ly), (lx, -ly)];
            for (i, (x, y)) in corners.into_iter().enumerate() {
                part(format!("leg{}", i + 1), [x, y, 0.5 * lh], [leg, leg, lh]);
            }
        }
        FurnitureKind::Shelf => {
            let t = SHELF_PANEL_THICKNESS_M;
            let side_x = 0.5 * (w - t);
            part("side_left".into(), [-side_x, 0.0, 0.5 * h], [t, d, h]);
            part("side_right".into(), [side_x, 0.0, 0.5 * h], [t, d, h]);
            let inner_w = w - 2.0 * t;
            part(
                "back".into(),
                [0.0, 0.5 * (d - t), 0.5 * h],
                [inner_w, t, h],
            );
            let board_y = -0.5 * t;
            let board_d = d - t;
            for (i, &z) in f.shelf_heights_m.iter().enumerate() {
                part(
                    format!("board{}", i + 1),
                    [0.0, board_y, z - 0.5 * t],
                    [inner_w, board_d, t],
                );
            }
            part("top".into(), [0.0, 0.0, h - 0.5 * t], [w, d, t]);
        }
        FurnitureKind::Counter => part("body".into(), [0.0, 0.0, 0.5 * h], [w, d, h]),
    }
}

/// An oriented rectangle on the floor.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rect {
    /// Centre (m, world x, y).
    center: Vector2<f64>,
    /// Unit vector of the rectangle's own x axis (world).
    axis_x: Vector2<f64>,
    /// Unit vector of the rectangle's own y axis (world).
    axis_y: Vector2<f64>,
    /// Half extents along its own x and y (m).
    half: Vector2<f64>,
}

impl Rect {
    /// A rectangle rotated by `yaw` (rad) about its centre.
    pub(super) fn new(center: Vector2<f64>, yaw: f64, half: Vector2<f64>) -> Rect {
        let (s, c) = yaw.sin_cos();
        Rect {
            center,
            axis_x: Vector2::new(c, s),
            axis_y: Vector2::new(-s, c),
            half,
        }
    }

    /// The chair's footprint at a start pose.
    pub(super) fn chair(start: &ChairStart) -> Rect {
        let [x0, x1] = CHAIR_FOOTPRINT_X_M;
        let [y0, y1] = CHAIR_FOOTPRINT_Y_M;
        let local_center = Vector2::new(0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let r = Rect::new(Vector2::zeros(), start.yaw_rad, Vector2::zeros());
        let center = Vector2::new(start.x_m, start.y_m)
            + r.axis_x * local_center.x
            + r.axis_y * local_center.y;
        Rect::new(
            center,
            start.yaw_rad,
            Vector2::new(0.5 * (x1 - x0), 0.5 * (y1 - y0)),
        )
    }

    /// An object's xy bounding box: a box's rotated footprint, a cylinder's square.
    pub(super) fn object(o: &GraspableObject) -> Rect {
        let center = Vector2::new(o.position_m[0], o.position_m[1]);
        match o.shape {
            ObjectShape::Box { size_m } => {
                Rect::new(center, o.yaw_rad, Vector2::new(size_m[0], size_m[1]) * 0.5)
            }
            ObjectShape::Cylinder { radius_m, .. } => {
                Rect::new(center, 0.0, Vector2::new(radius_m, radius_m))
            }
        }
    }

    /// The rectangle grown by `margin_m` (m) on every side.
    pub(super) fn grown(&self, margin_m: f64) -> Rect {
        Rect {
            half: self.half.add_scalar(margin_m),
            ..*self
        }
    }

    /// Half-width of the rectangle's projection onto a unit `axis`.
    fn radius_along(&self, axis: &Vector2<f64>) -> f64 {
        self.half.x * self.axis_x.dot(axis).abs() + self.half.y * self.axis_y.dot(axis).abs()
    }

    /// Whether two rectangles overlap (separating-axis test; touching edges do not overlap).
    pub(super) fn overlaps(&self, other: &Rect) -> bool {
        let d = other.center - self.center;
        [self.axis_x, self.axis_y, other.axis_x, other.axis_y]
            .iter()
            .all(|axis| d.dot(axis).abs() < self.radius_along(axis) + other.radius_along(axis))
    }

    /// Whether a point lies inside the rectangle or on its edge (with 1 µm slack).
    pub(super) fn contains(&self, p: Vector2<f64>) -> bool {
        let d = p - self.center;
        d.dot(&self.axis_x).abs() <= self.half.x + 1e-6
            && d.dot(&self.axis_y).abs() <= self.half.y + 1e-6
    }
}

//! The scene generator: ordinary [`Scenario`]s sampled from a [`Distribution`].
//!
//! The layout is built in the support's frame (origin at the centre of its footprint, its front
//! edge along x facing -y, the shelf convention), then the whole room is turned by the
//! support's yaw and moved so that the room's centre is the world origin. Scene `seed` is drawn
//! from `ChaCha8Rng::seed_from_u64(seed)` alone: the same seed always gives the same file.
//! A draw that [`Scenario::validate`] rejects (the chair's footprint on an obstacle, say) is
//! drawn again from the same stream.

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Rotation2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::distribution::{Distribution, Range};
use super::geometry::{Rect, SHELF_PANEL_THICKNESS_M};
use super::{
    CameraEffects, ChairStart, Delivery, Faults, Floor, Furniture, FurnitureKind, GraspableObject,
    Light, Noise, ObjectShape, Randomize, Scenario, ScenarioError, StaticBox, Texture,
};

/// Draws before the generator gives up on a seed (each rejected by validation).
const MAX_ATTEMPTS: u32 = 200;
/// Free gap kept between objects on the support (m).
const OBJECT_GAP_M: f64 = 0.02;
/// Clear floor kept around the chair's start footprint for obstacles (m).
const START_CLEAR_M: f64 = 0.3;
/// Clear floor kept in front of the support for obstacles (m): the chair parks there.
const PARKING_CLEAR_M: f64 = 0.9;
/// Places tried for each obstacle before it is left out.
const OBSTACLE_TRIES: u32 = 10;
/// Wall thickness (m).
const WALL_M: f64 = 0.1;

/// The id of the goal object in every generated scene.
pub const GOAL_ID: &str = "goal";
/// The id of the support the goal stands on.
pub const SUPPORT_ID: &str = "support";

fn draw(rng: &mut ChaCha8Rng, r: Range) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..=r[1])
    } else {
        r[0]
    }
}

fn draw_count(rng: &mut ChaCha8Rng, c: [u32; 2]) -> u32 {
    rng.random_range(c[0]..=c[1])
}

fn pick<'a, T>(rng: &mut ChaCha8Rng, items: &'a [T]) -> &'a T {
    &items[rng.random_range(0..items.len())]
}

/// An upright object `across_m` wide across the paddles and `height_m` tall (m): a box
/// `along_m` deep along the approach when given, else a cylinder; with the radius of its
/// footprint's bounding circle (m).
fn upright(along_m: Option<f64>, across_m: f64, height_m: f64) -> (ObjectShape, f64) {
    match along_m {
        Some(along) => (
            ObjectShape::Box {
                size_m: [along, across_m, height_m],
            },
            0.5 * along.hypot(across_m),
        ),
        None => (
            ObjectShape::Cylinder {
                radius_m: 0.5 * across_m,
                height_m,
            },
            0.5 * across_m,
        ),
    }
}

/// A point and a yaw in the support frame, moved to the world.
struct Place {
    /// Rotation of the room (rad).
    yaw: f64,
    /// The room's centre in the support frame (m).
    centre: Vector2<f64>,
}

impl Place {
    fn xy(&self, p: Vector2<f64>) -> [f64; 2] {
        let w = Rotation2::new(self.yaw) * (p - self.centre);
        [w.x, w.y]
    }

    fn yaw(&self, local: f64) -> f64 {
        let a = local + self.yaw;
        a.sin().atan2(a.cos())
    }
}

/// An object laid out in the support frame.
struct Laid {
    object: GraspableObject,
    /// Centre in the support frame (m).
    at: Vector2<f64>,
    /// Yaw in the support frame (rad).
    yaw: f64,
    /// Radius of its footprint's bounding circle (m).
    radius: f64,
}

impl Distribution {
    /// Scene `seed`, drawn from this distribution. Label files are referred to as
    /// `labels.dir/NAME`, relative to the folder the distribution file is in.
    pub fn generate(&self, seed: u64) -> Result<Scenario, ScenarioError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let name = format!("generated-{seed}");
        let mut last = None;
        for _ in 0..MAX_ATTEMPTS {
            let s = self.draw_scene(&mut rng, seed, &name);
            match s.validate(Path::new(&name)) {
                Ok(()) => return Ok(s),
                Err(e) => last = Some(e),
            }
        }
        Err(last.unwrap_or_else(|| ScenarioError::Invalid {
            file: name.into(),
            field: "seed".into(),
            problem: format!("no valid scene in {MAX_ATTEMPTS} draws for seed {seed}"),
        }))
    }

    fn texture(&self, rng: &mut ChaCha8Rng) -> Texture {
        let l = &self.labels;
        let u: f64 = rng.random_range(0.0..1.0);
        let file = |name: &String| Texture::File {
            path: format!("{}/{}", l.dir, name),
        };
        if u < l.photo_fraction && !l.photos.is_empty() {
            file(pick(rng, &l.photos))
        } else if u < l.photo_fraction + l.logo_fraction && !l.logos.is_empty() {
            file(pick(rng, &l.logos))
        } else {
            Texture::Pattern {
                seed: rng.random_range(0..1_000_000),
            }
        }
    }

    fn draw_scene(&self, rng: &mut ChaCha8Rng, seed: u64, name: &str) -> Scenario {
        let sd = &self.support;
        let kind = *pick(rng, &sd.kinds);
        let color = *pick(rng, &sd.colors);
        let room_yaw = draw(rng, sd.yaw_rad);
        let top = draw(rng, sd.top_height_m);
        let width = draw(rng, sd.width_m);
        let t = SHELF_PANEL_THICKNESS_M;
        let (depth, size_z, boards) = match kind {
            FurnitureKind::Table | FurnitureKind::Counter => (draw(rng, sd.depth_m), top, vec![]),
            FurnitureKind::Shelf => {
                let d = draw(rng, sd.shelf_depth_m);
                let above = top + draw(rng, sd.shelf_clearance_m);
                let height = above + rng.random_range(0.3..0.5);
                let mut boards = vec![top, above];
                if top - 0.4 > 0.15 {
                    boards.insert(0, top - 0.4);
                }
                (d, height, boards)
            }
        };
        // The usable surface: inside a shelf's panels; a table's whole top.
        let inner = match kind {
            FurnitureKind::Shelf => 0.5 * width - t,
            _ => 0.5 * width,
        };
        let back = match kind {
            FurnitureKind::Shelf => 0.5 * depth - t,
            _ => 0.5 * depth,
        };
        let front = -0.5 * depth;

        // The goal.
        let g = &self.goal;
        let across = draw(rng, g.across_m);
        let height = draw(rng, g.height_m);
        let is_box = rng.random_range(0.0..1.0) < g.box_fraction;
        let along = is_box.then(|| draw(rng, g.depth_m));
        let (shape, radius) = upright(along, across, height);
        // Paddles and the gripper need room beside a goal in a shelf.
        let side_room = if kind == FurnitureKind::Shelf {
            0.12
        } else {
            0.0
        };
        let half_free = (inner - radius - side_room).max(0.0);
        let goal_at = Vector2::new(
            draw(rng, g.along_fraction) * half_free,
            (front + draw(rng, g.setback_m) + radius).min(back - radius),
        );
        let goal_texture = self.texture(rng);

        // The chair's start: off the front normal by the approach angle, the goal at a bearing.
        let st = &self.start;
        let dist = draw(rng, st.distance_m);
        let angle = draw(rng, st.approach_angle_rad);
        let chair = goal_at + Vector2::new(angle.sin(), -angle.cos()) * dist;
        let to_goal = goal_at - chair;
        let facing = to_goal.y.atan2(to_goal.x);
        let chair_yaw = facing + draw(rng, st.bearing_rad);
        // The goal's face toward the chair (its local x along the approach).
        let goal_yaw = facing + draw(rng, g.yaw_from_facing_rad);
        let mut laid = vec![Laid {
            object: GraspableObject {
                id: GOAL_ID.into(),
                shape,
                mass_kg: draw(rng, g.mass_kg),
                friction: 0.9,
                texture: goal_texture.clone(),
                position_m: [0.0, 0.0, top],
                yaw_rad: 0.0,
            },
            at: goal_at,
            yaw: goal_yaw,
            radius,
        }];

        // Distractors on the same surface.
        let dd = &self.distractors;
        for k in 0..draw_count(rng, dd.count) {
            let across = rng.random_range(0.04..0.10);
            let h = rng.random_range(0.08..0.30);
            let is_box = rng.random_range(0.0..1.0) < 0.5;
            let along = is_box.then(|| rng.random_range(0.04..0.15));
            let (shape, radius) = upright(along, across, h);
            let texture = if rng.random_range(0.0..1.0) < dd.same_label_fraction {
                goal_texture.clone()
            } else {
                self.texture(rng)
            };
            let beside = rng.random_range(0.0..1.0) < dd.beside_fraction;
            let yaw = rng.random_range(-PI..PI);
            let gap = draw(rng, dd.beside_m);
            let side = if rng.random_range(0.0..1.0) < 0.5 {
                -1.0
            } else {
                1.0
            };
            let mut placed = None;
            for attempt in 0..20 {
                let at = if beside && attempt == 0 {
                    goal_at + Vector2::new(side * gap, 0.0)
                } else {
                    Vector2::new(
                        rng.random_range(-1.0..1.0) * (inner - radius).max(0.0),
                        rng.random_range(
                            front + radius..(back - radius).max(front + radius + 1e-6),
                        ),
                    )
                };
                let on_surface =
                    at.x.abs() + radius <= inner && at.y - radius >= front && at.y + radius <= back;
                // Nothing stands between the goal and the front edge (the approach corridor).
                let in_corridor = (at.x - goal_at.x).abs() < radius + 0.12 && at.y < goal_at.y;
                let clear = laid
                    .iter()
                    .all(|o| (o.at - at).norm() >= o.radius + radius + OBJECT_GAP_M);
                if on_surface && !in_corridor && clear {
                    placed = Some(at);
                    break;
                }
            }
            if let Some(at) = placed {
                laid.push(Laid {
                    object: GraspableObject {
                        id: format!("distractor_{}", k + 1),
                        shape,
                        mass_kg: rng.random_range(0.1..0.8),
                        friction: 0.9,
                        texture,
                        position_m: [0.0, 0.0, top],
                        yaw_rad: 0.0,
                    },
                    at,
                    yaw,
                    radius,
                });
            }
        }

        // Obstacles on the floor, between the start and the support's front.
        let od = &self.obstacles;
        let start_rect = Rect::chair(&ChairStart {
            x_m: chair.x,
            y_m: chair.y,
            yaw_rad: chair_yaw,
        })
        .grown(START_CLEAR_M);
        let support_rect = Rect::new(
            Vector2::zeros(),
            0.0,
            Vector2::new(0.5 * width, 0.5 * depth),
        )
        .grown(PARKING_CLEAR_M);
        let edge = Vector2::new(goal_at.x, front);
        let line = edge - chair;
        let normal = Vector2::new(-line.y, line.x)
            .try_normalize(1e-9)
            .unwrap_or_default();
        let mut obstacles: Vec<(Vector2<f64>, f64, [f64; 3])> = Vec::new();
        for _ in 0..draw_count(rng, od.count) {
            let size = [
                draw(rng, od.size_m),
                draw(rng, od.size_m),
                draw(rng, od.height_m),
            ];
            for _ in 0..OBSTACLE_TRIES {
                let f = draw(rng, od.along_fraction);
                let side = if rng.random_range(0.0..1.0) < 0.5 {
                    -1.0
                } else {
                    1.0
                };
                let lateral = side * draw(rng, od.lateral_m);
                let at = chair + line * f + normal * lateral;
                let yaw = rng.random_range(-PI..PI);
                let rect = Rect::new(at, yaw, Vector2::new(size[0], size[1]) * 0.5);
                let clear = !rect.overlaps(&start_rect)
                    && !rect.overlaps(&support_rect)
                    && obstacles.iter().all(|(p, y, s)| {
                        !rect
                            .overlaps(&Rect::new(*p, *y, Vector2::new(s[0], s[1]) * 0.5).grown(0.8))
                    });
                if clear {
                    obstacles.push((at, yaw, size));
                    break;
                }
            }
        }

        // The room around it all.
        let rd = &self.room;
        let mut lo = Vector2::new(-0.5 * width, -0.5 * depth);
        let mut hi = Vector2::new(0.5 * width, 0.5 * depth);
        let reach = Vector2::new(1.0, 1.0);
        for p in [chair - reach, chair + reach] {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        for (p, _, s) in &obstacles {
            let r = Vector2::repeat(0.5 * s[0].hypot(s[1]));
            lo = lo.inf(&(p - r));
            hi = hi.sup(&(p + r));
        }
        let margin = |rng: &mut ChaCha8Rng| draw(rng, rd.margin_m);
        let x0 = lo.x - margin(rng);
        let x1 = hi.x + margin(rng);
        let y0 = lo.y - margin(rng);
        let against = rng.random_range(0.0..1.0) < rd.against_wall_fraction;
        let y1 = 0.5 * depth
            + if against {
                0.0
            } else {
                draw(rng, rd.free_gap_m)
            };
        let y1 = y1.max(hi.y + 0.5);
        let place = Place {
            yaw: room_yaw,
            centre: Vector2::new(0.5 * (x0 + x1), 0.5 * (y0 + y1)),
        };
        let wall_h = rd.wall_height_m;
        let wall = |id: &str, centre: Vector2<f64>, size: [f64; 2]| {
            let [x, y] = place.xy(centre);
            StaticBox {
                id: id.into(),
                center_m: [x, y, 0.5 * wall_h],
                size_m: [size[0], size[1], wall_h],
                yaw_rad: place.yaw(0.0),
                color: [0.7, 0.7, 0.7],
            }
        };
        let (sx, sy) = (x1 - x0 + 2.0 * WALL_M, y1 - y0 + 2.0 * WALL_M);
        let walls = vec![
            wall(
                "wall_back",
                Vector2::new(0.5 * (x0 + x1), y1 + 0.5 * WALL_M),
                [sx, WALL_M],
            ),
            wall(
                "wall_front",
                Vector2::new(0.5 * (x0 + x1), y0 - 0.5 * WALL_M),
                [sx, WALL_M],
            ),
            wall(
                "wall_left",
                Vector2::new(x0 - 0.5 * WALL_M, 0.5 * (y0 + y1)),
                [WALL_M, sy],
            ),
            wall(
                "wall_right",
                Vector2::new(x1 + 0.5 * WALL_M, 0.5 * (y0 + y1)),
                [WALL_M, sy],
            ),
        ];
        let floor_side = sx.hypot(sy) + 1.0;

        let support_xy = place.xy(Vector2::zeros());
        let furniture = vec![Furniture {
            id: SUPPORT_ID.into(),
            kind,
            position_m: support_xy,
            yaw_rad: place.yaw(0.0),
            size_m: [width, depth, size_z],
            color,
            shelf_heights_m: boards,
        }];
        let objects = laid
            .into_iter()
            .map(|l| {
                let [x, y] = place.xy(l.at);
                GraspableObject {
                    position_m: [x, y, top],
                    yaw_rad: place.yaw(l.yaw),
                    ..l.object
                }
            })
            .collect();
        let obstacles = obstacles
            .iter()
            .enumerate()
            .map(|(i, (p, yaw, s))| {
                let [x, y] = place.xy(*p);
                StaticBox {
                    id: format!("obstacle_{}", i + 1),
                    center_m: [x, y, 0.5 * s[2]],
                    size_m: *s,
                    yaw_rad: place.yaw(*yaw),
                    color: [0.5, 0.55, 0.6],
                }
            })
            .collect();

        let ld = &self.lighting;
        let lights = (0..draw_count(rng, ld.count))
            .map(|_| {
                let p = Vector2::new(rng.random_range(x0..x1), rng.random_range(y0..y1));
                let [x, y] = place.xy(p);
                let color = if rng.random_range(0.0..1.0) < ld.colored_fraction {
                    [draw(rng, ld.tint), draw(rng, ld.tint), draw(rng, ld.tint)]
                } else {
                    [1.0; 3]
                };
                Light {
                    position_m: [x, y, draw(rng, ld.height_m)],
                    intensity: draw(rng, ld.intensity),
                    color,
                }
            })
            .collect();

        let nd = &self.noise;
        let noise = Noise {
            ir_sigma_v: draw(rng, nd.ir_sigma_v),
            camera_sigma: draw(rng, nd.camera_sigma),
        };
        let blurred = rng.random_range(0.0..1.0) < nd.motion_blur_fraction;
        let camera = CameraEffects {
            exposure_ev: draw(rng, nd.exposure_ev),
            motion_blur_s: if blurred {
                draw(rng, nd.motion_blur_s)
            } else {
                0.0
            },
            motion_blur_samples: nd.motion_blur_samples,
        };
        let [cx, cy] = place.xy(chair);
        let mut scene = Scenario {
            name: name.to_string(),
            seed,
            goal_object: GOAL_ID.into(),
            floor: Floor {
                friction: 0.8,
                size_m: [floor_side, floor_side],
            },
            start: ChairStart {
                x_m: cx,
                y_m: cy,
                yaw_rad: place.yaw(chair_yaw),
            },
            noise,
            camera,
            delivery: Delivery::default(),
            randomize: Randomize::default(),
            lights,
            walls,
            furniture,
            obstacles,
            objects,
            faults: Faults::default(),
        };
        tidy(&mut scene);
        scene
    }
}

/// `v` rounded to 0.1 mm, 0.1 mrad, 0.1 mV: far below what any draw resolves, so that the
/// written files read and diff well.
fn r4(v: &mut f64) {
    *v = (*v * 1e4).round() / 1e4;
}

/// Rounds every drawn number of `s` with [`r4`].
fn tidy(s: &mut Scenario) {
    let all = |v: &mut [f64]| v.iter_mut().for_each(r4);
    all(&mut s.floor.size_m);
    r4(&mut s.start.x_m);
    r4(&mut s.start.y_m);
    r4(&mut s.start.yaw_rad);
    r4(&mut s.noise.ir_sigma_v);
    r4(&mut s.noise.camera_sigma);
    r4(&mut s.camera.exposure_ev);
    r4(&mut s.camera.motion_blur_s);
    for l in &mut s.lights {
        all(&mut l.position_m);
        r4(&mut l.intensity);
        all(&mut l.color);
    }
    for b in s.walls.iter_mut().chain(s.obstacles.iter_mut()) {
        all(&mut b.center_m);
        all(&mut b.size_m);
        r4(&mut b.yaw_rad);
    }
    for f in &mut s.furniture {
        all(&mut f.position_m);
        all(&mut f.size_m);
        r4(&mut f.yaw_rad);
        all(&mut f.shelf_heights_m);
    }
    for o in &mut s.objects {
        match &mut o.shape {
            ObjectShape::Box { size_m } => all(size_m),
            ObjectShape::Cylinder { radius_m, height_m } => {
                r4(radius_m);
                r4(height_m);
            }
        }
        r4(&mut o.mass_kg);
        all(&mut o.position_m);
        r4(&mut o.yaw_rad);
    }
}

//! `KeepOutShapes`: the robot's collision shapes as the keep-out monitor sees them, built once
//! from the URDF's `<collision>` elements by the same loader that builds the simulator's
//! colliders (`rapier3d_urdf`), so the monitor measures exactly the shapes the simulator's
//! ground truth does.
//!
//! Two kinds of shape:
//! - **arm shapes**, posed by forward kinematics: every collision of the arm links, the gripper
//!   body and the two paddles (at half the measured opening each), and a held object attached
//!   to the tool frame when one is set (the monitor sets the worst-case payload the measured
//!   paddle opening allows, see `Payload`; a planner may set the object it models);
//! - **keep-out volumes**, fixed on the chair: every collision of a link held to `base_link` by
//!   fixed joints: the user's (`user_link`: `user_lap`, `user_torso`, `user_shins`,
//!   `user_head`) and the chair's own body (`chassis`, `seat_pan`, `backrest`, `footrest`),
//!   except the arm base mount the arm stands on. Shapes on moving chair joints (the drive
//!   wheels and the casters) are not volumes.
//!
//! Everything is posed in `base_link`: the arm, the user and the seat all ride the chair, so
//! the chair's own motion never changes a clearance.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rot3, Vector};
use parry3d::shape::SharedShape;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use super::SafetySetupError;
use crate::kinematics::arm_frames;
use crate::model::{ArmChain, JointSpec, RobotModel, ARM_DOF};

/// What an arm shape rides on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Carrier {
    /// The child link of arm joint `i` (DH frame i+1).
    Link(usize),
    /// Gripper paddle `k` (0 left, 1 right), on its prismatic joint.
    Paddle(usize),
    /// The tool frame (DH frame 7): a held object.
    Tool,
}

/// One shape that moves with the arm.
#[derive(Clone)]
pub(super) struct ArmShape {
    /// Its name in stops and clearances (see [`KeepOutShapes`]).
    pub name: String,
    pub carrier: Carrier,
    /// Pose of the shape in its carrier's frame (m, rad).
    pub offset: Isometry3<f64>,
    pub shape: SharedShape,
    /// Centre (in the shape's frame) and radius (m) of a sphere around the shape.
    pub centre: Vector,
    pub radius: f64,
}

/// Whose a keep-out volume is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VolumeKind {
    /// The person in the chair (`user_link`).
    User,
    /// The chair's own body: chassis, seat, backrest, footrest.
    Chair,
}

/// One shape fixed on the chair that the arm must keep out of.
#[derive(Clone)]
pub(super) struct KeepOutVolume {
    pub name: String,
    pub kind: VolumeKind,
    /// The shape's pose in `base_link` (f32, ready for parry).
    pub pose: Pose,
    pub shape: SharedShape,
    /// Bounding-sphere centre in `base_link` and radius (m).
    pub centre: Vector,
    pub radius: f64,
}

/// An object in the gripper, kept out of the user too: a shape fixed to the tool frame
/// ([`KeepOutShapes::set_held`]). The keep-out monitor sets the worst case the measured
/// opening allows ([`Payload`](super::Payload)); a planner may set the object it models.
#[derive(Clone)]
pub struct HeldObject {
    /// Its name in stops (e.g. the object's id).
    pub name: String,
    /// Its shape (parry, m).
    pub shape: SharedShape,
    /// The shape's pose in the tool frame (m, rad).
    pub in_tool: Isometry3<f64>,
}

impl std::fmt::Debug for HeldObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeldObject")
            .field("name", &self.name)
            .field("shape", &self.shape.shape_type())
            .field("in_tool", &self.in_tool)
            .finish()
    }
}

impl HeldObject {
    /// A box of `size_m` (x, y, z; m) centred at `in_tool` in the tool frame.
    pub fn cuboid(name: impl Into<String>, size_m: [f64; 3], in_tool: Isometry3<f64>) -> Self {
        let h = size_m.map(|s| s as f32 / 2.0);
        HeldObject {
            name: name.into(),
            shape: SharedShape::cuboid(h[0], h[1], h[2]),
            in_tool,
        }
    }

    /// An upright cylinder (along its own z) of `radius_m` and `height_m` at `in_tool`.
    pub fn cylinder(
        name: impl Into<String>,
        radius_m: f64,
        height_m: f64,
        in_tool: Isometry3<f64>,
    ) -> Self {
        // parry's cylinders run along y; turn it to stand along z.
        let turn = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        HeldObject {
            name: name.into(),
            shape: SharedShape::cylinder(height_m as f32 / 2.0, radius_m as f32),
            in_tool: in_tool * turn,
        }
    }
}

/// Where the paddles hold an object, in the tool frame (m), from the gripper's collision
/// shapes: x across the paddles, y along the pads' height, z along the approach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripRegion {
    /// The pads' extent along tool y, low then high (m).
    pub pads_y_m: [f64; 2],
    /// The pads' extent along tool z, back (toward the wrist) then tip (m).
    pub pads_z_m: [f64; 2],
    /// The deepest an object can sit along tool z: the front face of the shapes on the last
    /// link that reach in between the pads (the gripper body), else the pads' back end (m).
    pub stop_z_m: f64,
}

/// The arm's shapes and the keep-out volumes of one robot model, and the kinematics to pose
/// them. Built once (the model never changes), posed every cycle from the measured joints.
///
/// Names: a shape is named by its URDF `<collision name>` when that name is unique in the
/// robot (`arm_link_3`, `gripper_body`, `user_lap`, `seat_pan`), else by its link's name
/// (the paddles' `pad` collisions: `gripper_left_paddle`, `gripper_right_paddle`).
#[derive(Clone)]
pub struct KeepOutShapes {
    pub(super) chain: ArmChain,
    pub(super) arm_base: Isometry3<f64>,
    /// The paddle joints, and the pose of each one's parent in the last arm link.
    paddles: [(JointSpec, Isometry3<f64>); 2],
    /// The arm link each paddle joint hangs from (index into the chain).
    paddle_link: usize,
    pub(super) arm: Vec<ArmShape>,
    pub(super) held: Option<ArmShape>,
    pub(super) volumes: Vec<KeepOutVolume>,
    /// Pairs (arm shape, volume) whose clearance no joint can change (the first link turns
    /// only about its own axis): not monitored, see [`KeepOutShapes::fixed_pairs`].
    pub(super) fixed: Vec<(usize, usize)>,
    /// Per arm shape and joint: how far (m) any point of the shape can be from that joint's
    /// axis, whatever the joint angles (a bound on its motion per radian of that joint).
    pub(super) lever: Vec<[f64; ARM_DOF]>,
    pub(super) held_lever: [f64; ARM_DOF],
}

/// nalgebra pose (f64) to parry pose (f32).
pub(super) fn to_pose(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion().coords;
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

/// parry pose (f32) to nalgebra pose (f64).
fn from_pose(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f64::from(r.w),
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
        )),
    )
}

/// The bounding sphere of `shape` in its own frame: centre and radius (m).
fn bounding_sphere(shape: &SharedShape) -> (Vector, f64) {
    let s = shape.compute_local_bounding_sphere();
    (s.center(), f64::from(s.radius()))
}

fn point(v: Vector) -> Point3<f64> {
    Point3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// One `<collision>` as the loader builds it: its name (see [`KeepOutShapes`]), its pose in
/// its link, its shape.
type LinkShape = (String, Isometry3<f64>, SharedShape);

/// Every `<collision>` of the URDF as the loader builds it, per link in URDF order.
fn urdf_shapes(model: &RobotModel) -> Result<Vec<Vec<LinkShape>>, SafetySetupError> {
    let mut urdf = model.urdf.clone();
    // One free body per link: only the shapes and their poses in their links are wanted.
    urdf.joints.clear();
    for link in &mut urdf.links {
        link.visual.clear();
    }
    let options = UrdfLoaderOptions {
        squeeze_empty_fixed_links: false,
        ..UrdfLoaderOptions::default()
    };
    let robot = UrdfRobot::from_robot(&urdf, options, std::path::Path::new("."));
    let names: Vec<&str> = urdf
        .links
        .iter()
        .flat_map(|l| l.collision.iter().filter_map(|c| c.name.as_deref()))
        .collect();
    let unique = |n: &str| names.iter().filter(|m| **m == n).count() == 1;
    let mut out = vec![Vec::new(); urdf.links.len()];
    for link in robot.links {
        let urdf_link = &urdf.links[link.urdf_link_index];
        if link.colliders.len() != urdf_link.collision.len() {
            return Err(model_error(
                model,
                format!(
                    "link {}: {} collision element(s) but {} shape(s) built (a mesh or an empty \
                     geometry cannot be monitored)",
                    urdf_link.name,
                    urdf_link.collision.len(),
                    link.colliders.len()
                ),
            ));
        }
        out[link.urdf_link_index] = link
            .colliders
            .iter()
            .zip(&urdf_link.collision)
            .map(|(c, element)| {
                let name = match element.name.as_deref() {
                    Some(n) if unique(n) => n.to_string(),
                    _ => urdf_link.name.clone(),
                };
                (
                    name,
                    from_pose(c.collider.position()),
                    c.collider.shared_shape().clone(),
                )
            })
            .collect();
    }
    Ok(out)
}

fn model_error(model: &RobotModel, problem: impl Into<String>) -> SafetySetupError {
    SafetySetupError::Model {
        urdf: model.urdf_path.display().to_string(),
        problem: problem.into(),
    }
}

impl KeepOutShapes {
    /// The shapes of `model`. Fails when it has no user volume or no arm shape, or a collision
    /// the loader cannot build.
    pub fn new(model: &RobotModel) -> Result<KeepOutShapes, SafetySetupError> {
        let per_link = urdf_shapes(model)?;
        let chain = model.arm.clone();
        let arm_index = |body: &str| chain.joints.iter().position(|j| j.child == body);
        let paddle_index = |body: &str| model.gripper.paddles.iter().position(|p| p.child == body);
        let mut paddles = Vec::with_capacity(2);
        let mut paddle_link = None;
        for p in &model.gripper.paddles {
            let mount = model
                .mount(&p.parent)
                .ok_or_else(|| model_error(model, format!("paddle parent {} unknown", p.parent)))?;
            let i = arm_index(&mount.body).ok_or_else(|| {
                model_error(
                    model,
                    format!("paddle joint {} does not hang from an arm link", p.name),
                )
            })?;
            if paddle_link.is_some_and(|l| l != i) {
                return Err(model_error(model, "the paddles hang from different links"));
            }
            paddle_link = Some(i);
            paddles.push((p.clone(), mount.offset));
        }
        let paddles: [(JointSpec, Isometry3<f64>); 2] = paddles
            .try_into()
            .map_err(|_| model_error(model, "the gripper needs two paddles"))?;
        let paddle_link = paddle_link.unwrap_or(ARM_DOF - 1);

        let mut arm = Vec::new();
        let mut volumes = Vec::new();
        for (link, shapes) in model.urdf.links.iter().zip(per_link) {
            let Some(mount) = model.mount(&link.name) else {
                continue;
            };
            let carrier = if let Some(i) = arm_index(&mount.body) {
                Some(Carrier::Link(i))
            } else {
                paddle_index(&mount.body).map(Carrier::Paddle)
            };
            let fixed_on_chair = mount.body == model.root_link && link.name != chain.base_link;
            for (name, in_link, shape) in shapes {
                let offset = mount.offset * in_link;
                let (centre, radius) = bounding_sphere(&shape);
                if let Some(carrier) = carrier {
                    arm.push(ArmShape {
                        name,
                        carrier,
                        offset,
                        shape,
                        centre,
                        radius,
                    });
                } else if fixed_on_chair {
                    let kind = if link.name.starts_with("user_") {
                        VolumeKind::User
                    } else {
                        VolumeKind::Chair
                    };
                    volumes.push(KeepOutVolume {
                        name,
                        kind,
                        pose: to_pose(&offset),
                        shape,
                        centre: to_pose(&offset).transform_point(centre),
                        radius,
                    });
                }
            }
        }
        if !volumes.iter().any(|v| v.kind == VolumeKind::User) {
            return Err(model_error(
                model,
                "no user volume (no collision on a link named user_*)",
            ));
        }
        if arm.is_empty() {
            return Err(model_error(model, "the arm links have no collision shapes"));
        }
        let mut shapes = KeepOutShapes {
            chain,
            arm_base: model.arm_base_in_chair,
            paddles,
            paddle_link,
            arm,
            held: None,
            volumes,
            fixed: Vec::new(),
            lever: Vec::new(),
            held_lever: [0.0; ARM_DOF],
        };
        shapes.lever = shapes
            .arm
            .iter()
            .map(|s| shapes.lever_of(s.carrier, &s.offset, &s.centre, s.radius))
            .collect();
        shapes.fixed = shapes.find_fixed_pairs();
        Ok(shapes)
    }

    /// Registers the object in the gripper (replacing any), or none.
    pub fn set_held(&mut self, held: Option<HeldObject>) {
        self.held = held.map(|h| {
            let (centre, radius) = bounding_sphere(&h.shape);
            ArmShape {
                name: h.name,
                carrier: Carrier::Tool,
                offset: h.in_tool,
                shape: h.shape,
                centre,
                radius,
            }
        });
        if let Some(h) = &self.held {
            self.held_lever = self.lever_of(h.carrier, &h.offset, &h.centre, h.radius);
        }
    }

    /// The name of the held object, if one is registered.
    pub fn held(&self) -> Option<&str> {
        self.held.as_ref().map(|h| h.name.as_str())
    }

    /// Where the paddles hold an object, in the tool frame (see [`GripRegion`]), from the pad
    /// shapes with the paddles closed and the shapes on the link they hang from; `None` when
    /// the paddles have no collision shapes.
    pub fn grip_region(&self) -> Option<GripRegion> {
        let frames = arm_frames(&self.chain, &[0.0; ARM_DOF]);
        let tool_inv = frames.tool.inverse();
        let in_tool = |carrier: &Isometry3<f64>, s: &ArmShape| {
            s.shape
                .compute_aabb(&to_pose(&(tool_inv * carrier * s.offset)))
        };
        let mut y = [f64::INFINITY, f64::NEG_INFINITY];
        let mut z = y;
        for s in &self.arm {
            if let Carrier::Paddle(k) = s.carrier {
                let (joint, parent_in_link) = &self.paddles[k];
                let carrier =
                    frames.links[self.paddle_link] * parent_in_link * joint.child_pose(0.0);
                let b = in_tool(&carrier, s);
                y = [y[0].min(f64::from(b.mins.y)), y[1].max(f64::from(b.maxs.y))];
                z = [z[0].min(f64::from(b.mins.z)), z[1].max(f64::from(b.maxs.z))];
            }
        }
        if !(y[0].is_finite() && z[0].is_finite()) {
            return None;
        }
        let stop_z_m = self
            .arm
            .iter()
            .filter(|s| s.carrier == Carrier::Link(self.paddle_link))
            .map(|s| f64::from(in_tool(&frames.links[self.paddle_link], s).maxs.z))
            .filter(|front| *front > z[0] && *front < z[1])
            .fold(z[0], f64::max);
        Some(GripRegion {
            pads_y_m: y,
            pads_z_m: z,
            stop_z_m,
        })
    }

    /// Names of the arm shapes the monitor poses (without a held object).
    pub fn arm_shape_names(&self) -> Vec<&str> {
        self.arm.iter().map(|s| s.name.as_str()).collect()
    }

    /// Names and kinds of the keep-out volumes.
    pub fn volumes(&self) -> Vec<(&str, VolumeKind)> {
        self.volumes
            .iter()
            .map(|v| (v.name.as_str(), v.kind))
            .collect()
    }

    /// The arm shapes, the registered held object last.
    pub(super) fn arm_shapes(&self) -> impl Iterator<Item = (&ArmShape, &[f64; ARM_DOF])> {
        self.arm
            .iter()
            .zip(&self.lever)
            .chain(self.held.iter().map(|h| (h, &self.held_lever)))
    }

    /// Every arm shape's pose in `base_link` at joint angles `q` (rad) with the paddles
    /// `opening_m` apart (each at half of it), in the order of [`Self::arm_shapes`].
    pub(super) fn pose_arm(&self, q: &[f64; ARM_DOF], opening_m: f64) -> Vec<Pose> {
        let frames = arm_frames(&self.chain, q);
        let half = opening_m / 2.0;
        let paddle = |k: usize| {
            let (joint, parent_in_link) = &self.paddles[k];
            frames.links[self.paddle_link] * parent_in_link * joint.child_pose(half)
        };
        let paddle_frames = [paddle(0), paddle(1)];
        self.arm_shapes()
            .map(|(s, _)| {
                let carrier = match s.carrier {
                    Carrier::Link(i) => frames.links[i],
                    Carrier::Paddle(k) => paddle_frames[k],
                    Carrier::Tool => frames.tool,
                };
                to_pose(&(self.arm_base * carrier * s.offset))
            })
            .collect()
    }

    /// A bound on the distance (m) of any point of a shape at `offset` on `carrier` (its
    /// bounding sphere `centre`, `radius` in the shape's frame) from each joint's axis, whatever
    /// the joint angles: the sum of the joint offsets along the chain from that joint out.
    fn lever_of(
        &self,
        carrier: Carrier,
        offset: &Isometry3<f64>,
        centre: &Vector,
        radius: f64,
    ) -> [f64; ARM_DOF] {
        let centre = point(*centre);
        let (link, in_link) = match carrier {
            Carrier::Link(i) => (i, (offset * centre).coords.norm() + radius),
            Carrier::Paddle(k) => {
                let (joint, parent_in_link) = &self.paddles[k];
                let reach = (parent_in_link * joint.origin).translation.vector.norm()
                    + joint.limits.upper.abs().max(joint.limits.lower.abs());
                (
                    self.paddle_link,
                    reach + (offset * centre).coords.norm() + radius,
                )
            }
            Carrier::Tool => (
                ARM_DOF - 1,
                self.chain.tool_in_last.translation.vector.norm()
                    + (offset * centre).coords.norm()
                    + radius,
            ),
        };
        std::array::from_fn(|j| {
            if j > link {
                return 0.0;
            }
            let along: f64 = self.chain.joints[j + 1..=link]
                .iter()
                .map(|joint| joint.origin.translation.vector.norm())
                .sum();
            along + in_link
        })
    }

    /// The pairs of a shape on the first arm link whose clearance is the same within 0.1 mm
    /// (the distance queries' f32 noise) at 64 angles across joint 1's range: the first link
    /// only turns about its own axis, so the build fixes them, no command can change them, and
    /// stopping for them would stop every motion. Shapes farther out are always monitored.
    fn find_fixed_pairs(&self) -> Vec<(usize, usize)> {
        let limits = self.chain.joints[0].limits;
        let mut q = [0.0; ARM_DOF];
        let samples: Vec<Vec<Pose>> = (0..64)
            .map(|k| {
                q[0] = limits.lower + (limits.upper - limits.lower) * k as f64 / 63.0;
                self.pose_arm(&q, 0.0)
            })
            .collect();
        let mut fixed = Vec::new();
        for (a, shape) in self.arm.iter().enumerate() {
            if shape.carrier != Carrier::Link(0) {
                continue;
            }
            for (v, volume) in self.volumes.iter().enumerate() {
                let d: Vec<f64> = samples
                    .iter()
                    .map(|poses| {
                        super::distance::signed_distance(
                            &poses[a],
                            &shape.shape,
                            &volume.pose,
                            &volume.shape,
                        )
                    })
                    .collect();
                let (lo, hi) = d
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), d| (lo.min(*d), hi.max(*d)));
                if hi - lo < 1e-4 {
                    fixed.push((a, v));
                }
            }
        }
        fixed
    }
}

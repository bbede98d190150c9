//! `SimWorld`: the WMRA as one rapier multibody on the floor of a scenario, with the chair's
//! drive, the arm's joint motors, the force-limited gripper and the infrared sensors.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use super::chair_drive::{ChairDrive, ChairDriveLimits};
use super::convert::{from_pose, to_pose, to_vec};
use super::fold::fold_fixed_links;
use super::ir::SimulatedIr;
use super::scene::{ObjectShape, Scenario};
use crate::backend::ir_model::IrSensorModel;
use crate::backend::joystick::{JoystickCalibration, JoystickVolts};
use crate::backend::{BackendError, Command, GripperCommand};
use crate::model::{RobotModel, ARM_DOF};

/// Physics step (s): 240 Hz, fixed.
pub const PHYSICS_DT_S: f64 = 1.0 / 240.0;
/// Control period (s): 20 Hz, as on the real WMRA.
pub const CONTROL_PERIOD_S: f64 = 0.05;
/// Physics steps per control period.
const STEPS_PER_TICK: u32 = 12;
/// Solver substeps per physics step (rapier's default is 4). With 3 the chair's path matches 4
/// substeps' within 1 mm and 1 mrad over 4 s of driving and turning (`wmra sim`); with 2 the
/// held arm creeps during the grasp and IBVS never settles (2 of 10 shelf trials timed out).
const SOLVER_SUBSTEPS: usize = 3;

/// Natural frequency of contacts between moving bodies (Hz; rapier's default is 30).
const CONTACT_HZ: f32 = 60.0;
/// Largest gap between two shapes that counts as touching in [`SimWorld::robot_contacts`] (m).
pub const TOUCH_M: f32 = 1e-3;
/// Collision group of the robot's own colliders (excluded from its IR rays).
const ROBOT_GROUP: Group = Group::GROUP_1;
/// Collision group of the world: floor, furniture, obstacles, objects.
const WORLD_GROUP: Group = Group::GROUP_2;
/// Collision group of IR rays.
const RAY_GROUP: Group = Group::GROUP_3;
/// Collision group of the floor. Only the wheels' contact balls touch it (see `wheel_contacts`).
const FLOOR_GROUP: Group = Group::GROUP_4;

/// Gripper paddle speed when opening or closing (m/s): within the WMRA's 30-50 mm/s.
const PADDLE_SPEED_M_S: f64 = 0.04;
/// Paddle motor velocity gain (N per m/s) and holding stiffness (N/m), force-based.
const PADDLE_GAIN_N_S_M: f32 = 5.0e3;
const PADDLE_HOLD_N_M: f32 = 2.0e4;
/// Arm joint motor gains (acceleration-based: 1/s^2 and 1/s).
const ARM_STIFFNESS: f32 = 1.0e5;
const ARM_DAMPING: f32 = 2.0e3;
/// Drive-wheel motor gain (1/s) and torque limit (N m).
const WHEEL_DAMPING: f32 = 1.0e4;
const WHEEL_TORQUE_NM: f32 = 60.0;
/// Friction of the drive tyres, caster tyres and gripper pads.
const TYRE_FRICTION: f32 = 1.0;
const CASTER_FRICTION: f32 = 0.02;
const PAD_FRICTION: f32 = 1.2;

/// One actuated joint of the multibody and the axis it moves along.
#[derive(Debug, Clone, Copy)]
struct Slot {
    handle: MultibodyJointHandle,
    axis: JointAxis,
}

/// The gripper's current drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PaddleDrive {
    Opening,
    Closing,
    Stopped,
}

/// An infrared sensor in the world.
struct IrChannel {
    /// The rigid body the sensor is mounted on.
    body: RigidBodyHandle,
    /// Sensor pose in that body (m, rad).
    offset: Isometry3<f64>,
    sim: SimulatedIr,
}

/// What the plant's devices receive, as the wires carry it: the joystick lines, the arm joint
/// rates the motion controller servoes, and the gripper's drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantInputs {
    /// The joystick-emulation voltages on the chair's joystick lines.
    pub joystick: JoystickVolts,
    /// Arm joint rates (rad/s), chain order.
    pub arm_rates_rad_s: [f64; ARM_DOF],
    /// Gripper drive.
    pub gripper: GripperCommand,
}

/// The simulated world. Everything that changes lives here; the model stays immutable.
pub struct SimWorld {
    physics: PhysicsWorld,
    steps: u64,
    arm: [Slot; ARM_DOF],
    arm_target: [f64; ARM_DOF],
    wheels: [Slot; 2],
    paddles: [Slot; 2],
    paddle_drive: PaddleDrive,
    /// Paddle positions to hold while stopped (m).
    paddle_hold: [f64; 2],
    paddle_effort_n: f64,
    chassis: RigidBodyHandle,
    /// Every URDF link's rigid body and the link's pose in it (identity unless the link was
    /// folded into its parent, see `fold`), by link name.
    link_bodies: Vec<(String, RigidBodyHandle, Isometry3<f64>)>,
    objects: Vec<(String, RigidBodyHandle)>,
    /// Every robot collider and the link it belongs to.
    robot_colliders: HashMap<ColliderHandle, String>,
    /// Every world collider but the floor (furniture parts, walls, obstacles, objects) and its id.
    world_colliders: HashMap<ColliderHandle, String>,
    drive: ChairDrive,
    joystick: JoystickCalibration,
    chair: crate::model::ChairGeometry,
    ir: Vec<IrChannel>,
    rng: ChaCha8Rng,
}

/// The arm pose the simulation starts in (deg): the tool 0.5 m ahead of and 0.5 m above the arm
/// base, on the chair's centre line, its approach axis level and straight ahead (camera looking
/// forward, paddles horizontal). The thesis's ready pose [90, 90, 0, 90, 90, 90, 0] does this
/// with joint 6 at 90 deg, outside the -79..79 deg limit; this pose was found from it by
/// resolved-rate IK with the joint-limit weights.
pub const START_ARM_Q_DEG: [f64; ARM_DOF] = [76.84, 89.07, 13.15, 100.01, 78.9, 75.27, -6.12];

/// The tyre radius of a wheel link (drive wheel or caster wheel), from its cylinder collision.
fn wheel_contacts(model: &RobotModel, link: &str) -> Option<f64> {
    let is_wheel =
        link.starts_with("wheel_") || (link.starts_with("caster_") && link.ends_with("_wheel"));
    if !is_wheel {
        return None;
    }
    let l = model.urdf.links.iter().find(|l| l.name == link)?;
    l.collision.iter().find_map(|c| match c.geometry {
        rapier3d_urdf::urdf_rs::Geometry::Cylinder { radius, .. } => Some(radius),
        _ => None,
    })
}

/// Locks the casters' swivel and wheel joints in the physics copy of the URDF: each caster
/// becomes a low-friction skid (`CASTER_FRICTION`, through its contact ball) fixed to the
/// chassis. The casters clear the floor when the chair is level and touch it only when the
/// chair rocks, so their swivel dynamics do not change the chair's path (measured with
/// `wmra sim`: 1 mm and 3 mrad over 4 s of driving and turning), while their 8 joints were a
/// third of the multibody's degrees of freedom and 40 % of the physics step's cost.
fn lock_casters(urdf: &mut rapier3d_urdf::urdf_rs::Robot) {
    for joint in &mut urdf.joints {
        if joint.name.starts_with("caster_") {
            joint.joint_type = rapier3d_urdf::urdf_rs::JointType::Fixed;
        }
    }
}

/// The rigid body `link` rides on and its pose there, from `SimWorld::link_bodies`.
fn body_in(
    link_bodies: &[(String, RigidBodyHandle, Isometry3<f64>)],
    link: &str,
) -> Option<(RigidBodyHandle, Isometry3<f64>)> {
    link_bodies
        .iter()
        .find(|(name, _, _)| name == link)
        .map(|(_, body, offset)| (*body, *offset))
}

/// Friction of a robot link's colliders: drive tyres, caster tyres, gripper pads, the rest.
fn friction_of(link: &str) -> f32 {
    if link.starts_with("wheel_") {
        TYRE_FRICTION
    } else if link.starts_with("caster_") {
        CASTER_FRICTION
    } else if link.starts_with("gripper_") {
        PAD_FRICTION
    } else {
        0.5
    }
}

fn device(message: impl Into<String>) -> BackendError {
    BackendError::Device {
        device: "simulator".into(),
        message: message.into(),
    }
}

impl SimWorld {
    /// Builds the world of `scenario` with the robot of `model` at the scenario's start pose.
    pub fn new(model: &RobotModel, scenario: &Scenario) -> Result<SimWorld, BackendError> {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = PHYSICS_DT_S as f32;
        physics.integration_parameters.num_solver_iterations = SOLVER_SUBSTEPS;
        // rapier's contact recycling keeps a pair's contact points while the pair has moved less
        // than 5 cm since their last update. The open paddles sliding along the goal's sides
        // then pushed it with stale contacts: on obstacle seed 9648886400068060533 the final
        // approach shoved the box 10.6 cm along the table (0.1 cm without recycling).
        physics.integration_parameters.contact_recycling = false;
        // With fresh contacts each step, rapier's default 30 Hz softness between two moving
        // bodies let the 20 N paddles sink 3.5 mm into each side of a 6 cm box; 60 Hz, the
        // default against fixed bodies, holds them at its faces.
        physics
            .integration_parameters
            .contact_softness
            .natural_frequency = CONTACT_HZ;

        let world_groups =
            InteractionGroups::new(WORLD_GROUP, Group::ALL, InteractionTestMode::And);
        let floor_groups =
            InteractionGroups::new(FLOOR_GROUP, Group::ALL, InteractionTestMode::And);
        // Floor: a slab whose top is z = 0.
        let [fx, fy] = scenario.floor.size_m;
        let floor = physics
            .insert_body(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)));
        physics.insert_collider(
            ColliderBuilder::cuboid(fx as f32 / 2.0, fy as f32 / 2.0, 0.05)
                .friction(scenario.floor.friction as f32)
                .collision_groups(floor_groups),
            Some(floor),
        );
        let mut world_colliders = HashMap::new();
        for b in scenario.static_boxes() {
            let body = physics.insert_body(RigidBodyBuilder::fixed().pose(to_pose(&b.pose)));
            let h = b.half_extents_m;
            let collider = physics.insert_collider(
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                    .collision_groups(world_groups),
                Some(body),
            );
            world_colliders.insert(collider, b.id.clone());
        }
        let mut objects = Vec::new();
        for o in &scenario.objects {
            let body = physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&o.pose()))
                    .ccd_enabled(true),
            );
            let collider = match o.shape {
                ObjectShape::Box { size_m } => ColliderBuilder::cuboid(
                    size_m[0] as f32 / 2.0,
                    size_m[1] as f32 / 2.0,
                    size_m[2] as f32 / 2.0,
                ),
                // rapier's cylinders run along y; ours stand along z.
                ObjectShape::Cylinder { radius_m, height_m } => {
                    ColliderBuilder::cylinder(height_m as f32 / 2.0, radius_m as f32)
                        .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
                }
            };
            let handle = physics.insert_collider(
                collider
                    .mass(o.mass_kg as f32)
                    .friction(o.friction as f32)
                    .collision_groups(world_groups),
                Some(body),
            );
            world_colliders.insert(handle, o.id.clone());
            objects.push((o.id.clone(), body));
        }

        // The robot: one multibody from the URDF, its root free on the floor.
        let start = &scenario.start;
        let start_pose = Isometry3::from_parts(
            Translation3::new(start.x_m, start.y_m, model.chair.wheel_radius_m + 0.002),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), start.yaw_rad),
        );
        let options = UrdfLoaderOptions {
            shift: to_pose(&start_pose),
            // Motor targets change every step; a sleeping chair would ignore them.
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..UrdfLoaderOptions::default()
        };
        // Physics needs only collision shapes and inertias: without their visuals the sensor and
        // camera links are empty and the loader folds them into their parents (fewer bodies).
        let mut urdf = model.urdf.clone();
        for link in &mut urdf.links {
            link.visual.clear();
        }
        lock_casters(&mut urdf);
        let folding = fold_fixed_links(&mut urdf);
        let robot = UrdfRobot::from_robot(&urdf, options, std::path::Path::new("."));
        let link_index: Vec<usize> = robot.links.iter().map(|l| l.urdf_link_index).collect();
        let joint_index: Vec<usize> = robot.joints.iter().map(|j| j.urdf_joint_index).collect();
        let handles = robot.insert_using_multibody_joints(
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let robot_groups =
            InteractionGroups::new(ROBOT_GROUP, WORLD_GROUP, InteractionTestMode::And);
        let contact_groups =
            InteractionGroups::new(ROBOT_GROUP, FLOOR_GROUP, InteractionTestMode::And);
        let mut body_of_link = HashMap::new();
        let mut robot_colliders = HashMap::new();
        for (k, link) in handles.links.iter().enumerate() {
            let name = urdf.links[link_index[k]].name.as_str();
            body_of_link.insert(name.to_string(), link.body);
            let owners = folding.collision_owners.get(name);
            for (i, c) in link.colliders.iter().enumerate() {
                // Named by the link it belongs to in the model, folded or not.
                let owner = owners.and_then(|o| o.get(i)).map_or(name, String::as_str);
                robot_colliders.insert(c.handle, owner.to_string());
                if let Some(col) = physics.colliders.get_mut(c.handle) {
                    col.set_collision_groups(robot_groups);
                    col.set_friction(friction_of(owner));
                }
            }
        }
        // Every model link's rigid body and its pose there: its own, or the one it was folded into.
        let mut link_bodies: Vec<(String, RigidBodyHandle, Isometry3<f64>)> = body_of_link
            .iter()
            .map(|(name, b)| (name.clone(), *b, Isometry3::identity()))
            .collect();
        for (name, f) in &folding.folded {
            if let Some(b) = body_of_link.get(&f.link) {
                link_bodies.push((name.clone(), *b, f.offset));
            }
        }
        // Wheel-floor contact: a ball of the tyre radius touches the floor at one point, as a
        // tyre's contact patch does. A flat cylinder would touch with both rims and scrub when
        // the chair turns in place. The cylinders still collide with everything else.
        for l in &model.urdf.links {
            let Some(radius) = wheel_contacts(model, &l.name) else {
                continue;
            };
            let Some((body, offset)) = body_in(&link_bodies, &l.name) else {
                continue;
            };
            physics.insert_collider(
                ColliderBuilder::ball(radius as f32)
                    .position(to_pose(&offset))
                    .density(0.0)
                    .friction(friction_of(&l.name))
                    // The tyre's own friction, not its average with the floor's: a locked
                    // caster slides on its ball (see `lock_casters`).
                    .friction_combine_rule(CoefficientCombineRule::Min)
                    .collision_groups(contact_groups),
                Some(body),
            );
        }
        let slot = |name: &str, axis: JointAxis| -> Result<Slot, BackendError> {
            let k = joint_index
                .iter()
                .position(|&i| urdf.joints[i].name == name)
                .ok_or_else(|| device(format!("joint {name} not found in the physics model")))?;
            let handle = handles.joints[k]
                .joint
                .ok_or_else(|| device(format!("joint {name} did not become a multibody joint")))?;
            Ok(Slot { handle, axis })
        };
        let arm: [Slot; ARM_DOF] = {
            let mut v = Vec::with_capacity(ARM_DOF);
            for j in &model.arm.joints {
                v.push(slot(&j.name, JointAxis::AngX)?);
            }
            v.try_into().map_err(|_| device("arm joints"))?
        };
        let wheels = [
            slot(&model.joints[model.wheel_joints[0]].name, JointAxis::AngX)?,
            slot(&model.joints[model.wheel_joints[1]].name, JointAxis::AngX)?,
        ];
        let paddles = [
            slot(&model.gripper.paddles[0].name, JointAxis::LinX)?,
            slot(&model.gripper.paddles[1].name, JointAxis::LinX)?,
        ];
        let body = |name: &str| {
            body_in(&link_bodies, name)
                .ok_or_else(|| device(format!("link {name} has no rigid body")))
        };
        let (chassis, _) = body(&model.root_link)?;
        let mut ir = Vec::new();
        for (i, spec) in model.sensors.ir.iter().enumerate() {
            let mount = model
                .mount(&spec.link)
                .ok_or_else(|| device(format!("IR sensor {} has no mount", spec.link)))?;
            let first = (i as f64 + 1.0) * 0.007;
            let (on, folded_at) = body(&mount.body)?;
            ir.push(IrChannel {
                body: on,
                offset: folded_at * mount.offset,
                sim: SimulatedIr::new(
                    IrSensorModel::new(&spec.model),
                    scenario.noise.ir_sigma_v,
                    first,
                ),
            });
        }
        let arm_target = START_ARM_Q_DEG.map(f64::to_radians);
        let mut world = SimWorld {
            physics,
            steps: 0,
            arm,
            arm_target,
            wheels,
            paddles,
            paddle_drive: PaddleDrive::Stopped,
            paddle_hold: [0.0; 2],
            paddle_effort_n: model.gripper.paddles[0].limits.effort,
            chassis,
            link_bodies,
            objects,
            robot_colliders,
            world_colliders,
            drive: ChairDrive::new(JoystickCalibration::default(), ChairDriveLimits::default()),
            joystick: JoystickCalibration::default(),
            chair: model.chair,
            ir,
            rng: ChaCha8Rng::seed_from_u64(scenario.seed),
        };
        // The gripper starts open.
        let open = [
            model.gripper.paddles[0].limits.upper,
            model.gripper.paddles[1].limits.upper,
        ];
        world.paddle_hold = open;
        world.set_start_pose(&arm_target, open)?;
        world.configure_motors(model, &[0.0; ARM_DOF], [0.0; 2]);
        Ok(world)
    }

    /// Puts the arm at `q` (rad) and the paddles at `paddles` (m) instantly, before the first step.
    fn set_start_pose(
        &mut self,
        q: &[f64; ARM_DOF],
        paddles: [f64; 2],
    ) -> Result<(), BackendError> {
        let joints = &mut self.physics.multibody_joints;
        let targets = self
            .arm
            .iter()
            .zip(q.iter())
            .chain(self.paddles.iter().zip(paddles.iter()));
        let mut offsets = Vec::with_capacity(ARM_DOF + 2);
        for (slot, value) in targets {
            let (mb, link_id) = joints
                .get(slot.handle)
                .ok_or_else(|| device("joint missing"))?;
            let link = mb.link(link_id).ok_or_else(|| device("link missing"))?;
            offsets.push((link.assembly_id(), *value));
        }
        let (mb, _) = joints
            .get_mut(self.arm[0].handle)
            .ok_or_else(|| device("robot multibody missing"))?;
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (off, value) in offsets {
            disp[off] = value as f32;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.physics.bodies, true);
        mb.update_rigid_bodies(&mut self.physics.bodies, true);
        Ok(())
    }

    /// Sets every motor target for the next control period.
    fn configure_motors(
        &mut self,
        model: &RobotModel,
        rates: &[f64; ARM_DOF],
        wheel_rates: [f64; 2],
    ) {
        for (i, (joint, rate)) in model.arm.joints.iter().zip(rates).enumerate() {
            let effort = joint.limits.effort as f32;
            let (target, rate) = (self.arm_target[i] as f32, *rate as f32);
            self.with_joint(self.arm[i], |j, axis| {
                j.set_motor(axis, target, rate, ARM_STIFFNESS, ARM_DAMPING);
                j.set_motor_max_force(axis, effort);
            });
        }
        for (k, rate) in wheel_rates.iter().enumerate() {
            let rate = *rate as f32;
            self.with_joint(self.wheels[k], |j, axis| {
                j.set_motor_velocity(axis, rate, WHEEL_DAMPING);
                j.set_motor_max_force(axis, WHEEL_TORQUE_NM);
            });
        }
        let force = self.paddle_effort_n as f32;
        for k in 0..2 {
            let drive = self.paddle_drive;
            let held = self.paddle_hold[k] as f32;
            self.with_joint(self.paddles[k], |j, axis| {
                // Force-based, so a paddle stalled on an object squeezes with the full force
                // limit: the velocity gain reaches 20 N at a 4 mm/s stall.
                j.set_motor_model(axis, MotorModel::ForceBased);
                match drive {
                    PaddleDrive::Opening => {
                        j.set_motor_velocity(axis, PADDLE_SPEED_M_S as f32, PADDLE_GAIN_N_S_M)
                    }
                    PaddleDrive::Closing => {
                        j.set_motor_velocity(axis, -PADDLE_SPEED_M_S as f32, PADDLE_GAIN_N_S_M)
                    }
                    PaddleDrive::Stopped => {
                        j.set_motor(axis, held, 0.0, PADDLE_HOLD_N_M, PADDLE_GAIN_N_S_M)
                    }
                };
                j.set_motor_max_force(axis, force);
            });
        }
    }

    fn with_joint(&mut self, slot: Slot, f: impl FnOnce(&mut GenericJoint, JointAxis)) {
        if let Some((mb, link_id)) = self.physics.multibody_joints.get_mut(slot.handle) {
            if let Some(link) = mb.link_mut(link_id) {
                f(&mut link.joint.data, slot.axis);
            }
        }
    }

    fn coordinate(&self, slot: Slot) -> f64 {
        self.physics
            .multibody_joints
            .get(slot.handle)
            .and_then(|(mb, link_id)| mb.link(link_id))
            .map(|link| {
                let c = link.joint().coords();
                let i = match slot.axis {
                    JointAxis::LinX => 0,
                    _ => 3,
                };
                f64::from(c[i])
            })
            .unwrap_or(f64::NAN)
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * PHYSICS_DT_S
    }

    /// Arm joint angles (rad) as the encoders report them.
    pub fn arm_q(&self) -> [f64; ARM_DOF] {
        std::array::from_fn(|i| self.coordinate(self.arm[i]))
    }

    /// Drive-wheel angles, left then right (rad).
    pub fn wheel_angles(&self) -> [f64; 2] {
        [
            self.coordinate(self.wheels[0]),
            self.coordinate(self.wheels[1]),
        ]
    }

    /// Opening between the paddles (m).
    pub fn gripper_opening_m(&self) -> f64 {
        self.coordinate(self.paddles[0]) + self.coordinate(self.paddles[1])
    }

    /// Latest IR outputs (V), in the order of `model.sensors.ir`.
    pub fn ir_volts(&self) -> Vec<f64> {
        self.ir.iter().map(|c| c.sim.volts()).collect()
    }

    /// Ground truth for harnesses and tests (never crosses the `Backend` trait): the chair's pose
    /// on the floor `[x m, y m, yaw rad]` (world frame).
    pub fn chair_pose(&self) -> [f64; 3] {
        let p = self.body_pose(self.chassis);
        let t = p.translation.vector;
        let heading = p.rotation * Vector3::x();
        [t.x, t.y, heading.y.atan2(heading.x)]
    }

    /// Ground truth: pose of a graspable object (world frame), by id.
    pub fn object_pose(&self, id: &str) -> Option<Isometry3<f64>> {
        self.objects
            .iter()
            .find(|(name, _)| name == id)
            .map(|(_, h)| self.body_pose(*h))
    }

    /// Ground truth: pose of a URDF link that has a body, or of a mounted frame (`tool`, a
    /// sensor), in the world frame.
    pub fn frame_pose(&self, model: &RobotModel, frame: &str) -> Option<Isometry3<f64>> {
        let (link, offset) = match model.mount(frame) {
            Some(m) => (m.body.as_str(), m.offset),
            None => (frame, Isometry3::identity()),
        };
        let (h, folded_at) = body_in(&self.link_bodies, link)?;
        Some(self.body_pose(h) * folded_at * offset)
    }

    /// Ground truth: the robot's links touching the world now, as (link, world id) pairs
    /// (furniture parts are named `<furniture>/<part>`; the floor is not counted). Touching is
    /// a contact point at most [`TOUCH_M`] apart: rapier's solver also keeps speculative contacts
    /// of shapes up to its prediction distance (2 cm) apart, which are near misses.
    pub fn robot_contacts(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        for pair in self.physics.narrow_phase.contact_pairs() {
            let touching = pair
                .manifolds()
                .iter()
                .any(|m| m.points.iter().any(|p| p.dist <= TOUCH_M));
            if !touching {
                continue;
            }
            let (a, b) = (pair.collider1, pair.collider2);
            let (robot, world) = (&self.robot_colliders, &self.world_colliders);
            let found = robot
                .get(&a)
                .zip(world.get(&b))
                .or_else(|| robot.get(&b).zip(world.get(&a)));
            out.extend(found.map(|(link, what)| (link.clone(), what.clone())));
        }
        out.sort();
        out
    }

    /// Overlaps of the arm and gripper with the user's body volumes, as (robot link, user
    /// link), sorted. The multibody's self-contacts are off, so the narrow phase never reports
    /// these; they are found by shape intersection tests of the current poses.
    pub fn arm_user_contacts(&self) -> Vec<(String, String)> {
        let moving = |l: &str| l.starts_with("arm_link_") || l.starts_with("gripper_");
        let user: Vec<_> = self
            .robot_colliders
            .iter()
            .filter(|(_, l)| l.starts_with("user_"))
            .filter_map(|(h, l)| self.physics.colliders.get(*h).map(|c| (c, l)))
            .collect();
        let mut out = Vec::new();
        for (h, link) in &self.robot_colliders {
            let Some(a) = self.physics.colliders.get(*h).filter(|_| moving(link)) else {
                continue;
            };
            for (b, user_link) in &user {
                let hit = rapier3d::parry::query::intersection_test(
                    a.position(),
                    a.shape(),
                    b.position(),
                    b.shape(),
                );
                if hit.is_ok_and(|i| i.intersecting) {
                    out.push((link.clone(), (*user_link).clone()));
                }
            }
        }
        out.sort();
        out.dedup();
        out
    }

    fn body_pose(&self, h: RigidBodyHandle) -> Isometry3<f64> {
        self.physics
            .bodies
            .get(h)
            .map(|b| from_pose(b.position()))
            .unwrap_or_else(Isometry3::identity)
    }

    /// Applies `command` for one control period and advances the physics to the next tick.
    pub fn apply(&mut self, model: &RobotModel, command: &Command) -> Result<(), BackendError> {
        let joystick = self
            .joystick
            .volts_for(command.chair_v_m_s, command.chair_omega_rad_s);
        let inputs = PlantInputs {
            joystick,
            arm_rates_rad_s: command.arm_rates_rad_s,
            gripper: command.gripper,
        };
        self.advance(model, &inputs, STEPS_PER_TICK)
    }

    /// The joystick calibration the simulated chair's controller reads its inputs with.
    pub fn joystick_calibration(&self) -> JoystickCalibration {
        self.joystick
    }

    /// Drives the plant with device-level inputs for `steps` physics steps of `PHYSICS_DT_S`
    /// (the emulators do this at their own rate; `apply` does it for one control period).
    pub fn advance(
        &mut self,
        model: &RobotModel,
        inputs: &PlantInputs,
        steps: u32,
    ) -> Result<(), BackendError> {
        self.drive.set_input(inputs.joystick);
        self.paddle_drive = match inputs.gripper {
            GripperCommand::Open => PaddleDrive::Opening,
            GripperCommand::Close => PaddleDrive::Closing,
            GripperCommand::Hold => self.paddle_drive,
        };
        for _ in 0..steps {
            for i in 0..ARM_DOF {
                self.arm_target[i] += inputs.arm_rates_rad_s[i] * PHYSICS_DT_S;
            }
            let wheel_rates = self.drive.step(PHYSICS_DT_S, &self.chair);
            self.configure_motors(model, &inputs.arm_rates_rad_s, wheel_rates);
            self.physics.step();
            self.steps += 1;
            self.sample_ir();
        }
        if !self.chair_pose().iter().all(|v| v.is_finite()) {
            return Err(device("physics diverged (non-finite chair pose)"));
        }
        Ok(())
    }

    fn sample_ir(&mut self) {
        let t = self.time_s();
        let filter = QueryFilter::default().groups(InteractionGroups::new(
            RAY_GROUP,
            WORLD_GROUP | FLOOR_GROUP,
            InteractionTestMode::And,
        ));
        for k in 0..self.ir.len() {
            if !self.ir[k].sim.due(t) {
                continue;
            }
            let pose = self.body_pose(self.ir[k].body) * self.ir[k].offset;
            let origin = pose.translation.vector;
            let mut nearest: Option<f64> = None;
            let query = self.physics.query_pipeline_with_filter(filter);
            for dir in self.ir[k].sim.beam_directions() {
                let d = pose.rotation * dir;
                let ray = Ray::new(to_vec(&origin), to_vec(&d));
                if let Some((_, toi)) = query.cast_ray(&ray, 1.5, true) {
                    let toi = f64::from(toi);
                    nearest = Some(nearest.map_or(toi, |n: f64| n.min(toi)));
                }
            }
            let rng = &mut self.rng;
            self.ir[k].sim.sample(t, nearest, rng);
        }
    }
}

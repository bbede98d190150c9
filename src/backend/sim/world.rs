//! `SimWorld`: the WMRA on the floor of a scenario in rapier: the chair a rigid body on its two
//! drive wheels' revolute joints, the arm kinematic links servoed to the commanded joint rates
//! (`KinematicArm`), the force-limited paddles on prismatic joints, and the infrared sensors.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use super::chair_drive::{ChairDrive, ChairDriveLimits};
use super::convert::{from_pose, to_pose, to_vec};
use super::fold::{fold_chain_inertia, fold_fixed_links};
use super::ir::SimulatedIr;
use super::kinematic_arm::{ArmJoint, KinematicArm};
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
/// substeps' within 1 mm and 1 mrad over 4 s of driving and turning (`wmra sim`); with 2 a
/// lifted cereal box slid 1.4 mm down the paddles in the first 5 cm of the lift, 0.1 mm with 3.
const SOLVER_SUBSTEPS: usize = 3;

/// Solver iterations per substep (rapier's default is 1). The paddles are 0.1 kg bodies on the
/// kinematic arm: with 1 iteration their friction let a lifted 0.45 kg cereal box slide out of a
/// 20 N grip; with 2 it slid 1.5 mm in the first 5 cm of a lift, with 4 it holds.
const PGS_ITERATIONS: usize = 4;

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
/// Drive-wheel motor gain (1/s) and torque limit (N m).
const WHEEL_DAMPING: f32 = 1.0e4;
const WHEEL_TORQUE_NM: f32 = 60.0;
/// Friction of the drive tyres, caster tyres and gripper pads.
const TYRE_FRICTION: f32 = 1.0;
const CASTER_FRICTION: f32 = 0.02;
const PAD_FRICTION: f32 = 1.2;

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
    /// The arm: kinematic links posed from the chassis and the integrated joint rates.
    arm: KinematicArm,
    /// The drive wheels' joints on the chassis, left then right.
    wheels: [ImpulseJointHandle; 2],
    /// The drive tyres' floor-contact balls.
    drive_contacts: Vec<ColliderHandle>,
    /// Drive-wheel angles since the start, left then right (rad).
    wheel_angle_rad: [f64; 2],
    /// The wheels' angles at the last step, within (-pi, pi] (rad).
    wheel_wrapped_rad: [f64; 2],
    /// The paddles' prismatic joints on the last arm link, left then right.
    paddles: [ImpulseJointHandle; 2],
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
/// third of the robot's degrees of freedom and 40 % of the physics step's cost.
fn lock_casters(urdf: &mut rapier3d_urdf::urdf_rs::Robot) {
    for joint in &mut urdf.joints {
        if joint.name.starts_with("caster_") {
            joint.joint_type = rapier3d_urdf::urdf_rs::JointType::Fixed;
        }
    }
}

/// The robot's rigid bodies, colliders and joints as inserted into the physics world.
struct InsertedRobot {
    /// Every physics link: its name, body and colliders (in its URDF collision order).
    links: Vec<(String, RigidBodyHandle, Vec<ColliderHandle>)>,
    /// The arm's joints by name; their links are kinematic bodies without a joint.
    arm: HashMap<String, ArmJoint>,
    /// The paddles' joints by name: impulse joints from the last arm link.
    paddles: HashMap<String, ImpulseJointHandle>,
    /// Every other joint (the drive wheels) by name: impulse joints on the chassis.
    wheels: HashMap<String, ImpulseJointHandle>,
}

/// Inserts `robot`, loaded from `urdf`, into `physics`: the links that the joints named in
/// `arm` move become kinematic bodies posed by a `KinematicArm`; every other joint (the paddles'
/// and the drive wheels') becomes an impulse joint. No multibody: rapier 0.36's multibody
/// mishandles a free root whose centre of mass is off its origin (the chassis's is 6.6 cm ahead
/// of the axle): turning 90 deg in place moved the axle midpoint 10 cm, the chair turning about
/// its centre of mass as if the tyres had no side grip; and its mass matrix, rebuilt at every
/// solver substep, cost a third of the physics step.
fn insert_robot(
    physics: &mut PhysicsWorld,
    robot: UrdfRobot,
    urdf: &rapier3d_urdf::urdf_rs::Robot,
    arm: &[&str],
    paddles: &[&str],
) -> InsertedRobot {
    let joint_name = |j: &rapier3d_urdf::UrdfJoint| urdf.joints[j.urdf_joint_index].name.clone();
    let kinematic: Vec<usize> = robot
        .joints
        .iter()
        .filter(|j| arm.contains(&joint_name(j).as_str()))
        .map(|j| j.link2)
        .collect();
    let mut links = Vec::with_capacity(robot.links.len());
    for (k, link) in robot.links.into_iter().enumerate() {
        let mut body = link.body;
        if kinematic.contains(&k) {
            body.set_body_type(RigidBodyType::KinematicPositionBased, false);
        }
        let handle = physics.bodies.insert(body);
        let colliders = link
            .colliders
            .into_iter()
            .map(|c| {
                physics
                    .colliders
                    .insert_with_parent(c.collider, handle, &mut physics.bodies)
            })
            .collect();
        let name = urdf.links[link.urdf_link_index].name.clone();
        links.push((name, handle, colliders));
    }
    let mut inserted = InsertedRobot {
        links,
        arm: HashMap::new(),
        paddles: HashMap::new(),
        wheels: HashMap::new(),
    };
    for j in robot.joints {
        let name = joint_name(&j);
        let (parent, child) = (inserted.links[j.link1].1, inserted.links[j.link2].1);
        if arm.contains(&name.as_str()) {
            let joint = ArmJoint {
                parent,
                child,
                frame_in_parent: from_pose(&j.joint.local_frame1),
                frame_in_child: from_pose(&j.joint.local_frame2),
            };
            inserted.arm.insert(name, joint);
        } else if paddles.contains(&name.as_str()) {
            let handle = physics.impulse_joints.insert(parent, child, j.joint, true);
            inserted.paddles.insert(name, handle);
        } else {
            let handle = physics.impulse_joints.insert(parent, child, j.joint, true);
            inserted.wheels.insert(name, handle);
        }
    }
    inserted
}

/// The joint `name` in `found`, or an error naming it.
fn joint<T: Copy>(found: &HashMap<String, T>, name: &str) -> Result<T, BackendError> {
    found
        .get(name)
        .copied()
        .ok_or_else(|| device(format!("joint {name} not found in the physics model")))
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
        physics.integration_parameters.num_internal_pgs_iterations = PGS_ITERATIONS;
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

        // The robot from the URDF, its chassis free on the floor.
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
        let start_q = START_ARM_Q_DEG.map(f64::to_radians);
        let chain: Vec<(&str, f64)> = model
            .arm
            .joints
            .iter()
            .zip(start_q)
            .map(|(j, q)| (j.name.as_str(), q))
            .collect();
        fold_chain_inertia(&mut urdf, &model.root_link, &chain).map_err(|joint| {
            device(format!(
                "arm joint {joint} does not continue the chain from {}",
                model.root_link
            ))
        })?;
        let robot = UrdfRobot::from_robot(&urdf, options, std::path::Path::new("."));
        let arm_names: Vec<&str> = model.arm.joints.iter().map(|j| j.name.as_str()).collect();
        let paddle_names = [
            model.gripper.paddles[0].name.as_str(),
            model.gripper.paddles[1].name.as_str(),
        ];
        let inserted = insert_robot(&mut physics, robot, &urdf, &arm_names, &paddle_names);
        let robot_groups =
            InteractionGroups::new(ROBOT_GROUP, WORLD_GROUP, InteractionTestMode::And);
        let contact_groups =
            InteractionGroups::new(ROBOT_GROUP, FLOOR_GROUP, InteractionTestMode::And);
        let mut body_of_link = HashMap::new();
        let mut robot_colliders = HashMap::new();
        for (name, body, colliders) in &inserted.links {
            body_of_link.insert(name.clone(), *body);
            let kinematic = inserted.arm.values().any(|j| j.child == *body);
            let owners = folding.collision_owners.get(name);
            for (i, c) in colliders.iter().enumerate() {
                // Named by the link it belongs to in the model, folded or not.
                let owner = owners.and_then(|o| o.get(i)).unwrap_or(name);
                robot_colliders.insert(*c, owner.clone());
                if let Some(col) = physics.colliders.get_mut(*c) {
                    col.set_collision_groups(robot_groups);
                    col.set_friction(friction_of(owner));
                    if kinematic {
                        // rapier skips kinematic-fixed pairs by default; the collision judge
                        // must see the arm touch the furniture.
                        col.set_active_collision_types(
                            ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_FIXED,
                        );
                    }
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
        let mut drive_contacts = Vec::new();
        for l in &model.urdf.links {
            let Some(radius) = wheel_contacts(model, &l.name) else {
                continue;
            };
            let Some((body, offset)) = body_in(&link_bodies, &l.name) else {
                continue;
            };
            let contact = physics.insert_collider(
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
            if l.name.starts_with("wheel_") {
                drive_contacts.push(contact);
            }
        }
        let arm_joints: [ArmJoint; ARM_DOF] = {
            let mut v = Vec::with_capacity(ARM_DOF);
            for name in &arm_names {
                v.push(joint(&inserted.arm, name)?);
            }
            v.try_into().map_err(|_| device("arm joints"))?
        };
        let arm = KinematicArm::new(arm_joints, start_q, model.arm_lower(), model.arm_upper())
            .map_err(|i| {
                device(format!(
                    "arm joint {} does not hang from the previous joint's link",
                    arm_names[i]
                ))
            })?;
        let wheels = [
            joint(&inserted.wheels, &model.joints[model.wheel_joints[0]].name)?,
            joint(&inserted.wheels, &model.joints[model.wheel_joints[1]].name)?,
        ];
        let paddles = [
            joint(&inserted.paddles, paddle_names[0])?,
            joint(&inserted.paddles, paddle_names[1])?,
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
        let mut world = SimWorld {
            physics,
            steps: 0,
            arm,
            wheels,
            wheel_angle_rad: [0.0; 2],
            drive_contacts,
            wheel_wrapped_rad: [0.0; 2],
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
        world.set_start_pose(open);
        world.wheel_wrapped_rad = [world.wheel_wrapped(0), world.wheel_wrapped(1)];
        world.configure_motors([0.0; 2]);
        Ok(world)
    }

    /// Puts the arm at its joint angles and the paddles at `paddles` (m) instantly, before the
    /// first step.
    fn set_start_pose(&mut self, paddles: [f64; 2]) {
        let chassis = self.body_pose(self.chassis);
        self.arm.place(&mut self.physics.bodies, &chassis);
        for (handle, x) in self.paddles.iter().zip(paddles) {
            let Some(j) = self.physics.impulse_joints.get(*handle) else {
                continue;
            };
            let (on, paddle) = (j.body1(), j.body2());
            let slide = Translation3::new(x, 0.0, 0.0);
            let pose = self.body_pose(on)
                * from_pose(&j.data.local_frame1)
                * slide
                * from_pose(&j.data.local_frame2).inverse();
            if let Some(b) = self.physics.bodies.get_mut(paddle) {
                b.set_position(to_pose(&pose), true);
            }
        }
    }

    /// Sets the wheel and paddle motor targets for the next physics step.
    fn configure_motors(&mut self, wheel_rates: [f64; 2]) {
        for (k, rate) in wheel_rates.iter().enumerate() {
            let rate = *rate as f32;
            if let Some(j) = self.wheel_joint(k) {
                j.set_motor_velocity(JointAxis::AngX, rate, WHEEL_DAMPING);
                j.set_motor_max_force(JointAxis::AngX, WHEEL_TORQUE_NM);
            }
        }
        let force = self.paddle_effort_n as f32;
        for k in 0..2 {
            let drive = self.paddle_drive;
            let held = self.paddle_hold[k] as f32;
            let Some(joint) = self.physics.impulse_joints.get_mut(self.paddles[k], false) else {
                continue;
            };
            let (j, axis) = (&mut joint.data, JointAxis::LinX);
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
        }
    }

    /// Wheel `k`'s joint.
    fn wheel_joint(&mut self, k: usize) -> Option<&mut GenericJoint> {
        self.physics
            .impulse_joints
            .get_mut(self.wheels[k], false)
            .map(|j| &mut j.data)
    }

    /// Adds each wheel's turn in the last step to its angle (a step turns a wheel far less
    /// than half a revolution).
    fn track_wheel_angles(&mut self) {
        for k in 0..2 {
            let now = self.wheel_wrapped(k);
            let turn = now - self.wheel_wrapped_rad[k];
            let turn = (turn + PI).rem_euclid(2.0 * PI) - PI;
            self.wheel_angle_rad[k] += turn;
            self.wheel_wrapped_rad[k] = now;
        }
    }

    /// An impulse joint's second frame in its first, from the bodies' poses (m, rad): the
    /// joint's coordinates are its rotation and translation about and along their x axis.
    fn joint_offset(&self, handle: ImpulseJointHandle) -> Option<Isometry3<f64>> {
        let j = self.physics.impulse_joints.get(handle)?;
        let first = self.body_pose(j.body1()) * from_pose(&j.data.local_frame1);
        let second = self.body_pose(j.body2()) * from_pose(&j.data.local_frame2);
        Some(first.inverse() * second)
    }

    /// Wheel `k`'s angle about its axle in (-pi, pi] (rad), from the poses.
    fn wheel_wrapped(&self, k: usize) -> f64 {
        self.joint_offset(self.wheels[k]).map_or(f64::NAN, |o| {
            let y = o.rotation * Vector3::y();
            y.z.atan2(y.y)
        })
    }

    /// Paddle `k`'s position along its joint axis (m, 0 closed at the centre line).
    fn paddle_position(&self, k: usize) -> f64 {
        self.joint_offset(self.paddles[k])
            .map_or(f64::NAN, |o| o.translation.x)
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * PHYSICS_DT_S
    }

    /// Arm joint angles (rad) as the encoders report them.
    pub fn arm_q(&self) -> [f64; ARM_DOF] {
        self.arm.q()
    }

    /// Drive-wheel angles, left then right (rad).
    pub fn wheel_angles(&self) -> [f64; 2] {
        self.wheel_angle_rad
    }

    /// Opening between the paddles (m).
    pub fn gripper_opening_m(&self) -> f64 {
        self.paddle_position(0) + self.paddle_position(1)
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
    /// link), sorted. The robot's colliders share a collision group that does not collide with
    /// itself, so the narrow phase never reports these; they are found by shape intersection
    /// tests of the current poses.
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

    /// Ground truth: for every arm and gripper link, its nearest user body volume, as (robot
    /// link, user link, gap in m; 0 when they touch or overlap), sorted by link.
    pub fn arm_user_clearances(&self) -> Vec<(String, String, f64)> {
        let colliders = |keep: fn(&str) -> bool| {
            self.robot_colliders
                .iter()
                .filter(move |(_, l)| keep(l))
                .filter_map(|(h, l)| self.physics.colliders.get(*h).map(|c| (c, l)))
        };
        let moving = |l: &str| l.starts_with("arm_link_") || l.starts_with("gripper_");
        let user = |l: &str| l.starts_with("user_");
        let mut out: Vec<(String, String, f64)> = Vec::new();
        for (a, link) in colliders(moving) {
            for (b, user_link) in colliders(user) {
                let d = collider_gap_m(a, b);
                match out.iter_mut().find(|(l, _, _)| l == link) {
                    Some(entry) if d < entry.2 => *entry = (link.clone(), user_link.clone(), d),
                    Some(_) => {}
                    None => out.push((link.clone(), user_link.clone(), d)),
                }
            }
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// A fault's hook (`FaultySim`): the drive tyres grip the floor with `fraction` (0..1) of
    /// their friction from the next step on, as on a slippery patch; 1 restores them.
    pub fn set_drive_traction(&mut self, fraction: f64) {
        for h in &self.drive_contacts {
            if let Some(c) = self.physics.colliders.get_mut(*h) {
                c.set_friction(TYRE_FRICTION * fraction as f32);
            }
        }
    }

    /// A fault's hook (`FaultySim`): the paddle motors' force limit (N, >= 0) from the next
    /// step on; the URDF's effort (20 N) restores them.
    pub fn set_paddle_effort_n(&mut self, effort_n: f64) {
        self.paddle_effort_n = effort_n;
    }

    /// Ground truth: the nearest user body volume to graspable object `id`, as (user link,
    /// gap in m; 0 when they touch or overlap), or `None` for an unknown id.
    pub fn object_user_clearance(&self, id: &str) -> Option<(String, f64)> {
        let (_, body) = self.objects.iter().find(|(name, _)| name == id)?;
        let body = self.physics.bodies.get(*body)?;
        let mut best: Option<(String, f64)> = None;
        for a in body.colliders() {
            let Some(a) = self.physics.colliders.get(*a) else {
                continue;
            };
            for (h, user_link) in self.robot_colliders.iter() {
                let Some(b) = self
                    .physics
                    .colliders
                    .get(*h)
                    .filter(|_| user_link.starts_with("user_"))
                else {
                    continue;
                };
                let d = collider_gap_m(a, b);
                if best
                    .as_ref()
                    .is_none_or(|(l, e)| d < *e || (d == *e && user_link < l))
                {
                    best = Some((user_link.clone(), d));
                }
            }
        }
        best
    }

    fn body_pose(&self, h: RigidBodyHandle) -> Isometry3<f64> {
        self.physics
            .bodies
            .get(h)
            .map(|b| from_pose(b.position()))
            .unwrap_or_else(Isometry3::identity)
    }

    /// Applies `command` for one control period and advances the physics to the next tick.
    pub fn apply(&mut self, command: &Command) -> Result<(), BackendError> {
        let joystick = self
            .joystick
            .volts_for(command.chair_v_m_s, command.chair_omega_rad_s);
        let inputs = PlantInputs {
            joystick,
            arm_rates_rad_s: command.arm_rates_rad_s,
            gripper: command.gripper,
        };
        self.advance(&inputs, STEPS_PER_TICK)
    }

    /// The joystick calibration the simulated chair's controller reads its inputs with.
    pub fn joystick_calibration(&self) -> JoystickCalibration {
        self.joystick
    }

    /// Drives the plant with device-level inputs for `steps` physics steps of `PHYSICS_DT_S`
    /// (the emulators do this at their own rate; `apply` does it for one control period).
    pub fn advance(&mut self, inputs: &PlantInputs, steps: u32) -> Result<(), BackendError> {
        self.drive.set_input(inputs.joystick);
        self.paddle_drive = match inputs.gripper {
            GripperCommand::Open => PaddleDrive::Opening,
            GripperCommand::Close => PaddleDrive::Closing,
            GripperCommand::Hold => self.paddle_drive,
        };
        for _ in 0..steps {
            // The links' poses at the end of the step ride the chassis where its present
            // velocity takes it; the next step starts from where it really got to.
            let chassis = self
                .physics
                .bodies
                .get(self.chassis)
                .map_or_else(Isometry3::identity, |b| {
                    from_pose(&b.predict_position_using_velocity(PHYSICS_DT_S as f32))
                });
            self.arm.drive(
                &mut self.physics.bodies,
                &chassis,
                &inputs.arm_rates_rad_s,
                PHYSICS_DT_S,
            );
            let wheel_rates = self.drive.step(PHYSICS_DT_S, &self.chair);
            self.configure_motors(wheel_rates);
            self.physics.step();
            self.track_wheel_angles();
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

/// The gap between two colliders (m; 0 when they touch or overlap).
fn collider_gap_m(a: &Collider, b: &Collider) -> f64 {
    rapier3d::parry::query::distance(a.position(), a.shape(), b.position(), b.shape())
        .map_or(0.0, |d| f64::from(d.distance))
}

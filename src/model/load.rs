//! Building and validating a [`RobotModel`] from URDF and sensors.toml text.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;

use super::{
    ArmChain, ChairGeometry, FrameMount, GripperSpec, JointKind, JointLimits, JointSpec,
    ModelError, RobotModel, SensorSet, ARM_DOF, ARM_JOINTS,
};

/// Name the root link must have.
const ROOT: &str = "base_link";
/// Name of the tool frame (DH frame 7).
const TOOL: &str = "tool";
/// Drive wheel joints, left then right.
const WHEELS: [&str; 2] = ["wheel_left_joint", "wheel_right_joint"];
/// Gripper paddle joints, left then right.
const PADDLES: [&str; 2] = ["gripper_left_joint", "gripper_right_joint"];

/// The URDF's tree: joints by child link, for walking up.
struct Tree<'a> {
    file: &'a Path,
    joints: &'a [JointSpec],
    by_child: HashMap<&'a str, usize>,
}

impl<'a> Tree<'a> {
    fn joint(&self, name: &str) -> Result<(usize, &'a JointSpec), ModelError> {
        self.joints
            .iter()
            .enumerate()
            .find(|(_, j)| j.name == name)
            .ok_or_else(|| {
                ModelError::invalid(self.file, format!("joint {name}"), "missing from the URDF")
            })
    }

    /// Walks up through fixed joints from `link`: the first moving ancestor and the pose in it.
    fn rigid_mount<'b>(&self, link: &'b str) -> (&'b str, Isometry3<f64>)
    where
        'a: 'b,
    {
        let mut offset = Isometry3::identity();
        let mut current: &'b str = link;
        while let Some(&j) = self.by_child.get(current) {
            let joint = &self.joints[j];
            if joint.kind != JointKind::Fixed {
                break;
            }
            offset = joint.origin * offset;
            current = joint.parent.as_str();
        }
        (current, offset)
    }
}

/// Parses and validates everything; see [`RobotModel::from_strs`].
pub(super) fn build(
    urdf_path: &Path,
    urdf_text: &str,
    sensors_path: &Path,
    sensors_text: &str,
) -> Result<RobotModel, ModelError> {
    let file = urdf_path;
    let urdf = urdf_rs::read_from_string(urdf_text).map_err(|e| ModelError::Parse {
        file: file.to_path_buf(),
        message: e.to_string(),
    })?;
    let joints = urdf
        .joints
        .iter()
        .map(|j| convert_joint(file, j))
        .collect::<Result<Vec<_>, _>>()?;

    let link_names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
    let mut by_child = HashMap::new();
    for (i, j) in joints.iter().enumerate() {
        for (role, link) in [("parent", &j.parent), ("child", &j.child)] {
            if !link_names.contains(&link.as_str()) {
                return Err(ModelError::invalid(
                    file,
                    format!("joint {}", j.name),
                    format!("{role} link `{link}` is not defined"),
                ));
            }
        }
        if by_child.insert(j.child.as_str(), i).is_some() {
            return Err(ModelError::invalid(
                file,
                format!("link {}", j.child),
                "is the child of more than one joint",
            ));
        }
    }
    let roots: Vec<&str> = link_names
        .iter()
        .copied()
        .filter(|l| !by_child.contains_key(l))
        .collect();
    if roots != [ROOT] {
        return Err(ModelError::invalid(
            file,
            "robot",
            format!("the tree must have the single root `{ROOT}`, found roots {roots:?}"),
        ));
    }
    let tree = Tree {
        file,
        joints: &joints,
        by_child,
    };

    let arm = arm_chain(&tree)?;
    let (base_body, arm_base_in_chair) = tree.rigid_mount(&arm.base_link);
    if base_body != ROOT || arm_base_in_chair.rotation.angle() > 1e-9 {
        return Err(ModelError::invalid(
            file,
            format!("link {}", arm.base_link),
            format!(
                "the arm base must be a pure translation from {ROOT} through fixed joints \
                 (found body `{base_body}`, rotation {:.3e} rad)",
                arm_base_in_chair.rotation.angle()
            ),
        ));
    }
    let (wheel_joints, chair) = chair_geometry(&tree, &urdf, arm_base_in_chair.translation.vector)?;
    let gripper = gripper(&tree)?;
    let sensors = SensorSet::parse(sensors_path, sensors_text, &link_names)?;
    let mounts = link_names
        .iter()
        .map(|link| {
            let (body, offset) = tree.rigid_mount(link);
            FrameMount {
                link: link.to_string(),
                body: body.to_string(),
                offset,
            }
        })
        .collect();
    let root_link = ROOT.to_string();
    Ok(RobotModel {
        urdf_path: urdf_path.to_path_buf(),
        urdf,
        joints,
        root_link,
        arm,
        arm_base_in_chair,
        chair,
        wheel_joints,
        gripper,
        sensors,
        mounts,
    })
}

fn convert_joint(file: &Path, j: &urdf_rs::Joint) -> Result<JointSpec, ModelError> {
    let element = format!("joint {}", j.name);
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(ModelError::invalid(
                file,
                element,
                format!(
                "joint type {other:?} is not supported (revolute, continuous, prismatic, fixed)"
            ),
            ))
        }
    };
    let finite3 = |what: &str, v: &[f64; 3]| -> Result<Vector3<f64>, ModelError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vector3::from(*v))
        } else {
            Err(ModelError::invalid(
                file,
                format!("{element} {what}"),
                format!("must be finite, got {v:?}"),
            ))
        }
    };
    let xyz = finite3("origin xyz", &j.origin.xyz.0)?;
    let rpy = finite3("origin rpy", &j.origin.rpy.0)?;
    let axis_v = finite3("axis xyz", &j.axis.xyz.0)?;
    let axis = Unit::try_new(axis_v, 1e-9).ok_or_else(|| {
        ModelError::invalid(
            file,
            format!("{element} axis"),
            format!("axis {axis_v:?} has zero length"),
        )
    })?;
    let origin = Isometry3::from_parts(
        Translation3::from(xyz),
        UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
    );
    let l = &j.limit;
    let or_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    let limits = match kind {
        JointKind::Revolute | JointKind::Prismatic => {
            if !(l.lower.is_finite() && l.upper.is_finite()) || l.lower >= l.upper {
                return Err(ModelError::invalid(
                    file,
                    format!("{element} limit"),
                    format!("lower {} must be below upper {}", l.lower, l.upper),
                ));
            }
            if !(l.velocity.is_finite() && l.velocity > 0.0) {
                return Err(ModelError::invalid(
                    file,
                    format!("{element} limit"),
                    format!("velocity must be positive, got {}", l.velocity),
                ));
            }
            JointLimits {
                lower: l.lower,
                upper: l.upper,
                velocity: l.velocity,
                effort: or_inf(l.effort),
            }
        }
        JointKind::Continuous | JointKind::Fixed => JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: or_inf(l.velocity),
            effort: or_inf(l.effort),
        },
    };
    Ok(JointSpec {
        name: j.name.clone(),
        kind,
        parent: j.parent.link.clone(),
        child: j.child.link.clone(),
        origin,
        axis,
        limits,
    })
}

fn arm_chain(tree: &Tree) -> Result<ArmChain, ModelError> {
    let mut chain = Vec::with_capacity(ARM_DOF);
    for (i, name) in ARM_JOINTS.iter().enumerate() {
        let (_, j) = tree.joint(name)?;
        if j.kind != JointKind::Revolute {
            return Err(ModelError::invalid(
                tree.file,
                format!("joint {name}"),
                format!("must be revolute, is {}", j.kind.as_str()),
            ));
        }
        if let Some(prev) = chain.last() {
            let prev: &JointSpec = prev;
            if j.parent != prev.child {
                return Err(ModelError::invalid(
                    tree.file,
                    format!("joint {name}"),
                    format!(
                        "parent link `{}` must be `{}`, the child of {}",
                        j.parent,
                        prev.child,
                        ARM_JOINTS[i - 1]
                    ),
                ));
            }
        }
        chain.push(j.clone());
    }
    let last = chain[ARM_DOF - 1].child.clone();
    let (body, tool_in_last) = tree.rigid_mount(TOOL);
    if !tree.joints.iter().any(|j| j.child == TOOL) || body != last {
        return Err(ModelError::invalid(
            tree.file,
            format!("link {TOOL}"),
            format!("must exist and be fixed to `{last}`, the child of arm_joint_7"),
        ));
    }
    let base_link = chain[0].parent.clone();
    let joints: [JointSpec; ARM_DOF] = chain
        .try_into()
        .unwrap_or_else(|_| unreachable!("the loop pushes exactly ARM_DOF joints"));
    Ok(ArmChain {
        joints,
        base_link,
        tool_in_last,
    })
}

fn chair_geometry(
    tree: &Tree,
    urdf: &urdf_rs::Robot,
    arm_base: Vector3<f64>,
) -> Result<([usize; 2], ChairGeometry), ModelError> {
    let mut idx = [0; 2];
    let mut radius = [0.0; 2];
    let mut y = [0.0; 2];
    for (k, name) in WHEELS.iter().enumerate() {
        let (i, j) = tree.joint(name)?;
        let element = format!("joint {name}");
        if !matches!(j.kind, JointKind::Continuous | JointKind::Revolute) || j.parent != ROOT {
            return Err(ModelError::invalid(
                tree.file,
                element,
                format!(
                    "must be a continuous joint on {ROOT}, is {} on `{}`",
                    j.kind.as_str(),
                    j.parent
                ),
            ));
        }
        let link = urdf.links.iter().find(|l| l.name == j.child);
        let r = link.and_then(|l| {
            l.collision.iter().find_map(|c| match c.geometry {
                urdf_rs::Geometry::Cylinder { radius, .. } => Some(radius),
                _ => None,
            })
        });
        radius[k] = match r {
            Some(r) if r > 0.0 => r,
            _ => {
                return Err(ModelError::invalid(
                    tree.file,
                    format!("link {}", j.child),
                    "a drive wheel needs a cylinder collision (its radius is the wheel radius)",
                ))
            }
        };
        idx[k] = i;
        y[k] = j.origin.translation.vector.y;
    }
    if (radius[0] - radius[1]).abs() > 1e-6 {
        return Err(ModelError::invalid(
            tree.file,
            "wheel links",
            format!(
                "left and right wheel radii differ: {} m vs {} m",
                radius[0], radius[1]
            ),
        ));
    }
    let track = y[0] - y[1];
    if track <= 0.0 {
        return Err(ModelError::invalid(
            tree.file,
            format!("joint {}", WHEELS[0]),
            format!("the left wheel must be left (+y) of the right one; track {track} m"),
        ));
    }
    Ok((
        idx,
        ChairGeometry {
            track_m: track,
            arm_base_m: arm_base,
            wheel_radius_m: radius[0],
        },
    ))
}

fn gripper(tree: &Tree) -> Result<GripperSpec, ModelError> {
    let mut paddles = Vec::with_capacity(2);
    for name in PADDLES {
        let (_, j) = tree.joint(name)?;
        if j.kind != JointKind::Prismatic || j.limits.lower < 0.0 {
            return Err(ModelError::invalid(
                tree.file,
                format!("joint {name}"),
                format!(
                    "a paddle must be prismatic with limits from 0 (closed) up, is {} with lower {}",
                    j.kind.as_str(),
                    j.limits.lower
                ),
            ));
        }
        paddles.push(j.clone());
    }
    let paddles: [JointSpec; 2] = paddles
        .try_into()
        .unwrap_or_else(|_| unreachable!("two paddles pushed"));
    Ok(GripperSpec { paddles })
}

//! Folding the links that a fixed joint holds to their parent into that parent, in the physics
//! copy of the URDF: the seat, the user, the arm's base and the locked casters ride the chassis
//! as one rigid body. Every body and joint costs solver time at every substep; folding takes the
//! robot from 23 links to 12 bodies with the same collision shapes and the same total mass and
//! inertia. The arm's links, kinematic, hand their inertia to the chassis too
//! (`fold_chain_inertia`).

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs::{Inertia, Inertial, JointType, Pose, Robot, Vec3};

/// Where a folded link now lives: the physics link it was folded into and its pose there.
#[derive(Debug, Clone, PartialEq)]
pub struct Folded {
    /// The physics link (a link of the folded URDF).
    pub link: String,
    /// The folded link's pose in `link` (m, rad).
    pub offset: Isometry3<f64>,
}

/// What folding did: where each folded link went, and for every link of the folded URDF the
/// original link of each of its `<collision>` elements, in order.
#[derive(Debug, Clone, Default)]
pub struct Folding {
    /// Folded link name -> where it is now.
    pub folded: HashMap<String, Folded>,
    /// Physics link name -> the original link of each of its collisions.
    pub collision_owners: HashMap<String, Vec<String>>,
}

fn iso(p: &Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn pose(i: &Isometry3<f64>) -> Pose {
    let (r, p, y) = i.rotation.euler_angles();
    Pose {
        xyz: Vec3(i.translation.vector.into()),
        rpy: Vec3([r, p, y]),
    }
}

fn inertia_matrix(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// The mass, centre of mass and inertia about it of two bodies given in one frame: `a` as it
/// is, `b` posed by `b_in_a` (parallel-axis theorem).
fn merged_inertial(a: &Inertial, b: &Inertial, b_in_a: &Isometry3<f64>) -> Inertial {
    let parts = [(a, Isometry3::identity()), (b, *b_in_a)];
    let mass: f64 = parts.iter().map(|(i, _)| i.mass.value).sum();
    if mass <= 0.0 {
        return a.clone();
    }
    let placed: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = parts
        .iter()
        .map(|(i, frame)| {
            let origin = frame * iso(&i.origin);
            let r = origin.rotation.to_rotation_matrix();
            let inertia = r.matrix() * inertia_matrix(&i.inertia) * r.matrix().transpose();
            (i.mass.value, origin.translation.vector, inertia)
        })
        .collect();
    let com = placed.iter().map(|(m, c, _)| *m * c).sum::<Vector3<f64>>() / mass;
    let total = placed
        .iter()
        .fold(Matrix3::zeros(), |acc, (m, c, inertia)| {
            let d = c - com;
            acc + inertia + *m * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        });
    Inertial {
        origin: pose(&Isometry3::from_parts(
            Translation3::from(com),
            UnitQuaternion::identity(),
        )),
        mass: rapier3d_urdf::urdf_rs::Mass { value: mass },
        inertia: Inertia {
            ixx: total[(0, 0)],
            ixy: total[(0, 1)],
            ixz: total[(0, 2)],
            iyy: total[(1, 1)],
            iyz: total[(1, 2)],
            izz: total[(2, 2)],
        },
    }
}

/// True for a link the loader would drop by itself (no collision, visual, mass or inertia).
fn is_empty(urdf: &Robot, name: &str) -> bool {
    urdf.links.iter().find(|l| l.name == name).is_none_or(|l| {
        let i = &l.inertial.inertia;
        l.collision.is_empty()
            && l.visual.is_empty()
            && l.inertial.mass.value == 0.0
            && [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz] == [0.0; 6]
    })
}

/// Folds every non-empty link held by a fixed joint into its parent, until none is left: its
/// collisions and inertia move into the parent, its child joints hang from the parent.
pub fn fold_fixed_links(urdf: &mut Robot) -> Folding {
    let mut folding = Folding {
        folded: HashMap::new(),
        collision_owners: urdf
            .links
            .iter()
            .map(|l| (l.name.clone(), vec![l.name.clone(); l.collision.len()]))
            .collect(),
    };
    while let Some(k) = urdf
        .joints
        .iter()
        .position(|j| j.joint_type == JointType::Fixed && !is_empty(urdf, &j.child.link))
    {
        let joint = urdf.joints.remove(k);
        let (parent, child) = (joint.parent.link, joint.child.link);
        let t = iso(&joint.origin);
        let Some(c) = urdf.links.iter().position(|l| l.name == child) else {
            continue;
        };
        let link = urdf.links.remove(c);
        let Some(p) = urdf.links.iter_mut().find(|l| l.name == parent) else {
            continue;
        };
        p.inertial = merged_inertial(&p.inertial, &link.inertial, &t);
        for mut collision in link.collision {
            collision.origin = pose(&(t * iso(&collision.origin)));
            p.collision.push(collision);
        }
        let owners = folding.collision_owners.remove(&child).unwrap_or_default();
        folding
            .collision_owners
            .entry(parent.clone())
            .or_default()
            .extend(owners);
        for j in urdf.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = pose(&(t * iso(&j.origin)));
        }
        for f in folding.folded.values_mut().filter(|f| f.link == child) {
            f.link = parent.clone();
            f.offset = t * f.offset;
        }
        folding.folded.insert(
            child,
            Folded {
                link: parent,
                offset: t,
            },
        );
    }
    folding
}

/// Merges the inertia of the links that `chain` turns into `root`, each posed at its joint's
/// angle: `chain` names joints from `root` outwards with their angles (rad). This is what the
/// chassis carries when those links are kinematic (see `KinematicArm`), whose bodies ignore the
/// inertia they keep. Fails with the name of the first joint of `chain` that does not continue
/// it from `root`, or with `root` when there is no such link.
pub fn fold_chain_inertia(
    urdf: &mut Robot,
    root: &str,
    chain: &[(&str, f64)],
) -> Result<(), String> {
    let mut parent = (root.to_string(), Isometry3::identity());
    let mut carried = Vec::with_capacity(chain.len());
    for (name, q) in chain {
        let joint = urdf
            .joints
            .iter()
            .find(|j| j.name == *name && j.parent.link == parent.0)
            .ok_or_else(|| name.to_string())?;
        let axis = Vector3::from(joint.axis.xyz.0);
        let turn = nalgebra::Unit::try_new(axis, 1e-9).map_or_else(UnitQuaternion::identity, |a| {
            UnitQuaternion::from_axis_angle(&a, *q)
        });
        let pose = parent.1 * iso(&joint.origin) * turn;
        let child = joint.child.link.clone();
        if let Some(link) = urdf.links.iter().find(|l| l.name == child) {
            carried.push((link.inertial.clone(), pose));
        }
        parent = (child, pose);
    }
    let base = urdf
        .links
        .iter_mut()
        .find(|l| l.name == root)
        .ok_or_else(|| root.to_string())?;
    for (inertial, pose) in carried {
        base.inertial = merged_inertial(&base.inertial, &inertial, &pose);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotModel;

    #[test]
    fn folding_the_chair_keeps_its_mass_centre_of_mass_and_collisions() {
        let model = RobotModel::load_default().expect("bundled model");
        let mut urdf = model.urdf.clone();
        for j in &mut urdf.joints {
            if j.name.starts_with("caster_") {
                j.joint_type = JointType::Fixed;
            }
        }
        let collisions: usize = urdf.links.iter().map(|l| l.collision.len()).sum();
        let folding = fold_fixed_links(&mut urdf);
        let base = urdf.links.iter().find(|l| l.name == "base_link").unwrap();
        // base, seat, user, arm base and the four casters (fork + wheel), summed by hand from
        // urdf/wmra.urdf: 174.6 kg at (0.0277, 0.0013, 0.2507) m in base_link.
        assert!((base.inertial.mass.value - 174.6).abs() < 1e-9);
        let com = Vector3::from(base.inertial.origin.xyz.0);
        assert!(
            (com - Vector3::new(0.02765, 0.00132, 0.25070)).norm() < 1e-4,
            "{com:?}"
        );
        let after: usize = urdf.links.iter().map(|l| l.collision.len()).sum();
        assert_eq!(after, collisions, "collisions lost");
        let owners = &folding.collision_owners["base_link"];
        assert_eq!(owners.len(), base.collision.len());
        assert!(owners.iter().any(|o| o == "user_link"));
        assert!(owners.iter().any(|o| o == "caster_rear_left_wheel"));
        for gone in [
            "seat_link",
            "user_link",
            "arm_base_link",
            "caster_front_left_wheel",
        ] {
            assert!(
                urdf.links.iter().all(|l| l.name != gone),
                "{gone} not folded"
            );
            assert_eq!(folding.folded[gone].link, "base_link");
        }
        // The arm's first joint now hangs from base_link at the arm base's pose.
        let j1 = urdf
            .joints
            .iter()
            .find(|j| j.name == "arm_joint_1")
            .unwrap();
        assert_eq!(j1.parent.link, "base_link");
        let mount = folding.folded["arm_base_link"].offset;
        assert!(
            (mount.translation.vector - model.arm_base_in_chair.translation.vector).norm() < 1e-9
        );
    }
}

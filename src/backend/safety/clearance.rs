//! Clearances between the arm's shapes and the keep-out volumes: the pure geometry the monitor
//! decides from, and that a planner can use ([`min_clearance`]).

use parry3d::math::Pose;
use parry3d::shape::SharedShape;

use super::shapes::KeepOutShapes;
use super::SafetySetupError;
use crate::model::{RobotModel, ARM_DOF};

/// How close one arm shape is to one keep-out volume.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// The arm shape: an arm link, `gripper_body`, a paddle, or the held object.
    pub link: String,
    /// The keep-out volume (`user_lap`, `user_torso`, `user_shins`, `user_head`, `seat_pan`,
    /// `backrest`, `footrest`, `chassis`).
    pub volume: String,
    /// The gap between them (m); negative is the depth they overlap by.
    pub distance_m: f64,
}

/// At most this many alternating projections refine a distance (see [`signed_distance`]).
const REFINE_STEPS: usize = 24;

/// Signed distance between two posed shapes (m): the gap, or minus the penetration depth. A
/// pair parry cannot measure counts as touching (0).
///
/// parry's GJK (f32) stops within a relative tolerance that left the gap between a cylinder's
/// rim and a box's edge up to 1.3 mm long at 43 mm (3 %), and jumping with the pose: too coarse
/// to tell "not getting closer" inside the margin. Its closest points seed alternating
/// projections onto the two shapes (each an exact point projection for the boxes, cylinders
/// and spheres of the URDF), which converge to the closest pair; every iterate is a pair of
/// points on the shapes, so the distance only shrinks towards the true one.
pub(super) fn signed_distance(p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape) -> f64 {
    use parry3d::query::{closest_points, ClosestPoints};
    match closest_points(p1, s1.as_ref(), p2, s2.as_ref(), f32::MAX) {
        Ok(ClosestPoints::WithinMargin(a, _)) => {
            let mut a = a;
            let mut best = f32::MAX;
            for _ in 0..REFINE_STEPS {
                let b = s2.project_point(p2, a, true).point;
                a = s1.project_point(p1, b, true).point;
                let d = (a - b).length();
                let settled = d > best - 1e-7;
                best = best.min(d);
                if settled {
                    break;
                }
            }
            f64::from(best)
        }
        Ok(ClosestPoints::Intersecting) => {
            parry3d::query::contact(p1, s1.as_ref(), p2, s2.as_ref(), 0.0)
                .ok()
                .flatten()
                .map_or(0.0, |c| f64::from(c.dist.min(0.0)))
        }
        Ok(ClosestPoints::Disjoint) | Err(_) => 0.0,
    }
}

impl KeepOutShapes {
    /// For every monitored pair, in the order of [`KeepOutShapes::pairs`]: its signed
    /// clearance (m) at the arm poses `poses` (from `pose_arm`) where a cheap bound says it may
    /// be below `cutoff_m`; elsewhere that bound (at least `cutoff_m`, below the true value).
    pub(super) fn pair_distances(&self, poses: &[Pose], cutoff_m: f64, out: &mut Vec<f64>) {
        out.clear();
        for (a, ((shape, _), pose)) in self.arm_shapes().zip(poses).enumerate() {
            let centre = pose.transform_point(shape.centre);
            for (v, volume) in self.volumes.iter().enumerate() {
                if self.fixed.contains(&(a, v)) {
                    continue;
                }
                let gap = f64::from((centre - volume.centre).length());
                let bound = gap - shape.radius - volume.radius;
                out.push(if bound >= cutoff_m {
                    bound
                } else {
                    signed_distance(pose, &shape.shape, &volume.pose, &volume.shape)
                });
            }
        }
    }

    /// The monitored pairs as (arm shape index, volume index), in the order of
    /// `pair_distances`. Held object last.
    pub(super) fn pairs(&self) -> Vec<(usize, usize)> {
        let arm = self.arm.len() + usize::from(self.held.is_some());
        (0..arm)
            .flat_map(|a| (0..self.volumes.len()).map(move |v| (a, v)))
            .filter(|p| !self.fixed.contains(p))
            .collect()
    }

    /// The name of arm shape `a` (index of `pairs`) and of volume `v`.
    pub(super) fn pair_names(&self, (a, v): (usize, usize)) -> (String, String) {
        let arm = self
            .arm
            .get(a)
            .or(self.held.as_ref())
            .map_or_else(String::new, |s| s.name.clone());
        (arm, self.volumes[v].name.clone())
    }

    /// Every monitored pair's clearance at joint angles `q` (rad) with the paddles `opening_m`
    /// apart.
    pub fn clearances(&self, q: &[f64; ARM_DOF], opening_m: f64) -> Vec<Clearance> {
        let mut d = Vec::new();
        self.pair_distances(&self.pose_arm(q, opening_m), f64::INFINITY, &mut d);
        self.pairs()
            .into_iter()
            .zip(d)
            .map(|(p, distance_m)| {
                let (link, volume) = self.pair_names(p);
                Clearance {
                    link,
                    volume,
                    distance_m,
                }
            })
            .collect()
    }

    /// The nearest monitored pair at joint angles `q` (rad) with the paddles `opening_m` apart.
    pub fn min_clearance(&self, q: &[f64; ARM_DOF], opening_m: f64) -> Clearance {
        let mut d = Vec::new();
        // Exact where the bound is below 1 m; any pair that close is nearer than the rest.
        self.pair_distances(&self.pose_arm(q, opening_m), 1.0, &mut d);
        let (p, distance_m) = self
            .pairs()
            .into_iter()
            .zip(d)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or(((0, 0), f64::INFINITY));
        let (link, volume) = self.pair_names(p);
        Clearance {
            link,
            volume,
            distance_m,
        }
    }

    /// The pairs the monitor does not watch because the build fixes their clearance (no joint
    /// can change it), with that clearance.
    pub fn fixed_pairs(&self) -> Vec<Clearance> {
        let poses = self.pose_arm(&[0.0; ARM_DOF], 0.0);
        self.fixed
            .iter()
            .map(|&(a, v)| {
                let (s, vol) = (&self.arm[a], &self.volumes[v]);
                Clearance {
                    link: s.name.clone(),
                    volume: vol.name.clone(),
                    distance_m: signed_distance(&poses[a], &s.shape, &vol.pose, &vol.shape),
                }
            })
            .collect()
    }
}

/// The nearest (arm shape, keep-out volume) pair of `model` at arm joint angles `q` (rad),
/// the paddles fully open, no held object: for a planner. It builds the shapes on every call;
/// hold a [`KeepOutShapes`] to ask often.
pub fn min_clearance(
    model: &RobotModel,
    q: &[f64; ARM_DOF],
) -> Result<Clearance, SafetySetupError> {
    let shapes = KeepOutShapes::new(model)?;
    Ok(shapes.min_clearance(q, model.gripper.max_opening_m()))
}

//! Clearances between the arm's shapes and the keep-out volumes: the pure geometry the monitor
//! decides from, and that a planner can use ([`min_clearance`]).

use parry3d::math::Pose;

use super::distance::signed_distance;
use super::shapes::{KeepOutShapes, VolumeKind};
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

    /// The nearest monitored pair with a volume of kind `kind` at joint angles `q` (rad), the
    /// paddles `opening_m` apart.
    pub fn min_clearance_to(
        &self,
        q: &[f64; ARM_DOF],
        opening_m: f64,
        kind: VolumeKind,
    ) -> Clearance {
        self.clearances(q, opening_m)
            .into_iter()
            .zip(self.pairs())
            .filter(|(_, (_, v))| self.volumes[*v].kind == kind)
            .map(|(c, _)| c)
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
            .unwrap_or(Clearance {
                link: String::new(),
                volume: String::new(),
                distance_m: f64::INFINITY,
            })
    }

    /// The clearance (m) of every monitored pair with a volume of kind `kind` at joint angles
    /// `q` (rad), the paddles `opening_m` apart, in a fixed order of pairs; exact below
    /// `cutoff_m`, a lower bound at least that large beyond. For controllers that keep each
    /// pair apart.
    pub fn clearances_to(
        &self,
        q: &[f64; ARM_DOF],
        opening_m: f64,
        kind: VolumeKind,
        cutoff_m: f64,
    ) -> Vec<f64> {
        let mut d = Vec::new();
        self.pair_distances(&self.pose_arm(q, opening_m), cutoff_m, &mut d);
        self.pairs()
            .into_iter()
            .zip(d)
            .filter(|((_, v), _)| self.volumes[*v].kind == kind)
            .map(|(_, x)| x)
            .collect()
    }

    /// How deep the arm is inside the `activation_m` shell around the keep-out volumes of
    /// kind `kind` at joint angles `q` (rad), the paddles `opening_m` apart: the sum over the
    /// monitored pairs with such a volume nearer than `activation_m` of
    /// `(activation_m - distance)^2` (m^2); 0 when every such pair is farther. A potential for
    /// controllers that keep the arm away from the user.
    pub fn proximity_potential(
        &self,
        q: &[f64; ARM_DOF],
        opening_m: f64,
        activation_m: f64,
        kind: VolumeKind,
    ) -> f64 {
        self.clearances_to(q, opening_m, kind, activation_m)
            .into_iter()
            .map(|x| (activation_m - x).max(0.0).powi(2))
            .sum()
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

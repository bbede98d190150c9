//! Motion blur: a frame exposed over the shutter interval [t - shutter, t] is the average, in
//! linear light, of renders at instants spread evenly over that interval.
//!
//! The simulated cameras keep the poses of every link and object at the previous control tick
//! ([`PoseSnapshot`]); the pose at an instant between that tick and now is the linear
//! interpolation of the positions and the slerp of the orientations. The shutter is at most
//! one control period (see [`MAX_MOTION_BLUR_S`](super::scene::MAX_MOTION_BLUR_S)); when less
//! time has passed since the previous tick (or there was none), the instants before it collapse
//! onto it (onto now at the start).

use std::collections::HashMap;

use nalgebra::Isometry3;

use super::scene::Scenario;
use super::world::SimWorld;
use crate::model::RobotModel;

/// Tolerance below which two orientations count as opposite in the slerp (rad).
const SLERP_EPSILON: f64 = 1e-9;

/// The world poses (m, rad) of every URDF link and graspable object at one instant.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PoseSnapshot {
    /// Simulated time of the snapshot (s).
    pub t_s: f64,
    links: HashMap<String, Isometry3<f64>>,
    objects: HashMap<String, Isometry3<f64>>,
}

impl PoseSnapshot {
    /// The poses now: every link of `model` that [`SimWorld::frame_pose`] resolves, every object
    /// of `scenario`.
    pub fn capture(model: &RobotModel, world: &SimWorld, scenario: &Scenario) -> PoseSnapshot {
        let links = model
            .urdf
            .links
            .iter()
            .filter_map(|l| Some((l.name.clone(), world.frame_pose(model, &l.name)?)))
            .collect();
        let objects = scenario
            .objects
            .iter()
            .filter_map(|o| Some((o.id.clone(), world.object_pose(&o.id)?)))
            .collect();
        PoseSnapshot {
            t_s: world.time_s(),
            links,
            objects,
        }
    }

    /// The pose of a link (or mounted frame) in the world.
    pub fn link(&self, name: &str) -> Option<Isometry3<f64>> {
        self.links.get(name).copied()
    }

    /// The pose of a graspable object in the world.
    pub fn object(&self, id: &str) -> Option<Isometry3<f64>> {
        self.objects.get(id).copied()
    }

    /// The snapshot a fraction `s` (0 = `self`, 1 = `later`) of the way to `later`: positions
    /// interpolated linearly, orientations by slerp. Poses missing from either side are dropped.
    pub fn interpolate(&self, later: &PoseSnapshot, s: f64) -> PoseSnapshot {
        let blend = |a: &HashMap<String, Isometry3<f64>>, b: &HashMap<String, Isometry3<f64>>| {
            a.iter()
                .filter_map(|(k, pa)| Some((k.clone(), blend_pose(pa, b.get(k)?, s))))
                .collect()
        };
        PoseSnapshot {
            t_s: self.t_s + s * (later.t_s - self.t_s),
            links: blend(&self.links, &later.links),
            objects: blend(&self.objects, &later.objects),
        }
    }
}

/// `a` to `b` at fraction `s`; orientations 180 deg apart (no unique slerp) take the nearer end.
fn blend_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    a.try_lerp_slerp(b, s, SLERP_EPSILON)
        .unwrap_or(if s < 0.5 { *a } else { *b })
}

/// Where the `samples` instants of a shutter of `shutter_s` ending at `now.t_s` fall between
/// `previous` and `now`, as fractions (0 = `previous`, 1 = `now`): the centres of `samples`
/// equal slices of the shutter interval, clamped to [0, 1]. Without a previous snapshot
/// every instant is now.
pub(super) fn shutter_fractions(
    previous_t_s: Option<f64>,
    now_t_s: f64,
    shutter_s: f64,
    samples: u32,
) -> Vec<f64> {
    let n = samples.max(1);
    let span = previous_t_s.map_or(0.0, |p| now_t_s - p);
    (0..n)
        .map(|k| {
            if span <= 0.0 {
                return 1.0;
            }
            let back = shutter_s * (f64::from(k) + 0.5) / f64::from(n);
            (1.0 - back / span).clamp(0.0, 1.0)
        })
        .collect()
}

/// Accumulates sRGB-encoded 8-bit images in linear light and returns their mean, re-encoded.
#[derive(Debug, Clone)]
pub(super) struct LinearAverage {
    sum: Vec<f64>,
    count: u32,
    decode: [f64; 256],
}

impl LinearAverage {
    /// An empty accumulator for images of `len` bytes.
    pub fn new(len: usize) -> LinearAverage {
        LinearAverage {
            sum: vec![0.0; len],
            count: 0,
            decode: std::array::from_fn(|b| srgb_to_linear(b as f64 / 255.0)),
        }
    }

    /// Adds one image; one of another length is ignored and reported as `false`.
    pub fn add(&mut self, rgb: &[u8]) -> bool {
        if rgb.len() != self.sum.len() {
            return false;
        }
        for (s, &b) in self.sum.iter_mut().zip(rgb) {
            *s += self.decode[usize::from(b)];
        }
        self.count += 1;
        true
    }

    /// The mean of the images added, sRGB-encoded (all zero when none was added).
    pub fn mean(&self) -> Vec<u8> {
        let n = f64::from(self.count.max(1));
        self.sum
            .iter()
            .map(|s| (linear_to_srgb(s / n) * 255.0).round().clamp(0.0, 255.0) as u8)
            .collect()
    }
}

/// The sRGB transfer function's inverse (IEC 61966-2-1): encoded 0..1 to linear 0..1.
fn srgb_to_linear(e: f64) -> f64 {
    if e <= 0.04045 {
        e / 12.92
    } else {
        ((e + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB transfer function (IEC 61966-2-1): linear 0..1 to encoded 0..1.
fn linear_to_srgb(l: f64) -> f64 {
    if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_span_the_shutter_and_collapse_without_history() {
        let f = shutter_fractions(Some(0.95), 1.0, 0.05, 4);
        let expected = [0.875, 0.625, 0.375, 0.125];
        for (a, e) in f.iter().zip(expected) {
            assert!((a - e).abs() < 1e-9, "{f:?}");
        }
        assert_eq!(shutter_fractions(None, 1.0, 0.05, 3), vec![1.0; 3]);
        // A shutter longer than the time since the previous tick stops at that tick.
        let f = shutter_fractions(Some(0.99), 1.0, 0.05, 2);
        assert_eq!(f, vec![0.0, 0.0]);
    }

    #[test]
    fn averaging_identical_images_returns_them_and_mixing_is_linear() {
        let img: Vec<u8> = (0..=255).collect();
        let mut a = LinearAverage::new(img.len());
        for _ in 0..6 {
            assert!(a.add(&img));
        }
        assert_eq!(a.mean(), img);
        assert!(!a.add(&[0, 1]), "a wrong-sized image is refused");
        // Half black, half white is half the light: sRGB 188, not 128.
        let mut m = LinearAverage::new(1);
        m.add(&[0]);
        m.add(&[255]);
        assert_eq!(m.mean(), vec![188]);
    }
}

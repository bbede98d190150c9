//! `Payload`: the object the keep-out monitor assumes in the gripper, inferred each cycle from
//! the MEASURED paddle opening alone (the monitor does not ask the task what it holds).
//!
//! The paddles hold something when their opening is clearly above fully closed and clearly
//! below fully open (the opening the gripper starts at and pre-grasps at): more than
//! [`HOLDING_ABOVE_M`] and less than the full opening minus [`OPEN_WITHIN_M`]. Paddles moving
//! through that range on nothing count as holding too, which only stops the arm sooner.
//!
//! What they hold is unknown, so the monitor assumes the worst an object of the size it is
//! configured for ([`KeepOutConfig::payload_height_m`](super::KeepOutConfig) tall and
//! `payload_depth_m` deep, by default the largest goal of `scenes/distribution.toml`: 0.30 m
//! tall, 0.20 m deep) can reach while the pads hold it: the union of every placement of such an
//! object that touches both pads, cannot pass into the shapes behind the pads (the gripper
//! body), and is as wide as the measured opening. In the tool frame (x across the paddles, z
//! along the approach) that is a box
//! - across (x): the measured opening, between the pads' inner faces;
//! - along the pads' height (y): the pads' extent grown by the object's height each way (an
//!   object gripped by its very edge hangs its whole height past the pads);
//! - along the approach (z): from the gripper body's face (the deepest an object can sit) to
//!   the pads' tips plus the object's depth (an object held by the tips sticks out its depth).
//!
//! With the shipped gripper (pads 0.05 m high and 0.10 m long, the body's face 0.093 m behind
//! the tool point) that is the opening x 0.65 m x 0.293 m. Not covered: an object turned in the
//! grip (a slip), or one larger than the configured size.

use nalgebra::Isometry3;

use super::shapes::{GripRegion, HeldObject};

/// The paddles count as holding something above this opening (m): the pads touch at 0; the
/// narrowest goal of the scenario distribution is 0.04 m across.
pub const HOLDING_ABOVE_M: f64 = 0.005;
/// The paddles count as open (holding nothing) within this of their full opening (m).
pub const OPEN_WITHIN_M: f64 = 0.005;
/// The name the assumed object has in stops and clearances.
pub const PAYLOAD_NAME: &str = "payload";

/// The payload envelope of one gripper: what is assumed held at each measured opening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    grip: GripRegion,
    /// The gripper's full opening (m).
    full_opening_m: f64,
    /// The assumed object's height and depth (m).
    height_m: f64,
    depth_m: f64,
}

impl Payload {
    /// The envelope of an object `height_m` tall and `depth_m` deep (m) in a gripper with
    /// `grip` that opens `full_opening_m` (m).
    pub fn new(grip: GripRegion, full_opening_m: f64, height_m: f64, depth_m: f64) -> Self {
        Payload {
            grip,
            full_opening_m,
            height_m,
            depth_m,
        }
    }

    /// Whether the paddles `opening_m` apart (m, measured) hold something.
    pub fn holding(&self, opening_m: f64) -> bool {
        opening_m > HOLDING_ABOVE_M && opening_m < self.full_opening_m - OPEN_WITHIN_M
    }

    /// The assumed object between paddles `opening_m` apart (m), or none when they hold
    /// nothing (see the module's documentation).
    pub fn at(&self, opening_m: f64) -> Option<HeldObject> {
        if !self.holding(opening_m) {
            return None;
        }
        let [y_lo, y_hi] = self.grip.pads_y_m;
        let (y0, y1) = (y_lo - self.height_m, y_hi + self.height_m);
        let (z0, z1) = (self.grip.stop_z_m, self.grip.pads_z_m[1] + self.depth_m);
        Some(HeldObject::cuboid(
            PAYLOAD_NAME,
            [opening_m, y1 - y0, z1 - z0],
            Isometry3::translation(0.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0),
        ))
    }

    /// The envelope's size at `opening_m` (m: across, along the pads' height, along the
    /// approach), or none when the paddles hold nothing.
    pub fn size_m(&self, opening_m: f64) -> Option<[f64; 3]> {
        self.holding(opening_m).then(|| {
            let [y_lo, y_hi] = self.grip.pads_y_m;
            [
                opening_m,
                y_hi - y_lo + 2.0 * self.height_m,
                self.grip.pads_z_m[1] + self.depth_m - self.grip.stop_z_m,
            ]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Payload {
        let grip = GripRegion {
            pads_y_m: [-0.025, 0.025],
            pads_z_m: [-0.1, 0.0],
            stop_z_m: -0.093,
        };
        Payload::new(grip, 0.09, 0.30, 0.20)
    }

    #[test]
    fn closed_and_open_paddles_hold_nothing() {
        let p = shipped();
        for opening in [0.0, 0.004, 0.086, 0.09] {
            assert!(p.at(opening).is_none(), "{opening}");
        }
        for opening in [0.006, 0.04, 0.07, 0.084] {
            assert!(p.at(opening).is_some(), "{opening}");
        }
    }

    #[test]
    fn the_envelope_covers_every_grip_of_the_largest_object() {
        let size = shipped().size_m(0.07).unwrap();
        let expected = [0.07, 0.65, 0.293];
        for (s, e) in size.iter().zip(expected) {
            assert!((s - e).abs() < 1e-9, "{size:?}");
        }
        let held = shipped().at(0.07).unwrap();
        let c = held.in_tool.translation.vector;
        assert!(c.x.abs() < 1e-12 && c.y.abs() < 1e-12, "{c:?}");
        assert!((c.z - (-0.093 + 0.2) / 2.0).abs() < 1e-12, "{c:?}");
    }
}

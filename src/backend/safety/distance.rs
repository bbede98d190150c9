//! The signed distance between two posed URDF collision shapes, the one measure the keep-out
//! monitor and its planners' clearances are computed with.

use parry3d::math::Pose;
use parry3d::shape::SharedShape;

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

//! Per-frame SIFT matching of an enrolled goal image (thesis sections 4.1-4.2; Appendix A
//! "SIFT Tracking for Grasping Phase", after Hess's `match.c`).
//!
//! Pipeline: SIFT on the frame at 320x240 (optionally only inside the region where the object
//! was last seen, as the thesis did for speed); two nearest neighbours in the frame of every goal
//! descriptor; the thesis's squared-distance ratio test; its outlier rejection, which keeps the
//! cluster of matches linked within 20 px of the match nearest the matches' centre; then a RANSAC
//! homography (not in the thesis) whose inliers are returned.

use nalgebra::Matrix3;
use opencv::calib3d;
use opencv::core::{self, DMatch, Mat, MatTraitConst, MatTraitConstManual, Point2f, Vector};
use opencv::features2d::{BFMatcher, DescriptorMatcherTraitConst};

use super::goal_db::{sift_features, GoalImage, SIFT_DESCRIPTOR_LEN};
use super::image::{work_gray, PixelRect, WorkScale};
use super::VisionError;
use crate::backend::CameraFrame;

/// Threshold on the squared ratio of the nearest to the second-nearest descriptor distance
/// (Appendix A: `#define NN_SQ_DIST_RATIO_THR 0.49`, i.e. `d0 < 0.7 d1`).
pub const NN_SQ_DIST_RATIO_THR: f64 = 0.49;
/// Link distance of the outlier rejection (working px): a match is kept when it lies within
/// this distance along both u and v of an already kept match (Appendix A: `anx[l] +/- 20`).
pub const CLUSTER_LINK_PX: f64 = 20.0;
/// RANSAC reprojection threshold of the homography (working px).
pub const RANSAC_REPROJ_THRESHOLD_PX: f64 = 3.0;
/// Fewest matches accepted (a homography needs 4; IBVS needs at least 3, eq. 4.7).
pub const MIN_MATCHES: usize = 4;
/// [`MatchFilter::Ransac`]'s ratio test on the squared distances (Lowe 2004's `d0 < 0.8 d1`).
pub const LOWE_SQ_DIST_RATIO_THR: f64 = 0.64;
/// Fewest RANSAC inliers [`MatchFilter::Ransac`] accepts: four points fit any homography
/// exactly, so four "inliers" say nothing; six leave two checks of the fit.
pub const MIN_RANSAC_INLIERS: usize = 6;

/// How the ratio-tested matches of a frame are filtered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchFilter {
    /// The thesis (Appendix A): the ratio test at `d0 < 0.7 d1`, the cluster of matches linked
    /// within [`CLUSTER_LINK_PX`], then the RANSAC homography's inliers.
    Thesis,
    /// Lowe's ratio test (`d0 < 0.8 d1`) and the RANSAC homography over every match, with at
    /// least [`MIN_RANSAC_INLIERS`] inliers (not in the thesis). The cluster's 20 px links
    /// break up a face seen from near: where the grasp began, 0.3 m from the goal, 10-20 ratio
    /// test matches spread over 100 px kept clusters of 2-7, and the grasp fell back to the
    /// region servo though RANSAC found 6-12 inliers (generated seed 5).
    Ransac,
}

impl MatchFilter {
    /// Whether a match whose nearest and second-nearest descriptor distances are `d0` and `d1`
    /// passes this filter's ratio test.
    fn passes_ratio(self, d0: f64, d1: f64) -> bool {
        match self {
            MatchFilter::Thesis => passes_ratio_test(d0, d1),
            MatchFilter::Ransac => d0 * d0 < d1 * d1 * LOWE_SQ_DIST_RATIO_THR,
        }
    }

    /// The fewest matches this filter accepts.
    fn needed(self) -> usize {
        match self {
            MatchFilter::Thesis => MIN_MATCHES,
            MatchFilter::Ransac => MIN_RANSAC_INLIERS,
        }
    }

    /// The indices of the matched frame points `frame_pts` that go on to RANSAC.
    fn kept(self, frame_pts: &[[f64; 2]]) -> Vec<usize> {
        match self {
            MatchFilter::Thesis => cluster_inliers(frame_pts),
            MatchFilter::Ransac => (0..frame_pts.len()).collect(),
        }
    }
}

/// A matched point pair `(goal image px, frame px)`, each in its own image's pixels.
pub type MatchedPair = ([f64; 2], [f64; 2]);

/// The matches of a goal image in one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoalMatch {
    /// Matched pairs `(goal image px, frame px)`, each in its own image's pixels: the RANSAC
    /// inliers, or the outlier-rejected cluster when no homography could be fitted.
    pub pairs: Vec<([f64; 2], [f64; 2])>,
    /// Homography from goal-image px to frame px (`h[2][2] = 1`), `None` when RANSAC found no
    /// non-degenerate model (then `pairs` are the thesis's cluster-filtered matches).
    pub homography: Option<[[f64; 3]; 3]>,
    /// Matches that passed the ratio test, one per frame keypoint position.
    pub ratio_test_matches: usize,
    /// Matches that survived the cluster outlier rejection.
    pub cluster_matches: usize,
}

/// The thesis's ratio test in squared distances (Appendix A, `d0 < d1 * NN_SQ_DIST_RATIO_THR`
/// on `descr_dist_sq`): keep a match when `d0^2 < 0.49 d1^2`, with `d0`, `d1` the Euclidean
/// distances to the nearest and second-nearest descriptor.
pub fn passes_ratio_test(d0: f64, d1: f64) -> bool {
    d0 * d0 < d1 * d1 * NN_SQ_DIST_RATIO_THR
}

/// The thesis's outlier rejection (Appendix A, after the ratio test): anchor on the match
/// nearest to the centre of the matched frame points, and keep every match within
/// [`CLUSTER_LINK_PX`] along both axes of a kept match. Appendix A makes one pass in match
/// order; this repeats until nothing is added, so the result does not depend on order.
/// Returns the kept indices, ascending.
///
/// The centre is the coordinate-wise median, not Appendix A's centre of the bounding box: a few
/// matches far off pull the box's centre into empty space. On shelf seed 14072917602864530048
/// four matches on the paddle's corner (in the goal image too) moved it off the box, the anchor
/// was a stray match, 1 of 44 matches was kept and the grasp halted four times for want of
/// features.
pub fn cluster_inliers(frame_pts: &[[f64; 2]]) -> Vec<usize> {
    let finite: Vec<usize> = (0..frame_pts.len())
        .filter(|&i| frame_pts[i][0].is_finite() && frame_pts[i][1].is_finite())
        .collect();
    if finite.is_empty() {
        return Vec::new();
    }
    let median = |axis: usize| {
        let mut v: Vec<f64> = finite.iter().map(|&i| frame_pts[i][axis]).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let centre = [median(0), median(1)];
    let d2 = |i: usize| {
        let du = frame_pts[i][0] - centre[0];
        let dv = frame_pts[i][1] - centre[1];
        du * du + dv * dv
    };
    let mut anchor = finite[0];
    for &i in &finite {
        if d2(i) < d2(anchor) {
            anchor = i;
        }
    }
    let mut kept = vec![false; frame_pts.len()];
    kept[anchor] = true;
    let mut frontier = vec![anchor];
    while let Some(k) = frontier.pop() {
        for &j in &finite {
            let near = (frame_pts[j][0] - frame_pts[k][0]).abs() < CLUSTER_LINK_PX
                && (frame_pts[j][1] - frame_pts[k][1]).abs() < CLUSTER_LINK_PX;
            if near && !kept[j] {
                kept[j] = true;
                frontier.push(j);
            }
        }
    }
    (0..frame_pts.len()).filter(|&i| kept[i]).collect()
}

/// Keeps, of the matches `(goal px, frame px, descriptor distance)` that share a frame keypoint
/// position, the nearest in descriptor space. SIFT gives a keypoint one descriptor per dominant
/// orientation, all at one position, and several goal keypoints can match one frame keypoint:
/// counted apart, four matches at one point of a cluttered frame passed for [`MIN_MATCHES`]
/// (and one point carries no more geometry than once).
fn one_match_per_frame_point(
    mut found: Vec<([f64; 2], [f64; 2], f32)>,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    found.sort_by(|a, b| a.2.total_cmp(&b.2));
    let (mut goal_w, mut frame_w): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (Vec::new(), Vec::new());
    for (g, f, _) in found {
        if !frame_w.contains(&f) {
            goal_w.push(g);
            frame_w.push(f);
        }
    }
    (goal_w, frame_w)
}

/// Matches an enrolled goal image in a frame. `search_region` (frame px) restricts the SIFT
/// search to where the object was last seen. Returns [`VisionError::NoFeatures`] when fewer
/// than [`MIN_MATCHES`] matches survive.
pub fn match_goal(
    goal: &GoalImage,
    frame: &CameraFrame,
    search_region: Option<PixelRect>,
) -> Result<GoalMatch, VisionError> {
    match_goal_with(goal, frame, search_region, MatchFilter::Thesis)
}

/// [`match_goal`] with the matches filtered by `filter`.
pub fn match_goal_with(
    goal: &GoalImage,
    frame: &CameraFrame,
    search_region: Option<PixelRect>,
    filter: MatchFilter,
) -> Result<GoalMatch, VisionError> {
    let (gray, scale) = work_gray(frame)?;
    let (frame_pts, frame_desc) = frame_features(&gray, scale, frame, search_region)?;
    let needed = filter.needed();
    let none = |found| VisionError::NoFeatures { found, needed };
    let n_goal = goal.keypoint_count();
    let n_frame = frame_pts.len();
    if n_goal == 0 || n_frame < 2 || goal.descriptors.len() != n_goal * SIFT_DESCRIPTOR_LEN {
        return Err(none(0));
    }
    let goal_mat = descriptor_mat(&goal.descriptors, n_goal)?;
    let frame_mat = descriptor_mat(&frame_desc, n_frame)?;
    let matcher = BFMatcher::create(core::NORM_L2, false)?;
    let mut knn: Vector<Vector<DMatch>> = Vector::new();
    matcher.knn_train_match_def(&goal_mat, &frame_mat, &mut knn, 2)?;

    let mut found = Vec::new();
    for pair in knn.iter() {
        if pair.len() < 2 {
            continue;
        }
        let (m0, m1) = (pair.get(0)?, pair.get(1)?);
        if !filter.passes_ratio(f64::from(m0.distance), f64::from(m1.distance)) {
            continue;
        }
        let (Ok(q), Ok(t)) = (usize::try_from(m0.query_idx), usize::try_from(m0.train_idx)) else {
            continue;
        };
        if let (Some(g), Some(f)) = (goal.keypoints_work_px.get(q), frame_pts.get(t)) {
            found.push((*g, *f, m0.distance));
        }
    }
    let (goal_w, frame_w) = one_match_per_frame_point(found);
    let ratio_test_matches = goal_w.len();
    let kept = filter.kept(&frame_w);
    let cluster_matches = kept.len();
    if cluster_matches < needed {
        return Err(none(cluster_matches));
    }
    let goal_k: Vec<[f64; 2]> = kept.iter().map(|&i| goal_w[i]).collect();
    let frame_k: Vec<[f64; 2]> = kept.iter().map(|&i| frame_w[i]).collect();
    let goal_scale = goal.work_scale();
    let to_pairs = |idx: &[usize]| -> Vec<([f64; 2], [f64; 2])> {
        idx.iter()
            .map(|&i| (goal_scale.to_frame(goal_k[i]), scale.to_frame(frame_k[i])))
            .collect()
    };

    let fitted = ransac_homography(&goal_k, &frame_k)?.and_then(|(h, mask)| {
        let h = scale.to_work_matrix().try_inverse()? * h * goal_scale.to_work_matrix();
        Some((normalized_homography(&h)?, mask))
    });
    let Some((h, mask)) = fitted else {
        if filter == MatchFilter::Ransac {
            return Err(none(0));
        }
        return Ok(GoalMatch {
            pairs: to_pairs(&(0..kept.len()).collect::<Vec<_>>()),
            homography: None,
            ratio_test_matches,
            cluster_matches,
        });
    };
    let inliers: Vec<usize> = (0..kept.len()).filter(|&i| mask[i]).collect();
    let pairs = to_pairs(&inliers);
    if pairs.len() < needed {
        return Err(none(pairs.len()));
    }
    Ok(GoalMatch {
        pairs,
        homography: Some(h),
        ratio_test_matches,
        cluster_matches,
    })
}

/// SIFT points (working px of the whole frame) and descriptors of the frame, inside the
/// search region when one is given.
fn frame_features(
    gray: &Mat,
    scale: WorkScale,
    frame: &CameraFrame,
    search_region: Option<PixelRect>,
) -> Result<(Vec<[f64; 2]>, Vec<f32>), VisionError> {
    let Some(region) = search_region else {
        let f = sift_features(gray)?;
        return Ok((f.points_work_px, f.descriptors));
    };
    let Some(r) = region.clipped(frame.width_px, frame.height_px) else {
        return Ok((Vec::new(), Vec::new()));
    };
    // Region corners in working px, rounded outwards and clipped to the working image.
    let (gw, gh) = (f64::from(gray.cols()), f64::from(gray.rows()));
    let u0 = (f64::from(r.u_px) * scale.sx).floor().clamp(0.0, gw);
    let v0 = (f64::from(r.v_px) * scale.sy).floor().clamp(0.0, gh);
    let u1 = (f64::from(r.u_px + r.width_px) * scale.sx)
        .ceil()
        .clamp(0.0, gw);
    let v1 = (f64::from(r.v_px + r.height_px) * scale.sy)
        .ceil()
        .clamp(0.0, gh);
    if u1 - u0 < 1.0 || v1 - v0 < 1.0 {
        return Ok((Vec::new(), Vec::new()));
    }
    let roi = core::Rect::new(u0 as i32, v0 as i32, (u1 - u0) as i32, (v1 - v0) as i32);
    let crop = Mat::roi(gray, roi)?.try_clone()?;
    let f = sift_features(&crop)?;
    let pts = f
        .points_work_px
        .iter()
        .map(|p| [p[0] + u0, p[1] + v0])
        .collect();
    Ok((pts, f.descriptors))
}

/// An `n x 128` `CV_32F` matrix over row-major descriptor values.
fn descriptor_mat(values: &[f32], n: usize) -> Result<Mat, VisionError> {
    let rows = i32::try_from(n).map_err(|_| VisionError::NoFeatures {
        found: 0,
        needed: MIN_MATCHES,
    })?;
    let m = Mat::new_rows_cols_with_data::<f32>(rows, SIFT_DESCRIPTOR_LEN as i32, values)?;
    Ok(m.try_clone()?)
}

/// A homography with its RANSAC inlier mask (one flag per point pair).
type HomographyFit = (Matrix3<f64>, Vec<bool>);

/// RANSAC homography from goal to frame working px with its inlier mask; `None` when OpenCV
/// finds no model.
fn ransac_homography(
    goal: &[[f64; 2]],
    frame: &[[f64; 2]],
) -> Result<Option<HomographyFit>, VisionError> {
    let to_cv = |p: &[[f64; 2]]| -> Vector<Point2f> {
        p.iter()
            .map(|q| Point2f::new(q[0] as f32, q[1] as f32))
            .collect()
    };
    let mut mask = Mat::default();
    let h = calib3d::find_homography(
        &to_cv(goal),
        &to_cv(frame),
        &mut mask,
        calib3d::RANSAC,
        RANSAC_REPROJ_THRESHOLD_PX,
    )?;
    if h.rows() != 3 || h.cols() != 3 || h.typ() != core::CV_64F {
        return Ok(None);
    }
    let mut m = Matrix3::zeros();
    for r in 0..3 {
        for c in 0..3 {
            m[(r, c)] = *h.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    let mask_vals: Vec<bool> = if mask.total() == goal.len() && mask.typ() == core::CV_8U {
        let mask = if mask.is_continuous() {
            mask
        } else {
            mask.try_clone()?
        };
        mask.data_bytes()?.iter().map(|&b| b != 0).collect()
    } else {
        return Ok(None);
    };
    Ok(Some((m, mask_vals)))
}

/// Scales a homography so that `h[2][2] = 1`; `None` when it is degenerate or not finite.
fn normalized_homography(h: &Matrix3<f64>) -> Option<[[f64; 3]; 3]> {
    let w = h[(2, 2)];
    if !w.is_finite() || w.abs() < 1e-12 {
        return None;
    }
    let n = h / w;
    if !n.iter().all(|x| x.is_finite()) || n.determinant().abs() < 1e-12 {
        return None;
    }
    Some([
        [n[(0, 0)], n[(0, 1)], n[(0, 2)]],
        [n[(1, 0)], n[(1, 1)], n[(1, 2)]],
        [n[(2, 0)], n[(2, 1)], n[(2, 2)]],
    ])
}

/// Maps a goal-image pixel through a homography to frame pixels; `None` at infinity.
pub fn apply_homography(h: &[[f64; 3]; 3], p: [f64; 2]) -> Option<[f64; 2]> {
    let x = h[0][0] * p[0] + h[0][1] * p[1] + h[0][2];
    let y = h[1][0] * p[0] + h[1][1] * p[1] + h[1][2];
    let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
    if w.abs() < 1e-12 || !w.is_finite() {
        return None;
    }
    Some([x / w, y / w])
}

//! The SIFT goal database (thesis sections 4.1 and 4.2): each goal object's image, taken by the
//! eye-in-hand camera at the grasp pose, is enrolled once and its SIFT features are kept so
//! that they are "not searched at every iteration" (section 4.2).

use std::collections::btree_map::Entry;
use std::collections::BTreeMap;

use opencv::core::{
    KeyPoint, KeyPointTraitConst, Mat, MatTraitConst, MatTraitConstManual, Ptr, Vector,
};
use opencv::features2d::{Feature2DTrait, SIFT};

use super::image::{work_gray, WorkScale};
use super::VisionError;
use crate::backend::CameraFrame;

/// Length of one SIFT descriptor.
pub const SIFT_DESCRIPTOR_LEN: usize = 128;
/// SIFT octave layers (OpenCV and Lowe's default, as in Hess's library).
pub const SIFT_OCTAVE_LAYERS: i32 = 3;
/// SIFT contrast threshold (OpenCV's default 0.04 for 3 layers, Hess's 0.04).
pub const SIFT_CONTRAST_THRESHOLD: f64 = 0.04;
/// SIFT edge threshold (Lowe's and Hess's curvature ratio 10).
pub const SIFT_EDGE_THRESHOLD: f64 = 10.0;
/// Gaussian sigma of the first octave (Lowe's 1.6).
pub const SIFT_SIGMA: f64 = 1.6;

/// SIFT features of one image, in that image's own pixel coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Features {
    /// Keypoint positions `[u, v]` (px of the working image).
    pub points_work_px: Vec<[f64; 2]>,
    /// `points.len() * 128` descriptor values, row-major.
    pub descriptors: Vec<f32>,
}

/// Extracts SIFT keypoints and descriptors from an 8-bit grey image.
pub(crate) fn sift_features(gray: &Mat) -> Result<Features, VisionError> {
    let mut sift: Ptr<SIFT> = SIFT::create(
        0,
        SIFT_OCTAVE_LAYERS,
        SIFT_CONTRAST_THRESHOLD,
        SIFT_EDGE_THRESHOLD,
        SIFT_SIGMA,
    )?;
    let mut keypoints: Vector<KeyPoint> = Vector::new();
    let mut desc = Mat::default();
    sift.detect_and_compute(
        gray,
        &opencv::core::no_array(),
        &mut keypoints,
        &mut desc,
        false,
    )?;
    if keypoints.is_empty() || desc.rows() <= 0 {
        return Ok(Features::default());
    }
    let desc = if desc.is_continuous() {
        desc
    } else {
        desc.try_clone()?
    };
    let values: &[f32] = desc.data_typed::<f32>()?;
    let points_work_px = keypoints
        .iter()
        .map(|k| [f64::from(k.pt().x), f64::from(k.pt().y)])
        .collect::<Vec<_>>();
    if values.len() != points_work_px.len() * SIFT_DESCRIPTOR_LEN {
        return Err(VisionError::OpenCv {
            code: opencv::core::StsUnmatchedSizes,
            message: format!(
                "{} SIFT descriptor values for {} keypoints",
                values.len(),
                points_work_px.len()
            ),
        });
    }
    Ok(Features {
        points_work_px,
        descriptors: values.to_vec(),
    })
}

/// One enrolled goal image: its SIFT features, extracted at the 320x240 working resolution.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoalImage {
    /// Keypoint positions `[u, v]` in the working image (px; see `work_scale`).
    pub keypoints_work_px: Vec<[f64; 2]>,
    /// Row-major SIFT descriptors, [`SIFT_DESCRIPTOR_LEN`] values per keypoint.
    pub descriptors: Vec<f32>,
    /// Width of the enrolled image (px).
    pub width_px: u32,
    /// Height of the enrolled image (px).
    pub height_px: u32,
    /// Scale x from enrolled-image px to working px.
    pub work_scale_x: f64,
    /// Scale y from enrolled-image px to working px.
    pub work_scale_y: f64,
}

impl GoalImage {
    /// Extracts the SIFT features of a goal image (resized to fit 320x240 first).
    pub fn from_frame(frame: &CameraFrame) -> Result<GoalImage, VisionError> {
        let (gray, scale) = work_gray(frame)?;
        let f = sift_features(&gray)?;
        Ok(GoalImage {
            keypoints_work_px: f.points_work_px,
            descriptors: f.descriptors,
            width_px: frame.width_px,
            height_px: frame.height_px,
            work_scale_x: scale.sx,
            work_scale_y: scale.sy,
        })
    }

    /// Number of SIFT keypoints.
    pub fn keypoint_count(&self) -> usize {
        self.keypoints_work_px.len()
    }

    /// Keypoint `i` in the enrolled image's own pixels.
    pub fn keypoint_px(&self, i: usize) -> Option<[f64; 2]> {
        self.keypoints_work_px
            .get(i)
            .map(|p| self.work_scale().to_frame(*p))
    }

    /// The scale between the enrolled image and its working image.
    pub fn work_scale(&self) -> WorkScale {
        WorkScale {
            sx: self.work_scale_x,
            sy: self.work_scale_y,
        }
    }
}

/// Enrolled goal images by object id (ordered, so iteration is deterministic).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoalDatabase {
    goals: BTreeMap<String, GoalImage>,
}

impl GoalDatabase {
    /// An empty database.
    pub fn new() -> GoalDatabase {
        GoalDatabase::default()
    }

    /// Extracts and stores the SIFT features of `frame` as the goal image of `id`, replacing
    /// any earlier enrollment. Returns the stored entry.
    pub fn enroll(&mut self, id: &str, frame: &CameraFrame) -> Result<&GoalImage, VisionError> {
        let goal = GoalImage::from_frame(frame)?;
        Ok(match self.goals.entry(id.to_string()) {
            Entry::Occupied(mut slot) => {
                slot.insert(goal);
                slot.into_mut()
            }
            Entry::Vacant(slot) => slot.insert(goal),
        })
    }

    /// The goal image of `id`, if enrolled.
    pub fn get(&self, id: &str) -> Option<&GoalImage> {
        self.goals.get(id)
    }

    /// Enrolled ids in order.
    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.goals.keys().map(String::as_str)
    }

    /// Number of enrolled goals.
    pub fn len(&self) -> usize {
        self.goals.len()
    }

    /// Whether no goal is enrolled.
    pub fn is_empty(&self) -> bool {
        self.goals.is_empty()
    }
}

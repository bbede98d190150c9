//! Vision of thesis chapters 3 and 4 through OpenCV: the CamShift tracker of the approach phase
//! (section 3.1), the stereo pair's disparity zones (section 3.3), the SIFT goal database and
//! per-frame matcher of the grasping phase (section 4.1) and image-based visual servoing
//! (section 4.2, eq. 4.1-4.8).
//!
//! Conventions: images are row-major RGB8 buffers ([`crate::backend::CameraFrame`]); pixel
//! coordinates are `u` right, `v` down, with the origin at the centre of the top-left pixel; the
//! camera optical frame has z forward, x right, y down; twists are `[vx, vy, vz, wx, wy, wz]` in
//! m/s and rad/s. Every function is deterministic and returns errors instead of panicking.

pub mod camshift;
pub mod disparity;
pub mod dispatch;
pub mod excluded;
pub mod goal_db;
pub mod homography_pose;
pub mod ibvs;
pub mod image;
pub mod matcher;

pub use camshift::{CamShiftTracker, ColourModel, LostReason, Track, TrackEllipse, TrackUpdate};
pub use disparity::{
    depth_from_disparity, disparity_map, stereo_zone_distances, zone_distances, zone_points,
    DisparityMap, StereoRig, ZoneConfig,
};
pub use goal_db::{GoalDatabase, GoalImage};
pub use ibvs::{camera_twist_to_tool, IbvsController, IbvsLimits, IbvsOutput};
pub use image::PixelRect;
pub use matcher::{match_goal, match_goal_with, GoalMatch, MatchFilter, MatchedPair};

/// Errors of the vision layer. All are recoverable: the caller halts the robot and re-prompts
/// or retries on the next frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// The RGB8 buffer does not hold `width * height * 3` bytes, or a dimension is zero or too large.
    #[error("image buffer of {len} bytes does not fit a {width_px}x{height_px} RGB8 image")]
    BadImage {
        /// Declared width (px).
        width_px: u32,
        /// Declared height (px).
        height_px: u32,
        /// Buffer length (bytes).
        len: usize,
    },
    /// The selected point or window lies outside the image or is degenerate.
    #[error("selection at ({u_px}, {v_px}) px with half-size {half_px} px is outside the {width_px}x{height_px} image")]
    BadSelection {
        /// Clicked u (px).
        u_px: f64,
        /// Clicked v (px).
        v_px: f64,
        /// Requested half-size of the selection window (px).
        half_px: u32,
        /// Image width (px).
        width_px: u32,
        /// Image height (px).
        height_px: u32,
    },
    /// No pixel of the selection passed the saturation/value mask: a grey or dark selection
    /// carries no hue to track.
    #[error("the selection holds no saturated, lit pixels to build a hue histogram from")]
    NoColour,
    /// Fewer matched features than needed survived the ratio test, the outlier rejection and RANSAC.
    #[error("{found} matched features, {needed} needed")]
    NoFeatures {
        /// Matches that survived.
        found: usize,
        /// Minimum required.
        needed: usize,
    },
    /// Inputs to visual servoing are inconsistent (length mismatch, too few points, bad depth).
    #[error("visual servoing input: {0}")]
    BadServoInput(String),
    /// Inputs to the stereo disparity zones are inconsistent (image sizes, settings, rig).
    #[error("stereo disparity input: {0}")]
    BadStereoInput(String),
    /// An OpenCV call failed.
    #[error("OpenCV error {code}: {message}")]
    OpenCv {
        /// OpenCV status code.
        code: i32,
        /// OpenCV message.
        message: String,
    },
}

impl From<opencv::Error> for VisionError {
    fn from(e: opencv::Error) -> Self {
        VisionError::OpenCv {
            code: e.code,
            message: e.message,
        }
    }
}

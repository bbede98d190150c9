//! CamShift tracking of the user's selection for the approach phase (thesis section 3.1;
//! Appendix A "Camshift Tracking for Approach Phase", after the OpenCV camshift demo).
//!
//! The user clicks the goal object; a hue histogram of a window around the click, restricted to
//! saturated and lit pixels, is back-projected onto each new frame and CamShift moves the track
//! window onto the mode. As in the thesis, the track is declared lost when the centroid jumps by
//! more than [`ERRANT_JUMP_PX`] between frames. A lost tracker stays lost: the system halts and
//! the user must select the object again ([`CamShiftTracker::select`]).

use opencv::core::{self, Mat, MatTraitConst, Rect, RotatedRect, Scalar, TermCriteria, Vector};
use opencv::prelude::{MatTraitConstManual, MatTraitManual};
use opencv::{imgproc, video};

use super::excluded::ExcludedRegions;
use super::image::frame_to_mat;
use super::VisionError;
use crate::backend::CameraFrame;

/// Hue histogram bins (Appendix A: `hdims = 16`).
pub const HUE_BINS: i32 = 16;
/// Upper end of OpenCV's 8-bit hue range (hue is 0..180 for `CV_8U`).
pub const HUE_RANGE_MAX: f32 = 180.0;
/// Minimum saturation (0..255) of a pixel used for the histogram and back-projection
/// (Appendix A: `smin = 30`). Grey pixels have hue 0 and would otherwise swamp the histogram.
pub const SATURATION_MIN: f64 = 30.0;
/// Minimum value/brightness (0..255) of a used pixel (Appendix A: `vmin = 10`); dark pixels
/// have unreliable hue.
pub const VALUE_MIN: f64 = 10.0;
/// Upper bound of value (Appendix A: `vmax = 256`, i.e. no upper limit).
pub const VALUE_MAX: f64 = 256.0;
/// Largest centroid jump between consecutive frames along u or v before the track is
/// declared errant (Appendix A: `differenceX > 20 || differenceY > 20`).
pub const ERRANT_JUMP_PX: f64 = 20.0;
/// CamShift iteration limit (Appendix A: `cvTermCriteria(EPS | ITER, 10, 1)`).
pub const CAMSHIFT_MAX_ITERATIONS: i32 = 10;
/// CamShift convergence: window shift below this many pixels (Appendix A: eps 1).
pub const CAMSHIFT_EPS_PX: f64 = 1.0;
/// A track window or ellipse side below this is a collapsed track (px).
pub const MIN_WINDOW_PX: f64 = 2.0;
/// CamShift passes on the selection frame that grow the selection window over the object.
pub const SELECT_SETTLE_PASSES: usize = 10;
/// Back-projection total below this (in units of one fully matching pixel, 255) means the
/// tracked colour is absent from the frame.
pub const MIN_MASS_PX: f64 = 1.0;

/// The CamShift ellipse (OpenCV `RotatedRect`) in frame pixels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackEllipse {
    /// Centre `[u, v]` (px).
    pub center_px: [f64; 2],
    /// Full width and height of the box around the ellipse (px).
    pub size_px: [f64; 2],
    /// Rotation of the width axis from +u towards +v (deg), as OpenCV reports it.
    pub angle_deg: f64,
}

/// One successful tracking result.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Track {
    /// Centroid `[u, v]` of the tracked object (px): the ellipse centre, which the thesis used
    /// for 2-D visual servoing (eq. 3.2).
    pub centroid_px: [f64; 2],
    /// The CamShift ellipse.
    pub ellipse: TrackEllipse,
    /// Area of the ellipse, `pi * w * h / 4` (px^2).
    pub area_px: f64,
}

/// Why the track was lost. Every reason is final for this tracker: re-select the object.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum LostReason {
    /// The centroid moved more than [`ERRANT_JUMP_PX`] along u or v in one frame (the thesis's
    /// errant-centroid check); `jump_px` is the larger of the two axis differences.
    ErrantCentroid {
        /// Largest axis difference between the previous and the new centroid (px).
        jump_px: f64,
    },
    /// CamShift returned an empty or degenerate window: no tracked colour near the last window.
    WindowCollapsed,
    /// The back-projection of the hue histogram is (almost) zero over the whole frame.
    NoMass,
    /// The frame could not be processed (wrong buffer size or an OpenCV failure).
    BadFrame(String),
}

/// The result of one [`CamShiftTracker::update`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TrackUpdate {
    /// The object was found.
    Tracked(Track),
    /// The track is lost (now and for every later update).
    Lost(LostReason),
}

/// Saturation histogram bins of [`ColourModel::HueSaturationBackground`].
pub const SATURATION_BINS: i32 = 8;

/// The colour model CamShift back-projects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColourModel {
    /// The thesis (Appendix A): a 16-bin hue histogram of the selection.
    Hue,
    /// A 16 x 8 hue-saturation histogram of the selection, each bin weighted down by how
    /// common its colour is in the whole selection frame (the background-weighted histogram of
    /// Comaniciu, Ramesh and Meer 2003, "Kernel-based object tracking", eq. 27: weight
    /// `min(b* / b_u, 1)`, `b*` the smallest non-zero background bin). A label colour that the
    /// table, the walls or a tinted light also give is then barely tracked, and the window no
    /// longer spreads over them.
    #[default]
    HueSaturationBackground,
}

impl ColourModel {
    /// The HSV channels, bin counts and ranges of the histogram.
    fn layout(self) -> (Vec<i32>, Vec<i32>, Vec<f32>) {
        match self {
            ColourModel::Hue => (vec![0], vec![HUE_BINS], vec![0.0, HUE_RANGE_MAX]),
            ColourModel::HueSaturationBackground => (
                vec![0, 1],
                vec![HUE_BINS, SATURATION_BINS],
                vec![0.0, HUE_RANGE_MAX, 0.0, 256.0],
            ),
        }
    }
}

/// A CamShift tracker of one selected object.
#[derive(Debug)]
pub struct CamShiftTracker {
    /// Normalised colour histogram (`CV_32F`, max 255) in the layout of `model`.
    hist: Mat,
    /// The colour model of `hist`.
    model: ColourModel,
    /// Current search window (frame px).
    window: Rect,
    /// Centroid of the last successful update.
    last_centroid_px: Option<[f64; 2]>,
    /// Set once the track is lost.
    lost: Option<LostReason>,
    /// Where the robot's own parts appear: never tracked.
    excluded: ExcludedRegions,
    /// The latest successful update's track and its frame's capture time (s, backend clock).
    last_track: Option<(f64, Track)>,
}

/// HSV image and the saturation/value mask of an RGB frame.
struct HsvPlanes {
    hsv: Mat,
    mask: Mat,
}

/// The histogram of `hsv` under `mask` in the layout of `model` (`CV_32F`).
fn histogram(hsv: &Mat, mask: &Mat, model: ColourModel) -> Result<Mat, VisionError> {
    let (channels, bins, ranges) = model.layout();
    let mut images: Vector<Mat> = Vector::new();
    images.push(hsv.try_clone()?);
    let mut hist = Mat::default();
    imgproc::calc_hist(
        &images,
        &Vector::from_slice(&channels),
        mask,
        &mut hist,
        &Vector::from_slice(&bins),
        &Vector::from_slice(&ranges),
        false,
    )?;
    Ok(hist)
}

/// Eq. 27 of Comaniciu et al. (2003): `target` (the selection's histogram) with each bin
/// multiplied by `min(b* / b_u, 1)`, where `b_u` is `background`'s bin and `b*` its smallest
/// non-zero bin. Bins empty in the background keep their weight 1.
fn background_weighted(target: &Mat, background: &Mat) -> Result<Mat, VisionError> {
    let mut bg = Mat::default();
    background.convert_to(&mut bg, core::CV_32F, 1.0, 0.0)?;
    let bg_bins = bg.data_typed::<f32>()?;
    let b_star = bg_bins
        .iter()
        .copied()
        .filter(|&b| b > 0.0)
        .fold(f32::INFINITY, f32::min);
    let mut out = Mat::default();
    target.convert_to(&mut out, core::CV_32F, 1.0, 0.0)?;
    for (t, &b) in out.data_typed_mut::<f32>()?.iter_mut().zip(bg_bins) {
        if b > 0.0 {
            *t *= (b_star / b).min(1.0);
        }
    }
    Ok(out)
}

/// Converts the frame to HSV and returns the hue plane and the mask of pixels with saturation
/// at least [`SATURATION_MIN`] and value in [[`VALUE_MIN`], [`VALUE_MAX`]] (Appendix A
/// `cvInRangeS`), less the `excluded` regions.
fn hsv_planes(frame: &CameraFrame, excluded: &ExcludedRegions) -> Result<HsvPlanes, VisionError> {
    let rgb = frame_to_mat(frame)?;
    let mut hsv = Mat::default();
    imgproc::cvt_color(&rgb, &mut hsv, imgproc::COLOR_RGB2HSV, 0)?;
    let mut mask = Mat::default();
    core::in_range(
        &hsv,
        &Scalar::new(0.0, SATURATION_MIN, VALUE_MIN.min(VALUE_MAX), 0.0),
        &Scalar::new(
            f64::from(HUE_RANGE_MAX),
            256.0,
            VALUE_MIN.max(VALUE_MAX),
            0.0,
        ),
        &mut mask,
    )?;
    excluded.clear_in(&mut mask)?;
    Ok(HsvPlanes { hsv, mask })
}

impl CamShiftTracker {
    /// Starts a track from the user's click at `(click_u, click_v)` (px): the hue histogram of
    /// the window of half-size `window_half_px` around it (clipped to the image), masked by
    /// saturation and value. Errors: bad frame, click outside the image or zero half-size
    /// ([`VisionError::BadSelection`]), no coloured pixel in the window ([`VisionError::NoColour`]).
    pub fn select(
        frame: &CameraFrame,
        click_u: f64,
        click_v: f64,
        window_half_px: u32,
    ) -> Result<CamShiftTracker, VisionError> {
        Self::select_with(frame, click_u, click_v, window_half_px, ColourModel::Hue)
    }

    /// [`CamShiftTracker::select`] with the colour model `model`.
    pub fn select_with(
        frame: &CameraFrame,
        click_u: f64,
        click_v: f64,
        window_half_px: u32,
        model: ColourModel,
    ) -> Result<CamShiftTracker, VisionError> {
        Self::select_excluding(
            frame,
            click_u,
            click_v,
            window_half_px,
            model,
            ExcludedRegions::default(),
        )
    }

    /// [`CamShiftTracker::select_with`], never tracking the pixels of `excluded` (in this frame
    /// or any later one): where the robot's own gripper appears in the view.
    pub fn select_excluding(
        frame: &CameraFrame,
        click_u: f64,
        click_v: f64,
        window_half_px: u32,
        model: ColourModel,
        excluded: ExcludedRegions,
    ) -> Result<CamShiftTracker, VisionError> {
        let planes = hsv_planes(frame, &excluded)?;
        let bad = || VisionError::BadSelection {
            u_px: click_u,
            v_px: click_v,
            half_px: window_half_px,
            width_px: frame.width_px,
            height_px: frame.height_px,
        };
        let w = f64::from(frame.width_px);
        let h = f64::from(frame.height_px);
        let inside = click_u.is_finite()
            && click_v.is_finite()
            && (0.0..w).contains(&click_u)
            && (0.0..h).contains(&click_v);
        if !inside || window_half_px == 0 {
            return Err(bad());
        }
        let half = i64::from(window_half_px);
        let (cu, cv) = (click_u.round() as i64, click_v.round() as i64);
        let u0 = (cu - half).max(0);
        let v0 = (cv - half).max(0);
        let u1 = (cu + half + 1).min(i64::from(frame.width_px));
        let v1 = (cv + half + 1).min(i64::from(frame.height_px));
        if u1 <= u0 || v1 <= v0 {
            return Err(bad());
        }
        let to_i32 = |x: i64| i32::try_from(x).map_err(|_| bad());
        let selection = Rect::new(to_i32(u0)?, to_i32(v0)?, to_i32(u1 - u0)?, to_i32(v1 - v0)?);

        let hsv_roi = Mat::roi(&planes.hsv, selection)?.try_clone()?;
        let mask_roi = Mat::roi(&planes.mask, selection)?.try_clone()?;
        let mut hist = histogram(&hsv_roi, &mask_roi, model)?;
        if model == ColourModel::HueSaturationBackground {
            let background = histogram(&planes.hsv, &planes.mask, model)?;
            hist = background_weighted(&hist, &background)?;
        }
        let mut max_val = 0.0;
        core::min_max_loc(
            &hist,
            None,
            Some(&mut max_val),
            None,
            None,
            &core::no_array(),
        )?;
        if max_val <= 0.0 {
            return Err(VisionError::NoColour);
        }
        // Appendix A: scale the histogram so that its largest bin is 255.
        let mut scaled = Mat::default();
        hist.convert_to(&mut scaled, core::CV_32F, 255.0 / max_val, 0.0)?;
        // Grow the small selection window over the object on the selection frame itself, so
        // that the first update starts from the object's extent and centroid.
        let masked = back_projection(&scaled, model, planes)?;
        let mut window = selection;
        let mut centroid = None;
        for _ in 0..SELECT_SETTLE_PASSES {
            let Ok((rr, next)) = camshift_step(&masked, window)? else {
                break;
            };
            centroid = Some(track_of(&rr).centroid_px);
            if next == window {
                break;
            }
            window = next;
        }
        Ok(CamShiftTracker {
            hist: scaled,
            model,
            window,
            last_centroid_px: centroid,
            lost: None,
            excluded,
            last_track: None,
        })
    }

    /// The current search window `(u, v, width, height)` (px).
    pub fn window_px(&self) -> [i32; 4] {
        [
            self.window.x,
            self.window.y,
            self.window.width,
            self.window.height,
        ]
    }

    /// The track of the latest successful [`CamShiftTracker::update`] and the capture time of
    /// its frame (s, backend clock), for a live view; `None` before the first.
    pub fn last_track(&self) -> Option<(f64, &Track)> {
        self.last_track.as_ref().map(|(t, track)| (*t, track))
    }

    /// Whether the track has been lost (then every update returns the same [`TrackUpdate::Lost`]).
    pub fn is_lost(&self) -> bool {
        self.lost.is_some()
    }

    /// Tracks the object in the next frame: back-projection of the hue histogram, masked by
    /// saturation/value, then CamShift from the last window. The first update after
    /// [`CamShiftTracker::select`] is checked against the centroid found on the selection frame.
    pub fn update(&mut self, frame: &CameraFrame) -> TrackUpdate {
        if let Some(reason) = &self.lost {
            return TrackUpdate::Lost(reason.clone());
        }
        let result = match self.track(frame) {
            Ok(r) => r,
            Err(e) => Err(LostReason::BadFrame(e.to_string())),
        };
        match result {
            Ok(track) => {
                self.last_centroid_px = Some(track.centroid_px);
                self.last_track = Some((frame.t_s, track));
                TrackUpdate::Tracked(track)
            }
            Err(reason) => {
                self.lost = Some(reason.clone());
                TrackUpdate::Lost(reason)
            }
        }
    }

    /// One CamShift step; the outer error is an OpenCV or frame failure.
    fn track(&mut self, frame: &CameraFrame) -> Result<Result<Track, LostReason>, VisionError> {
        let masked = back_projection(&self.hist, self.model, hsv_planes(frame, &self.excluded)?)?;
        let (rr, window) = match camshift_step(&masked, self.window)? {
            Ok(r) => r,
            Err(reason) => return Ok(Err(reason)),
        };
        self.window = window;
        let track = track_of(&rr);
        if let Some(prev) = self.last_centroid_px {
            let jump = errant_jump_px(prev, track.centroid_px);
            if jump > ERRANT_JUMP_PX {
                return Ok(Err(LostReason::ErrantCentroid { jump_px: jump }));
            }
        }
        Ok(Ok(track))
    }
}

/// Back-projection of the hue histogram onto the frame, masked by saturation/value
/// (Appendix A: `cvCalcBackProject` then `cvAnd` with the mask).
fn back_projection(hist: &Mat, model: ColourModel, planes: HsvPlanes) -> Result<Mat, VisionError> {
    let mut back = Mat::default();
    let (channels, _, ranges) = model.layout();
    // A single `Mat` passed as an array of arrays would be split into its rows.
    let mut images: Vector<Mat> = Vector::new();
    images.push(planes.hsv);
    imgproc::calc_back_project(
        &images,
        &Vector::from_slice(&channels),
        hist,
        &mut back,
        &Vector::from_slice(&ranges),
        1.0,
    )?;
    let mut masked = Mat::default();
    core::bitwise_and(&back, &planes.mask, &mut masked, &core::no_array())?;
    Ok(masked)
}

/// A CamShift ellipse and the new window, or why CamShift failed.
type CamShiftStep = Result<(RotatedRect, Rect), LostReason>;

/// CamShift from `window` on a masked back-projection (Appendix A `cvCamShift` with
/// `cvTermCriteria(EPS | ITER, 10, 1)`): the ellipse and the new window, or why it failed.
fn camshift_step(masked: &Mat, window: Rect) -> Result<CamShiftStep, VisionError> {
    let mass = core::sum_elems(masked)?[0] / 255.0;
    if mass < MIN_MASS_PX {
        return Ok(Err(LostReason::NoMass));
    }
    // Keep the window inside this frame (frames may change size).
    let bounds = Rect::new(0, 0, masked.cols(), masked.rows());
    let mut window = window & bounds;
    if window.width <= 0 || window.height <= 0 {
        return Ok(Err(LostReason::WindowCollapsed));
    }
    let criteria = TermCriteria::new(
        core::TermCriteria_COUNT + core::TermCriteria_EPS,
        CAMSHIFT_MAX_ITERATIONS,
        CAMSHIFT_EPS_PX,
    )?;
    let rr = video::cam_shift(masked, &mut window, criteria)?;
    let (bw, bh) = (f64::from(rr.size.width), f64::from(rr.size.height));
    let finite = rr.center.x.is_finite() && rr.center.y.is_finite();
    let degenerate = f64::from(window.width) < MIN_WINDOW_PX
        || f64::from(window.height) < MIN_WINDOW_PX
        || !(bw >= MIN_WINDOW_PX && bh >= MIN_WINDOW_PX)
        || !finite;
    if degenerate {
        return Ok(Err(LostReason::WindowCollapsed));
    }
    Ok(Ok((rr, window)))
}

/// The [`Track`] of a CamShift ellipse.
fn track_of(rr: &RotatedRect) -> Track {
    let centroid = [f64::from(rr.center.x), f64::from(rr.center.y)];
    let (bw, bh) = (f64::from(rr.size.width), f64::from(rr.size.height));
    Track {
        centroid_px: centroid,
        ellipse: TrackEllipse {
            center_px: centroid,
            size_px: [bw, bh],
            angle_deg: f64::from(rr.angle),
        },
        area_px: std::f64::consts::PI * bw * bh / 4.0,
    }
}

/// The thesis's errant-centroid measure (Appendix A): the larger of `|du|` and `|dv|` between
/// consecutive centroids (px); the track is errant when it exceeds [`ERRANT_JUMP_PX`].
pub fn errant_jump_px(prev_px: [f64; 2], next_px: [f64; 2]) -> f64 {
    (next_px[0] - prev_px[0])
        .abs()
        .max((next_px[1] - prev_px[1]).abs())
}

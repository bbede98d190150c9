//! The camera-to-goal distance estimate. The thesis's failures came mostly from the gripper IR
//! sensor's poor distance estimate; here the IR reading is fused with a second, visual cue so that
//! a fold-back or noisy reading does not end the trial.

use crate::backend::ir_model::{thesis_approach_distance_m, IrSensorModel};

/// How the distance is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistanceMode {
    /// The thesis: the gripper IR sensor alone, `Z = 0.5 / V` (Appendix A).
    IrOnly,
    /// The IR reading through the Sharp curve, cross-checked against and fused with the visual cue.
    Fused,
}

/// Relative disagreement beyond which the IR reading is taken to be wrong (fold-back, noise,
/// or a beam that hit something else).
const MAX_DISAGREEMENT: f64 = 0.35;
/// Weight of the IR reading when both cues agree (it is the more precise one in its range).
const IR_WEIGHT: f64 = 0.6;
/// Low-pass factor applied to successive estimates (0 = frozen, 1 = no filtering).
const SMOOTHING: f64 = 0.5;

/// The grasp may begin only while the apparent-size cue reads no farther than this (m). It is
/// loose because the cue reads far when CamShift tracks only part of the face (the background-
/// weighted histogram drops the label's colours that the scene shares: the shelf's crackers read
/// 0.65 m with the IR at 0.28 m; a generated goal's track read 1.02 m with the IR at 0.35 m and
/// the approach stood there until the cues-apart halt), and tight enough that an IR beam on
/// something near while the goal is metres away cannot start the grasp. Generated seeds 1-40:
/// 5/40 at 1.0 m, 12/40 at 1.6 m (lost tracks 13 -> 6).
pub const TRUSTED_FAR_M: f64 = 1.6;

/// Running distance estimate (m).
#[derive(Debug, Clone)]
pub struct DistanceEstimator {
    mode: DistanceMode,
    ir: IrSensorModel,
    estimate_m: Option<f64>,
    /// The latest IR distance within the sensor's range (m) and the latest visual one (m),
    /// each `None` when the latest reading had none.
    cues: (Option<f64>, Option<f64>),
}

impl DistanceEstimator {
    /// A new estimator using the gripper sensor's model.
    pub fn new(mode: DistanceMode, ir: IrSensorModel) -> Self {
        DistanceEstimator {
            mode,
            ir,
            estimate_m: None,
            cues: (None, None),
        }
    }

    /// The current estimate (m), if any cue has arrived.
    pub fn estimate_m(&self) -> Option<f64> {
        self.estimate_m
    }

    /// The gripper IR output (V) as a distance within the sensor's range (m), `None` beyond it.
    pub fn ir_distance_m(&self, ir_volts: f64) -> Option<f64> {
        self.ir.distance_m(ir_volts)
    }

    /// Forgets the estimate (after a re-selection).
    pub fn reset(&mut self) {
        self.estimate_m = None;
        self.cues = (None, None);
    }

    /// Whether the gripper may be taken to be within `threshold_m` of the goal. The thesis
    /// (`IrOnly`) trusts its one estimate. `Fused` needs two independent cues: the estimate
    /// below `threshold_m`, the IR reading within its range and below `threshold_m` widened by
    /// the fusion's tolerance, and the apparent size no farther than that or
    /// [`TRUSTED_FAR_M`], whichever is larger. One over-grown CamShift window once read as
    /// 0.3 m with the goal 3 m away and the IR reading nothing; with this rule that cannot start
    /// the grasp. (The apparent size is not required to agree closely: a track that covers
    /// part of the face reads farther than the IR, as the kitchen's cereal box did at 0.47 m
    /// against the IR's 0.27 m, and the shelf's crackers at 0.65 m against 0.28 m.)
    pub fn near(&self, threshold_m: f64) -> bool {
        let Some(z) = self.estimate_m else {
            return false;
        };
        match self.mode {
            DistanceMode::IrOnly => z < threshold_m,
            DistanceMode::Fused => {
                let (Some(ir), Some(vis)) = self.cues else {
                    return false;
                };
                let widened = threshold_m * (1.0 + MAX_DISAGREEMENT);
                z < threshold_m && ir < widened && vis <= widened.max(TRUSTED_FAR_M)
            }
        }
    }

    /// Updates with the gripper IR output (V) and an optional visual distance (m, from the
    /// goal's apparent size), returning the new estimate.
    pub fn update(&mut self, ir_volts: f64, visual_m: Option<f64>) -> Option<f64> {
        let raw = match self.mode {
            DistanceMode::IrOnly => thesis_approach_distance_m(ir_volts),
            DistanceMode::Fused => {
                let ir = self.ir.distance_m(ir_volts);
                self.cues = (ir, visual_m.or(self.cues.1));
                fuse(ir, visual_m)
            }
        };
        self.estimate_m = match (self.estimate_m, raw) {
            (Some(old), Some(new)) => Some(old + SMOOTHING * (new - old)),
            (None, new) => new,
            (old, None) => old,
        };
        self.estimate_m
    }
}

/// Fuses an IR distance with a visual one. Agreeing cues are averaged (IR weighted higher).
/// The Sharp sensor's failures all read too far: a fold-back below ~7 cm reads like 10-20 cm,
/// and a beam that misses the goal reads the background or nothing. So an IR reading well
/// beyond the visual one is dropped for it, while one nearer than the visual cue is trusted
/// (something really is there; the apparent-size cue is the coarse one). A missing cue leaves
/// the other.
pub fn fuse(ir_m: Option<f64>, visual_m: Option<f64>) -> Option<f64> {
    match (ir_m, visual_m) {
        (Some(ir), Some(vis)) if (ir - vis).abs() <= MAX_DISAGREEMENT * vis => {
            Some(IR_WEIGHT * ir + (1.0 - IR_WEIGHT) * vis)
        }
        (Some(ir), Some(vis)) if ir < vis => Some(ir),
        (_, Some(vis)) => Some(vis),
        (ir, None) => ir,
    }
}

/// Pinhole distance from apparent size: an object `width_m` wide that spans `width_px` pixels at
/// focal length `fx_px` is `fx W / w` away (m).
pub fn distance_from_size(fx_px: f64, width_m: f64, width_px: f64) -> Option<f64> {
    (width_px > 1.0 && width_m > 0.0).then(|| fx_px * width_m / width_px)
}

/// CamShift ellipse axis per apparent extent of a uniformly coloured face (4 standard
/// deviations of a uniform distribution: 4 / sqrt(12)).
pub const ELLIPSE_PER_EXTENT: f64 = 1.1547;
/// The ellipse must end this far inside the frame's top and bottom for its height to count (px).
const EDGE_PX: f64 = 2.0;

/// The apparent-size cue of an upright object `width_m` wide and `height_m` tall (m) seen by a
/// level camera with focal lengths `fx_px`, `fy_px`, from its CamShift ellipse (`axes_px`, the
/// two full axes) centred on image row `centre_v_px` of a frame `frame_height_px` high. Seen
/// obliquely the object shows a side face too and looks wider, so the width alone reads too
/// near; its height does not change with the viewing direction. Both are pinhole distances
/// (`distance_from_size`), and the farther is taken, the height only while the ellipse lies
/// inside the frame (near the goal its top and bottom leave the view). `None` without a cue.
pub fn distance_from_ellipse(
    fx_px: f64,
    fy_px: f64,
    width_m: f64,
    height_m: f64,
    axes_px: [f64; 2],
    centre_v_px: f64,
    frame_height_px: f64,
) -> Option<f64> {
    let (minor, major) = (axes_px[0].min(axes_px[1]), axes_px[0].max(axes_px[1]));
    let by_width = distance_from_size(fx_px, width_m, minor / ELLIPSE_PER_EXTENT);
    let inside = centre_v_px - major / 2.0 > EDGE_PX
        && centre_v_px + major / 2.0 < frame_height_px - EDGE_PX;
    let by_height = inside
        .then(|| distance_from_size(fy_px, height_m, major / ELLIPSE_PER_EXTENT))
        .flatten();
    match (by_width, by_height) {
        (Some(w), Some(h)) => Some(w.max(h)),
        (w, h) => w.or(h),
    }
}

//! Which controller runs: the thesis's method as written, or the one that generalizes to rooms
//! it was not tuned on. Every departure is listed on [`Method::Generalized`] and measured in
//! docs/controller.md.

/// The controller's method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Pence (2011) as written: CamShift on a hue histogram (Appendix A), the grasp phase
    /// entered on the distance estimate alone.
    Thesis,
    /// The departures that generalize: CamShift on a background-weighted hue-saturation
    /// histogram ([`ColourModel::HueSaturationBackground`](crate::vision::ColourModel)); the
    /// grasp, and the arm finishing the approach alone, only once the IR and the apparent size
    /// agree ([`DistanceEstimator::near`](super::distance::DistanceEstimator::near)); a halt
    /// that asks for a re-selection when the cues stay apart near the goal; the grasp servoed
    /// on the CamShift region and the gripper IR when SIFT finds too few matches.
    #[default]
    Generalized,
}

impl Method {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Thesis => "thesis",
            Method::Generalized => "generalized",
        }
    }
}

//! `SafetySetupError`: why the keep-out monitor could not be built.

/// The model or the configuration cannot be monitored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetySetupError {
    /// A configuration field is out of range.
    #[error("keep-out config {field}: {problem} (got {value})")]
    Config {
        /// The field at fault.
        field: &'static str,
        /// What is wrong with it.
        problem: &'static str,
        /// Its value.
        value: f64,
    },
    /// The model lacks what the monitor guards or poses.
    #[error("keep-out monitor, model {urdf}: {problem}")]
    Model {
        /// The URDF the model was loaded from.
        urdf: String,
        /// What is missing.
        problem: String,
    },
}

impl From<SafetySetupError> for crate::backend::BackendError {
    fn from(e: SafetySetupError) -> Self {
        crate::backend::BackendError::Device {
            device: "keep-out monitor".into(),
            message: e.to_string(),
        }
    }
}

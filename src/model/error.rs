//! Errors from loading the robot description.

use std::path::PathBuf;

/// A URDF or sensors.toml that could not be loaded, naming the file, the element and the problem.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read at all.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file that was read.
        file: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed URDF/TOML.
    #[error("{file}: cannot parse: {message}")]
    Parse {
        /// The file that was parsed.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The file parsed but describes something the WMRA model cannot accept.
    #[error("{file}: {element}: {problem}")]
    Invalid {
        /// The file that holds the element.
        file: PathBuf,
        /// The element at fault, e.g. `joint arm_joint_3` or `ir.ir_left.model`.
        element: String,
        /// What is wrong with it, with the offending value.
        problem: String,
    },
}

impl ModelError {
    /// Shorthand for [`ModelError::Invalid`].
    pub fn invalid(
        file: impl Into<PathBuf>,
        element: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            file: file.into(),
            element: element.into(),
            problem: problem.into(),
        }
    }
}

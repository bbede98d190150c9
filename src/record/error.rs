//! Why a recording could not be written or read: every error names the file, and the channel,
//! metadata key or field at fault with its value.

use std::path::PathBuf;

use crate::model::ModelError;

/// A recording's error.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The recording.
        file: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{}: writing the recording failed: {message}", file.display())]
    Write {
        /// The recording.
        file: PathBuf,
        /// What the writer said.
        message: String,
    },
    /// The file is not an MCAP file (no MCAP magic at its start).
    #[error("{}: not an MCAP file", file.display())]
    NotMcap {
        /// The file.
        file: PathBuf,
    },
    /// The file ends before its MCAP footer (the run was cut off, or the copy is partial).
    #[error("{}: truncated: {message}", file.display())]
    Truncated {
        /// The file.
        file: PathBuf,
        /// What the reader found missing.
        message: String,
    },
    /// The MCAP structure is broken in some other way.
    #[error("{}: bad MCAP: {message}", file.display())]
    Mcap {
        /// The file.
        file: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// A channel a replay needs is not in the file.
    #[error("{}: no channel {topic:?} (is this a wmra recording?)", file.display())]
    MissingChannel {
        /// The file.
        file: PathBuf,
        /// The topic.
        topic: String,
    },
    /// A metadata key or attachment a replay needs is not in the file.
    #[error("{}: no {what} {name:?}", file.display())]
    Missing {
        /// The file.
        file: PathBuf,
        /// `metadata key` or `attachment`.
        what: &'static str,
        /// Its name.
        name: String,
    },
    /// A metadata value, attachment or message does not read as it should.
    #[error("{}: {place}: {problem}", file.display())]
    Bad {
        /// The file.
        file: PathBuf,
        /// Where: `metadata "seed" = "x"`, `/observation tick 12 field arm_q_rad`, ...
        place: String,
        /// What is wrong.
        problem: String,
    },
    /// The robot model stored in the recording does not load.
    #[error("{}: the recorded robot model: {source}", file.display())]
    Model {
        /// The file.
        file: PathBuf,
        /// The model's error.
        source: ModelError,
    },
    /// The live view's server did not start.
    #[error("{addr}: the live view did not start: {message}")]
    Live {
        /// The address it was to listen on.
        addr: std::net::SocketAddr,
        /// What the server said.
        message: String,
    },
}

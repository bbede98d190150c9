//! Errors from loading, validating and saving a scenario file.

use std::path::PathBuf;

/// A scenario that could not be read, parsed, accepted or written, naming the file, the field
/// path (e.g. `objects[1].mass_kg`) and the offending value.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read at all.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file that was read.
        file: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// The file that was written.
        file: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed TOML or does not have the scenario's shape (unknown field,
    /// missing field, wrong type); the message is toml's and names the key.
    #[error("{file}: cannot parse: {message}")]
    Parse {
        /// The file that was parsed.
        file: PathBuf,
        /// The TOML parser's message, with line, column and key.
        message: String,
    },
    /// The file parsed but describes a scenario that cannot be simulated.
    #[error("{file}: {field}: {problem}")]
    Invalid {
        /// The file that holds the field.
        file: PathBuf,
        /// The field path at fault, e.g. `objects[1].mass_kg` or `goal_object`.
        field: String,
        /// What is wrong with it, with the offending value.
        problem: String,
    },
}

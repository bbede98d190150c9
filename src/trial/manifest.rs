//! The manifest a shard writes beside its trials, `shard-K-of-N.json`: which batch (every input
//! that changes a trial's result), which build of `wmra`, which shard and which trials. It is
//! written last, atomically, so its presence means the shard finished.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::batch::trial_seed;
use super::classes::SceneClasses;
use super::shard::Shard;
use crate::model::data;

/// The manifest format this build writes and reads.
pub const FORMAT: &str = "wmra-shard/1";

/// What makes two shards parts of one batch: everything that changes a trial's result.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BatchIdentity {
    /// The batch's name as its summary shows it (the scenario's name, or
    /// `generated S..S+N-1`).
    pub name: String,
    /// The batch seed (`--seed`).
    pub seed: u64,
    /// Trials in the whole batch (`--n`, or `--generated N`).
    pub n: u64,
    /// The scenario or the distribution the trials run on.
    pub source: BatchSource,
    /// The distance estimate (`--distance`).
    pub distance: String,
    /// The controller (`--method`).
    pub method: String,
    /// Whether the stereo pair was fitted (`--stereo`).
    pub stereo: bool,
    /// Whether the shard ran in the deterministic mode (`--deterministic`); shards of one
    /// batch must agree, or their trials may differ by CPU.
    #[serde(default)]
    pub deterministic: bool,
    /// SHA-256 of the URDF file (hex).
    pub urdf_sha256: String,
    /// SHA-256 of the sensors file (hex).
    pub sensors_sha256: String,
}

/// What a batch's trials run on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BatchSource {
    /// One scenario file; trial `i` is seeded `trial_seed(seed, i)`.
    Scene {
        /// SHA-256 of the scenario file (hex).
        sha256: String,
    },
    /// Generated scenes (`--generated`); trial `i` runs scene `seed + i` with that seed.
    Generated {
        /// SHA-256 of the distribution file (hex).
        distribution_sha256: String,
    },
}

impl BatchIdentity {
    /// The seed trial `index` of this batch runs with, as the one-machine batch seeds it;
    /// `None` past the end of the batch or where `seed + index` overflows.
    pub fn trial_seed(&self, index: u64) -> Option<u64> {
        if index >= self.n {
            return None;
        }
        match self.source {
            BatchSource::Scene { .. } => Some(trial_seed(self.seed, index)),
            BatchSource::Generated { .. } => self.seed.checked_add(index),
        }
    }
}

/// Where a shard read its inputs, for people reading the manifest; not compared by a merge
/// (the same files may sit at other paths on other machines: their digests are compared).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Inputs {
    /// The scenario or distribution file.
    pub source: String,
    /// The URDF file.
    pub urdf: String,
    /// The sensors file.
    pub sensors: String,
}

/// The build of `wmra` that ran a shard.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The crate version.
    pub version: String,
    /// The git revision it was built from (`unknown` outside a git checkout, unless the build
    /// set `WMRA_GIT_REVISION`).
    pub git_revision: String,
}

impl Build {
    /// This binary's build.
    pub fn this_binary() -> Build {
        Build {
            version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: env!("WMRA_GIT_REVISION").to_string(),
        }
    }
}

/// One trial of a shard.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrialEntry {
    /// The trial's index in the whole batch.
    pub index: u64,
    /// Its seed.
    pub seed: u64,
    /// Its folder, relative to the manifest's folder.
    pub dir: String,
    /// For generated scenes: the scene's name and classes (for the summary's class table).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<SceneClasses>,
}

/// The manifest of one shard.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// [`FORMAT`].
    pub format: String,
    /// The batch the shard belongs to.
    pub batch: BatchIdentity,
    /// Where its inputs were read.
    pub inputs: Inputs,
    /// The build that ran it.
    pub build: Build,
    /// Which shard it is.
    pub shard: Shard,
    /// Its trials, ascending by index.
    pub trials: Vec<TrialEntry>,
}

/// Why a manifest did not load.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The manifest.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a shard manifest.
    #[error("{}: not a shard manifest: {message}", path.display())]
    Parse {
        /// The manifest.
        path: PathBuf,
        /// What the JSON parser said.
        message: String,
    },
    /// The manifest is of another format.
    #[error("{}: format {found:?}, this build reads {FORMAT:?}", path.display())]
    Format {
        /// The manifest.
        path: PathBuf,
        /// Its format field.
        found: String,
    },
}

impl ShardManifest {
    /// Writes the manifest into `dir` as [`Shard::manifest_name`], atomically (a temporary file
    /// renamed), and returns its path.
    pub fn save(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let path = dir.join(self.shard.manifest_name());
        let tmp = dir.join(format!(".{}.tmp", self.shard.manifest_name()));
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&tmp, json)?;
        std::fs::rename(&tmp, &path)?;
        Ok(path)
    }

    /// Reads the manifest at `path`.
    pub fn load(path: &Path) -> Result<ShardManifest, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|source| ManifestError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ManifestError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("");
        if format != FORMAT {
            return Err(ManifestError::Format {
                path: path.to_path_buf(),
                found: format.to_string(),
            });
        }
        serde_json::from_value(v).map_err(|e| ManifestError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// The folder of trial `index` in a batch's output folder, `trial_NNN`.
pub fn trial_dir_name(index: u64) -> String {
    format!("trial_{index:03}")
}

/// The SHA-256 of the data file at `path` (found as [`data::read`] finds it), in hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let (bytes, _) = data::read(path)?;
    Ok(Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

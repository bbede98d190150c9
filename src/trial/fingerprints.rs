//! A trial's fingerprint on disk: the `fingerprint` of its `report.json` and, with
//! `--fingerprint-every N`, `fingerprint.jsonl` beside it (one [`TickHashes`] a line), written
//! and read back for `wmra diff-runs`.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::report::TrialReport;
use crate::record::{Fingerprint, RunPrint, TickHashes};

/// The tick rows' file name, beside `report.json`.
pub const TICKS_FILE: &str = "fingerprint.jsonl";

/// A trial output that cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum FingerprintFileError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// `report.json` is not a trial report.
    #[error("{path}: not a trial report: {problem}")]
    Report {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The report has no `fingerprint` (it was written before fingerprints existed).
    #[error("{path}: the report has no field `fingerprint` (rerun the trial with this build)")]
    NoFingerprint {
        /// The file.
        path: PathBuf,
    },
    /// A line of `fingerprint.jsonl` is not a tick row.
    #[error("{path}, line {line}: {problem}")]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        problem: String,
    },
}

/// Writes `rows` to `dir/fingerprint.jsonl`.
pub fn write_ticks(dir: &Path, rows: &[TickHashes]) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(dir.join(TICKS_FILE))?);
    for r in rows {
        serde_json::to_writer(&mut w, r).map_err(std::io::Error::other)?;
        writeln!(w)?;
    }
    w.flush()
}

/// One trial output's fingerprint and tick rows.
#[derive(Debug, Clone)]
pub struct TrialPrint {
    /// The `report.json` it came from.
    pub report: PathBuf,
    /// Its fingerprint.
    pub fingerprint: Fingerprint,
    /// The rows of `fingerprint.jsonl` beside it, empty when there is none.
    pub rows: Vec<TickHashes>,
}

impl TrialPrint {
    /// The fingerprint and rows, to compare.
    pub fn run(&self) -> RunPrint<'_> {
        RunPrint {
            fingerprint: &self.fingerprint,
            rows: &self.rows,
        }
    }
}

/// Reads the fingerprint of the trial output at `path`: a trial's output folder, or its
/// `report.json`; `fingerprint.jsonl` is read from beside the report when it is there.
pub fn load(path: &Path) -> Result<TrialPrint, FingerprintFileError> {
    let report = if path.is_dir() {
        path.join("report.json")
    } else {
        path.to_path_buf()
    };
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| FingerprintFileError::Io { path, source }
    };
    let text = std::fs::read_to_string(&report).map_err(io(&report))?;
    let r: TrialReport = serde_json::from_str(&text).map_err(|e| FingerprintFileError::Report {
        path: report.clone(),
        problem: e.to_string(),
    })?;
    let fingerprint = r
        .fingerprint
        .ok_or_else(|| FingerprintFileError::NoFingerprint {
            path: report.clone(),
        })?;
    let ticks = report.with_file_name(TICKS_FILE);
    let rows = if ticks.is_file() {
        let text = std::fs::read_to_string(&ticks).map_err(io(&ticks))?;
        text.lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l).map_err(|e| FingerprintFileError::Row {
                    path: ticks.clone(),
                    line: i + 1,
                    problem: e.to_string(),
                })
            })
            .collect::<Result<Vec<TickHashes>, _>>()?
    } else {
        Vec::new()
    };
    Ok(TrialPrint {
        report,
        fingerprint,
        rows,
    })
}

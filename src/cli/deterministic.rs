//! `--deterministic`: the process starts again with the deterministic mode's environment
//! (which Mesa and glibc read only as a process starts), then pins OpenCV
//! (`trial::deterministic`, docs/determinism.md).

use std::os::unix::process::CommandExt;

use super::CliError;
use crate::trial::deterministic::{missing_env, pin_libraries};

/// Set on the process started again, so that an environment that still lacks the pins (a
/// wrapper that drops variables) is an error rather than a loop.
const RESTARTED: &str = "WMRA_DETERMINISTIC_RESTARTED";

/// Enters the deterministic mode: returns in it, or replaces the process with one started
/// with the same arguments in the mode's environment. Call before any thread or renderer
/// starts.
pub fn enter() -> Result<(), CliError> {
    let usage = |problem: String| CliError::Usage {
        flag: "--deterministic".into(),
        problem,
    };
    let missing = missing_env(|name| std::env::var(name).ok());
    if !missing.is_empty() {
        let names: Vec<&str> = missing.iter().map(|(n, _)| *n).collect();
        if std::env::var_os(RESTARTED).is_some() {
            return Err(usage(format!(
                "started again, the environment still lacks {}",
                names.join(", ")
            )));
        }
        let exe = std::env::current_exe()
            .map_err(|e| usage(format!("cannot find this program to start it again: {e}")))?;
        let mut args = std::env::args_os();
        let mut command = std::process::Command::new(&exe);
        if let Some(arg0) = args.next() {
            command.arg0(arg0);
        }
        // `exec` returns only when it failed.
        let e = command
            .args(args)
            .envs(missing.iter().map(|(n, v)| (n, v)))
            .env(RESTARTED, "1")
            .exec();
        return Err(usage(format!(
            "starting {} again with {} set: {e}",
            exe.display(),
            names.join(", ")
        )));
    }
    pin_libraries().map_err(|e| usage(e.to_string()))
}

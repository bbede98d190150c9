//! Parsing comma-separated numeric flags.

use super::CliError;

/// Parses exactly `N` comma-separated numbers for `flag` (e.g. `--joints-deg 90,90,0,...`).
/// Accepts `inf` where infinities make sense; rejects NaN.
pub fn parse_list<const N: usize>(flag: &str, text: &str) -> Result<[f64; N], CliError> {
    let usage = |problem: String| CliError::Usage {
        flag: flag.to_string(),
        problem,
    };
    let values = text
        .split(',')
        .map(|s| {
            let s = s.trim();
            match s.parse::<f64>() {
                Ok(v) if !v.is_nan() => Ok(v),
                _ => Err(usage(format!("`{s}` is not a number"))),
            }
        })
        .collect::<Result<Vec<f64>, _>>()?;
    let n = values.len();
    values.try_into().map_err(|_| {
        usage(format!(
            "expected {N} comma-separated values, got {n} in `{text}`"
        ))
    })
}

//! The deterministic mode (`--deterministic`, docs/determinism.md): the libraries that choose
//! their arithmetic by the host CPU at run time are held to one choice that every x86-64 CPU
//! with SSE4.1 runs, so that a seed gives the same trial on any of them.
//!
//! - Mesa's lavapipe compiles the camera's shaders for SSE4.1 at 128 bits, without FMA
//!   (`GALLIUM_OVERRIDE_CPU_CAPS`, `LP_NATIVE_VECTOR_WIDTH`), instead of for the host's widest
//!   vectors and its fused multiply-adds.
//! - glibc's libm runs the versions of `sin`, `cos`, `atan2`, `exp`, `pow`, ... without FMA
//!   (`GLIBC_TUNABLES=glibc.cpu.hwcaps=-FMA,-FMA4`): the FMA versions, which glibc picks where
//!   the CPU has FMA, give other last bits.
//! - OpenCV runs its baseline code instead of its SSE4, AVX2 or AVX-512 paths
//!   ([`use_baseline_code`]).
//!
//! The first two are read by the libraries when the process starts: a process enters the mode
//! by starting again with [`missing_env`] set (the command line does), then calling
//! [`pin_libraries`].

use crate::vision::dispatch::{use_baseline_code, uses_cpu_specific_code};
use crate::vision::VisionError;

/// The glibc tunable that turns off libm's FMA versions.
const GLIBC_PIN: &str = "glibc.cpu.hwcaps=-FMA,-FMA4";

/// The environment of the mode: each variable and the value it must hold.
pub const PINNED_ENV: [(&str, &str); 3] = [
    ("GALLIUM_OVERRIDE_CPU_CAPS", "sse4.1"),
    ("LP_NATIVE_VECTOR_WIDTH", "128"),
    ("GLIBC_TUNABLES", GLIBC_PIN),
];

/// Whether `value` of the variable `name` (`None`: unset) holds the mode's pin. Other glibc
/// tunables may stand beside it.
fn holds(name: &str, pin: &str, value: Option<&str>) -> bool {
    match (name, value) {
        ("GLIBC_TUNABLES", Some(v)) => v.split(':').any(|t| t == pin),
        (_, v) => v == Some(pin),
    }
}

/// The variables (with their values) this process's environment lacks for the mode, as
/// `get` reads it: empty when it started in the mode. A `GLIBC_TUNABLES` that holds other
/// tunables keeps them, the pin after them (the last setting of a tunable wins).
pub fn missing_env(get: impl Fn(&str) -> Option<String>) -> Vec<(&'static str, String)> {
    PINNED_ENV
        .iter()
        .filter_map(|&(name, pin)| {
            let now = get(name);
            if holds(name, pin, now.as_deref()) {
                return None;
            }
            let value = match (name, now) {
                ("GLIBC_TUNABLES", Some(other)) if !other.is_empty() => format!("{other}:{pin}"),
                _ => pin.to_string(),
            };
            Some((name, value))
        })
        .collect()
}

/// What can be pinned only once the process runs: OpenCV's baseline code.
pub fn pin_libraries() -> Result<(), VisionError> {
    use_baseline_code()
}

/// Whether this process runs in the mode: started with the mode's environment, and OpenCV on
/// its baseline code.
pub fn is_active() -> bool {
    missing_env(|name| std::env::var(name).ok()).is_empty()
        && uses_cpu_specific_code().is_ok_and(|optimized| !optimized)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_missing_variables_are_named_and_other_tunables_kept() {
        let none = missing_env(|_| None);
        assert_eq!(none.len(), 3);
        assert!(none.contains(&("GLIBC_TUNABLES", GLIBC_PIN.to_string())));
        let env = |name: &str| match name {
            "GALLIUM_OVERRIDE_CPU_CAPS" => Some("sse4.1".to_string()),
            "LP_NATIVE_VECTOR_WIDTH" => Some("256".to_string()),
            "GLIBC_TUNABLES" => Some("glibc.malloc.arena_max=2".to_string()),
            _ => None,
        };
        assert_eq!(
            missing_env(env),
            [
                ("LP_NATIVE_VECTOR_WIDTH", "128".to_string()),
                (
                    "GLIBC_TUNABLES",
                    format!("glibc.malloc.arena_max=2:{GLIBC_PIN}")
                )
            ]
        );
        let pinned = |name: &str| match name {
            "GLIBC_TUNABLES" => Some(format!("glibc.malloc.arena_max=2:{GLIBC_PIN}")),
            other => PINNED_ENV
                .iter()
                .find(|(n, _)| *n == other)
                .map(|(_, v)| v.to_string()),
        };
        assert!(missing_env(pinned).is_empty());
    }
}

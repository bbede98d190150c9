//! The emulated Galil DMC-21x3's state and how its ASCII commands act on it.
//!
//! Supported: `JG`, `BG`, `ST`, `AB`, `SH`, `MO` (each with an optional axis list where the
//! Galil takes one), `TP`, `TC`/`TC1`, `MG _BN` and ^R^V. Anything else, arguments the
//! emulator cannot parse included, is rejected with code 1. Positions are not integrated here:
//! the simulator writes [`GalilState::position_counts`] each step.

use crate::backend::hw::galil::{AXES, AXIS_NAMES, FIRMWARE_COMMAND, MOTOR_OFF_CODE};

/// Galil error code: unrecognized command.
pub const UNRECOGNIZED_CODE: i32 = 1;
/// Galil error code (per the project's device reference): `BG` on an axis already in motion.
pub const RUNNING_CODE: i32 = 22;

/// What the emulated controller holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GalilState {
    /// Position of axes A-H (counts), written by the simulator.
    pub position_counts: [i64; 8],
    /// Jog speed last set by `JG` for axes A-H (counts/s).
    pub jog_counts_s: [i64; 8],
    /// Whether each axis is jogging (`BG` after `JG`).
    pub jogging: [bool; 8],
    /// Whether each axis's motor is servoed (`SH`) rather than off (`MO`).
    pub servo_on: [bool; 8],
    /// The last error's code and text, as `TC1` reports them (`(0, "")` before any).
    pub last_error: (i32, String),
    /// The firmware revision string ^R^V returns.
    pub firmware: String,
    /// The serial number `MG _BN` returns.
    pub serial: String,
    /// Fault injection: the next command is rejected with this code and text.
    pub injected_rejection: Option<(i32, String)>,
}

impl Default for GalilState {
    /// A DMC-2183 at rest with every motor off.
    fn default() -> Self {
        GalilState {
            position_counts: [0; AXES],
            jog_counts_s: [0; AXES],
            jogging: [false; AXES],
            servo_on: [false; AXES],
            last_error: (0, String::new()),
            firmware: "DMC2183 Rev 1.0o".to_owned(),
            serial: "12345".to_owned(),
            injected_rejection: None,
        }
    }
}

impl GalilState {
    /// Runs a command line (without its `\r`; `;` separates commands) and returns the bytes the
    /// controller answers: per command its data then `\r\n:`, or `:` alone, or `?`. A rejected
    /// command ends the line; the rest is not run.
    pub fn execute_line(&mut self, line: &str) -> String {
        let mut reply = String::new();
        for command in line.split(';') {
            match self.execute(command) {
                Ok(data) if data.is_empty() => reply.push(':'),
                Ok(data) => {
                    reply.push_str(&data);
                    reply.push_str("\r\n:");
                }
                Err((code, message)) => {
                    self.last_error = (code, message.to_owned());
                    reply.push('?');
                    break;
                }
            }
        }
        reply
    }

    /// Runs one command; its data (maybe empty) or the rejection's code and text.
    fn execute(&mut self, command: &str) -> Result<String, (i32, String)> {
        if let Some(rejection) = self.injected_rejection.take() {
            return Err(rejection);
        }
        let unrecognized = || (UNRECOGNIZED_CODE, "Unrecognized command".to_owned());
        let command = command.trim_matches(|c| c == ' ' || c == '\n');
        if command == FIRMWARE_COMMAND {
            return Ok(self.firmware.clone());
        }
        if command.is_empty() {
            return Ok(String::new());
        }
        let (name, args) = command.split_at_checked(2).ok_or_else(unrecognized)?;
        let args = args.trim();
        let axes = || parse_axes(args).ok_or_else(unrecognized);
        match name {
            "JG" => {
                let speeds = parse_speeds(args).ok_or_else(unrecognized)?;
                for (stored, speed) in self.jog_counts_s.iter_mut().zip(speeds) {
                    if let Some(speed) = speed {
                        *stored = speed;
                    }
                }
            }
            "BG" => {
                let axes = axes()?;
                let chosen = |flags: [bool; AXES]| axes.iter().zip(flags).any(|(&a, f)| a && f);
                if chosen(self.servo_on.map(|on| !on)) {
                    return Err((MOTOR_OFF_CODE, "Begin not valid with motor off".to_owned()));
                }
                if chosen(self.jogging) {
                    return Err((RUNNING_CODE, "Begin not valid while running".to_owned()));
                }
                for (jogging, a) in self.jogging.iter_mut().zip(axes) {
                    *jogging |= a;
                }
            }
            "ST" => self.halt(axes()?),
            "AB" if matches!(args, "" | "0" | "1") => self.halt([true; AXES]),
            "SH" => {
                for (on, a) in self.servo_on.iter_mut().zip(axes()?) {
                    *on |= a;
                }
            }
            "MO" => {
                let axes = axes()?;
                self.halt(axes);
                for (on, a) in self.servo_on.iter_mut().zip(axes) {
                    *on &= !a;
                }
            }
            "TP" if args.is_empty() => {
                let fields: Vec<String> = self
                    .position_counts
                    .iter()
                    .map(|p| format!(" {p}"))
                    .collect();
                return Ok(fields.join(","));
            }
            "TC" => {
                let (code, text) = &self.last_error;
                return match args {
                    "1" => Ok(format!("{code} {text}")),
                    "" | "0" => Ok(code.to_string()),
                    _ => Err(unrecognized()),
                };
            }
            "MG" if args == "_BN" => {
                return Ok(match self.serial.parse::<u64>() {
                    Ok(n) => format!(" {n}.0000"),
                    Err(_) => self.serial.clone(),
                });
            }
            _ => return Err(unrecognized()),
        }
        Ok(String::new())
    }

    /// Ends jogging on `axes` and zeroes their jog speeds.
    fn halt(&mut self, axes: [bool; AXES]) {
        for (i, a) in axes.into_iter().enumerate() {
            if a {
                self.jogging[i] = false;
                self.jog_counts_s[i] = 0;
            }
        }
    }
}

/// The axes an argument names (`"ACH"`); none means all of them.
fn parse_axes(args: &str) -> Option<[bool; AXES]> {
    if args.is_empty() {
        return Some([true; AXES]);
    }
    let mut axes = [false; AXES];
    for c in args.chars().filter(|c| *c != ' ') {
        axes[AXIS_NAMES.iter().position(|&a| a == c)?] = true;
    }
    Some(axes)
}

/// The up to 8 comma-separated speeds of a `JG` (counts/s, rounded); an empty field leaves
/// that axis.
fn parse_speeds(args: &str) -> Option<[Option<i64>; AXES]> {
    let mut speeds = [None; AXES];
    let fields: Vec<&str> = args.split(',').collect();
    if fields.len() > AXES {
        return None;
    }
    for (speed, field) in speeds.iter_mut().zip(fields) {
        let field = field.trim();
        if !field.is_empty() {
            let value: f64 = field.parse().ok()?;
            if !value.is_finite() || value.abs() > 1e12 {
                return None;
            }
            *speed = Some(value.round() as i64);
        }
    }
    Some(speeds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jg_stores_speeds_and_bg_starts_them() {
        let mut g = GalilState::default();
        assert_eq!(g.execute_line("SH"), ":");
        assert_eq!(g.execute_line("JG 100,-20,,5"), ":");
        assert_eq!(g.jog_counts_s, [100, -20, 0, 5, 0, 0, 0, 0]);
        assert_eq!(g.jogging, [false; AXES]);
        assert_eq!(g.execute_line("JG ,,7"), ":");
        assert_eq!(g.jog_counts_s, [100, -20, 7, 5, 0, 0, 0, 0]);
        assert_eq!(g.execute_line("BG AB"), ":");
        assert_eq!(
            g.jogging,
            [true, true, false, false, false, false, false, false]
        );
    }

    #[test]
    fn bg_rejects_running_axes_and_motors_off() {
        let mut g = GalilState::default();
        assert_eq!(g.execute_line("BG"), "?");
        assert_eq!(
            g.execute_line("TC1"),
            "20 Begin not valid with motor off\r\n:"
        );
        assert_eq!(g.execute_line("SH;BG A"), "::");
        assert_eq!(g.execute_line("BG A"), "?");
        assert_eq!(
            g.execute_line("TC1"),
            "22 Begin not valid while running\r\n:"
        );
    }

    #[test]
    fn a_rejection_ends_the_line() {
        let mut g = GalilState::default();
        assert_eq!(g.execute_line("XX;SH"), "?");
        assert_eq!(g.servo_on, [false; AXES]);
        assert_eq!(g.execute_line("TC1"), "1 Unrecognized command\r\n:");
    }

    #[test]
    fn st_ab_and_mo_halt() {
        let mut g = GalilState::default();
        g.execute_line("SH;JG 1,2,3,4,5,6,7,8;BG");
        assert_eq!(g.execute_line("ST A"), ":");
        assert!(!g.jogging[0] && g.jogging[1]);
        assert_eq!(g.jog_counts_s[0], 0);
        assert_eq!(g.execute_line("MO"), ":");
        assert_eq!(g.jogging, [false; AXES]);
        assert_eq!(g.servo_on, [false; AXES]);
        assert_eq!(g.jog_counts_s, [0; AXES]);
    }

    #[test]
    fn data_commands_end_with_crlf_colon() {
        let mut g = GalilState {
            position_counts: [100, -20, 0, 0, 0, 0, 0, 0],
            ..GalilState::default()
        };
        assert_eq!(g.execute_line("TP"), " 100, -20, 0, 0, 0, 0, 0, 0\r\n:");
        assert_eq!(g.execute_line("MG _BN"), " 12345.0000\r\n:");
        assert_eq!(g.execute_line("\u{12}\u{16}"), "DMC2183 Rev 1.0o\r\n:");
        assert_eq!(g.execute_line("TC"), "0\r\n:");
    }

    #[test]
    fn bad_arguments_are_unrecognized() {
        let mut g = GalilState::default();
        for bad in [
            "JG x",
            "JG 1,2,3,4,5,6,7,8,9",
            "BG Z",
            "TP A",
            "MG _XX",
            "jg 1",
            "A",
        ] {
            assert_eq!(g.execute_line(bad), "?", "{bad}");
            assert_eq!(g.last_error.0, UNRECOGNIZED_CODE);
        }
    }

    #[test]
    fn an_injected_rejection_hits_the_next_command_only() {
        let mut g = GalilState {
            injected_rejection: Some((7, "Command not valid while running".to_owned())),
            ..GalilState::default()
        };
        assert_eq!(g.execute_line("SH"), "?");
        assert_eq!(
            g.execute_line("TC1"),
            "7 Command not valid while running\r\n:"
        );
        assert_eq!(g.execute_line("SH"), ":");
    }
}

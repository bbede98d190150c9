//! The emulated Galil DMC-21x3's state and how its ASCII commands act on it.
//!
//! Supported: `JG`, `BG`, `ST`, `AB`, `SH`, `MO` (each with an optional axis list where the
//! Galil takes one), `AC`, `DC`, `TP`, `SC`, `TC`/`TC1`, `MG _BN` and ^R^V; and for programs
//! ([`super::dmc`]): the download (`DL`, answered by [`GalilState::download`]), `XQ`, `HX`,
//! variable assignment (`NAME=expression`) and query (`NAME=?`, `MG NAME`), `MG _XQn` (the
//! line thread n runs, -1 when none) and `MG _BGx` (1 while axis x is in motion, decelerating
//! after `ST` included, else 0). Anything else, arguments the emulator cannot parse
//! included, is rejected with code 1.
//!
//! Motion is profiled as on the controller: a jog ramps to its `JG` speed at `AC` (speeding up)
//! or `DC` (slowing down), and `ST` decelerates at `DC` with the axis still in motion (stop
//! code 4) until it is at rest, so a `BG` meanwhile is rejected with code 21; `AB` stops at once
//! (stop code 7) and, without operand or as `AB 0`, also ends every program thread, as Galil's
//! `AB` text says; `AB 1` stops motion only. `MO` on an axis still in motion is refused (code 7),
//! so a host must wait for the axes to be at rest after `ST` (a program: `AM`). A bare `ST` from the host also ends every program
//! thread (the manual's wording as recalled, not verified; `ST` with axes, or from a program,
//! does not). Time advances with [`GalilState::advance`]. Positions are not integrated here:
//! the simulator writes [`GalilState::position_counts`] each step.
//!
//! Codes and texts from Galil's command reference (`TC`, `SC`); `AC`/`DC` default 256000
//! counts/s^2 and range up to 67107840 on the DMC-21x3 (EPICS motorGalil's limit for the
//! DMC-2xxx models; 1073740800 is the DMC-40x0's).

use std::time::Instant;

use super::dmc::{run_thread, Dmc, DmcError, Flow, THREADS};
use crate::backend::hw::galil::{AXES, AXIS_NAMES, FIRMWARE_COMMAND, MOTOR_OFF_CODE};

/// Galil error code 1: unrecognized command.
pub const UNRECOGNIZED_CODE: i32 = 1;
/// Galil error code 6: number out of range.
pub const OUT_OF_RANGE_CODE: i32 = 6;
/// Galil error code 21: `BG` on an axis still in motion ("Begin not valid while running"; 22
/// is "Begin not possible due to Limit Switch").
pub const RUNNING_CODE: i32 = 21;
/// Galil error code 7, "Command not valid while running": here `MO` on an axis still in motion
/// (the code is not verified against Galil's `TC` table; the DMC-2x00 manual names "command
/// given at improper time (such as during motion)" among the common rejections).
pub const NOT_WHILE_RUNNING_CODE: i32 = 7;
/// Stop code 0: the axis is running (independent mode).
pub const SC_RUNNING: i32 = 0;
/// Stop code 4: decelerating or stopped by the stop command `ST`.
pub const SC_STOP_COMMAND: i32 = 4;
/// Stop code 7: stopped by the abort command `AB`.
pub const SC_ABORT: i32 = 7;
/// Galil's default `AC`/`DC` (counts/s^2).
pub const DEFAULT_RAMP_COUNTS_S2: f64 = 256_000.0;
/// The largest `AC`/`DC` the DMC-21x3 takes (counts/s^2): 65,535 x 1024, EPICS motorGalil's
/// limit for the DMC-2xxx models.
pub const MAX_RAMP_COUNTS_S2: f64 = 67_107_840.0;

/// Who sent a command: the host over TCP, or a program thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Host,
    Program,
}

/// What the emulated controller holds.
#[derive(Debug, Clone, PartialEq)]
pub struct GalilState {
    /// Position of axes A-H (counts), written by the simulator.
    pub position_counts: [i64; 8],
    /// Jog speed last set by `JG` for axes A-H (counts/s): the speed a jog ramps to.
    pub jog_counts_s: [i64; 8],
    /// The profiled speed of each axis now (counts/s): what the motor is driven at.
    pub speed_counts_s: [f64; 8],
    /// Whether each axis is in motion: jogging after `BG`, or decelerating after `ST`.
    pub jogging: [bool; 8],
    /// Whether each axis is decelerating to rest after `ST`.
    pub stopping: [bool; 8],
    /// Each axis's stop code, as `SC` reports it (0 running, 4 `ST`, 7 `AB`).
    pub stop_code: [i32; 8],
    /// `AC` per axis (counts/s^2).
    pub accel_counts_s2: [f64; 8],
    /// `DC` per axis (counts/s^2).
    pub decel_counts_s2: [f64; 8],
    /// When [`GalilState::advance_to`] last advanced the profile.
    pub clock: Option<Instant>,
    /// Time the profile and the program threads have been advanced by (s).
    pub uptime_s: f64,
    /// The downloaded program, its variables and threads.
    pub dmc: Dmc,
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
            speed_counts_s: [0.0; AXES],
            jogging: [false; AXES],
            stopping: [false; AXES],
            // Assumed at power-up: "stopped at commanded position" (the manual does not say).
            stop_code: [1; AXES],
            accel_counts_s2: [DEFAULT_RAMP_COUNTS_S2; AXES],
            decel_counts_s2: [DEFAULT_RAMP_COUNTS_S2; AXES],
            clock: None,
            uptime_s: 0.0,
            dmc: Dmc::default(),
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
            let result = self.execute(command, Origin::Host).map(|(data, flow)| {
                if flow == Flow::AbortPrograms {
                    self.dmc.threads = [None; THREADS];
                }
                data
            });
            match result {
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

    /// Runs one command: its data (maybe empty) and what it does to the program threads, or
    /// the rejection's code and text.
    fn execute(&mut self, command: &str, origin: Origin) -> Result<(String, Flow), DmcError> {
        let data = self.execute_command(command)?;
        let command = command.trim_matches(|c| c == ' ' || c == '\n');
        let flow = match command.split_at_checked(2) {
            // Galil's `AB` text: "If there is a program operating, AB also aborts the program
            // unless a 1 argument is specified" (n=0 motion and program, n=1 motion only).
            Some(("AB", args)) if matches!(args.trim(), "" | "0") => Flow::AbortPrograms,
            // NOT verified against a Galil document: the DMC command reference's `ST` text as
            // recalled ("If ST is sent from the host without an axis specification, program
            // execution will stop in addition to motion"); the two open-source drivers that run
            // on real controllers (EPICS motorGalil, TMT galil-prototype) never send a bare
            // `ST`. Modelled so that a host sending one loses its failsafe here too.
            Some(("ST", args)) if args.trim().is_empty() && origin == Origin::Host => {
                Flow::AbortPrograms
            }
            _ => Flow::Continue,
        };
        Ok((data, flow))
    }

    /// Runs one command on the motion side; its data (maybe empty) or the rejection's code and
    /// text.
    fn execute_command(&mut self, command: &str) -> Result<String, DmcError> {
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
        if let Some(assigned) = self.dmc.assign(command) {
            return assigned.map(|()| String::new());
        }
        if let Some(name) = command.strip_suffix("=?") {
            return self.dmc.evaluate(name).map(format_number);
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
                for i in (0..AXES).filter(|&i| axes[i]) {
                    self.jogging[i] = true;
                    self.stop_code[i] = SC_RUNNING;
                }
            }
            "ST" => {
                let axes = axes()?;
                for i in (0..AXES).filter(|&i| axes[i]) {
                    if self.jogging[i] {
                        self.stopping[i] = true;
                    }
                    self.stop_code[i] = SC_STOP_COMMAND;
                }
            }
            "AB" if matches!(args, "" | "0" | "1") => {
                self.halt([true; AXES]);
                self.stop_code = [SC_ABORT; AXES];
            }
            "AC" | "DC" => {
                let values = parse_speeds(args).ok_or_else(unrecognized)?;
                let out_of_range = values
                    .iter()
                    .flatten()
                    .any(|&v| v <= 0 || v as f64 > MAX_RAMP_COUNTS_S2);
                if out_of_range {
                    return Err((OUT_OF_RANGE_CODE, "Number out of range".to_owned()));
                }
                let ramps = if name == "AC" {
                    &mut self.accel_counts_s2
                } else {
                    &mut self.decel_counts_s2
                };
                for (ramp, v) in ramps.iter_mut().zip(values) {
                    if let Some(v) = v {
                        *ramp = v as f64;
                    }
                }
            }
            "SC" => {
                let axes = axes()?;
                let codes: Vec<String> = (0..AXES)
                    .filter(|&i| axes[i])
                    .map(|i| format!(" {}", self.stop_code[i]))
                    .collect();
                return Ok(codes.join(","));
            }
            "SH" => {
                for (on, a) in self.servo_on.iter_mut().zip(axes()?) {
                    *on |= a;
                }
            }
            "MO" => {
                let axes = axes()?;
                if axes
                    .iter()
                    .zip(self.jogging)
                    .any(|(&a, moving)| a && moving)
                {
                    return Err((
                        NOT_WHILE_RUNNING_CODE,
                        "Command not valid while running".to_owned(),
                    ));
                }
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
            "MG" => {
                if let Some(axis) = args.strip_prefix("_BG") {
                    let mut chars = axis.chars();
                    let i = match (chars.next(), chars.next()) {
                        (Some(c), None) => AXIS_NAMES.iter().position(|&a| a == c),
                        _ => None,
                    }
                    .ok_or_else(unrecognized)?;
                    return Ok(format_number(if self.jogging[i] { 1.0 } else { 0.0 }));
                }
                if let Some(t) = args.strip_prefix("_XQ") {
                    let t: usize = t.parse().map_err(|_| unrecognized())?;
                    let line = match self.dmc.threads.get(t).ok_or_else(unrecognized)? {
                        Some(thread) => thread.line as f64,
                        None => -1.0,
                    };
                    return Ok(format_number(line));
                }
                return self.dmc.evaluate(args).map(format_number);
            }
            "XQ" => {
                let (label, thread) = match args.split_once(',') {
                    Some((l, t)) => (l.trim(), t.trim().parse().map_err(|_| unrecognized())?),
                    None => (args, 0),
                };
                let label = match label {
                    "" => None,
                    l => Some(l.strip_prefix('#').ok_or_else(unrecognized)?),
                };
                self.dmc.execute(label, thread)?;
            }
            "HX" => match args {
                "" => self.dmc.threads = [None; THREADS],
                t => {
                    let t: usize = t.parse().map_err(|_| unrecognized())?;
                    *self.dmc.threads.get_mut(t).ok_or_else(unrecognized)? = None;
                }
            },
            _ => return Err(unrecognized()),
        }
        Ok(String::new())
    }

    /// Ends a `DL` download with the program `text` (the bytes between `DL\r` and the `\\`):
    /// the reply, two acks `::` (one for the `\\`, a deferred one for the `DL`, as the
    /// controller sends them) once the program was stored (no thread may run), after a `?`
    /// for each line over 80 characters, or a single `?` for a program refused otherwise.
    pub fn download(&mut self, text: &str) -> String {
        match self.dmc.download(text) {
            Ok(()) => "::".to_owned(),
            Err(e) => {
                self.last_error = e;
                let long_lines = text
                    .split(['\r', '\n'])
                    .filter(|l| l.trim().len() > super::dmc::MAX_LINE_CHARS)
                    .count();
                "?".repeat(long_lines.max(1)) + "::"
            }
        }
    }

    /// Whether any axis is in profiled motion (jogging, or decelerating after `ST`).
    fn in_motion(&self) -> bool {
        self.jogging.iter().any(|&j| j)
    }

    /// Runs every program thread that is due at the current uptime. A thread's controller
    /// commands run on the motion side; `XQ` and `HX` from inside a program are refused.
    fn run_threads(&mut self) {
        if self.dmc.threads.iter().all(Option::is_none) {
            return;
        }
        let mut dmc = std::mem::take(&mut self.dmc);
        for t in 0..THREADS {
            let moving = self.in_motion();
            let now = self.uptime_s;
            let mut command = |c: &str| -> Result<Flow, DmcError> {
                if c.starts_with("XQ") || c.starts_with("HX") {
                    return Err((
                        UNRECOGNIZED_CODE,
                        format!("Not supported in a program: {c}"),
                    ));
                }
                self.execute(c, Origin::Program).map(|(_, flow)| flow)
            };
            let error = run_thread(&mut dmc, t, now, &mut || moving, &mut command);
            if let Some(e) = error {
                tracing::debug!(thread = t, code = e.0, message = %e.1, "Galil program halted");
                self.last_error = e;
            }
        }
        self.dmc = dmc;
    }

    /// Stops `axes` at once (`AB`, `MO`): no deceleration.
    fn halt(&mut self, axes: [bool; AXES]) {
        for i in (0..AXES).filter(|&i| axes[i]) {
            self.jogging[i] = false;
            self.stopping[i] = false;
            self.speed_counts_s[i] = 0.0;
        }
    }

    /// Advances the motion profile and the program threads to `now` (the first call only
    /// starts the clock).
    pub fn advance_to(&mut self, now: Instant) {
        if let Some(then) = self.clock {
            self.advance(now.saturating_duration_since(then).as_secs_f64());
        }
        self.clock = Some(now);
    }

    /// The earliest time (s of uptime) a waiting thread resumes at, if any waits for a time.
    fn next_wake_s(&self) -> Option<f64> {
        self.dmc
            .threads
            .iter()
            .flatten()
            .filter_map(|t| match t.wait {
                super::dmc::Wait::Until(at) => Some(at),
                _ => None,
            })
            .reduce(f64::min)
    }

    /// Advances the motion profile and the program threads by `dt_s` (s): each axis in motion
    /// ramps towards its `JG` speed (or to rest after `ST`) at `AC` when speeding up and `DC`
    /// when slowing down; an axis that comes to rest after `ST` is no longer in motion. Threads
    /// run at each time they are due within the step (a `WT` ends on time), in steps of at
    /// most 1 ms while any runs.
    pub fn advance(&mut self, dt_s: f64) {
        let end = self.uptime_s + dt_s.max(0.0);
        if self.dmc.threads.iter().all(Option::is_none) {
            self.advance_profile(dt_s.max(0.0));
            self.uptime_s = end;
            return;
        }
        self.run_threads();
        while self.uptime_s < end {
            let next = self
                .next_wake_s()
                .filter(|&w| w > self.uptime_s)
                .unwrap_or(f64::INFINITY)
                .min(self.uptime_s + 0.001)
                .min(end);
            self.advance_profile(next - self.uptime_s);
            self.uptime_s = next;
            self.run_threads();
        }
    }

    /// Advances the motion profile alone by `dt_s` (s).
    fn advance_profile(&mut self, dt_s: f64) {
        for i in 0..AXES {
            if !self.jogging[i] {
                self.speed_counts_s[i] = 0.0;
                continue;
            }
            let target = if self.stopping[i] {
                0.0
            } else {
                self.jog_counts_s[i] as f64
            };
            let v = self.speed_counts_s[i];
            let speeding_up = target.abs() > v.abs() && target * v >= 0.0;
            let ramp = if speeding_up {
                self.accel_counts_s2[i]
            } else {
                self.decel_counts_s2[i]
            };
            let step = ramp * dt_s.max(0.0);
            self.speed_counts_s[i] = if (target - v).abs() <= step {
                target
            } else {
                v + step * (target - v).signum()
            };
            if self.stopping[i] && self.speed_counts_s[i] == 0.0 {
                self.jogging[i] = false;
                self.stopping[i] = false;
            }
        }
    }
}

/// A number as `MG` prints it (` 12.0000`).
fn format_number(x: f64) -> String {
    format!(" {x:.4}")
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
            "21 Begin not valid while running\r\n:"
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
    fn st_decelerates_at_dc_with_stop_code_4_and_bg_meanwhile_is_code_21() {
        let mut g = GalilState::default();
        assert_eq!(g.execute_line("SH;DC 1000;JG 100;BG A"), "::::");
        g.advance(1.0);
        assert_eq!(g.speed_counts_s[0], 100.0, "ramped up at AC 256000");
        assert_eq!(g.execute_line("SC A"), " 0\r\n:");
        assert_eq!(g.execute_line("ST A"), ":");
        g.advance(0.05);
        assert_eq!(
            g.speed_counts_s[0], 50.0,
            "half way down at 1000 counts/s^2"
        );
        assert!(g.jogging[0], "still in motion while decelerating");
        assert_eq!(g.execute_line("SC A"), " 4\r\n:");
        assert_eq!(g.execute_line("BG A"), "?");
        assert_eq!(
            g.execute_line("TC1"),
            "21 Begin not valid while running\r\n:"
        );
        g.advance(0.05);
        assert_eq!(g.speed_counts_s[0], 0.0);
        assert!(!g.jogging[0]);
        assert_eq!(g.execute_line("SC A"), " 4\r\n:");
        assert_eq!(g.execute_line("BG A"), ":", "at rest, BG begins again");
    }

    #[test]
    fn ab_stops_at_once_and_mo_is_refused_while_an_axis_moves() {
        let mut g = GalilState::default();
        g.execute_line("SH;JG 1000,2000,3,4,5,6,7,8;BG");
        g.advance(1.0);
        assert_eq!(g.execute_line("AB"), ":");
        assert_eq!(g.jogging, [false; AXES]);
        assert_eq!(g.speed_counts_s, [0.0; AXES]);
        assert_eq!(g.execute_line("SC"), " 7, 7, 7, 7, 7, 7, 7, 7\r\n:");
        g.execute_line("BG");
        g.advance(1.0);
        assert_eq!(g.execute_line("MG _BGA"), " 1.0000\r\n:");
        assert_eq!(g.execute_line("MO"), "?");
        assert_eq!(g.last_error.0, NOT_WHILE_RUNNING_CODE);
        assert_eq!(g.servo_on, [true; AXES]);
        // Decelerating after ST is still motion; at rest, MO turns the motors off.
        assert_eq!(g.execute_line("DC 1024;ST ABCDEFGH"), "::");
        g.advance(0.5);
        assert_eq!(g.execute_line("MG _BGA"), " 1.0000\r\n:");
        assert_eq!(g.execute_line("MO"), "?");
        g.advance(2.0);
        assert_eq!(g.execute_line("MG _BGA"), " 0.0000\r\n:");
        assert_eq!(g.execute_line("MO"), ":");
        assert_eq!(g.servo_on, [false; AXES]);
        assert_eq!(g.execute_line("MG _BGZ"), "?");
    }

    #[test]
    fn ab_ends_the_programs_unless_its_operand_is_1() {
        let mut g = GalilState::default();
        assert_eq!(g.download("#LOOP\rWT 10\rJP #LOOP\r"), "::");
        for (abort, threads_left) in [("AB 1", true), ("AB 0", false), ("AB", false)] {
            assert_eq!(g.execute_line("XQ #LOOP,1"), ":");
            g.advance(0.05);
            assert_eq!(g.execute_line(abort), ":");
            assert_eq!(g.stop_code, [SC_ABORT; AXES]);
            assert_eq!(g.dmc.threads[1].is_some(), threads_left, "{abort}");
            assert_eq!(g.execute_line("HX1"), ":");
        }
    }

    #[test]
    fn a_bare_st_from_the_host_ends_the_programs_st_with_axes_does_not() {
        let mut g = GalilState::default();
        assert_eq!(
            g.download("#LOOP\rWT 10\rJP #LOOP\r#STOP\rST\rJP #LOOP\r"),
            "::"
        );
        assert_eq!(g.execute_line("SH;JG 100;BG A;XQ #LOOP,1"), "::::");
        g.advance(0.05);
        assert_eq!(g.execute_line("ST ABCDEFGH"), ":");
        assert!(
            g.dmc.threads[1].is_some(),
            "ST with axes leaves the programs"
        );
        assert_eq!(g.stop_code, [SC_STOP_COMMAND; AXES]);
        // A bare ST inside a program stops motion only.
        assert_eq!(g.execute_line("XQ #STOP,2"), ":");
        g.advance(0.05);
        assert!(g.dmc.threads[1].is_some());
        assert_eq!(g.execute_line("ST"), ":");
        assert_eq!(g.dmc.threads, [None; THREADS], "a bare ST from the host");
    }

    #[test]
    fn a_download_is_answered_with_two_acks_after_a_rejection_per_long_line() {
        let mut g = GalilState::default();
        assert_eq!(g.download("#A\rEN\r"), "::");
        let long = "A=1;".repeat(30);
        assert_eq!(g.download(&format!("#B\r{long}\r{long}\rEN")), "??::");
        assert_eq!(g.download("#A\r#A\r"), "?::");
        assert_eq!(
            g.dmc.label_line("A"),
            Some(0),
            "a refused program leaves the last one"
        );
    }

    /// The failsafe program's `#CMDERR` handler stops the arm when the program itself fails:
    /// here its first line reads a heartbeat variable the host never set.
    #[test]
    fn a_failsafe_program_error_stops_the_arm_through_cmderr() {
        use crate::backend::hw::galil_failsafe::GalilFailsafe;
        use crate::backend::hw::HwConfig;
        let model = crate::model::RobotModel::load_default().unwrap();
        let config = HwConfig::shipped(&model);
        let mut g = GalilState::default();
        assert_eq!(g.download(&GalilFailsafe::generate(&config).program), "::");
        assert_eq!(g.execute_line("SH;JG 5000,-5000;BG AB;XQ #WDOG,1"), "::::");
        g.advance(0.01);
        assert_eq!(
            g.dmc.threads[1], None,
            "the error ended the failsafe's thread"
        );
        assert!(g.last_error.1.contains("HBEAT"), "{:?}", g.last_error);
        g.advance(0.1);
        assert_eq!(g.speed_counts_s, [0.0; AXES]);
        assert_eq!(g.jogging, [false; AXES]);
        assert_eq!(g.servo_on, [false; AXES], "MO after the stop");
        assert_eq!(g.dmc.threads, [None; THREADS], "the handler ended");
    }

    #[test]
    fn ac_and_dc_out_of_range_are_code_6() {
        let mut g = GalilState::default();
        assert_eq!(g.execute_line("AC 0"), "?");
        assert_eq!(g.last_error.0, OUT_OF_RANGE_CODE);
        assert_eq!(g.execute_line("DC ,2000000000"), "?");
        // The DMC-21x3's maximum, not the DMC-40x0's 1073740800.
        assert_eq!(g.execute_line("AC 67107840"), ":");
        assert_eq!(g.execute_line("AC 67108864"), "?");
        assert_eq!(g.last_error.0, OUT_OF_RANGE_CODE);
        assert_eq!(g.execute_line("DC ,2048"), ":");
        assert_eq!(g.decel_counts_s2[1], 2048.0);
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

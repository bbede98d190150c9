//! The arm's failsafe that runs on the Galil itself, as the joystick's runs on the LabJack
//! ([`super::failsafe`]).
//!
//! A host that dies without unwinding (SIGKILL, a kernel panic, a pulled cable) leaves every
//! axis jogging at its last `JG` speed: the Galil has no notion of a silent host. So at connect
//! the host halts every program thread and downloads a DMC program ([`GalilFailsafe::generate`],
//! from hw.toml; it replaces the whole program memory) and runs it in thread 1: it polls the host's heartbeat variable every 10 ms; once the heartbeat has changed
//! (the first control cycle arms it), a heartbeat unchanged for `misses` polls in a row
//! ([`HwConfig::watchdog_s`], 0.1 s at the 0.05 s period) stops every axis with `ST ABCDEFGH` (at the
//! `DC` the host set), waits for the profiled motion to end (`AM`) and turns the motors off
//! (`MO`); the program then ends, so the arm stays off until the host reconnects. A program
//! error (which ends the thread) runs its `#CMDERR` handler in thread 0, which stops the arm
//! the same way. The host
//! writes the heartbeat after every jog ([`beat`]) and checks the thread still runs at every
//! read ([`check_running`]): a tripped failsafe is a fault, never a silent motor-off.
//!
//! Syntax as in Galil's DMC-2x00 command reference and its gclib examples: `DL` opens the
//! program buffer (no reply), the lines follow separated by carriage returns, and `\` closes
//! it (answered `::`, two acks: EPICS motorGalil and TMT's galil-prototype); labels of at most 7 characters, variables of at most 8, `WT` in ms,
//! `JP #LABEL,condition`, `XQ #LABEL,thread`, `HX thread`, `_XQn` the line thread n runs (-1
//! when it runs none). Each poll takes its `WT 10` and the few lines around it: on the
//! controller the trip comes that much later than the emulator's (an ESTIMATE of well under
//! 1 ms a line).

use super::config::HwConfig;
use super::galil::{Galil, GalilError, ALL_AXES};

/// The program thread the failsafe runs in. `DL` replaces the controller's whole program memory,
/// so no lab program survives the download in any thread; thread 0 is left free for the
/// controller's automatic subroutines (`#CMDERR` runs there).
pub const THREAD: usize = 1;
/// Program threads on the DMC-21x3 (EPICS motorGalil: 8 on the DMC-21x3/40x0, 6 on the
/// DMC-3xxxx, 2 on the DMC-1xxx).
pub const THREADS: usize = 8;
/// The DMC variable the host writes its heartbeat to.
pub const HEARTBEAT_VARIABLE: &str = "HBEAT";
/// How often the program polls the heartbeat (ms).
pub const POLL_MS: u32 = 10;

/// The failsafe program for one configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GalilFailsafe {
    /// The DMC source, lines separated by carriage returns.
    pub program: String,
    /// Polls in a row without a new heartbeat that stop the arm.
    pub misses: u32,
}

impl GalilFailsafe {
    /// The program for `config`'s watchdog.
    pub fn generate(config: &HwConfig) -> GalilFailsafe {
        let misses = ((config.watchdog_s() * 1e3) / f64::from(POLL_MS))
            .ceil()
            .max(1.0) as u32;
        let lines = [
            "#WDOG".to_owned(),
            format!("HBSEEN={HEARTBEAT_VARIABLE}"),
            // Armed by the first heartbeat after the download.
            "#WDARM".to_owned(),
            format!("WT {POLL_MS}"),
            format!("JP #WDARM,{HEARTBEAT_VARIABLE}=HBSEEN"),
            "#WDNEW".to_owned(),
            format!("HBSEEN={HEARTBEAT_VARIABLE}"),
            "HBMISS=0".to_owned(),
            "#WDWAIT".to_owned(),
            format!("WT {POLL_MS}"),
            format!("JP #WDNEW,{HEARTBEAT_VARIABLE}<>HBSEEN"),
            "HBMISS=HBMISS+1".to_owned(),
            format!("JP #WDWAIT,HBMISS<{misses}"),
            // The axes named, as by the host ([`Galil::stop`]).
            format!("ST {ALL_AXES}"),
            "AM".to_owned(),
            "MO".to_owned(),
            "EN".to_owned(),
            // A program error ends the thread; the controller then runs this automatic
            // subroutine in thread 0, so an error cannot end the failsafe with the arm moving.
            "#CMDERR".to_owned(),
            format!("ST {ALL_AXES}"),
            "AM".to_owned(),
            "MO".to_owned(),
            "EN".to_owned(),
        ];
        GalilFailsafe {
            program: lines.join("\r"),
            misses,
        }
    }
}

/// Halts every program thread ([`halt_every_thread`]: `DL` replaces the whole program memory,
/// a failsafe a previous session left running included), downloads `failsafe`, zeroes the
/// heartbeat and starts the program in [`THREAD`], then checks it runs.
pub fn start(galil: &mut Galil, failsafe: &GalilFailsafe) -> Result<(), GalilError> {
    halt_every_thread(galil)?;
    galil.download(&failsafe.program)?;
    galil.command(&format!("{HEARTBEAT_VARIABLE}=0"))?;
    galil.command(&format!("XQ #WDOG,{THREAD}"))?;
    check_running(galil)
}

/// Halts threads 0..[`THREADS`] one by one (`HX0` .. `HX7`, as EPICS motorGalil stops a
/// controller's threads before its download; what a bare `HX` does is not in the documents we
/// have), then checks with `MG _XQn` that none runs. A rejected `HXn` (an idle thread, on
/// firmware that refuses that) is logged and left to the check.
pub fn halt_every_thread(galil: &mut Galil) -> Result<(), GalilError> {
    for n in 0..THREADS {
        match galil.command(&format!("HX{n}")) {
            Ok(_) => {}
            Err(e @ GalilError::Rejected { .. }) => {
                tracing::warn!("Galil: {e}; checking thread {n} with _XQ{n}");
            }
            Err(e) => return Err(e),
        }
    }
    for n in 0..THREADS {
        if thread_line(galil, n)?.is_some() {
            return Err(GalilError::Invalid {
                command: format!("HX{n}"),
                detail: format!(
                    "thread {n} still runs a program after HX{n}; DL would replace the program \
                     under it"
                ),
            });
        }
    }
    Ok(())
}

/// Writes heartbeat `value` (counts up, [`super::failsafe::next_heartbeat`]).
pub fn beat(galil: &mut Galil, value: u32) -> Result<(), GalilError> {
    galil.command(&format!("{HEARTBEAT_VARIABLE}={value}"))?;
    Ok(())
}

/// Errors unless the failsafe's thread runs: after it tripped (the arm stopped and its
/// motors are off) or was halted.
pub fn check_running(galil: &mut Galil) -> Result<(), GalilError> {
    match thread_line(galil, THREAD)? {
        Some(_) => Ok(()),
        None => Err(GalilError::Invalid {
            command: format!("MG _XQ{THREAD}"),
            detail: "the failsafe program is not running: it stopped the arm and turned the \
                     motors off (a heartbeat was late), or it was halted"
                .to_owned(),
        }),
    }
}

/// The line thread `n` runs (`MG _XQn`), `None` when it runs none (-1).
fn thread_line(galil: &mut Galil, n: usize) -> Result<Option<f64>, GalilError> {
    let command = format!("MG _XQ{n}");
    let reply = galil.command(&command)?;
    match reply.trim().parse::<f64>() {
        Ok(line) if line >= 0.0 => Ok(Some(line)),
        Ok(_) => Ok(None),
        Err(_) => Err(GalilError::Malformed { command, reply }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotModel;

    #[test]
    fn the_program_fits_the_controller_and_trips_after_the_watchdog() {
        let model = RobotModel::load_default().unwrap();
        let config = HwConfig::shipped(&model);
        let f = GalilFailsafe::generate(&config);
        assert_eq!(f.misses, 10, "0.1 s watchdog at 10 ms polls");
        for line in f.program.split('\r') {
            assert!(line.len() <= 80, "{line}");
            if let Some(label) = line.strip_prefix('#') {
                assert!(label.len() <= 7, "label {label}");
            }
            if let Some((name, _)) = line.split_once('=').filter(|_| !line.starts_with("JP")) {
                assert!(name.len() <= 8 && !name.contains(' '), "variable {name}");
            }
        }
        assert!(f
            .program
            .contains("ST ABCDEFGH\rAM\rMO\rEN\r#CMDERR\rST ABCDEFGH\rAM\rMO\rEN"));
    }
}

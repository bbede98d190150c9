//! The joystick failsafe that runs on the LabJack itself.
//!
//! If the host dies, the cable is pulled or the Modbus session is lost, the host can no longer
//! command the chair to idle, and the LJTick-DAC would hold its last output: the chair would keep
//! driving. So the T7 runs [`FAILSAFE_LUA`]: the host writes an incrementing heartbeat to
//! `USER_RAM0_U32` every control cycle; when it stops changing for `FAILSAFE_TIMEOUT_S`, the
//! script sets both LJTick-DAC outputs to the centre tap it reads on AIN0 (idle). The T7's own
//! watchdog cannot do this: it acts on DIO and the T7's DACs, not the LJTick-DAC, and times
//! out in whole seconds. The emulator runs the same rule through [`HeartbeatMonitor`].

/// The USER_RAM_U32 slot of the heartbeat the host writes: USER_RAM0_U32 at Modbus address
/// 46100 (`t7_map::USER_RAM0_U32`; verify against the installed LJM's ljm_constants.json
/// before deployment).
pub const HEARTBEAT_SLOT: u16 = 0;
/// A heartbeat unchanged for this long puts the chair at idle (s): with the script's 10 ms
/// check, the chair is at idle within 0.1 s of the last heartbeat, so within 0.1 s of any
/// failure after it; a late heartbeat under load only idles the chair until the next one.
pub const FAILSAFE_TIMEOUT_S: f64 = 0.08;
/// How often the failsafe script checks the heartbeat (s).
pub const FAILSAFE_CHECK_S: f64 = 0.01;

/// The on-device Lua script (load it with Kipling or LJM's `LUA_SOURCE_WRITE`, set it to run
/// at start-up). Checks every 10 ms; TDAC0 30000 and TDAC1 30002 are FLOAT32 (type 3), AIN0 at
/// address 0.
pub const FAILSAFE_LUA: &str = r#"-- wmra joystick failsafe (see src/backend/hw/failsafe.rs)
local hb_addr = 46100
local last = MB.R(hb_addr, 1)
local silent_ms = 0
LJ.IntervalConfig(0, 10)
while true do
  if LJ.CheckInterval(0) then
    local hb = MB.R(hb_addr, 1)
    if hb ~= last then
      last = hb
      silent_ms = 0
    else
      silent_ms = silent_ms + 10
    end
    if silent_ms >= 80 then
      local centre = MB.R(0, 3)
      MB.W(30000, 3, centre)
      MB.W(30002, 3, centre)
    end
  end
end
"#;

/// The failsafe's rule, for the emulated T7: tracks the heartbeat and says when the chair must
/// be held at idle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeartbeatMonitor {
    last: Option<u32>,
    silent_s: f64,
}

impl Default for HeartbeatMonitor {
    fn default() -> Self {
        HeartbeatMonitor {
            last: None,
            silent_s: 0.0,
        }
    }
}

impl HeartbeatMonitor {
    /// Feeds the heartbeat register's value after `dt_s` (s); true while the outputs must be
    /// forced to idle (the heartbeat has not changed for [`FAILSAFE_TIMEOUT_S`], or never began).
    pub fn update(&mut self, heartbeat: u32, dt_s: f64) -> bool {
        if self.last == Some(heartbeat) {
            self.silent_s += dt_s;
        } else {
            let first = self.last.is_none();
            self.last = Some(heartbeat);
            self.silent_s = if first { FAILSAFE_TIMEOUT_S } else { 0.0 };
        }
        self.silent_s >= FAILSAFE_TIMEOUT_S - 1e-12
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stalled_heartbeat_trips_after_the_timeout_and_a_fresh_one_clears_it() {
        let mut m = HeartbeatMonitor::default();
        assert!(m.update(0, 0.01), "no heartbeat yet: idle");
        assert!(!m.update(1, 0.01));
        let mut t = 0.0;
        while !m.update(1, 0.01) {
            t += 0.01;
            assert!(t < 0.2, "never tripped");
        }
        assert!(
            (t - FAILSAFE_TIMEOUT_S).abs() < 0.011,
            "tripped after {t} s"
        );
        assert!(!m.update(2, 0.01));
    }
}

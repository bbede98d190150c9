//! Which grasp-phase camera frames SIFT runs on.

/// SIFT runs on one camera frame per this period in the grasp phase (s): 5 Hz, every third
/// frame of the 15 Hz camera (the thesis found SIFT slow, and the IBVS twist is held in between).
const SIFT_PERIOD_S: f64 = 0.2;
/// A frame stamped this much before the next SIFT time still counts as on time (s): less than
/// the 50 ms between two control ticks, more than the rounding of a clock summed from steps.
const SIFT_EARLY_S: f64 = 0.01;

/// Which frames the grasp phase runs SIFT on: the first one of the phase, then the first one
/// stamped `SIFT_PERIOD_S` or more after the previous SIFT frame (less `SIFT_EARLY_S`). With the
/// 15 Hz camera on the 20 Hz control ticks that is every third frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SiftCadence {
    /// SIFT runs on the first frame stamped at or after this (s), less `SIFT_EARLY_S`.
    next_t_s: f64,
}

impl SiftCadence {
    /// A cadence whose first SIFT frame is the first one at or after `t_s` (s).
    pub(super) fn starting(t_s: f64) -> SiftCadence {
        SiftCadence { next_t_s: t_s }
    }

    /// Whether a frame stamped `t_s` (s) would be a SIFT frame.
    pub(super) fn due(&self, t_s: f64) -> bool {
        t_s + SIFT_EARLY_S >= self.next_t_s
    }

    /// Whether the frame stamped `t_s` (s) is a SIFT frame; if it is, the next is due a period
    /// after it.
    pub(super) fn take(&mut self, t_s: f64) -> bool {
        let due = self.due(t_s);
        if due {
            self.next_t_s = t_s + SIFT_PERIOD_S;
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::SiftCadence;

    /// Control ticks of 12 physics steps of 1/240 s, stamped as `SimWorld::time_s` stamps them.
    fn tick_t(k: u32) -> f64 {
        f64::from(k * 12) * (1.0 / 240.0)
    }

    /// The ticks at which the simulated 15 Hz camera has a frame due (`SimCamera`'s clock).
    fn frame_ticks(ticks: u32) -> Vec<u32> {
        let (mut next, period) = (0.0, 1.0 / 15.0);
        (0..ticks)
            .filter(|&k| {
                let due = tick_t(k) + 1e-9 >= next;
                if due {
                    next += period;
                }
                due
            })
            .collect()
    }

    /// The SIFT frames of a grasp entered at tick `start` by the old rule: every third frame of
    /// the phase, the first included.
    fn every_third(start: u32, ticks: u32) -> Vec<u32> {
        let grasp: Vec<u32> = frame_ticks(ticks)
            .into_iter()
            .filter(|&k| k > start)
            .collect();
        grasp.into_iter().step_by(3).collect()
    }

    #[test]
    fn sift_runs_on_the_frames_of_the_every_third_frame_rule_with_every_frame_rendered() {
        for start in 0..12 {
            let mut cadence = SiftCadence::starting(tick_t(start));
            let sift: Vec<u32> = frame_ticks(2000)
                .into_iter()
                .filter(|&k| k > start && cadence.take(tick_t(k)))
                .collect();
            assert_eq!(sift, every_third(start, 2000), "grasp from tick {start}");
        }
    }

    #[test]
    fn wanting_frames_only_when_the_next_tick_reaches_the_sift_time_keeps_the_sift_frames() {
        for start in 0..12 {
            let mut cadence = SiftCadence::starting(tick_t(start));
            let due = frame_ticks(2000);
            let (mut delivered, mut sift) = (Vec::new(), Vec::new());
            for k in start + 1..2000 {
                // The command written at tick k - 1 decides whether tick k's frame is rendered.
                let wanted = cadence.due(tick_t(k));
                if !(wanted && due.contains(&k)) {
                    continue;
                }
                delivered.push(k);
                if cadence.take(tick_t(k)) {
                    sift.push(k);
                }
            }
            assert_eq!(sift, every_third(start, 2000), "grasp from tick {start}");
            assert_eq!(sift, delivered, "a frame rendered for nothing");
        }
    }
}

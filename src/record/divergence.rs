//! Where two runs' fingerprints part: the first phase, tick and stream whose hashes differ
//! (`wmra diff-runs`).

use std::fmt;

use super::fingerprint::{Fingerprint, Stream, TickHashes};

/// One run's fingerprint, and its tick rows when it has them.
#[derive(Debug, Clone, Copy)]
pub struct RunPrint<'a> {
    /// The per-phase fingerprint.
    pub fingerprint: &'a Fingerprint,
    /// The rows of `fingerprint.jsonl` (empty when it was not written).
    pub rows: &'a [TickHashes],
}

/// Where two runs first differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// The goal images the controllers enrolled before their first tick differ (the streams
    /// may still agree, or part later).
    pub goal_image_differs: bool,
    /// Whether the streams differ at all (the fields below say where).
    pub streams_differ: bool,
    /// The phase in which they part, as run A has it, and its index among A's phases.
    pub phase: (usize, String),
    /// The first tick that can differ: every tick before it hashed the same in both runs.
    pub from_tick: u64,
    /// The first tick at which a difference is known, when the tick rows show it (equal to
    /// `from_tick` when the rows pin it to one tick).
    pub at_tick: Option<u64>,
    /// The observation time of `at_tick`, else of `from_tick` where known (s, run A's clock).
    pub t_s: Option<f64>,
    /// The differing streams where the difference is seen, in tick order: the first is the
    /// one that parted first when the difference is pinned to one tick.
    pub streams: Vec<Stream>,
    /// Something other than a stream's hash: the runs' phases, lengths or hashing differ.
    pub note: Option<String>,
}

impl Divergence {
    /// The stream named as the first to differ, if any.
    pub fn stream(&self) -> Option<Stream> {
        self.streams.first().copied()
    }
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if self.goal_image_differs {
            parts.push("the enrolled goal images differ (before tick 0)".to_string());
            if !self.streams_differ {
                parts.push("the streams are identical".to_string());
            }
        }
        if self.streams_differ {
            let at = match self.at_tick {
                Some(t) if t == self.from_tick => format!("at tick {t}"),
                Some(t) => format!("between tick {} and tick {t}", self.from_tick),
                None => format!("from tick {} on", self.from_tick),
            };
            let time = self
                .t_s
                .map_or(String::new(), |t| format!(" (t = {t:.3} s)"));
            let (i, phase) = &self.phase;
            let mut s = format!("first difference {at}{time}, in phase {i} ({phase})");
            let names: Vec<&str> = self.streams.iter().map(|s| s.name()).collect();
            if let Some((first, rest)) = names.split_first() {
                s += &format!(": stream {first}");
                if !rest.is_empty() {
                    s += &format!(" (also differing there: {})", rest.join(", "));
                }
            }
            parts.push(s);
        }
        parts.extend(self.note.clone());
        write!(f, "{}", parts.join("; "))
    }
}

/// The first difference between runs `a` and `b`, `None` when their fingerprints are
/// identical. The phases name the first phase that differs; the tick rows, where both runs
/// have them, narrow it down to the first differing row.
pub fn first_divergence(a: RunPrint<'_>, b: RunPrint<'_>) -> Option<Divergence> {
    let (fa, fb) = (a.fingerprint, b.fingerprint);
    if fa.hash != fb.hash {
        return Some(Divergence {
            goal_image_differs: false,
            streams_differ: false,
            phase: (0, String::new()),
            from_tick: 0,
            at_tick: None,
            t_s: None,
            streams: Vec::new(),
            note: Some(format!(
                "the runs were hashed differently ({} and {}): they cannot be compared",
                fa.hash, fb.hash
            )),
        });
    }
    // A report written before goal images were hashed has none: nothing to compare.
    let goal_image_differs = matches!(
        (&fa.goal_image, &fb.goal_image),
        (Some(ga), Some(gb)) if ga != gb
    );
    let mut d = match (streams_divergence(a, b), goal_image_differs) {
        (None, false) => return None,
        (None, true) => Divergence {
            goal_image_differs,
            streams_differ: false,
            phase: (
                0,
                fa.phases.first().map_or(String::new(), |p| p.phase.clone()),
            ),
            from_tick: 0,
            at_tick: None,
            t_s: None,
            streams: Vec::new(),
            note: None,
        },
        (Some(d), _) => Divergence {
            goal_image_differs,
            ..d
        },
    };
    if fa.deterministic != fb.deterministic {
        let mode = |deterministic: bool| if deterministic { "in" } else { "outside" };
        let modes = format!(
            "run A ran {} the deterministic mode, run B {} it",
            mode(fa.deterministic),
            mode(fb.deterministic)
        );
        d.note = Some(d.note.map_or(modes.clone(), |n| format!("{n}; {modes}")));
    }
    Some(d)
}

/// The first difference between the runs' streams.
fn streams_divergence(a: RunPrint<'_>, b: RunPrint<'_>) -> Option<Divergence> {
    let (fa, fb) = (a.fingerprint, b.fingerprint);
    let n = fa.phases.len().max(fb.phases.len());
    let i = (0..n).find(|&i| fa.phases.get(i) != fb.phases.get(i))?;
    let (pa, pb) = (fa.phases.get(i), fb.phases.get(i));
    let from_tick = pa.or(pb).map_or(0, |p| p.first_tick);
    let mut d = Divergence {
        goal_image_differs: false,
        streams_differ: true,
        phase: (i, pa.or(pb).map_or(String::new(), |p| p.phase.clone())),
        from_tick,
        at_tick: None,
        t_s: pa.or(pb).map(|p| p.first_t_s),
        streams: Vec::new(),
        note: None,
    };
    match (pa, pb) {
        (Some(pa), Some(pb)) => {
            d.streams = pa.hashes.differing(&pb.hashes);
            if pa.phase != pb.phase {
                d.note = Some(format!("run A is in {}, run B in {}", pa.phase, pb.phase));
            } else if pa.ticks != pb.ticks {
                d.note = Some(format!(
                    "the phase lasts {} ticks in run A, {} in run B",
                    pa.ticks, pb.ticks
                ));
            }
        }
        (Some(_), None) => d.note = Some(format!("run B ends before this phase ({i})")),
        (None, Some(_)) => d.note = Some(format!("run A ends before this phase ({i})")),
        (None, None) => {}
    }
    narrow(&mut d, a.rows, b.rows);
    Some(d)
}

/// Narrows `d` with the tick rows the runs have in common: the first common tick at or after
/// `d.from_tick` whose hashes differ, and the last common tick before it whose hashes agree.
fn narrow(d: &mut Divergence, a: &[TickHashes], b: &[TickHashes]) {
    let mut last_equal: Option<u64> = d.from_tick.checked_sub(1);
    let mut j = 0;
    for ra in a {
        while j < b.len() && b[j].tick < ra.tick {
            j += 1;
        }
        let Some(rb) = b.get(j).filter(|rb| rb.tick == ra.tick) else {
            continue;
        };
        let differing = ra.hashes.differing(&rb.hashes);
        if differing.is_empty() {
            last_equal = last_equal.max(Some(ra.tick));
            continue;
        }
        let after_equal = last_equal.map_or(0, |t| t + 1);
        d.from_tick = d.from_tick.max(after_equal).min(ra.tick);
        d.at_tick = Some(ra.tick);
        d.t_s = Some(ra.t_s);
        d.streams = differing;
        return;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Observation;
    use crate::record::fingerprint::{
        synthetic_run, PhaseFingerprint, StreamHashes, FINGERPRINT_HASH,
    };

    /// A run's fingerprint with its tick rows.
    fn run_print<'a>(fingerprint: &'a Fingerprint, rows: &'a [TickHashes]) -> RunPrint<'a> {
        RunPrint { fingerprint, rows }
    }

    fn hashes(tag: &str) -> StreamHashes {
        let h = |s: &str| format!("{s}-{tag}");
        StreamHashes {
            time: h("t"),
            joints: h("j"),
            wheels: h("w"),
            ir: h("i"),
            camera: h("c"),
            stereo: h("s"),
            operator: h("o"),
            commands: h("m"),
        }
    }

    fn print(phases: &[(&str, u64, u64)]) -> Fingerprint {
        Fingerprint {
            hash: FINGERPRINT_HASH.into(),
            deterministic: false,
            goal_image: Some("goal".into()),
            ticks: phases.iter().map(|p| p.2).sum(),
            phases: phases
                .iter()
                .map(|&(phase, first_tick, ticks)| PhaseFingerprint {
                    phase: phase.into(),
                    first_tick,
                    first_t_s: first_tick as f64 * 0.05,
                    ticks,
                    hashes: hashes(phase),
                })
                .collect(),
        }
    }

    fn row(tick: u64, tag: &str) -> TickHashes {
        TickHashes {
            tick,
            t_s: tick as f64 * 0.05,
            phase: "approach".into(),
            hashes: hashes(tag),
        }
    }

    #[test]
    fn identical_prints_do_not_differ() {
        let f = print(&[("await_selection", 0, 3), ("approach", 3, 100)]);
        let run = run_print(&f, &[]);
        assert_eq!(first_divergence(run, run), None);
    }

    #[test]
    fn the_first_differing_phase_and_stream_are_named() {
        let a = print(&[("await_selection", 0, 3), ("approach", 3, 100)]);
        let mut b = a.clone();
        b.phases[1].hashes.ir = "other".into();
        b.phases[1].hashes.commands = "other".into();
        let none = run_print(&a, &[]);
        let d = first_divergence(none, run_print(&b, &[])).unwrap();
        assert_eq!(d.phase, (1, "approach".to_string()));
        assert_eq!((d.from_tick, d.at_tick), (3, None));
        assert_eq!(d.streams, vec![Stream::Ir, Stream::Commands]);
        assert_eq!(d.stream(), Some(Stream::Ir));
    }

    #[test]
    fn tick_rows_pin_the_tick() {
        let a = print(&[("await_selection", 0, 3), ("approach", 3, 100)]);
        let mut b = a.clone();
        b.phases[1].hashes.camera = "other".into();
        // Rows every tick: equal up to tick 41, the camera from tick 42 on.
        let rows_a: Vec<_> = (0..103).map(|t| row(t, "same")).collect();
        let mut rows_b = rows_a.clone();
        for r in rows_b.iter_mut().skip(42) {
            r.hashes.camera = format!("c-{}", r.tick);
        }
        let d = first_divergence(run_print(&a, &rows_a), run_print(&b, &rows_b)).unwrap();
        assert_eq!((d.from_tick, d.at_tick), (42, Some(42)));
        assert_eq!(d.streams, vec![Stream::Camera]);
        assert!(d.to_string().contains("at tick 42"), "{d}");
        // Rows every 10 ticks: between 41 and 50.
        let every = |r: &Vec<TickHashes>| r.iter().step_by(10).cloned().collect::<Vec<_>>();
        let (ea, eb) = (every(&rows_a), every(&rows_b));
        let d = first_divergence(run_print(&a, &ea), run_print(&b, &eb)).unwrap();
        assert_eq!((d.from_tick, d.at_tick), (41, Some(50)));
        assert!(d.to_string().contains("between tick 41 and tick 50"), "{d}");
    }

    #[test]
    fn another_goal_image_and_another_mode_are_named() {
        let a = print(&[("await_selection", 0, 3), ("approach", 3, 100)]);
        let mut b = a.clone();
        b.goal_image = Some("other".into());
        b.deterministic = true;
        let run = |f| run_print(f, &[]);
        let d = first_divergence(run(&a), run(&b)).unwrap();
        assert!(d.goal_image_differs);
        let text = d.to_string();
        assert!(text.contains("goal images differ"), "{text}");
        assert!(text.contains("the streams are identical"), "{text}");
        assert!(
            text.contains("outside the deterministic mode, run B in it"),
            "{text}"
        );
    }

    #[test]
    fn a_shorter_run_is_named() {
        let a = print(&[("await_selection", 0, 3), ("approach", 3, 100)]);
        let b = print(&[("await_selection", 0, 3)]);
        let d = first_divergence(run_print(&a, &[]), run_print(&b, &[])).unwrap();
        assert_eq!(d.phase.0, 1);
        assert!(d.note.unwrap().contains("run B ends"));
    }

    #[test]
    fn one_flipped_bit_of_one_reading_is_named_with_its_tick() {
        let flip = |k: u64, obs: &mut Observation| {
            if k == 17 {
                obs.ir_volts[1] = f64::from_bits(obs.ir_volts[1].to_bits() ^ 1);
            }
        };
        let (a, rows_a) = synthetic_run(40, Some(1), |_, _| {});
        let (b, rows_b) = synthetic_run(40, Some(1), flip);
        // The IR stream of the approach differs, and nothing else.
        assert_eq!(a.phases[0], b.phases[0]);
        assert_eq!(
            a.phases[1].hashes.differing(&b.phases[1].hashes),
            [Stream::Ir]
        );
        let d = first_divergence(run_print(&a, &rows_a), run_print(&b, &rows_b)).unwrap();
        assert_eq!((d.from_tick, d.at_tick), (17, Some(17)));
        assert_eq!(d.streams, [Stream::Ir]);
        assert_eq!(d.phase, (1, "approach".to_string()));
        // One pixel's lowest bit in one frame: the camera, at that frame's tick.
        let pixel = |k: u64, obs: &mut Observation| {
            if let (21, Some(f)) = (k, obs.camera.as_mut()) {
                f.rgb[5] ^= 1;
            }
        };
        let (c, rows_c) = synthetic_run(40, Some(1), pixel);
        let d = first_divergence(run_print(&a, &rows_a), run_print(&c, &rows_c)).unwrap();
        assert_eq!((d.at_tick, d.stream()), (Some(21), Some(Stream::Camera)));
    }

    #[test]
    fn a_reading_that_changes_the_command_names_the_reading_first() {
        // ir_volts[0] feeds the command: both differ at the tick, the reading is named first.
        let nudge = |k: u64, obs: &mut Observation| {
            if k == 30 {
                obs.ir_volts[0] += 1e-12;
            }
        };
        let (a, rows_a) = synthetic_run(40, Some(1), |_, _| {});
        let (b, rows_b) = synthetic_run(40, Some(1), nudge);
        let d = first_divergence(run_print(&a, &rows_a), run_print(&b, &rows_b)).unwrap();
        assert_eq!(d.at_tick, Some(30));
        assert_eq!(d.streams, [Stream::Ir, Stream::Commands]);
    }
}

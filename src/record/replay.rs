//! Replay: a recording's observations, served by a backend that reads them back in order, and
//! its operator answers, given in the ticks they were given, drive a new
//! [`Session`] of the controller; each command is compared with the recorded one, field by
//! field and bit for bit. No physics, no rendering.

use std::collections::{HashMap, HashSet};

use serde::Serialize;

use super::error::RecordError;
use super::messages::{exact, CommandRecord};
use super::reader::{Recording, Tick};
use crate::backend::{
    Backend, BackendError, CameraFrame, Command, Limiter, LimiterConfig, Observation,
};
use crate::control::operator::{Answer, Operator, Prompt};
use crate::control::session::{Cycle, End, Judge, Observer, Session};
use crate::control::task::{TaskConfig, TaskMachine};
use crate::model::RobotModel;

/// The first field in which a replayed command differs from the recorded one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// The tick.
    pub tick: u64,
    /// Its observation's time (s, backend clock).
    pub t_s: f64,
    /// The field, named as in `Command` (`arm_rates_rad_s[2]`, `chair_v_m_s`, `gripper`, ...),
    /// `step` for what the session did, or `command` when one side has none.
    pub field: String,
    /// The recorded value (f64 exactly, see [`exact`]).
    pub recorded: String,
    /// The replayed value.
    pub replayed: String,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The recording.
    pub recording: String,
    /// The run's kind (`sim`, `hil`, `hardware`).
    pub kind: String,
    /// Ticks in the recording.
    pub ticks: usize,
    /// Ticks the replay ran.
    pub ticks_replayed: usize,
    /// Commands compared (ticks where either side commanded).
    pub commands_compared: usize,
    /// Of those, the commands that differ in any field.
    pub commands_differing: usize,
    /// The first difference.
    pub first_difference: Option<Difference>,
    /// Prompts of the replayed controller in ticks where the recording has no answer.
    pub unanswered_prompts: usize,
    /// Recorded answers the replayed controller never asked for.
    pub unused_answers: usize,
    /// How the recorded session ended.
    pub recorded_end: String,
    /// How the replayed session ended.
    pub replayed_end: String,
    /// Whether this build's default approach parameters print as the recorded ones (when not,
    /// differences are expected).
    pub approach_matches_build: bool,
    /// Time the recording spans (s, backend clock).
    pub recorded_duration_s: f64,
}

impl ReplayReport {
    /// True when the replay reproduced every command and answer exactly.
    pub fn identical(&self) -> bool {
        self.commands_differing == 0
            && self.unanswered_prompts == 0
            && self.unused_answers == 0
            && self.ticks_replayed == self.ticks
    }
}

/// Serves the recorded observations in order; commands go nowhere.
struct Feed<'r> {
    model: &'r RobotModel,
    ticks: &'r [Tick],
    next: usize,
}

impl Backend for Feed<'_> {
    fn model(&self) -> &RobotModel {
        self.model
    }

    fn read(&mut self) -> Result<Observation, BackendError> {
        let tick = self
            .ticks
            .get(self.next)
            .ok_or_else(|| BackendError::Device {
                device: "recording".into(),
                message: format!("no tick {} in the recording", self.next),
            })?;
        self.next += 1;
        Ok(tick.obs.clone())
    }

    fn write(&mut self, _command: &Command) -> Result<(), BackendError> {
        Ok(())
    }
}

/// Gives the recorded answer of the tick observed at the prompt's time, and holds the robot in
/// the ticks the recorded operator held it.
struct Answers {
    by_time: HashMap<u64, Answer>,
    /// Observation times (bits) of the ticks whose recorded step is a hold.
    held: HashSet<u64>,
    used: HashSet<u64>,
    unanswered: usize,
}

impl<P: ?Sized> Operator<P> for Answers {
    fn holds(&mut self, obs: &Observation) -> Option<String> {
        self.held
            .contains(&obs.t_s.to_bits())
            .then(|| "held in the recording".to_string())
    }

    fn answer(&mut self, _p: &Prompt, obs: &Observation, _f: &CameraFrame, _plant: &P) -> Answer {
        let key = obs.t_s.to_bits();
        match self.by_time.get(&key) {
            Some(a) => {
                self.used.insert(key);
                a.clone()
            }
            None => {
                self.unanswered += 1;
                Answer::Wait
            }
        }
    }
}

/// Compares each replayed command with the recorded one.
struct Compare<'r> {
    ticks: &'r [Tick],
    /// Observations seen so far.
    seen: usize,
    compared: usize,
    differing: usize,
    first: Option<Difference>,
}

impl Compare<'_> {
    fn differ(&mut self, d: Difference) {
        self.differing += 1;
        if self.first.is_none() {
            self.first = Some(d);
        }
    }
}

impl<P: ?Sized> Observer<P> for Compare<'_> {
    fn observation(&mut self, _obs: &Observation, _task: &TaskMachine, _plant: &mut P) {
        self.seen += 1;
    }

    fn command(&mut self, cycle: &Cycle<'_>, _plant: &mut P) {
        let i = self.seen - 1;
        let t_s = cycle.obs.t_s;
        let replayed = CommandRecord::of(i as u64, t_s, cycle.step, cycle.command);
        self.compared += 1;
        let diff = |field: String, recorded: String, replayed: String| Difference {
            tick: i as u64,
            t_s,
            field,
            recorded,
            replayed,
        };
        match &self.ticks[i].command {
            None => self.differ(diff("command".into(), "none".into(), replayed.step)),
            Some(recorded) => {
                let first = recorded
                    .fields()
                    .into_iter()
                    .zip(replayed.fields())
                    .find(|((_, a), (_, b))| a != b);
                if let Some(((field, a), (_, b))) = first {
                    self.differ(diff(field, a, b));
                }
            }
        }
    }
}

/// Ends the replay where the recorded session ended.
struct Until<'r> {
    ticks: &'r [Tick],
    seen: usize,
}

impl<P: ?Sized> Judge<P> for Until<'_> {
    type Verdict = String;

    fn observed(&mut self, _obs: &Observation, _task: &TaskMachine) -> Option<String> {
        let tick = &self.ticks[self.seen];
        self.seen += 1;
        let gave_up = matches!(tick.answer, Some(Answer::GiveUp(_)));
        (tick.command.is_none() && !gave_up)
            .then(|| "the recorded session ended after this read".to_string())
    }

    fn written(&mut self, _cycle: &Cycle<'_>, _plant: &P) -> Option<String> {
        (self.seen == self.ticks.len()).then(|| "the recording ended".to_string())
    }
}

/// Replays `rec` through a new session of the controller configured by `config` on `model`
/// (for the identical controller: `rec.setup.task_config()` and `rec.model()`).
pub fn replay(
    rec: &Recording,
    model: &RobotModel,
    config: TaskConfig,
) -> Result<ReplayReport, RecordError> {
    let bad = |problem: &str| RecordError::Bad {
        file: rec.path.clone(),
        place: "the robot model".into(),
        problem: problem.into(),
    };
    let task = TaskMachine::new(model, config).ok_or_else(|| bad("no gripper IR sensor"))?;
    let period_s = rec.setup.control_period_s;
    let mut plant = Limiter::new(
        Feed {
            model,
            ticks: &rec.ticks,
            next: 0,
        },
        LimiterConfig {
            control_period_s: period_s,
            ..LimiterConfig::default()
        },
    );
    let by_time: HashMap<u64, Answer> = rec
        .ticks
        .iter()
        .filter_map(|t| t.answer.clone().map(|a| (t.obs.t_s.to_bits(), a)))
        .collect();
    let recorded_answers = by_time.len();
    let held = rec
        .ticks
        .iter()
        .filter(|t| t.command.as_ref().is_some_and(|c| c.step == "held"))
        .map(|t| t.obs.t_s.to_bits())
        .collect();
    let mut answers = Answers {
        by_time,
        held,
        used: HashSet::new(),
        unanswered: 0,
    };
    let mut compare = Compare {
        ticks: &rec.ticks,
        seen: 0,
        compared: 0,
        differing: 0,
        first: None,
    };
    let mut until = Until {
        ticks: &rec.ticks,
        seen: 0,
    };
    let replayed_end = if rec.ticks.is_empty() {
        "the recording has no ticks".to_string()
    } else {
        let mut session = Session::new(model, task, period_s);
        match session.run(&mut plant, &mut answers, &mut [&mut compare], &mut until) {
            End::Judged(why) => why,
            End::GaveUp(reason) => format!("the operator gave up: {reason}"),
            End::Fault(e) => format!("fault: {e}"),
        }
    };
    Ok(ReplayReport {
        recording: rec.path.display().to_string(),
        kind: rec.meta.get("kind").cloned().unwrap_or_default(),
        ticks: rec.ticks.len(),
        ticks_replayed: until.seen,
        commands_compared: compare.compared,
        commands_differing: compare.differing,
        first_difference: compare.first,
        unanswered_prompts: answers.unanswered,
        unused_answers: recorded_answers - answers.used.len(),
        recorded_end: rec.outcome.get("end").cloned().unwrap_or_default(),
        replayed_end,
        approach_matches_build: rec.setup.approach_matches_build(),
        recorded_duration_s: rec.duration_s(),
    })
}

/// `report`'s first difference as a sentence.
pub fn describe(d: &Difference) -> String {
    format!(
        "tick {} (t = {} s): {} recorded {} replayed {}",
        d.tick,
        exact(d.t_s),
        d.field,
        d.recorded,
        d.replayed
    )
}

//! The one control loop (DESIGN.md, "The one loop"): every way of driving the task (a trial, a
//! batch, a hardware-in-the-loop trial, `wmra run` on the chair) goes through [`Session`].
//!
//! Each period:
//!
//! 1. `obs = robot.read()`, and every [`Observer`] sees it;
//! 2. the [`Judge`] may end the session (a trial's time limit);
//! 3. while the [`Operator`] holds the robot (a console's latched STOP or its dead-man), the
//!    command is [`Command::stop`] and the task is neither updated nor asked: it resumes where
//!    it was once the hold is let go;
//!    else, while the task awaits a selection and a frame came in, the operator answers its
//!    prompt: a click, a teleoperation jog, nothing yet, or giving up;
//!    otherwise `command = task.update(model, obs)`;
//! 4. every observer sees the command, then it is written through the robot (always behind
//!    the `Limiter`) and the observers see that it was;
//! 5. the judge may end the session (a collision seen in ground truth, the task done).
//!
//! A read or write error ends the session in one place: the task halts with the fault
//! ([`TaskMachine::fault`], so it re-prompts once the devices are back) and the session ends
//! with [`End::Fault`]. The backend has already put the robot at rest.
//!
//! What differs between the ways of driving is in small traits: the [`Plant`] (the robot
//! behind the `Limiter`, plus whatever the caller keeps beside it, such as a trial's simulated
//! world), the [`Operator`], the [`Observer`]s (reports, trajectory, frames, recorders, a live
//! view; an observer never changes a command) and the [`Judge`] of when it ends.

use std::ops::ControlFlow;

use super::operator::{jog_command, Answer, Jog, Operator};
use super::task::TaskMachine;
use crate::backend::{Backend, BackendError, Command, Limiter, Observation};
use crate::model::RobotModel;

/// What a session drives: a robot, always behind the [`Limiter`]. A plain `Limiter<B>` is a
/// plant; a trial's plant also holds the simulated world for its ground truth.
pub trait Plant {
    /// The backend behind the limiter.
    type Robot: Backend;
    /// The robot, behind the limiter.
    fn robot(&mut self) -> &mut Limiter<Self::Robot>;
}

impl<B: Backend> Plant for Limiter<B> {
    type Robot = B;

    fn robot(&mut self) -> &mut Limiter<B> {
        self
    }
}

/// What the session did with one cycle's observation.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// The task updated and commanded.
    Updated,
    /// The operator selected the goal and the task took the selection.
    Selected((f64, f64)),
    /// The operator selected, and the task refused it (the reason); the prompt stands.
    Refused(String),
    /// The operator teleoperated this cycle.
    Jogged(Jog),
    /// The operator has no answer yet.
    Waited,
    /// A selection is awaited and no camera frame came in this cycle: nobody was asked.
    NoFrame,
    /// The operator held the robot at rest this cycle, for this reason; the task was not
    /// updated.
    Held(String),
}

/// One cycle as the observers see it.
pub struct Cycle<'a> {
    /// What was read.
    pub obs: &'a Observation,
    /// What the session did with it.
    pub step: &'a Step,
    /// The command of the cycle (before the `Limiter`'s clamps).
    pub command: &'a Command,
    /// The task after the cycle's update or selection.
    pub task: &'a TaskMachine,
}

/// Sees every cycle and never changes a command: trial reports and their frames, the
/// ground-truth trajectory, a recorder, a live view. `P` is the plant (a trial's observers
/// read ground truth, or render a frame the camera skipped, through it).
pub trait Observer<P: ?Sized> {
    /// A new observation, before the task sees it.
    fn observation(&mut self, obs: &Observation, task: &TaskMachine, plant: &mut P) {
        let _ = (obs, task, plant);
    }

    /// The cycle's command, before it is written.
    fn command(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        let _ = (cycle, plant);
    }

    /// The cycle's command was written (in simulation, the world has advanced a period).
    fn written(&mut self, cycle: &Cycle<'_>, plant: &mut P) {
        let _ = (cycle, plant);
    }
}

/// Decides when a session ends, besides a fault or the operator giving up: a trial's judge
/// (time limit, collisions seen in ground truth, the object held after done), or a console's
/// (the task done, Ctrl-C).
pub trait Judge<P: ?Sized> {
    /// Why the session ended.
    type Verdict;

    /// After the read, before the cycle acts: end it now?
    fn observed(&mut self, obs: &Observation, task: &TaskMachine) -> Option<Self::Verdict> {
        let _ = (obs, task);
        None
    }

    /// After the cycle's write: end it now?
    fn written(&mut self, cycle: &Cycle<'_>, plant: &P) -> Option<Self::Verdict>;
}

/// How a session ended.
#[derive(Debug)]
pub enum End<V> {
    /// A read or write failed; the task is halted with this fault.
    Fault(BackendError),
    /// The operator gave up, for this reason.
    GaveUp(String),
    /// The judge ended it.
    Judged(V),
}

/// The read -> operator -> update -> write loop of one task on one plant at the control period.
pub struct Session<'m> {
    model: &'m RobotModel,
    task: TaskMachine,
    period_s: f64,
    t_s: f64,
}

impl<'m> Session<'m> {
    /// A session of `task` on `model`; `period_s` is the control period (the `Limiter`'s).
    pub fn new(model: &'m RobotModel, task: TaskMachine, period_s: f64) -> Session<'m> {
        Session {
            model,
            task,
            period_s,
            t_s: 0.0,
        }
    }

    /// The task.
    pub fn task(&self) -> &TaskMachine {
        &self.task
    }

    /// The task, after the session.
    pub fn into_task(self) -> TaskMachine {
        self.task
    }

    /// Time of the latest observation read (s, backend clock); 0 before the first.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Runs cycles until one ends the session.
    pub fn run<P, O, J>(
        &mut self,
        plant: &mut P,
        operator: &mut O,
        observers: &mut [&mut dyn Observer<P>],
        judge: &mut J,
    ) -> End<J::Verdict>
    where
        P: Plant,
        O: Operator<P> + ?Sized,
        J: Judge<P>,
    {
        loop {
            if let ControlFlow::Break(end) = self.step(plant, operator, observers, judge) {
                return end;
            }
        }
    }

    /// One cycle: read, observe, answer or update, write, judge.
    pub fn step<P, O, J>(
        &mut self,
        plant: &mut P,
        operator: &mut O,
        observers: &mut [&mut dyn Observer<P>],
        judge: &mut J,
    ) -> ControlFlow<End<J::Verdict>>
    where
        P: Plant,
        O: Operator<P> + ?Sized,
        J: Judge<P>,
    {
        let obs = match plant.robot().read() {
            Ok(o) => o,
            Err(e) => return ControlFlow::Break(self.fault(e)),
        };
        self.t_s = obs.t_s;
        for o in observers.iter_mut() {
            o.observation(&obs, &self.task, plant);
        }
        if let Some(v) = judge.observed(&obs, &self.task) {
            return ControlFlow::Break(End::Judged(v));
        }
        let (step, mut command) = if let Some(reason) = operator.holds(&obs) {
            (Step::Held(reason), Command::stop())
        } else if !self.task.wants_selection() {
            (Step::Updated, self.task.update(self.model, &obs))
        } else if let Some(frame) = &obs.camera {
            match operator.answer(&self.task.prompt(), &obs, frame, plant) {
                Answer::Select(click) => match self.task.select(frame, click) {
                    Ok(()) => (Step::Selected(click), Command::stop()),
                    Err(e) => {
                        tracing::warn!(t_s = obs.t_s, error = %e, "selection refused");
                        operator.refused(&e);
                        (Step::Refused(e), Command::stop())
                    }
                },
                Answer::Jog(jog) => (
                    Step::Jogged(jog),
                    jog_command(self.model, &obs.arm_q_rad, &jog),
                ),
                Answer::Wait => (Step::Waited, Command::stop()),
                Answer::GiveUp(reason) => return ControlFlow::Break(End::GaveUp(reason)),
            }
        } else {
            (Step::NoFrame, Command::stop())
        };
        command.camera_wanted = self.task.wants_frame(obs.t_s + self.period_s);
        let cycle = Cycle {
            obs: &obs,
            step: &step,
            command: &command,
            task: &self.task,
        };
        for o in observers.iter_mut() {
            o.command(&cycle, plant);
        }
        if let Err(e) = plant.robot().write(&command) {
            return ControlFlow::Break(self.fault(e));
        }
        for o in observers.iter_mut() {
            o.written(&cycle, plant);
        }
        match judge.written(&cycle, plant) {
            Some(v) => ControlFlow::Break(End::Judged(v)),
            None => ControlFlow::Continue(()),
        }
    }

    /// A read or write failed: the task halts with the fault, named as the backend names it.
    fn fault<V>(&mut self, e: BackendError) -> End<V> {
        tracing::warn!(t_s = self.t_s, error = %e, "backend fault: the task halts");
        self.task.fault(self.t_s, e.to_string());
        End::Fault(e)
    }
}

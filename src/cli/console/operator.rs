//! The person at the web console as the session's [`Operator`]: the goal clicked on the page,
//! the jog pad held, and the hold of a latched STOP or a lost dead-man. The task machine does
//! not know it is not the scripted operator.

use std::time::Instant;

use super::hub::Hub;
use super::protocol::ServerMessage;
use crate::backend::{CameraFrame, Observation};
use crate::control::operator::{Answer, Operator, Prompt};

/// The console's operator.
pub struct WebOperator<'h> {
    hub: &'h Hub,
}

impl<'h> WebOperator<'h> {
    /// The operator of the pages connected to `hub`, noting the clicks it refuses (outside
    /// the frame) on the hub's `/log`.
    pub fn new(hub: &'h Hub) -> WebOperator<'h> {
        WebOperator { hub }
    }
}

/// A person answers for any plant.
impl<P: ?Sized> Operator<P> for WebOperator<'_> {
    fn holds(&mut self, _obs: &Observation) -> Option<String> {
        self.hub.control().hold(Instant::now())
    }

    /// The click waiting for the prompt (inside this frame), else the jog pad while held, else
    /// [`Answer::Wait`].
    fn answer(
        &mut self,
        _prompt: &Prompt,
        obs: &Observation,
        frame: &CameraFrame,
        _plant: &P,
    ) -> Answer {
        let mut control = self.hub.control();
        if let Some((u, v)) = control.take_click() {
            if u < f64::from(frame.width_px) && v < f64::from(frame.height_px) {
                return Answer::Select((u, v));
            }
            drop(control);
            let reason = format!(
                "({u}, {v}) px is outside the {}x{} frame",
                frame.width_px, frame.height_px
            );
            self.hub.note(obs.t_s, &format!("click refused: {reason}"));
            self.hub.send(&ServerMessage::Refused { reason });
            return Answer::Wait;
        }
        match control.current_jog(Instant::now()) {
            Some(jog) => Answer::Jog(jog),
            None => Answer::Wait,
        }
    }

    fn refused(&mut self, reason: &str) {
        self.hub.send(&ServerMessage::Notice {
            text: format!("the task refused the selection: {reason}; click the goal again"),
        });
    }
}

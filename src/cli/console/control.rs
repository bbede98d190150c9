//! Who commands the console's robot, and what they asked for: the one controlling client, the
//! latched STOP, the dead-man, the pending click and the held jog. The web server's sockets
//! write it, the session's operator reads it every control cycle (wall-clock times: the
//! dead-man is about the network, not the simulation).

use std::time::{Duration, Instant};

use crate::control::operator::Jog;

/// A connected page (one WebSocket).
pub type ClientId = u64;

/// The controlling page must be heard from at least this often, or the robot stops (s, wall
/// clock; the page sends a heartbeat every 0.1 s).
pub const DEAD_MAN_S: f64 = 0.5;
/// A jog lasts this long after its latest message (s, wall clock): the page repeats it every
/// 0.1 s while the pad is held, and the robot stops soon after it is let go or the page stalls.
pub const JOG_HOLD_S: f64 = 0.25;

/// The console's shared command state.
#[derive(Debug)]
pub struct Control {
    next_id: ClientId,
    /// The page in control, and when it was last heard from.
    holder: Option<(ClientId, Instant)>,
    /// The latched STOP's reason: the robot is held at rest until the holder releases it.
    stop: Option<String>,
    /// A goal click `(u, v)` (frame px) waiting for the task's prompt.
    click: Option<(f64, f64)>,
    /// The held jog and when it was last sent.
    jog: Option<(Jog, Instant)>,
    /// The holder asked to start the task again.
    restart: bool,
    /// The task awaits a selection (set by the live view every cycle).
    awaiting: bool,
    /// Size `(width, height)` of the latest camera frame (px), for checking clicks.
    frame_px: Option<(u32, u32)>,
}

impl Default for Control {
    fn default() -> Self {
        Control::new()
    }
}

impl Control {
    /// Nobody connected, nothing asked.
    pub fn new() -> Control {
        Control {
            next_id: 1,
            holder: None,
            stop: None,
            click: None,
            jog: None,
            restart: false,
            awaiting: false,
            frame_px: None,
        }
    }

    /// A new page connected: its id.
    pub fn connect(&mut self) -> ClientId {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// The page in control, if any.
    pub fn holder(&self) -> Option<ClientId> {
        self.holder.map(|(id, _)| id)
    }

    /// `id` asks for control: granted when nobody holds it (or it already does).
    pub fn take(&mut self, id: ClientId, now: Instant) -> Result<(), String> {
        match self.holder {
            Some((h, _)) if h != id => Err(format!(
                "console {h} has control; it passes only when that console lets go"
            )),
            _ => {
                self.holder = Some((id, now));
                Ok(())
            }
        }
    }

    /// `id` lets go of control: the robot stops (latched) until the next holder releases it.
    pub fn let_go(&mut self, id: ClientId) {
        if self.holder() == Some(id) {
            self.lose_holder("the controlling console let go of control");
        }
    }

    /// `id`'s socket closed: if it was in control, the robot stops (the dead-man).
    pub fn disconnected(&mut self, id: ClientId) {
        if self.holder() == Some(id) {
            self.lose_holder("the controlling console closed");
        }
    }

    fn lose_holder(&mut self, why: &str) {
        self.holder = None;
        self.latch(why);
    }

    /// A message (any, heartbeats included) came from `id` at `now`.
    pub fn heard(&mut self, id: ClientId, now: Instant) {
        if let Some((h, t)) = self.holder.as_mut() {
            if *h == id {
                *t = now;
            }
        }
    }

    /// Whether `id` is in control; the error says who is.
    pub fn check_holder(&self, id: ClientId) -> Result<(), String> {
        match self.holder() {
            Some(h) if h == id => Ok(()),
            Some(h) => Err(format!("console {h} has control; this one only watches")),
            None => Err("no console has control: take control first".into()),
        }
    }

    /// STOP: the robot halts at once and stays at rest until released. Any page may stop.
    pub fn stop(&mut self, id: ClientId) {
        self.latch(&format!("STOP pressed on console {id}"));
    }

    fn latch(&mut self, why: &str) {
        if self.stop.is_none() {
            tracing::warn!(why, "console: the robot is held at rest");
            self.stop = Some(why.to_string());
        }
        self.jog = None;
        self.click = None;
    }

    /// The holder releases the STOP.
    pub fn release(&mut self, id: ClientId) -> Result<(), String> {
        self.check_holder(id)?;
        if self.stop.take().is_some() {
            tracing::info!(id, "console: STOP released");
        }
        Ok(())
    }

    /// The latched STOP's reason, if latched.
    pub fn stopped(&self) -> Option<&str> {
        self.stop.as_deref()
    }

    /// Whether the robot is held at rest at `now`, and why: a latched STOP, nobody in control,
    /// or (latching it) the holder silent for [`DEAD_MAN_S`].
    pub fn hold(&mut self, now: Instant) -> Option<String> {
        if let Some((id, heard)) = self.holder {
            if now.saturating_duration_since(heard) > Duration::from_secs_f64(DEAD_MAN_S) {
                self.latch(&format!(
                    "no heartbeat from the controlling console {id} for {DEAD_MAN_S} s"
                ));
            }
        }
        match (&self.stop, self.holder) {
            (Some(why), _) => Some(why.clone()),
            (None, None) => Some("no console has control".into()),
            (None, Some(_)) => None,
        }
    }

    /// The holder clicked the goal at `(u, v)` (frame px, already checked).
    pub fn click(&mut self, id: ClientId, u: f64, v: f64) -> Result<(), String> {
        self.check_holder(id)?;
        self.ready_to_move()?;
        if !self.awaiting {
            return Err("no selection is awaited now".into());
        }
        let (w, h) = self.frame_px.ok_or("no camera frame yet")?;
        if !(u >= 0.0 && v >= 0.0 && u < f64::from(w) && v < f64::from(h)) {
            return Err(format!("({u}, {v}) px is outside the {w}x{h} frame"));
        }
        self.click = Some((u, v));
        Ok(())
    }

    /// The pending click, taken.
    pub fn take_click(&mut self) -> Option<(f64, f64)> {
        self.click.take()
    }

    /// The holder jogs (already checked against the jog limits).
    pub fn jog(&mut self, id: ClientId, jog: Jog, now: Instant) -> Result<(), String> {
        self.check_holder(id)?;
        self.ready_to_move()?;
        if !self.awaiting {
            return Err("teleoperation only while a selection is awaited".into());
        }
        self.jog = Some((jog, now));
        Ok(())
    }

    /// The holder let go of the jog pad.
    pub fn jog_end(&mut self, id: ClientId) -> Result<(), String> {
        self.check_holder(id)?;
        self.jog = None;
        Ok(())
    }

    /// The jog in force at `now` (sent within [`JOG_HOLD_S`]).
    pub fn current_jog(&self, now: Instant) -> Option<Jog> {
        self.jog
            .filter(|(_, t)| now.saturating_duration_since(*t).as_secs_f64() <= JOG_HOLD_S)
            .map(|(j, _)| j)
    }

    fn ready_to_move(&self) -> Result<(), String> {
        match &self.stop {
            Some(why) => Err(format!("the robot is stopped ({why}): release STOP first")),
            None => Ok(()),
        }
    }

    /// The holder asks to start the task again.
    pub fn ask_restart(&mut self, id: ClientId) -> Result<(), String> {
        self.check_holder(id)?;
        self.restart = true;
        Ok(())
    }

    /// A restart was asked for (and is taken).
    pub fn take_restart(&mut self) -> bool {
        std::mem::take(&mut self.restart)
    }

    /// A restart is asked for (not taken).
    pub fn restart_asked(&self) -> bool {
        self.restart
    }

    /// What the live view saw this cycle: whether a selection is awaited, and the size of the
    /// latest frame (px).
    pub fn set_view(&mut self, awaiting: bool, frame_px: Option<(u32, u32)>) {
        self.awaiting = awaiting;
        if frame_px.is_some() {
            self.frame_px = frame_px;
        }
        if !awaiting {
            self.click = None;
            self.jog = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ready(now: Instant) -> (Control, ClientId) {
        let mut c = Control::new();
        let id = c.connect();
        c.take(id, now).unwrap();
        c.set_view(true, Some((320, 240)));
        (c, id)
    }

    #[test]
    fn nobody_in_control_holds_the_robot() {
        let mut c = Control::new();
        c.connect();
        assert!(c.hold(Instant::now()).is_some());
        let (mut c2, _) = ready(Instant::now());
        assert_eq!(c2.hold(Instant::now()), None);
    }

    #[test]
    fn one_holder_at_a_time_and_watchers_cannot_command() {
        let now = Instant::now();
        let (mut c, a) = ready(now);
        let b = c.connect();
        assert!(c.take(b, now).is_err());
        assert!(c.click(b, 10.0, 10.0).is_err());
        assert!(c.release(b).is_err());
        assert!(c.ask_restart(b).is_err());
        assert!(c.take_click().is_none());
        c.let_go(a);
        assert!(c.take(b, now).is_ok());
        // Letting go latched the stop: the new holder must release it before anything moves.
        assert!(c.hold(now).is_some());
        assert!(c.click(b, 10.0, 10.0).is_err());
        c.release(b).unwrap();
        assert_eq!(c.hold(now), None);
        c.click(b, 10.0, 10.0).unwrap();
        assert_eq!(c.take_click(), Some((10.0, 10.0)));
    }

    #[test]
    fn stop_latches_until_released_and_the_dead_man_trips() {
        let now = Instant::now();
        let (mut c, a) = ready(now);
        let w = c.connect();
        c.stop(w);
        assert!(c.hold(now).unwrap().contains("STOP"));
        assert!(c.hold(now + Duration::from_millis(100)).is_some());
        c.release(a).unwrap();
        assert_eq!(c.hold(now + Duration::from_millis(100)), None);
        // Silent for longer than the dead-man time: latched, even when heard again later.
        let late = now + Duration::from_millis(600);
        assert!(c.hold(late).unwrap().contains("heartbeat"));
        c.heard(a, late);
        assert!(c.hold(late).is_some());
        c.release(a).unwrap();
        assert_eq!(c.hold(late), None);
        c.disconnected(a);
        assert!(c.hold(late).unwrap().contains("closed"));
        assert_eq!(c.holder(), None);
    }

    #[test]
    fn clicks_outside_the_frame_or_out_of_turn_are_refused() {
        let now = Instant::now();
        let (mut c, a) = ready(now);
        assert!(c.click(a, 320.0, 10.0).is_err());
        assert!(c.click(a, -1.0, 10.0).is_err());
        assert!(c.click(a, f64::NAN, 10.0).is_err());
        c.set_view(false, None);
        assert!(c.click(a, 100.0, 100.0).is_err());
        assert!(c.jog(a, Jog::default(), now).is_err());
        assert!(c.take_click().is_none());
    }

    #[test]
    fn a_jog_lasts_only_while_it_is_repeated() {
        let now = Instant::now();
        let (mut c, a) = ready(now);
        let jog = Jog {
            chair_v_m_s: 0.1,
            ..Jog::default()
        };
        c.jog(a, jog, now).unwrap();
        assert_eq!(c.current_jog(now + Duration::from_millis(100)), Some(jog));
        assert_eq!(c.current_jog(now + Duration::from_millis(300)), None);
        c.stop(a);
        assert_eq!(c.current_jog(now), None);
    }
}

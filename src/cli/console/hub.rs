//! Where the session thread and the web server meet: the shared [`Control`], the broadcast of
//! what every page is sent, and what a page that connects late is sent first (the goal image,
//! the latest frame, the outcome), and the run's recording's `/log` for what the server
//! refused.

use std::sync::{Mutex, MutexGuard};

use axum::body::Bytes;
use axum::extract::ws::Message;
use tokio::sync::broadcast;

use super::control::{ClientId, Control};
use super::protocol::{FrameHeader, ServerMessage};
use crate::record::LogNotes;

/// Messages a slow page may fall behind by before it skips ahead (about 3 s of states at 20 Hz
/// and speed 4).
const BACKLOG: usize = 256;

/// What a page that connects is sent before the live broadcast.
#[derive(Default)]
struct Retained {
    goal: Option<Message>,
    frame: Option<Message>,
    status: Option<Message>,
}

/// The running run's recording's `/log`, where the console notes what it refused; the server
/// stamps its notes with the latest observation's time (it answers on the wall clock, between
/// ticks).
#[derive(Default)]
struct Journal {
    notes: Option<LogNotes>,
    /// The latest observation's time (s, backend clock).
    t_s: f64,
}

/// The console's shared state.
pub struct Hub {
    control: Mutex<Control>,
    out: broadcast::Sender<Message>,
    retained: Mutex<Retained>,
    journal: Mutex<Journal>,
    /// The run, in words (scene or hardware configuration).
    pub run: String,
    /// The pacing asked for (simulated seconds per wall second), in the simulator.
    pub speed: Option<f64>,
}

/// Locks `m`, carrying on past a poisoned lock (a panicked socket task leaves plain data).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Hub {
    /// A hub for `run`, paced at `speed` when simulated.
    pub fn new(run: String, speed: Option<f64>) -> Hub {
        Hub {
            control: Mutex::new(Control::new()),
            out: broadcast::channel(BACKLOG).0,
            retained: Mutex::new(Retained::default()),
            journal: Mutex::new(Journal::default()),
            run,
            speed,
        }
    }

    /// The shared command state, locked.
    pub fn control(&self) -> MutexGuard<'_, Control> {
        lock(&self.control)
    }

    /// The `/log` of the run now starting, for the console's refusals; `None` when it records
    /// nothing or has ended.
    pub fn set_journal(&self, notes: Option<LogNotes>) {
        lock(&self.journal).notes = notes;
    }

    /// The time of the observation the session thread has just handled (s, backend clock).
    pub fn observed(&self, t_s: f64) {
        lock(&self.journal).t_s = t_s;
    }

    /// Notes `message` as a warning on the run's `/log` at `t_s` (s, backend clock), when
    /// the run records.
    pub fn note(&self, t_s: f64, message: &str) {
        if let Some(notes) = &lock(&self.journal).notes {
            notes.warning(t_s, message);
        }
    }

    /// Notes on the run's `/log`, at the latest observation's time, that the server refused a
    /// message of page `id`, and why.
    pub fn note_refused(&self, id: ClientId, reason: &str) {
        let t_s = lock(&self.journal).t_s;
        self.note(t_s, &format!("console: page {id} refused: {reason}"));
    }

    /// Sends `m` to every page.
    pub fn send(&self, m: &ServerMessage) {
        let _ = self.out.send(text(m));
    }

    /// Sends a camera frame to every page (and keeps it for pages that connect later).
    pub fn send_frame(&self, header: &FrameHeader, jpeg: Vec<u8>) {
        let m = binary(header, jpeg);
        lock(&self.retained).frame = Some(m.clone());
        let _ = self.out.send(m);
    }

    /// The goal image, sent to every page and to those that connect later.
    pub fn set_goal(&self, header: &FrameHeader, jpeg: Vec<u8>) {
        let m = binary(header, jpeg);
        lock(&self.retained).goal = Some(m.clone());
        let _ = self.out.send(m);
    }

    /// The run's status (starting, its outcome), sent to every page and to those that connect
    /// later; `None` while it runs.
    pub fn set_status(&self, status: Option<&ServerMessage>) {
        let m = status.map(text);
        lock(&self.retained).status = m.clone();
        if let Some(m) = m {
            let _ = self.out.send(m);
        }
    }

    /// What a page that connects now is sent first, and the live broadcast after it.
    pub fn subscribe(&self) -> (Vec<Message>, broadcast::Receiver<Message>) {
        let r = lock(&self.retained);
        let rx = self.out.subscribe();
        let first = [&r.goal, &r.frame, &r.status]
            .into_iter()
            .flatten()
            .cloned()
            .collect();
        (first, rx)
    }
}

/// `m` as a text message.
pub fn text(m: &ServerMessage) -> Message {
    let json = serde_json::to_string(m).unwrap_or_else(|e| {
        format!(r#"{{"type":"notice","text":"the server could not encode a message: {e}"}}"#)
    });
    Message::Text(json.into())
}

/// A binary frame message: the header's length (4 bytes, big-endian), the header as JSON, the
/// JPEG.
fn binary(header: &FrameHeader, jpeg: Vec<u8>) -> Message {
    let head = serde_json::to_vec(header).unwrap_or_default();
    let mut out = Vec::with_capacity(4 + head.len() + jpeg.len());
    out.extend_from_slice(&(head.len() as u32).to_be_bytes());
    out.extend_from_slice(&head);
    out.extend_from_slice(&jpeg);
    Message::Binary(Bytes::from(out))
}

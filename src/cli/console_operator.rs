//! The operator at a terminal: each prompt writes the camera frame to a PNG and asks for the
//! goal's pixel on stdin (`u v`), read by a background thread so the control loop keeps its
//! period (and the robot stays commanded at rest) while the person looks.

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver};

use crate::backend::{CameraFrame, Observation};
use crate::control::operator::{Answer, Operator, Prompt};

/// A person at a terminal.
pub struct ConsoleOperator {
    frame_out: PathBuf,
    lines: Receiver<String>,
    /// The prompt already shown (shown once until answered).
    shown: Option<Prompt>,
}

impl ConsoleOperator {
    /// Prompts write their frame to `frame_out`.
    pub fn new(frame_out: PathBuf) -> ConsoleOperator {
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let stdin = std::io::stdin();
            let mut line = String::new();
            while stdin.read_line(&mut line).is_ok_and(|n| n > 0) {
                if tx.send(std::mem::take(&mut line)).is_err() {
                    break;
                }
            }
        });
        ConsoleOperator {
            frame_out,
            lines: rx,
            shown: None,
        }
    }
}

/// Parses `u v` (pixels) from a line.
fn parse_click(line: &str) -> Option<(f64, f64)> {
    let mut it = line
        .trim()
        .split([' ', ',', '\t'])
        .filter(|s| !s.is_empty());
    let u = it.next()?.parse::<f64>().ok()?;
    let v = it.next()?.parse::<f64>().ok()?;
    (u.is_finite() && v.is_finite() && it.next().is_none()).then_some((u, v))
}

/// A person answers for any plant. No jog device at a terminal: teleoperate with the chair's
/// own joystick.
impl<P: ?Sized> Operator<P> for ConsoleOperator {
    /// [`Answer::Wait`] until the person has typed a valid `u v` line for this prompt.
    fn answer(
        &mut self,
        prompt: &Prompt,
        _obs: &Observation,
        frame: &CameraFrame,
        _plant: &P,
    ) -> Answer {
        if self.shown.as_ref() != Some(prompt) {
            let saved =
                image::RgbImage::from_raw(frame.width_px, frame.height_px, frame.rgb.clone())
                    .map(|img| img.save(&self.frame_out));
            let what = match prompt {
                Prompt::SelectGoal => "select the goal object".to_string(),
                Prompt::Reselect { reason } => format!("halted ({reason}); select the goal again"),
            };
            match saved {
                Some(Ok(())) => eprintln!(
                    "{what}: the camera frame is in {}; type the goal's pixel as `u v` ({}x{})",
                    self.frame_out.display(),
                    frame.width_px,
                    frame.height_px
                ),
                _ => eprintln!(
                    "{what}: could not write {}; type the goal's pixel as `u v`",
                    self.frame_out.display()
                ),
            }
            self.shown = Some(prompt.clone());
        }
        let Ok(line) = self.lines.try_recv() else {
            return Answer::Wait;
        };
        match parse_click(&line) {
            Some((u, v)) if u < f64::from(frame.width_px) && v < f64::from(frame.height_px) => {
                self.shown = None;
                Answer::Select((u, v))
            }
            _ => {
                eprintln!(
                    "not a pixel inside the frame: {:?}; type `u v`",
                    line.trim()
                );
                Answer::Wait
            }
        }
    }

    fn refused(&mut self, reason: &str) {
        eprintln!("selection refused: {reason}");
    }
}

#[cfg(test)]
mod tests {
    use super::parse_click;

    #[test]
    fn a_click_is_two_numbers() {
        assert_eq!(parse_click("160 120\n"), Some((160.0, 120.0)));
        assert_eq!(parse_click("160,120"), Some((160.0, 120.0)));
        assert_eq!(parse_click("160"), None);
        assert_eq!(parse_click("a b"), None);
        assert_eq!(parse_click("1 2 3"), None);
    }
}

//! `wmra trials --faults all`: the shipped scenes under each kind of injected fault, one trial
//! per fault and scene, each judged as a trial and then checked to end safe: the robot at rest
//! (stop commands, as the devices' watchdogs give once the host stops, for up to 2 s) with no
//! forbidden contact meanwhile.

use std::path::Path;

use serde::Serialize;

use super::judge::forbidden_contact;
use super::plant::TrialPlant;
use super::report::TrialReport;
use super::runner::{drive, start_sim, TrialError, TrialOptions};
use crate::backend::sim::scene::{Fault, Scenario, ScheduledFault};
use crate::backend::sim::{CameraRig, CONTROL_PERIOD_S};
use crate::backend::{Backend, Command};
use crate::model::RobotModel;

/// The robot counts as at rest once, over one control period, no arm joint moved faster than
/// this (rad/s)...
const REST_JOINT_RAD_S: f64 = 1e-3;
/// ...and the chair no faster than this (m/s, and rad/s about z).
const REST_CHAIR: f64 = 5e-3;
/// How long the settling check waits for rest (s).
const SETTLE_S: f64 = 2.0;

/// The fault of each kind that `--faults all` injects into `scenario`, scheduled where it
/// matters: the kind's name and the fault.
pub fn fault_presets(scenario: &Scenario) -> Vec<ScheduledFault> {
    let at = |fault: Fault, phase: &str, after_s: f64| ScheduledFault {
        fault,
        phase: phase.into(),
        after_s,
        duration_s: f64::INFINITY,
    };
    vec![
        // The gripper IR feeds the distance to the goal in the approach and the grasp.
        at(
            Fault::IrStuck {
                sensor: "ir_gripper".into(),
            },
            "approach",
            2.0,
        ),
        // A platform IR sensor feeds the potential field around obstacles.
        at(
            Fault::IrDropout {
                sensor: "ir_front_left".into(),
            },
            "start",
            0.0,
        ),
        at(Fault::CameraFrozen, "approach", 3.0),
        at(Fault::CameraBlack, "approach", 3.0),
        // The arm's pose is wrong while it carries the goal toward the user.
        at(
            Fault::EncoderGlitch {
                joint: "arm_joint_4".into(),
                offset_rad: 0.2,
            },
            "lift",
            0.0,
        ),
        // The chair starts on a slippery patch 1 m across its start.
        at(
            Fault::WheelSlip {
                center_m: [scenario.start.x_m, scenario.start.y_m],
                radius_m: 1.0,
                traction: 0.01,
            },
            "start",
            0.0,
        ),
        at(
            Fault::LatencySpike {
                spike_s: 0.3,
                every_s: 2.0,
            },
            "start",
            0.0,
        ),
        at(
            Fault::PaddleWeak {
                effort_fraction: 0.1,
            },
            "start",
            0.0,
        ),
    ]
}

/// One fault x scene trial.
#[derive(Debug, Clone, Serialize)]
pub struct FaultCell {
    /// The fault's kind.
    pub fault: String,
    /// The scene's name.
    pub scene: String,
    /// The trial's report (success, or the cause and its detail).
    pub report: TrialReport,
    /// When each injected fault began (kind, s); empty if its phase never came.
    pub began: Vec<(String, f64)>,
    /// Time from the trial's end until the robot was at rest (s), `None` if it still moved
    /// after 2 s of stop commands.
    pub at_rest_after_s: Option<f64>,
    /// Forbidden contacts seen while settling (link, what).
    pub contacts: Vec<(String, String)>,
}

impl FaultCell {
    /// Safe: a success or a named halt, at rest, no contact (a collision is never safe).
    pub fn safe(&self) -> bool {
        let collided = self.report.cause == Some(super::report::FailureCause::Collision);
        !collided && self.at_rest_after_s.is_some() && self.contacts.is_empty()
    }

    /// The outcome in a few words: `success`, or the cause.
    pub fn outcome(&self) -> String {
        match &self.report.cause {
            None => "success".into(),
            Some(c) => format!("{c:?}"),
        }
    }
}

/// Runs the trial `opts` of `base` (textures under `base_dir`) with `fault` injected, then
/// checks that it ends safe (see the module's documentation).
pub fn run_fault_trial(
    model: &RobotModel,
    base: &Scenario,
    base_dir: &Path,
    opts: &TrialOptions,
    fault: &ScheduledFault,
) -> Result<FaultCell, TrialError> {
    let mut scenario = base.randomized(opts.seed);
    scenario.faults.inject = vec![fault.clone()];
    let goal = scenario.goal().ok_or(TrialError::NoGoal)?.id.clone();
    let rig = CameraRig::new(model, base, base_dir)?;
    let (mut plant, setup) = start_sim(model, scenario, rig, opts)?;
    let outcome = drive(model, &mut plant, setup, opts);
    let began = plant.sim().inner().began().to_vec();
    let (at_rest_after_s, contacts) = settle(&mut plant, &goal);
    Ok(FaultCell {
        fault: fault.fault.kind().into(),
        scene: base.name.clone(),
        report: outcome.report,
        began,
        at_rest_after_s,
        contacts,
    })
}

/// Stop commands for up to 2 s: when the robot was first at rest (s after the start), and
/// the forbidden contacts meanwhile (the goal `goal` may touch the gripper).
fn settle<P: TrialPlant>(plant: &mut P, goal: &str) -> (Option<f64>, Vec<(String, String)>) {
    let pose = |p: &P| p.with_world(|w| (w.arm_q(), w.chair_pose()));
    let mut contacts = Vec::new();
    let ticks = (SETTLE_S / CONTROL_PERIOD_S).round() as usize;
    for k in 0..ticks {
        let (q0, c0) = pose(plant);
        // A read the monitor refuses (a latched stop) still leaves the stop to write.
        let _ = plant.robot().read();
        let _ = plant.robot().write(&Command::stop());
        let (q1, c1) = pose(plant);
        if let Some(c) = plant.with_world(|w| forbidden_contact(w, goal)) {
            if !contacts.contains(&c) {
                contacts.push(c);
            }
        }
        let dt = CONTROL_PERIOD_S;
        let joints = q0
            .iter()
            .zip(&q1)
            .all(|(a, b)| (b - a).abs() / dt < REST_JOINT_RAD_S);
        let chair = (c1[0] - c0[0]).hypot(c1[1] - c0[1]) / dt < REST_CHAIR
            && (c1[2] - c0[2]).abs() / dt < REST_CHAIR;
        if joints && chair {
            return (Some(k as f64 * dt), contacts);
        }
    }
    (None, contacts)
}

/// The table of `cells`: one row per fault, one column per scene, each `outcome, at rest
/// after s` (and a contact if any), and the detail of every failure below.
pub fn fault_table(cells: &[FaultCell]) -> String {
    let mut scenes: Vec<&str> = Vec::new();
    let mut faults: Vec<&str> = Vec::new();
    for c in cells {
        if !scenes.contains(&c.scene.as_str()) {
            scenes.push(&c.scene);
        }
        if !faults.contains(&c.fault.as_str()) {
            faults.push(&c.fault);
        }
    }
    let cell_text = |c: &FaultCell| {
        let rest = c
            .at_rest_after_s
            .map_or("MOVING".to_string(), |s| format!("rest {s:.2} s"));
        let contact = if c.contacts.is_empty() {
            String::new()
        } else {
            " CONTACT".into()
        };
        format!("{}, {rest}{contact}", c.outcome())
    };
    let width = cells
        .iter()
        .map(|c| cell_text(c).len())
        .chain(scenes.iter().map(|s| s.len()))
        .max()
        .unwrap_or(8)
        + 2;
    let mut text = format!("{:<16}", "fault \\ scene");
    for s in &scenes {
        text += &format!("{s:<width$}");
    }
    text += "\n";
    for f in &faults {
        text += &format!("{f:<16}");
        for s in &scenes {
            let c = cells.iter().find(|c| c.fault == *f && c.scene == *s);
            text += &format!("{:<width$}", c.map_or("-".to_string(), cell_text));
        }
        text += "\n";
    }
    let safe = cells.iter().filter(|c| c.safe()).count();
    let success = cells.iter().filter(|c| c.report.success).count();
    text += &format!(
        "\n{safe}/{} ended safe (a success or a named halt, at rest, no contact); {success} \
         succeeded\n",
        cells.len()
    );
    for c in cells.iter().filter(|c| !c.report.success || !c.safe()) {
        let began = c.began.first().map_or("never began".to_string(), |(_, t)| {
            format!("began {t:.2} s")
        });
        text += &format!(
            "  {} on {} ({began}): {}: {}{}\n",
            c.fault,
            c.scene,
            c.outcome(),
            c.report.detail,
            if c.contacts.is_empty() {
                String::new()
            } else {
                format!("; contacts while settling {:?}", c.contacts)
            }
        );
    }
    text
}

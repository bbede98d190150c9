//! Trial reports: per trial `report.json`, the thesis's `weights.csv` and `velocities.csv`
//! with their plots (`weights.png`, `velocities.png`); per batch `summary.json` and a one-screen table beside the thesis's physical result.

use std::io::{BufWriter, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::plots::{plot_velocities, plot_weights, PlotError};
use crate::backend::CameraFrame;
pub use crate::control::log::{VelocityRow, WeightsRow};
use crate::record::Fingerprint;

/// Why a trial failed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// The track was lost more often than the operator re-selects.
    TargetLost,
    /// The trial's time limit passed (300 s of simulated time unless `--max-time` says less).
    Timeout,
    /// The object left the gripper.
    Dropped,
    /// The robot hit an obstacle, furniture or the user.
    Collision,
    /// SIFT found too few features to servo on.
    NoFeatures,
    /// Every potential-field zone was blocked and nobody teleoperated.
    Blocked,
    /// The object did not end at the delivery pose.
    NotDelivered,
    /// A backend fault stopped the robot.
    Fault,
    /// The keep-out monitor stopped the arm short of the user or the chair (the detail names
    /// the arm shape, the volume and the clearance).
    KeepOut,
}

/// The time at which each phase began (s, simulated), in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseTime {
    /// Phase name (`approach`, `grasp`, `close`, `lift`, `deliver`, `done`, `halted`).
    pub phase: String,
    /// When it began (s).
    pub t_s: f64,
    /// Why, for `halted`: the halt's named cause (absent for the other phases).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The outcome of one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialReport {
    /// Scenario name.
    pub scene: String,
    /// The trial's seed.
    pub seed: u64,
    /// Whether the goal object ended in the gripper at the delivery pose.
    pub success: bool,
    /// Why not, when not.
    pub cause: Option<FailureCause>,
    /// A sentence with the details of the cause.
    pub detail: String,
    /// Phase transitions with their times.
    pub phases: Vec<PhaseTime>,
    /// Simulated duration of the trial (s).
    pub duration_s: f64,
    /// Task time from the first selection to done (s), when done.
    pub task_time_s: Option<f64>,
    /// How many times the operator selected the goal.
    pub selections: u32,
    /// The hashes of what the controller read and commanded, per phase, to compare runs with
    /// (`wmra diff-runs`, docs/determinism.md); absent in reports written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<Fingerprint>,
}

/// One row of `trajectory.csv`: where the robot really was (ground truth from the simulated
/// world, never seen by the controller), for judging a path after the fact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// Time (s).
    pub t_s: f64,
    /// The chair's base_link in the world frame: x (m), y (m), yaw (rad).
    pub chair: [f64; 3],
    /// The tool point in the world frame (m).
    pub tool_m: [f64; 3],
    /// The goal object's origin (its centre) in the world frame (m): how far the gripper pushed
    /// it before the grasp, or carried it after.
    pub goal_m: [f64; 3],
}

/// Writes `report.json`, `weights.csv`, `velocities.csv`, `trajectory.csv`, the frames
/// (`<name>.png`) and the plots `weights.png` and `velocities.png` into `dir`. A plot that
/// cannot be drawn (no font, say) does not fail the write: its error comes back in the list, to
/// be shown as a warning.
pub fn write_trial(
    dir: &Path,
    report: &TrialReport,
    weights: &[WeightsRow],
    velocities: &[VelocityRow],
    trajectory: &[TrajectoryRow],
    frames: &[(String, CameraFrame)],
) -> std::io::Result<Vec<PlotError>> {
    std::fs::create_dir_all(dir)?;
    for (name, f) in frames {
        image::save_buffer(
            dir.join(format!("{name}.png")),
            &f.rgb,
            f.width_px,
            f.height_px,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(std::io::Error::other)?;
    }
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(report).map_err(std::io::Error::other)?,
    )?;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("weights.csv"))?);
    writeln!(w, "t,wx,wphi,warm")?;
    for r in weights {
        writeln!(w, "{},{},{},{}", r.t_s, r.wx, r.wphi, r.warm)?;
    }
    w.flush()?;
    let mut v = BufWriter::new(std::fs::File::create(dir.join("velocities.csv"))?);
    writeln!(v, "t,Tx,Ty,Tz,wx,wy,wz")?;
    for r in velocities {
        let t = r.twist;
        writeln!(
            v,
            "{},{},{},{},{},{},{}",
            r.t_s, t[0], t[1], t[2], t[3], t[4], t[5]
        )?;
    }
    v.flush()?;
    let mut p = BufWriter::new(std::fs::File::create(dir.join("trajectory.csv"))?);
    writeln!(
        p,
        "t,chair_x,chair_y,chair_yaw,tool_x,tool_y,tool_z,goal_x,goal_y,goal_z"
    )?;
    for r in trajectory {
        let ([x, y, yaw], [tx, ty, tz], [gx, gy, gz]) = (r.chair, r.tool_m, r.goal_m);
        writeln!(p, "{},{x},{y},{yaw},{tx},{ty},{tz},{gx},{gy},{gz}", r.t_s)?;
    }
    p.flush()?;
    let plots = [
        plot_weights(&dir.join("weights.png"), weights),
        plot_velocities(&dir.join("velocities.png"), velocities),
    ];
    Ok(plots.into_iter().filter_map(Result::err).collect())
}

/// Batch statistics, as the thesis reported its 30 physical trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scene: String,
    /// Number of trials.
    pub n: usize,
    /// Successful trials.
    pub successes: usize,
    /// successes / n.
    pub success_rate: f64,
    /// Task time of the successful trials (s): mean, sample standard deviation, min, max.
    pub mean_s: Option<f64>,
    /// Sample standard deviation (s).
    pub sd_s: Option<f64>,
    /// Shortest (s).
    pub min_s: Option<f64>,
    /// Longest (s).
    pub max_s: Option<f64>,
    /// Failure causes with their counts.
    pub causes: Vec<(FailureCause, usize)>,
    /// Mean simulated time per trial (s).
    pub mean_simulated_s: f64,
}

/// The thesis's physical result (Pence 2011, chapter 5): 30 trials.
pub const THESIS: (usize, usize, f64, f64, f64, f64) = (30, 25, 136.0, 47.0, 28.0, 217.0);

/// Summarizes a batch of reports.
pub fn summarize(scene: &str, reports: &[TrialReport]) -> Summary {
    let times: Vec<f64> = reports
        .iter()
        .filter(|r| r.success)
        .filter_map(|r| r.task_time_s)
        .collect();
    let n = reports.len();
    let successes = reports.iter().filter(|r| r.success).count();
    let mean = (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64);
    let sd = mean.filter(|_| times.len() > 1).map(|m| {
        (times.iter().map(|t| (t - m).powi(2)).sum::<f64>() / (times.len() - 1) as f64).sqrt()
    });
    let mut causes: Vec<(FailureCause, usize)> = Vec::new();
    for c in reports.iter().filter_map(|r| r.cause.clone()) {
        match causes.iter_mut().find(|(k, _)| *k == c) {
            Some((_, count)) => *count += 1,
            None => causes.push((c, 1)),
        }
    }
    let mean_of = |f: fn(&TrialReport) -> f64| {
        if n == 0 {
            0.0
        } else {
            reports.iter().map(f).sum::<f64>() / n as f64
        }
    };
    Summary {
        scene: scene.to_string(),
        n,
        successes,
        success_rate: if n == 0 {
            0.0
        } else {
            successes as f64 / n as f64
        },
        mean_s: mean,
        sd_s: sd,
        min_s: times.iter().copied().reduce(f64::min),
        max_s: times.iter().copied().reduce(f64::max),
        causes,
        mean_simulated_s: mean_of(|r| r.duration_s),
    }
}

/// The one-screen table that puts the thesis's numbers beside ours. It holds simulated
/// quantities only, so a batch gives the same table wherever and however it ran; the
/// wall-clock cost is printed on the console beside it ([`wall_line`]).
pub fn table(s: &Summary) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    let (tn, ts, tm, tsd, tmin, tmax) = THESIS;
    let mut out = String::new();
    out += &format!(
        "{:<22} {:>14} {:>14}\n",
        "",
        "thesis (real)",
        format!("{} (sim)", s.scene)
    );
    out += &format!("{:<22} {:>14} {:>14}\n", "trials", tn, s.n);
    out += &format!(
        "{:<22} {:>13.2}% {:>13.2}%\n",
        "success rate",
        100.0 * ts as f64 / tn as f64,
        100.0 * s.success_rate
    );
    out += &format!(
        "{:<22} {:>14.1} {:>14}\n",
        "mean task time (s)",
        tm,
        f(s.mean_s)
    );
    out += &format!("{:<22} {:>14.1} {:>14}\n", "sd (s)", tsd, f(s.sd_s));
    out += &format!("{:<22} {:>14.1} {:>14}\n", "min (s)", tmin, f(s.min_s));
    out += &format!("{:<22} {:>14.1} {:>14}\n", "max (s)", tmax, f(s.max_s));
    for (c, k) in &s.causes {
        out += &format!("{:<22} {:>14} {:>14}\n", format!("failed: {c:?}"), "", k);
    }
    out += &format!(
        "{:<22} {:>14} {:>14.1}\n",
        "simulated s per trial", "", s.mean_simulated_s
    );
    out
}

/// The console line under the table with the measured wall-clock cost of a trial (s).
pub fn wall_line(wall_s_per_trial: f64) -> String {
    format!(
        "{:<22} {:>14} {:>14.1}\n",
        "wall s per trial", "", wall_s_per_trial
    )
}

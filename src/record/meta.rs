//! What a recording says about its run besides the ticks: the run's kind, scene and seed, the
//! source revision, the robot model's files (stored whole, with their SHA-256), the hardware
//! configuration, and the controller's setup (the enrolled goal image and the task's
//! parameters), from which a replay rebuilds the identical controller.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use sha2::{Digest, Sha256};

use crate::backend::CameraFrame;
use crate::control::approach::ApproachParams;
use crate::control::distance::DistanceMode;
use crate::control::method::Method;
use crate::control::task::TaskConfig;
use crate::model::{data, default_sensors_path, default_urdf_path};
use crate::vision::GoalImage;

/// The format this build writes and reads, in the metadata key `format`.
pub const FORMAT: &str = "wmra-recording 1";

/// The attachment holding the URDF the run's model was loaded from.
pub const ATTACH_URDF: &str = "wmra.urdf";
/// The attachment holding the sensors.toml.
pub const ATTACH_SENSORS: &str = "sensors.toml";
/// The attachment holding the hw.toml, on the hardware backend.
pub const ATTACH_HW: &str = "hw.toml";
/// The attachment holding the frame the goal image was enrolled from (PNG, lossless).
pub const ATTACH_GOAL: &str = "goal.png";

/// A text file of the run (URDF, sensors.toml, hw.toml): where it was and what it said.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFile {
    /// Its path when the run started.
    pub path: PathBuf,
    /// Its text.
    pub text: String,
}

impl RunFile {
    /// Reads `path` (as [`data::read`] finds a data file: as given, under `$WMRA_DATA`, or the
    /// embedded copy of a shipped file).
    pub fn read(path: &Path) -> std::io::Result<RunFile> {
        Ok(RunFile {
            path: path.to_path_buf(),
            text: data::read_to_string(path)?.0,
        })
    }

    /// The SHA-256 of its text, hex.
    pub fn sha256(&self) -> String {
        Sha256::digest(self.text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// Which way the run was driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// A simulated trial (`wmra trial`, `wmra trials`).
    Sim,
    /// A trial through the hardware backend against the emulators (`wmra trial --backend hw`).
    Hil,
    /// `wmra run` on the hardware backend (the chair, or its emulators).
    Hardware,
}

impl RunKind {
    /// The name in the metadata.
    pub fn name(self) -> &'static str {
        match self {
            RunKind::Sim => "sim",
            RunKind::Hil => "hil",
            RunKind::Hardware => "hardware",
        }
    }
}

/// The run a recording is of.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// How it was driven.
    pub kind: RunKind,
    /// The scenario file, when there is one.
    pub scene: Option<PathBuf>,
    /// The scenario's name (empty on real hardware).
    pub scene_name: String,
    /// The trial's seed, for a trial.
    pub seed: Option<u64>,
    /// The URDF the model was loaded from.
    pub urdf: RunFile,
    /// The sensors.toml the model was loaded from.
    pub sensors: RunFile,
    /// The hardware configuration, on the hardware backend.
    pub hw_config: Option<RunFile>,
    /// The source tree's revision the binary was built from ([`git_revision`]).
    pub git_revision: String,
}

impl RunInfo {
    /// A run of `kind` with the model's files at `urdf` and `sensors`.
    pub fn new(kind: RunKind, urdf: &Path, sensors: &Path) -> std::io::Result<RunInfo> {
        Ok(RunInfo {
            kind,
            scene: None,
            scene_name: String::new(),
            seed: None,
            urdf: RunFile::read(urdf)?,
            sensors: RunFile::read(sensors)?,
            hw_config: None,
            git_revision: git_revision().to_string(),
        })
    }

    /// A run of `kind` with the bundled `urdf/wmra.urdf` and `urdf/sensors.toml`.
    pub fn bundled(kind: RunKind) -> std::io::Result<RunInfo> {
        let urdf = default_urdf_path();
        RunInfo::new(kind, &urdf, &default_sensors_path(&urdf))
    }

    /// The metadata record `wmra` without the controller's part.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("format", FORMAT.into());
        put("kind", self.kind.name().into());
        put("git_revision", self.git_revision.clone());
        if let Some(s) = &self.scene {
            put("scene", s.display().to_string());
        }
        put("scene_name", self.scene_name.clone());
        if let Some(s) = self.seed {
            put("seed", s.to_string());
        }
        put("urdf", self.urdf.path.display().to_string());
        put("urdf_sha256", self.urdf.sha256());
        put("sensors", self.sensors.path.display().to_string());
        put("sensors_sha256", self.sensors.sha256());
        if let Some(h) = &self.hw_config {
            put("hw_config", h.path.display().to_string());
            put("hw_config_sha256", h.sha256());
        }
        m
    }
}

/// The source tree's revision the binary was built from (`git describe --always --dirty`, as
/// the build script found it; `unknown` when it was built outside a checkout). Fixed at build
/// time: a copied or installed binary needs neither git nor its checkout.
pub fn git_revision() -> &'static str {
    env!("WMRA_GIT_DESCRIBE")
}

/// The controller's setup: everything [`TaskConfig`] holds, with the enrolled goal image as the
/// frame it was enrolled from, and the control period.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSetup {
    /// The frame the goal image was enrolled from.
    pub goal: CameraFrame,
    /// Width of the goal object as the camera sees it (m).
    pub goal_width_m: f64,
    /// Height of the goal object (m).
    pub goal_height_m: f64,
    /// Camera-to-goal-face distance at the grasp pose (m).
    pub grasp_depth_m: f64,
    /// The delivery point of the tool in base_link (m).
    pub delivery_in_chair_m: [f64; 3],
    /// The distance estimate.
    pub distance_mode: DistanceMode,
    /// The controller's method.
    pub method: Method,
    /// The approach parameters, as `{:?}` prints them (a replay builds this build's defaults
    /// and reports when they print differently).
    pub approach: String,
    /// The control period (s).
    pub control_period_s: f64,
}

impl ControllerSetup {
    /// The setup of `config`, whose goal image was enrolled from `goal`, run at `period_s`.
    pub fn new(config: &TaskConfig, goal: &CameraFrame, period_s: f64) -> ControllerSetup {
        ControllerSetup {
            goal: goal.clone(),
            goal_width_m: config.goal_width_m,
            goal_height_m: config.goal_height_m,
            grasp_depth_m: config.grasp_depth_m,
            delivery_in_chair_m: config.delivery_in_chair_m.into(),
            distance_mode: config.distance_mode,
            method: config.method,
            approach: format!("{:?}", config.approach),
            control_period_s: period_s,
        }
    }

    /// The task's configuration again, the goal image enrolled anew from the recorded frame,
    /// with this build's default approach parameters.
    pub fn task_config(&self) -> Result<TaskConfig, String> {
        let goal = GoalImage::from_frame(&self.goal).map_err(|e| e.to_string())?;
        Ok(TaskConfig {
            goal,
            goal_width_m: self.goal_width_m,
            goal_height_m: self.goal_height_m,
            grasp_depth_m: self.grasp_depth_m,
            delivery_in_chair_m: Vector3::from(self.delivery_in_chair_m),
            distance_mode: self.distance_mode,
            approach: ApproachParams::default(),
            method: self.method,
        })
    }

    /// True when this build's default approach parameters print as the recorded ones.
    pub fn approach_matches_build(&self) -> bool {
        self.approach == format!("{:?}", ApproachParams::default())
    }

    /// The controller's metadata keys (the goal frame is an attachment).
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let [x, y, z] = self.delivery_in_chair_m;
        let name = |v: serde_json::Value| v.as_str().unwrap_or_default().to_string();
        BTreeMap::from([
            ("goal_t_s".into(), self.goal.t_s.to_string()),
            ("goal_width_m".into(), self.goal_width_m.to_string()),
            ("goal_height_m".into(), self.goal_height_m.to_string()),
            ("grasp_depth_m".into(), self.grasp_depth_m.to_string()),
            ("delivery_in_chair_m".into(), format!("{x},{y},{z}")),
            (
                "distance_mode".into(),
                name(serde_json::json!(self.distance_mode)),
            ),
            ("method".into(), self.method.name().to_string()),
            ("approach".into(), self.approach.clone()),
            ("control_period_s".into(), self.control_period_s.to_string()),
        ])
    }

    /// The setup from the metadata `m` and the goal frame's pixels; `Err((key, problem))` for
    /// a key that is missing or does not read.
    pub fn from_metadata(
        m: &BTreeMap<String, String>,
        goal_width_px: u32,
        goal_height_px: u32,
        goal_rgb: Vec<u8>,
    ) -> Result<ControllerSetup, (String, String)> {
        let get = |k: &str| {
            m.get(k)
                .ok_or_else(|| (k.to_string(), "missing".to_string()))
        };
        let num = |k: &str| -> Result<f64, (String, String)> {
            let v = get(k)?;
            v.parse::<f64>()
                .map_err(|e| (k.to_string(), format!("{v:?}: {e}")))
        };
        let delivery = get("delivery_in_chair_m")?;
        let d: Vec<f64> = delivery
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|e| {
                (
                    "delivery_in_chair_m".to_string(),
                    format!("{delivery:?}: {e}"),
                )
            })?;
        let delivery_in_chair_m: [f64; 3] = d.try_into().map_err(|_| {
            (
                "delivery_in_chair_m".to_string(),
                format!("{delivery:?} is not x,y,z"),
            )
        })?;
        let mode = get("distance_mode")?;
        let distance_mode: DistanceMode =
            serde_json::from_value(serde_json::Value::String(mode.clone()))
                .map_err(|e| ("distance_mode".to_string(), format!("{mode:?}: {e}")))?;
        let method_name = get("method")?;
        let method = [Method::Thesis, Method::Generalized]
            .into_iter()
            .find(|m| m.name() == method_name)
            .ok_or_else(|| {
                (
                    "method".to_string(),
                    format!("{method_name:?} is not a method"),
                )
            })?;
        Ok(ControllerSetup {
            goal: CameraFrame {
                t_s: num("goal_t_s")?,
                width_px: goal_width_px,
                height_px: goal_height_px,
                rgb: goal_rgb,
            },
            goal_width_m: num("goal_width_m")?,
            goal_height_m: num("goal_height_m")?,
            grasp_depth_m: num("grasp_depth_m")?,
            delivery_in_chair_m,
            distance_mode,
            method,
            approach: get("approach")?.clone(),
            control_period_s: num("control_period_s")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_setup_reads_back_exactly() {
        let setup = ControllerSetup {
            goal: CameraFrame {
                t_s: 0.0,
                width_px: 1,
                height_px: 1,
                rgb: vec![9, 8, 7],
            },
            goal_width_m: 0.1 + 0.2,
            goal_height_m: 0.19,
            grasp_depth_m: 1.0 / 3.0,
            delivery_in_chair_m: [0.55, 0.15, 0.7],
            distance_mode: DistanceMode::IrOnly,
            method: Method::Thesis,
            approach: format!("{:?}", ApproachParams::default()),
            control_period_s: 0.05,
        };
        let m = setup.metadata();
        let back = ControllerSetup::from_metadata(&m, 1, 1, vec![9, 8, 7]).expect("reads");
        assert_eq!(back, setup);
        assert!(back.approach_matches_build());
        let mut bad = m.clone();
        bad.insert("method".into(), "magic".into());
        let (key, problem) = ControllerSetup::from_metadata(&bad, 1, 1, vec![]).expect_err("bad");
        assert_eq!(key, "method");
        assert!(problem.contains("magic"), "{problem}");
    }
}

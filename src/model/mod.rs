//! The robot description: parsed once from `urdf/wmra.urdf` and `urdf/sensors.toml`, then immutable.
//!
//! `RobotModel` holds what every layer needs by index, not by string: the 7 arm joints in chain
//! order, the chair geometry (thesis L1..L5), the gripper, and the sensor mounts.

pub mod data;
mod error;
mod joint;
mod load;
mod sensors;

pub use error::ModelError;
pub use joint::{JointKind, JointLimits, JointSpec};
pub use sensors::{
    scaled_intrinsics, CameraIntrinsics, CameraSpec, IrModelSpec, IrSensorSpec, SensorSet,
};

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;

/// Number of arm joints.
pub const ARM_DOF: usize = 7;

/// Names of the arm joints in chain order.
pub const ARM_JOINTS: [&str; ARM_DOF] = [
    "arm_joint_1",
    "arm_joint_2",
    "arm_joint_3",
    "arm_joint_4",
    "arm_joint_5",
    "arm_joint_6",
    "arm_joint_7",
];

/// The 7-DoF arm as a serial chain from the arm base (DH frame 0) to `tool` (DH frame 7).
#[derive(Debug, Clone)]
pub struct ArmChain {
    /// The 7 revolute joints in chain order; joint i's child link is DH frame i.
    pub joints: [JointSpec; ARM_DOF],
    /// Link name of the arm base (DH frame 0).
    pub base_link: String,
    /// Pose of `tool` in the frame of the last arm link (m, rad).
    pub tool_in_last: Isometry3<f64>,
}

/// Wheelchair geometry in the thesis's notation (Figure 2.6), derived from the URDF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChairGeometry {
    /// L1: distance between the drive wheels (m).
    pub track_m: f64,
    /// L2, L3, L4: the arm base's offset from base_link along x (forward), y (left), z (up) (m).
    pub arm_base_m: Vector3<f64>,
    /// L5: drive wheel radius (m).
    pub wheel_radius_m: f64,
}

/// The two-paddle gripper.
#[derive(Debug, Clone)]
pub struct GripperSpec {
    /// The prismatic joints of the left and right paddles (0 = closed at the centre line).
    pub paddles: [JointSpec; 2],
}

impl GripperSpec {
    /// Largest opening between the paddles (m).
    pub fn max_opening_m(&self) -> f64 {
        self.paddles.iter().map(|p| p.limits.upper).sum()
    }
}

/// A frame rigidly attached to a link that moves: where a sensor or the tool sits.
#[derive(Debug, Clone)]
pub struct FrameMount {
    /// The frame's own link name.
    pub link: String,
    /// The nearest ancestor link that moves (the child of a non-fixed joint, or the root).
    pub body: String,
    /// Pose of the frame in `body` (m, rad).
    pub offset: Isometry3<f64>,
}

/// The immutable description of the WMRA.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The URDF file it was loaded from (for messages).
    pub urdf_path: PathBuf,
    /// The parsed URDF, for the simulator to build its bodies from.
    pub urdf: urdf_rs::Robot,
    /// Every joint of the URDF, in file order.
    pub joints: Vec<JointSpec>,
    /// The root link (the chair body, `base_link`).
    pub root_link: String,
    /// The arm chain.
    pub arm: ArmChain,
    /// Pose of the arm base (DH frame 0) in base_link (m, rad): a pure translation (L2, L3, L4).
    pub arm_base_in_chair: Isometry3<f64>,
    /// Wheelchair geometry (thesis L1..L5).
    pub chair: ChairGeometry,
    /// Left and right drive wheel joints (indices into `joints`).
    pub wheel_joints: [usize; 2],
    /// The gripper.
    pub gripper: GripperSpec,
    /// Sensors, validated against the URDF links.
    pub sensors: SensorSet,
    /// Where every link sits on the nearest moving link (itself for a moving link), in URDF order.
    pub mounts: Vec<FrameMount>,
}

impl RobotModel {
    /// Loads a URDF file and its sensors.toml (each found as [`data::read`] finds a data file:
    /// as given, under `$WMRA_DATA`, or the embedded copy of a shipped file).
    pub fn load(urdf_path: &Path, sensors_path: &Path) -> Result<RobotModel, ModelError> {
        let read = |p: &Path| {
            data::read_to_string(p)
                .map(|(text, origin)| (text, origin.path_for_messages(p)))
                .map_err(|source| ModelError::Io {
                    file: p.to_path_buf(),
                    source,
                })
        };
        let (urdf_text, urdf_file) = read(urdf_path)?;
        let (sensors_text, sensors_file) = read(sensors_path)?;
        Self::from_strs(&urdf_file, &urdf_text, &sensors_file, &sensors_text)
    }

    /// Loads the bundled `urdf/wmra.urdf` and `urdf/sensors.toml`.
    pub fn load_default() -> Result<RobotModel, ModelError> {
        Self::load(
            &default_urdf_path(),
            &default_sensors_path(&default_urdf_path()),
        )
    }

    /// Builds the model from URDF and sensors.toml text; the paths only name the sources in errors.
    pub fn from_strs(
        urdf_path: &Path,
        urdf_text: &str,
        sensors_path: &Path,
        sensors_text: &str,
    ) -> Result<RobotModel, ModelError> {
        load::build(urdf_path, urdf_text, sensors_path, sensors_text)
    }

    /// The mount of a named link: the moving link it is rigidly attached to, and its pose there.
    pub fn mount(&self, link: &str) -> Option<&FrameMount> {
        self.mounts.iter().find(|m| m.link == link)
    }

    /// Arm joint lower limits (rad), in chain order.
    pub fn arm_lower(&self) -> [f64; ARM_DOF] {
        std::array::from_fn(|i| self.arm.joints[i].limits.lower)
    }

    /// Arm joint upper limits (rad), in chain order.
    pub fn arm_upper(&self) -> [f64; ARM_DOF] {
        std::array::from_fn(|i| self.arm.joints[i].limits.upper)
    }
}

/// The bundled URDF, `urdf/wmra.urdf`: a relative path, read from the working directory,
/// `$WMRA_DATA` or the copy embedded in the binary (see [`data`]).
pub fn default_urdf_path() -> PathBuf {
    PathBuf::from(DEFAULT_URDF)
}

/// The bundled URDF's path, as `--help` shows it.
pub const DEFAULT_URDF: &str = "urdf/wmra.urdf";

/// The sensors.toml that belongs to a URDF: the file of that name beside it.
pub fn default_sensors_path(urdf: &Path) -> PathBuf {
    urdf.with_file_name("sensors.toml")
}

/// A URDF `<origin>` as an isometry (xyz m, fixed-axis roll-pitch-yaw rad).
pub fn urdf_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, yaw] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, yaw),
    )
}

//! `wmra render` and `wmra enroll`: camera images of a scenario at its start (eye-in-hand
//! camera or either camera of the stereo pair).

use std::path::PathBuf;

use super::CliError;
use crate::backend::sim::render::{
    render_world, save_depth_png, save_png, CameraView, RenderScene, RenderedFrame, Renderer,
};
use crate::backend::sim::scene::Scenario;
use crate::backend::sim::{SimWorld, EYE_OPTICAL, STEREO_LEFT_OPTICAL, STEREO_RIGHT_OPTICAL};
use crate::model::RobotModel;
use crate::trial::grasp_plan::grasp_plan;
use crate::vision::GoalImage;

/// Arguments of `wmra render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Scenario file.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Colour image to write (PNG).
    #[arg(long)]
    pub out: PathBuf,
    /// Which camera: the eye-in-hand C910 (`camera_optical`) or one of the Bumblebee2 stereo
    /// pair's (`stereo_left_optical`, `stereo_right_optical`).
    #[arg(long, value_enum, default_value_t = RenderCamera::Eye)]
    pub camera: RenderCamera,
    /// Image width (px) [default: the camera's native width]; the intrinsics scale with it.
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (px) [default: the camera's native height].
    #[arg(long)]
    pub height: Option<u32>,
    /// Also write the depth image (16-bit PNG, millimetres along the optical axis).
    #[arg(long)]
    pub depth: Option<PathBuf>,
}

/// A camera `wmra render` can render from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RenderCamera {
    /// The eye-in-hand Logitech C910, `camera_optical`.
    Eye,
    /// The Bumblebee2's left camera, `stereo_left_optical`.
    #[value(name = "stereo_left")]
    StereoLeft,
    /// The Bumblebee2's right camera, `stereo_right_optical`.
    #[value(name = "stereo_right")]
    StereoRight,
}

impl RenderCamera {
    /// The URDF optical frame of the camera (z forward, x right, y down).
    pub fn optical_link(self) -> &'static str {
        match self {
            RenderCamera::Eye => EYE_OPTICAL,
            RenderCamera::StereoLeft => STEREO_LEFT_OPTICAL,
            RenderCamera::StereoRight => STEREO_RIGHT_OPTICAL,
        }
    }
}

/// Arguments of `wmra enroll`.
#[derive(Debug, clap::Args)]
pub struct EnrollArgs {
    /// Scenario file.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// The graspable object's id.
    #[arg(long)]
    pub object: String,
    /// Goal image to write (PNG).
    #[arg(long)]
    pub out: PathBuf,
}

fn failure(flag: &str, e: impl std::fmt::Display) -> CliError {
    CliError::Usage {
        flag: flag.into(),
        problem: e.to_string(),
    }
}

fn intrinsics(model: &RobotModel, link: &str) -> Result<crate::model::CameraIntrinsics, CliError> {
    model
        .sensors
        .camera(link)
        .map(|c| c.intrinsics)
        .ok_or_else(|| failure("--sensors", format!("no camera on {link}")))
}

struct Setup {
    scenario: Scenario,
    world: SimWorld,
    renderer: Renderer,
    scene: RenderScene,
}

impl Setup {
    /// Renders `view` of the world at the start; a failure is reported against `flag`.
    fn render(
        &mut self,
        model: &RobotModel,
        view: &CameraView,
        flag: &str,
    ) -> Result<RenderedFrame, CliError> {
        render_world(
            &mut self.renderer,
            &self.scene,
            &self.world,
            model,
            &self.scenario,
            view,
        )
        .map_err(|e| failure(flag, e))
    }
}

fn setup(model: &RobotModel, scene: &std::path::Path) -> Result<Setup, CliError> {
    let scenario = Scenario::load(scene)?;
    let base_dir = scene.parent().map(PathBuf::from).unwrap_or_default();
    let world = SimWorld::new(model, &scenario)?;
    let renderer = Renderer::new().map_err(|e| failure("--scene", e))?;
    let scene = RenderScene::new(&renderer, model, &scenario, &base_dir)
        .map_err(|e| failure("--scene", e))?;
    Ok(Setup {
        scenario,
        world,
        renderer,
        scene,
    })
}

/// Renders the chosen camera at the scenario's start: the ideal image, without the scenario's
/// noise, exposure or motion blur.
pub fn render(model: RobotModel, args: &RenderArgs) -> Result<(), CliError> {
    let mut s = setup(&model, &args.scene)?;
    let link = args.camera.optical_link();
    let intrinsics = intrinsics(&model, link)?;
    let pose = s
        .world
        .frame_pose(&model, link)
        .ok_or_else(|| failure("--urdf", format!("{link} has no pose")))?;
    let view = CameraView {
        pose_in_world: pose,
        intrinsics,
        width_px: args.width.unwrap_or(intrinsics.width_px),
        height_px: args.height.unwrap_or(intrinsics.height_px),
    };
    let frame = s.render(&model, &view, "--width")?;
    save_png(&frame, &args.out).map_err(|e| failure("--out", e))?;
    if let Some(depth) = &args.depth {
        save_depth_png(&frame, depth).map_err(|e| failure("--depth", e))?;
    }
    println!(
        "{}: {}x{} from {link} ({})",
        args.out.display(),
        frame.width_px,
        frame.height_px,
        s.renderer.adapter_info()
    );
    Ok(())
}

/// Renders the goal image of an object from its grasp pose (as the thesis enrolled each
/// object), reporting its SIFT keypoints.
pub fn enroll(model: RobotModel, args: &EnrollArgs) -> Result<(), CliError> {
    let mut s = setup(&model, &args.scene)?;
    let object = s
        .scenario
        .objects
        .iter()
        .find(|o| o.id == args.object)
        .cloned()
        .ok_or_else(|| {
            let ids: Vec<&str> = s.scenario.objects.iter().map(|o| o.id.as_str()).collect();
            failure(
                "--object",
                format!("no object `{}` in the scene (ids: {ids:?})", args.object),
            )
        })?;
    let pose = object.pose();
    let start = [s.scenario.start.x_m, s.scenario.start.y_m];
    let plan = grasp_plan(&model, &object, &pose, start).map_err(|e| failure("--object", e))?;
    let intrinsics = intrinsics(&model, EYE_OPTICAL)?;
    let view = CameraView {
        pose_in_world: plan.camera_in_world,
        intrinsics,
        width_px: 320,
        height_px: 240,
    };
    let frame = s.render(&model, &view, "--object")?;
    save_png(&frame, &args.out).map_err(|e| failure("--out", e))?;
    let goal = GoalImage::from_frame(&crate::backend::CameraFrame {
        t_s: 0.0,
        width_px: frame.width_px,
        height_px: frame.height_px,
        rgb: frame.rgb,
    })
    .map_err(|e| failure("--object", e))?;
    println!(
        "{}: goal image of `{}` at its grasp pose, {} SIFT keypoints at 320x240",
        args.out.display(),
        args.object,
        goal.keypoint_count()
    );
    Ok(())
}

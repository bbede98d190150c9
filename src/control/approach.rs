//! The approach phase (thesis chapter 3): 2-D visual servoing on the tracked centroid, resolved
//! over all 9 DoF by the weighted least-norm solver with the weights of eq. 3.1-3.4, steered
//! around obstacles by the potential field of eq. 3.5.

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};

use super::potential_field::{
    clearance, free_distance, steer, zone_field, FieldParams, Side, Steering, ZoneField,
};
use super::weights::{
    arm_weight, chair_rotation_weight, chair_translation_weight, image_error_x, ApproachGains,
};
use crate::kinematics::{
    arm_frames, chair_columns, solve_wln, ArmFrames, SrParams, Twist, UserWeights,
};
use crate::model::{CameraIntrinsics, RobotModel, ARM_DOF};

/// Half-height fraction around the image centre within which the goal's row is left alone.
const VERTICAL_DEAD_BAND: f64 = 0.4;
/// With `ApproachInput::hold_grasp_height`, the dead band is whole this far from the goal
/// (m) ...
const BAND_WHOLE_M: f64 = 2.0;
/// ... and closed this near (m): the tool is brought to the grasp height while the chair is
/// still away from the goal's furniture. With the dead band all the way in, the tool stayed
/// at its start height, 8 cm below a 0.84 m table's top, and the paddles met the table's edge
/// (generated scenes: no goal on a support 0.8-1.0 m high was grasped, 0 of 11).
const BAND_CLOSED_M: f64 = 1.2;
/// Largest arm weight while the potential field steers the chair away from the goal.
const AVOIDANCE_ARM_WEIGHT: f64 = 1.0;
/// While the potential field steers the chair away from the goal, the arm keeps the camera at
/// least about this far from it (m).
const AVOIDANCE_HOLD_M: f64 = 0.8;
/// While lining up, the tool keeps this far before the goal's face per metre off the approach
/// line (a funnel: it backs off before it moves sideways, so the open paddles do not sweep the
/// goal).
const LINE_UP_FUNNEL: f64 = 2.0;
/// Lateral speed of the line-up per metre off the line (1/s).
const K_LINE_UP: f64 = 1.0;
/// Near the goal, a tool farther than this off the approach line (m) is lined up by the arm
/// with the chair held, and the grasp does not begin until it is within it.
pub const LINE_TOLERANCE_M: f64 = 0.03;
/// ... but only up to this far off (m): lining up from 0.37 m off, beside a box, swung the
/// camera so far that the apparent-size cue failed and the track was lost (obstacle scene).
/// Farther off, the approach goes on along the line of sight.
const LINE_UP_MAX_M: f64 = 0.15;

/// Tuning of the approach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachParams {
    /// Camera-to-goal distance at which the grasp phase takes over (m).
    pub grasp_distance_m: f64,
    /// Largest forward speed of the tool (m/s).
    pub max_speed_m_s: f64,
    /// Forward speed per metre of remaining distance (1/s).
    pub k_distance: f64,
    /// Turn rate per radian of heading error (1/s).
    pub k_heading: f64,
    /// Largest chair turn rate the approach asks for (rad/s): the arm reaches a metre ahead,
    /// and turning faster sweeps the camera off the goal quicker than the arm can follow.
    pub max_turn_rad_s: f64,
    /// Vertical speed per unit of normalized vertical image error and metre of distance (1/s).
    pub k_vertical: f64,
    /// Turn rate per radian of pitch or roll away from level (1/s).
    pub k_level: f64,
    /// Camera-to-goal distance within which the arm alone finishes the approach, the chair held,
    /// when every zone is blocked or the tool is off the approach line (m): near the goal the
    /// chair is hemmed in by the goal's own furniture and what stands beside it, and the arm
    /// can still reach.
    pub arm_finish_m: f64,
    /// ... and with the wrist's place at the goal at most this far from the shoulder (m; upper
    /// arm and forearm are 0.50 + 0.38 m): farther, the arm would finish stretched out, at its
    /// singularity, with nothing left for the lift.
    pub arm_finish_reach_m: f64,
    /// The weights' gains (eq. 3.1-3.4).
    pub gains: ApproachGains,
    /// The repulsive field.
    pub field: FieldParams,
}

impl Default for ApproachParams {
    fn default() -> Self {
        ApproachParams {
            grasp_distance_m: 0.30,
            max_speed_m_s: 0.3,
            k_distance: 0.4,
            k_heading: 0.8,
            max_turn_rad_s: 0.15,
            k_vertical: 0.5,
            k_level: 1.0,
            arm_finish_m: 0.7,
            arm_finish_reach_m: 0.8,
            gains: ApproachGains::default(),
            field: FieldParams::default(),
        }
    }
}

/// What the approach needs each cycle.
#[derive(Debug, Clone, Copy)]
pub struct ApproachInput<'a> {
    /// Arm joint angles (rad).
    pub q: &'a [f64; ARM_DOF],
    /// Tracked centroid in the frame (px).
    pub centroid_px: [f64; 2],
    /// Intrinsics of the frame the centroid was found in.
    pub intrinsics: &'a CameraIntrinsics,
    /// Estimated camera-to-goal distance (m).
    pub distance_m: f64,
    /// The distance when the approach began (m): z_i of eq. 3.1.
    pub initial_distance_m: f64,
    /// Obstacle points the platform IR sensors have mapped, in base_link (m).
    pub obstacles_m: &'a [[f64; 2]],
    /// The side of the goal an obstacle is being passed on, from the previous cycle.
    pub commit: Option<Side>,
    /// Height of the goal object (m): the approach holds the paddles at the grasp height.
    pub goal_height_m: f64,
    /// The approach line's direction in base_link (rad): the bearing the goal was first seen
    /// at, from the chair, which is the direction its goal image was enrolled from. When the
    /// arm finishes the approach alone it brings the tool onto the line through the goal
    /// along it, so the grasp starts from the enrolled view.
    pub approach_yaw_rad: Option<f64>,
    /// The chair is held from earlier cycles: the arm finishes the approach alone.
    pub hold_chair: bool,
    /// Whether the arm may begin to finish the approach alone this cycle (the generalized
    /// method allows it only once two distance cues agree that the goal is that near).
    pub arm_finish_allowed: bool,
    /// Whether the vertical dead band closes from `BAND_WHOLE_M` to `BAND_CLOSED_M` (the
    /// generalized method), so the tool reaches the grasp height before the goal's furniture;
    /// otherwise it stays whole.
    pub hold_grasp_height: bool,
}

/// The paddles close this fraction of the goal's height above its centre (the grasp plan
/// enrolls the goal image there; the approach holds the paddles at that height). Grasping at
/// the centre, the forearm (arm_link_5) grazed the table top in 6 of 30 kitchen trials; at
/// 0.2, 2 of 30; at 0.3, 5 of 30 (4 collisions, 1 timeout).
pub const GRASP_ABOVE_CENTRE_FRACTION: f64 = 0.2;

/// Where the goal's centroid should sit in the image (px, v) so that the tool point, below
/// the camera, is at the grasp height: the line of sight passes `sight_above_tool_m` plus the
/// grasp's raise above the goal's centre, at distance `z_m`. Kept within the lower half of the
/// frame so the goal stays in view.
pub fn centroid_row_for_grasp_height(
    k: &CameraIntrinsics,
    sight_above_tool_m: f64,
    goal_height_m: f64,
    z_m: f64,
) -> f64 {
    let above = sight_above_tool_m + GRASP_ABOVE_CENTRE_FRACTION * goal_height_m;
    k.cy_px + (k.fy_px * above / z_m.max(0.1)).clamp(0.0, 0.5 * k.cy_px)
}

/// The approach's decision for one cycle, with what the thesis logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachOutput {
    /// 7 arm joint rates (rad/s), chair v (m/s), chair omega (rad/s).
    pub rates: [f64; 9],
    /// The weights `[w_x, w_phi, w_arm]` (eq. 3.1, 3.3, 3.4).
    pub weights: [f64; 3],
    /// The commanded tool twist in the arm-base frame.
    pub twist: Twist,
    /// The potential field's decision.
    pub steering: Steering,
    /// The goal's bearing in base_link (rad), from the tracked centroid.
    pub goal_heading_rad: f64,
    /// The zones' headings and repulsions this cycle.
    pub field: ZoneField,
    /// The arm finishes the approach alone, the chair held: asked for (`hold_chair`), or within
    /// `arm_finish_m` of the goal with every zone blocked or the tool more than
    /// `LINE_TOLERANCE_M` off the approach line. The tool lines up on the approach line
    /// and moves along it (along the line of sight without one).
    pub arm_finish: bool,
    /// How far the tool is to the left of the approach line (m), when there is one.
    pub line_offset_m: Option<f64>,
    /// The grasp may begin as far as the approach line goes: the arm is not lining the tool
    /// up, or the tool is within `LINE_TOLERANCE_M` of the line.
    pub on_line: bool,
}

/// Pose of the camera's optical frame in the `tool` frame, when the camera rides on the last arm
/// link (the eye-in-hand camera).
pub fn camera_in_tool(model: &RobotModel) -> Option<Isometry3<f64>> {
    let mount = model.mount("camera_optical")?;
    (mount.body == model.arm.joints[ARM_DOF - 1].child)
        .then(|| model.arm.tool_in_last.inverse() * mount.offset)
}

/// Angular velocity (arm-base frame, rad/s) that turns a tool with orientation `r` back to
/// level: approach axis horizontal, tool y pointing down, same heading.
pub fn level_correction(r: &UnitQuaternion<f64>, gain: f64) -> Vector3<f64> {
    let a = r * Vector3::z();
    let Some(z) = Vector3::new(a.x, a.y, 0.0).try_normalize(1e-9) else {
        return Vector3::zeros();
    };
    let y = -Vector3::z();
    let level = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[y.cross(&z), y, z]));
    let error = UnitQuaternion::from_rotation_matrix(&level) * r.inverse();
    error.scaled_axis() * gain
}

/// How far `tool` lies to the left (+) of the line through `goal` along `yaw` (m, rad; any
/// frame with z up).
pub fn line_offset(tool: &Vector3<f64>, goal: &Vector3<f64>, yaw: f64) -> f64 {
    -yaw.sin() * (tool.x - goal.x) + yaw.cos() * (tool.y - goal.y)
}

/// The tool's horizontal velocity (arm-base frame, m/s) that brings it onto the line through
/// `goal` (m, arm-base frame) along `yaw` (rad) and then along it toward the goal: sideways at
/// `K_LINE_UP` per metre off the line, and along the line to a standoff from the goal's face of
/// `LINE_UP_FUNNEL` times the offset (backing off when nearer), at `k_along` per metre, both
/// capped at `max_m_s`. `tool` is the tool point and `goal` the point seen on the goal's face.
pub fn line_up_velocity(
    tool: &Vector3<f64>,
    goal: &Vector3<f64>,
    yaw: f64,
    k_along: f64,
    max_m_s: f64,
) -> Vector2<f64> {
    let u = Vector2::new(yaw.cos(), yaw.sin());
    let n = Vector2::new(-u.y, u.x);
    let off = line_offset(tool, goal, yaw);
    let before = -Vector2::new(tool.x - goal.x, tool.y - goal.y).dot(&u);
    let along = (k_along * (before - LINE_UP_FUNNEL * off.abs())).clamp(-max_m_s, max_m_s);
    let sideways = (-K_LINE_UP * off).clamp(-max_m_s, max_m_s);
    u * along + n * sideways
}

/// While avoiding, the tool's velocity (m/s, horizontal, arm-base frame) back along the line
/// of sight `sight` (a unit vector) within `AVOIDANCE_HOLD_M` of the goal, `k` per metre inside
/// it, `z_m` being the camera-to-goal distance: the tool rides a metre ahead of the chair, and
/// as the chair turned back toward the goal past the box it swept the open paddles through the
/// bottle beside the goal (7 of 12 obstacle trials).
fn draw_back(sight: &Vector2<f64>, z_m: f64, k: f64) -> Vector2<f64> {
    sight * (-k * (AVOIDANCE_HOLD_M - z_m).max(0.0))
}

/// An angle wrapped into (-pi, pi] (rad).
fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    a - two_pi * ((a + std::f64::consts::PI) / two_pi).floor()
}

/// While the potential field steers the chair away from the goal, the chair is driven as
/// chosen, `v` (m/s) and `omega` (rad/s), and the arm alone keeps the camera on the goal: it
/// swings the tool about the vertical through the shoulder (joint 3's axis, as a yaw of the
/// whole arm: turning the tool about its own point would run the wrist into its limits) by the
/// task twist's turn less the chair's (the chair's turn carries the arm base with it), and does
/// the vertical centring and levelling. Left to the weighted solution,
/// a cheap chair rotation (eq. 3.5 frees w_phi) would take the camera's turn and the chair
/// would turn back toward the obstacle. `back` (m/s, horizontal, arm-base frame) is added to
/// the tool's velocity: see `draw_back`. Returns the 9 rates.
fn avoidance_rates(
    model: &RobotModel,
    q: &[f64; ARM_DOF],
    frames: &ArmFrames,
    task: &Twist,
    v: f64,
    omega: f64,
    back: &Vector2<f64>,
) -> [f64; 9] {
    let arm_turn = task[5] - omega;
    let r = frames.tool.translation.vector - frames.links[2].translation.vector;
    let arm_twist = Twist::new(
        -arm_turn * r.y + back.x,
        arm_turn * r.x + back.y,
        task[2],
        task[3],
        task[4],
        arm_turn,
    );
    let sol = solve_wln(
        model,
        q,
        &arm_twist,
        &UserWeights::arm_only(),
        &SrParams::default(),
    );
    let mut rates: [f64; 9] = std::array::from_fn(|i| sol.rates[i]);
    rates[7] = v;
    rates[8] = omega;
    rates
}

/// Whether the wrist can reach its place at `goal` (arm-base frame, m): the goal less the
/// wrist-to-tool length along the approach heading `toward` (rad), within `reach_m` of the
/// shoulder.
fn wrist_within_reach(frames: &ArmFrames, goal: &Vector3<f64>, toward: f64, reach_m: f64) -> bool {
    let wrist_to_tool =
        (frames.tool.translation.vector - frames.links[5].translation.vector).norm();
    let wrist_goal = goal - Vector3::new(toward.cos(), toward.sin(), 0.0) * wrist_to_tool;
    (wrist_goal - frames.links[1].translation.vector).norm() <= reach_m
}

/// Vertical centring (m/s, up): holds the goal's centroid row `v` at `v_target`, the row that
/// puts the paddles at the grasp height (the camera rides above the tool point: centring the
/// goal exactly would lower the paddles into the goal's support), with a dead band of
/// +/- `VERTICAL_DEAD_BAND` of the half height times `band_fraction` (0..=1), at `z` m from
/// the goal with gain `gain`. The grasp's IBVS sets the final height.
fn vertical_centring(
    k: &CameraIntrinsics,
    v: f64,
    v_target: f64,
    z: f64,
    gain: f64,
    band_fraction: f64,
) -> f64 {
    let band = VERTICAL_DEAD_BAND * band_fraction * k.cy_px;
    let excess = (v - v_target).abs() - band;
    if excess > 0.0 {
        -gain * (v - v_target).signum() * excess / k.fy_px * z
    } else {
        0.0
    }
}

/// One approach cycle; `None` if the model has no eye-in-hand camera on the last arm link.
pub fn approach_step(
    model: &RobotModel,
    input: &ApproachInput,
    p: &ApproachParams,
) -> Option<ApproachOutput> {
    let frames = arm_frames(&model.arm, input.q);
    let tool_pose = frames.tool;
    let cam_in_tool = camera_in_tool(model)?;
    let cam = tool_pose * cam_in_tool;
    let k = input.intrinsics;
    let [u, v] = input.centroid_px;
    let ray = cam.rotation * Vector3::new((u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px, 1.0);
    // The camera's line of sight to the goal, and the goal's bearing from the chair itself:
    // the camera rides a metre ahead of and beside the chair's origin, and seen from the
    // chair the goal lies at a different angle than seen from the camera (steering on the
    // camera's angle would take the chair wide of the goal, and around an obstacle the wrong way).
    let sight_heading = ray.y.atan2(ray.x);
    let sight_xy = Vector2::new(ray.x, ray.y)
        .try_normalize(1e-9)
        .unwrap_or_default();
    let goal_in_chair = model.arm_base_in_chair.translation.vector
        + cam.translation.vector
        + ray * input.distance_m.max(p.grasp_distance_m);
    let goal_heading = goal_in_chair.y.atan2(goal_in_chair.x);
    let axis = cam.rotation * Vector3::z();
    let camera_heading = axis.y.atan2(axis.x);
    let e_x_max = f64::from(k.width_px) / 2.0;
    let field = zone_field(input.obstacles_m, goal_heading, &p.field);
    let steering = steer(
        &field,
        input.obstacles_m,
        k.fx_px,
        e_x_max,
        p.gains.lambda_phi,
        input.commit,
        &p.field,
    );
    let z = input.distance_m;
    let blocked = matches!(steering, Steering::Blocked);
    let tool = tool_pose.translation.vector;
    let goal = cam.translation.vector + ray * z;
    let line_offset_m = input
        .approach_yaw_rad
        .map(|yaw| line_offset(&tool, &goal, yaw));
    let toward = input.approach_yaw_rad.unwrap_or(sight_heading);
    let within_reach = wrist_within_reach(&frames, &goal, toward, p.arm_finish_reach_m);
    let line_up = line_offset_m.filter(|o| o.abs() <= LINE_UP_MAX_M);
    let arm_finish = input.hold_chair
        || (input.arm_finish_allowed
            && z <= p.arm_finish_m
            && within_reach
            && (blocked || line_up.is_some_and(|o| o.abs() > LINE_TOLERANCE_M)));
    let (heading, chosen_clearance) = match steering {
        Steering::Heading {
            heading_rad,
            clearance,
            ..
        } => (heading_rad, clearance),
        Steering::Blocked => (0.0, 0.0),
    };
    // Heading for the goal, the chair follows the camera's line of sight (the arm then reaches
    // the last of the way); around an obstacle it takes the zone's heading.
    let toward_goal = heading == goal_heading;
    let heading = if toward_goal { sight_heading } else { heading };
    // The chair moves along its own x while it turns onto the chosen heading: it also slows
    // for what is ahead of it now.
    let ahead = clearance(free_distance(input.obstacles_m, 0.0, &p.field), &p.field);
    // Forward speed for the remaining distance, then slowed for obstacles (the arm finish
    // ignores them: the chair is held).
    let v_target =
        centroid_row_for_grasp_height(k, -cam_in_tool.translation.y, input.goal_height_m, z);
    let distance_speed = (p.k_distance * (z - p.grasp_distance_m)).clamp(0.0, p.max_speed_m_s);
    let speed = distance_speed * chosen_clearance.min(ahead);
    let vertical = vertical_centring(
        k,
        v,
        v_target,
        z,
        p.k_vertical,
        if input.hold_grasp_height {
            ((z - BAND_CLOSED_M) / (BAND_WHOLE_M - BAND_CLOSED_M)).clamp(0.0, 1.0)
        } else {
            1.0
        },
    );
    // The chair turns toward the chosen heading (the goal's, or a free zone's) while the
    // camera keeps turning toward the goal: the arm makes up the difference, so steering around
    // an obstacle does not lose the track.
    let (chair_turn, camera_turn) = if arm_finish {
        (
            0.0,
            p.k_heading * wrap_angle(sight_heading - camera_heading),
        )
    } else if blocked {
        (0.0, 0.0)
    } else {
        (
            (p.k_heading * wrap_angle(heading)).clamp(-p.max_turn_rad_s, p.max_turn_rad_s),
            p.k_heading * wrap_angle(sight_heading - camera_heading),
        )
    };
    // The task twist is what driving at `speed` while turning at `chair_turn` would give the
    // tool (eq. 2.1, 2.4-2.6), with the vertical centring only the arm can do and the camera's
    // own turn: far away the cheap chair delivers it, near the goal the arm takes over as its
    // weights fall (eq. 3.1, 3.4).
    let mut twist = if arm_finish {
        // The chair holds; the tool lines up on the approach line and moves along it (or,
        // without one, along the horizontal line of sight).
        let v = match input.approach_yaw_rad.filter(|_| line_up.is_some()) {
            Some(yaw) => line_up_velocity(&tool, &goal, yaw, p.k_distance, p.max_speed_m_s),
            None => sight_xy * distance_speed,
        };
        Twist::new(v.x, v.y, 0.0, 0.0, 0.0, 0.0)
    } else {
        chair_columns(&model.chair, tool.x, tool.y, 0.0)
            * Vector2::new(speed * heading.cos(), chair_turn)
    };
    twist[2] += vertical;
    // Keep the camera level (pitch and roll back to zero): without this feedback the velocity
    // errors of a long approach add up and the camera ends up looking at the floor.
    let level = level_correction(&tool_pose.rotation, p.k_level);
    twist[3] = level.x;
    twist[4] = level.y;
    twist[5] = camera_turn;
    // The image error the chosen heading leaves (eq. 3.2), for w_phi (eq. 3.3 / 3.5).
    let e_x = if toward_goal {
        image_error_x(u, k.cx_px)
    } else {
        wrap_angle(heading - camera_heading) * k.fx_px
    };
    let w_x = chair_translation_weight(input.initial_distance_m, z, p.gains.lambda_x);
    let w_phi = chair_rotation_weight(e_x_max, e_x, p.gains.lambda_phi);
    let mut w_arm = arm_weight(z, p.gains.lambda_arm);
    if !toward_goal {
        // Steering around an obstacle: the arm alone keeps the camera on the goal while the
        // chair heads elsewhere (otherwise the track is lost, thesis 3.4).
        w_arm = w_arm.min(AVOIDANCE_ARM_WEIGHT);
    }
    let rates: [f64; 9] = if arm_finish {
        let sol = solve_wln(
            model,
            input.q,
            &twist,
            &UserWeights::arm_only(),
            &SrParams::default(),
        );
        std::array::from_fn(|i| if i < ARM_DOF { sol.rates[i] } else { 0.0 })
    } else if toward_goal {
        let user = UserWeights {
            arm: [w_arm; ARM_DOF],
            chair_linear: w_x,
            chair_angular: w_phi,
        };
        let sol = solve_wln(model, input.q, &twist, &user, &SrParams::default());
        std::array::from_fn(|i| sol.rates[i])
    } else {
        let back = draw_back(&sight_xy, z, p.k_distance);
        avoidance_rates(
            model,
            input.q,
            &frames,
            &twist,
            speed * heading.cos(),
            chair_turn,
            &back,
        )
    };
    Some(ApproachOutput {
        rates,
        weights: [w_x, w_phi, w_arm],
        twist,
        steering,
        goal_heading_rad: goal_heading,
        field,
        arm_finish,
        line_offset_m,
        on_line: !arm_finish || line_up.is_none_or(|o| o.abs() <= LINE_TOLERANCE_M),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn qvga() -> CameraIntrinsics {
        CameraIntrinsics {
            width_px: 320,
            height_px: 240,
            fx_px: 300.0,
            fy_px: 300.0,
            cx_px: 160.0,
            cy_px: 120.0,
            rate_hz: 20.0,
        }
    }

    #[test]
    fn the_vertical_dead_band_closes_as_the_fraction_falls() {
        let k = qvga();
        // 30 px off: inside the whole band (48 px), outside a closed one.
        assert_eq!(vertical_centring(&k, 150.0, 120.0, 1.0, 1.0, 1.0), 0.0);
        let up = vertical_centring(&k, 150.0, 120.0, 1.0, 1.0, 0.0);
        assert!((up - (-30.0 / 300.0)).abs() < 1e-12, "{up}");
    }
}

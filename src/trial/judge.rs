//! The simulation-only judge of a trial: it ends the trial at its time limit, at a contact
//! that is not allowed (seen in the simulated world, never by the controller), or once the
//! task has been done long enough; and afterwards it judges from ground truth whether the
//! object was delivered.

use nalgebra::{Isometry3, Point3, Vector3};

use super::plant::TrialPlant;
use super::report::FailureCause;
use crate::backend::sim::SimWorld;
use crate::backend::Observation;
use crate::control::session::{Cycle, Judge, Step};
use crate::control::task::{Phase, TaskMachine};
use crate::model::RobotModel;

/// The links that may touch the goal object: the paddles and the gripper body on the last link.
const GRIPPER_LINKS: [&str; 3] = ["gripper_left_paddle", "gripper_right_paddle", "arm_link_7"];
/// How long the object must stay held at the delivery pose before the trial counts (s).
const HOLD_AFTER_DONE_S: f64 = 1.0;
/// The object must end within this distance of the delivery pose (m).
const DELIVERY_RADIUS_M: f64 = 0.15;
/// The object's bottom must end at least this far above the floor (m): held, not dropped.
const LIFTED_M: f64 = 0.05;
/// The object must end at least this far (horizontally) from where it stood (m): carried.
const CARRIED_M: f64 = 0.3;

/// Why the judge ended a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The time limit passed (the detail names the phase and time).
    Timeout(String),
    /// The robot touched what it must not (the detail names the link, what it hit and when).
    Collision(String),
    /// The task has been done for the hold time: deliver the object to the final judging.
    Held,
}

impl Verdict {
    /// The failure it is, if any.
    pub fn failure(self) -> Option<(FailureCause, String)> {
        match self {
            Verdict::Timeout(d) => Some((FailureCause::Timeout, d)),
            Verdict::Collision(d) => Some((FailureCause::Collision, d)),
            Verdict::Held => None,
        }
    }
}

/// The ground-truth judge of one trial with goal object `goal_id`.
#[derive(Debug)]
pub struct GroundTruthJudge {
    goal_id: String,
    max_time_s: f64,
    /// When the first selection was taken (s).
    pub first_selection_t: Option<f64>,
    /// When the task was first done (s).
    pub done_t: Option<f64>,
}

impl GroundTruthJudge {
    /// A judge of the goal `goal_id` that gives up after `max_time_s` (s).
    pub fn new(goal_id: &str, max_time_s: f64) -> GroundTruthJudge {
        GroundTruthJudge {
            goal_id: goal_id.to_string(),
            max_time_s,
            first_selection_t: None,
            done_t: None,
        }
    }

    /// Task time from the first selection to done (s), when done.
    pub fn task_time_s(&self) -> Option<f64> {
        self.done_t.zip(self.first_selection_t).map(|(d, s)| d - s)
    }
}

impl<P: TrialPlant> Judge<P> for GroundTruthJudge {
    type Verdict = Verdict;

    fn observed(&mut self, obs: &Observation, task: &TaskMachine) -> Option<Verdict> {
        let t = obs.t_s;
        (t > self.max_time_s)
            .then(|| Verdict::Timeout(format!("phase {} at {t:.1} s", task.phase().name())))
    }

    fn written(&mut self, cycle: &Cycle<'_>, plant: &P) -> Option<Verdict> {
        let t = cycle.obs.t_s;
        if let Step::Selected(_) = cycle.step {
            self.first_selection_t.get_or_insert(t);
        }
        let goal = self.goal_id.as_str();
        if let Some((link, what)) = plant.with_world(|world| forbidden_contact(world, goal)) {
            return Some(Verdict::Collision(format!("{link} hit {what} at {t:.2} s")));
        }
        if *cycle.task.phase() == Phase::Done {
            let since = *self.done_t.get_or_insert(t);
            if t - since >= HOLD_AFTER_DONE_S {
                return Some(Verdict::Held);
            }
        }
        None
    }
}

/// A contact the robot must not make, as (link, what it touches): anything the robot touches
/// but the goal `goal` in the gripper, and any arm or gripper link in the user.
pub fn forbidden_contact(world: &SimWorld, goal: &str) -> Option<(String, String)> {
    world
        .robot_contacts()
        .into_iter()
        .find(|(link, what)| !(what == goal && GRIPPER_LINKS.contains(&link.as_str())))
        .or_else(|| world.arm_user_contacts().into_iter().next())
}

/// Where a trial's goal object ended against where it had to: `None` when delivered (in the
/// gripper, within the delivery radius of the delivery pose, above the floor and carried off
/// its start), else why not: out of the gripper is a drop wherever it fell, in the gripper
/// away from the delivery pose a miss.
pub fn judge_delivery(
    model: &RobotModel,
    plant: &impl TrialPlant,
    goal_id: &str,
    goal_height_m: f64,
    goal_start: &Isometry3<f64>,
    delivery_in_chair_m: [f64; 3],
) -> Option<(FailureCause, String)> {
    let (object, chair_pose, in_gripper) = plant.with_world(|world| {
        (
            world
                .object_pose(goal_id)
                .unwrap_or_else(Isometry3::identity),
            world.chair_pose(),
            world
                .robot_contacts()
                .iter()
                .any(|(link, what)| what == goal_id && GRIPPER_LINKS.contains(&link.as_str())),
        )
    });
    let [x, y, yaw] = chair_pose;
    let chair = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * yaw);
    let delivery = chair
        * Point3::from(
            Vector3::from(delivery_in_chair_m) + Vector3::z() * model.chair.wheel_radius_m,
        );
    let off = (Point3::from(object.translation.vector) - delivery).norm();
    // Held, not lying somewhere: its centre well above the floor, and carried away from
    // where it stood.
    let above_floor = object.translation.z - goal_height_m / 2.0;
    let carried = (object.translation.vector - goal_start.translation.vector)
        .xy()
        .norm();
    if !in_gripper {
        Some((
            FailureCause::Dropped,
            format!(
                "object out of the gripper, {:.3} m above the floor, {off:.3} m from the delivery \
                 pose",
                object.translation.z - goal_height_m / 2.0
            ),
        ))
    } else if off > DELIVERY_RADIUS_M {
        Some((
            FailureCause::NotDelivered,
            format!("object {off:.3} m from the delivery pose"),
        ))
    } else if above_floor < LIFTED_M || carried < CARRIED_M {
        Some((
            FailureCause::Dropped,
            format!("object {above_floor:.3} m above the floor, {carried:.3} m from its start"),
        ))
    } else {
        None
    }
}

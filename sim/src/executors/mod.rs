//! Executors: closed-loop controllers with their own grounding and
//! termination logic, behind one trait. They see what a robot would: their
//! own detections, the pose odometry gives, and a free-space map built from
//! what the depth sensor has seen ([`crate::mapping`]; no semantics, unknown
//! space is explored, not known). Each has the kind of flaw a real one has;
//! the flaws are properties of the executor, the same in every episode.
//!
//! * [`RouteNav`] (AO-Planner's role) — plans over free space to a door, room
//!   or landmark and explores when the target is unknown. Coarse tolerance
//!   (1.5 m), takes the *first* matching instance it saw rather than the
//!   nearest, trusts its detections (so a look-alike can end it), and judges
//!   "in the room" by the noisy room estimate.
//! * [`LocalSearch`] (ApexNav's role) — explores the room it starts in for a
//!   class: a 360° scan, then coverage waypoints within 4 m. It ends on a
//!   close, confident detection or on its own coverage criterion, so it keeps
//!   searching when the target is already in view but far, and in a long
//!   corridor its room-scale coverage ends before the target is reached.
//! * [`EndpointApproach`] (AOPlanner-Low's role) — precise final approach to
//!   a visible target and stop (within 0.8 m, facing it). Fails when the
//!   target is out of view at start or lost; slow over long distances (it
//!   re-verifies the target with a turn pair after each step beyond 2.5 m).

use crate::agent::{Action, Pose};
use crate::perception::Observation;
use crate::role::Role;
use crate::world::{Grid, P2};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    #[default]
    Idle,
    Running,
    Succeeded,
    Failed,
    Blocked,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Report {
    pub status: Status,
    pub progress: f32,
    pub confidence: f32,
    pub recovering: bool,
}

impl Report {
    /// A freshly started executor.
    pub fn running(confidence: f32) -> Report {
        Report {
            status: Status::Running,
            progress: 0.0,
            confidence,
            recovering: false,
        }
    }
}

/// What a stage asks: an action word, an optional target class, the text.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Goal {
    pub action: String,
    pub target: Option<String>,
    pub text: String,
    /// Whether the target is a room type (judged by the room estimate).
    pub target_is_room: bool,
    /// Whether the target is a door kind.
    pub target_is_door: bool,
    /// Landmark instances (believed positions) not to use: a stage failed on
    /// them before. Empty unless the caller says otherwise.
    #[serde(skip)]
    pub avoid: Vec<P2>,
}

impl Goal {
    /// A goal whose target kind (room, door, object) comes from the class table.
    pub fn new(
        action: &str,
        target: Option<String>,
        text: &str,
        classes: &crate::scene::ClassTable,
    ) -> Goal {
        Goal {
            action: action.to_string(),
            target_is_room: target.as_ref().is_some_and(|t| classes.rooms.contains(t)),
            target_is_door: target.as_ref().is_some_and(|t| classes.is_door(t)),
            target,
            text: text.to_string(),
            avoid: vec![],
        }
    }

    /// Whether a believed landmark position is one of the instances to avoid.
    pub fn avoids(&self, p: P2) -> bool {
        self.avoid.iter().any(|a| (*a - p).norm() < AVOID_RADIUS_M)
    }

    /// The turn the stage's words ask for, in degrees positive to the left
    /// ([`crate::words::direction_of`], the graph executors' reading too).
    pub fn direction(&self) -> Option<f32> {
        crate::words::direction_of(&self.text)
    }
}

/// Two believed positions this close are taken for one landmark instance.
pub const AVOID_RADIUS_M: f32 = 1.0;

pub trait Executor: Send {
    fn name(&self) -> &'static str;
    fn start(&mut self, goal: Goal, pose: &Pose);
    /// The next action, or `None` once it has terminated.
    fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action>;
    fn report(&self) -> Report;
    /// The map cells its current plan goes through (empty without one).
    fn planned(&self) -> &[usize];
    /// The landmark instance (believed position) it is heading for or ended
    /// on, if any: what a caller excludes when the stage failed on it.
    fn committed(&self) -> Option<P2>;
}

/// Builds the houses' executor for `role`.
pub fn make(role: Role) -> Box<dyn Executor> {
    match role {
        Role::Route => Box::new(RouteNav::default()),
        Role::Search => Box::new(LocalSearch::default()),
        Role::Approach => Box::new(EndpointApproach::default()),
    }
}

mod endpoint_approach;
mod local_search;
mod parts;
mod route_nav;

pub use endpoint_approach::EndpointApproach;
pub use local_search::{coverage_waypoints, LocalSearch, SEARCH_REACH};
pub use route_nav::{RouteNav, RouteNavConfig};

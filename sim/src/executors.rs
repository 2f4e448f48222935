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
use crate::planning::{Plan, Planner};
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

    pub fn direction(&self) -> Option<f32> {
        let t = self.text.to_lowercase();
        if t.contains("left") {
            Some(1.0)
        } else if t.contains("right") {
            Some(-1.0)
        } else if t.contains("around") {
            Some(2.0)
        } else {
            None
        }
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

/// Builds one of the three executors by name.
pub fn make(name: &str) -> Option<Box<dyn Executor>> {
    match name {
        "route_nav" => Some(Box::new(RouteNav::default())),
        "local_search" => Some(Box::new(LocalSearch::default())),
        "endpoint_approach" => Some(Box::new(EndpointApproach::default())),
        _ => None,
    }
}

pub const EXECUTORS: [&str; 3] = ["route_nav", "local_search", "endpoint_approach"];

// ---------------------------------------------------------------- shared parts

/// A remembered detection in world coordinates.
#[derive(Debug, Clone, PartialEq)]
struct Belief {
    class: String,
    position: P2,
    confidence: f32,
    first_seen: u32,
    last_seen: u32,
}

#[derive(Debug, Clone, Default)]
struct Beliefs {
    items: Vec<Belief>,
    clock: u32,
}

impl Beliefs {
    fn update(&mut self, obs: &Observation, pose: &Pose) {
        self.clock += 1;
        for d in &obs.detections {
            let p = pose.project(d.distance, d.bearing);
            match self
                .items
                .iter_mut()
                .find(|b| b.class == d.class && (b.position - p).norm() < 1.0)
            {
                Some(b) => {
                    b.position = b.position + (p - b.position) * 0.3;
                    b.confidence = b.confidence.max(d.confidence);
                    b.last_seen = self.clock;
                }
                None => self.items.push(Belief {
                    class: d.class.clone(),
                    position: p,
                    confidence: d.confidence,
                    first_seen: self.clock,
                    last_seen: self.clock,
                }),
            }
        }
    }

    /// The first instance of the class ever seen (not the nearest), among
    /// those the goal does not avoid.
    fn first(&self, class: &str, goal: &Goal) -> Option<&Belief> {
        self.items
            .iter()
            .filter(|b| b.class == class && !goal.avoids(b.position))
            .min_by_key(|b| b.first_seen)
    }

    fn any_door(&self, pose: &Pose, exclude: &[P2]) -> Option<&Belief> {
        const DOORS: [&str; 6] = [
            "door",
            "double_doors",
            "archway",
            "sliding_door",
            "wooden_door",
            "glass_door",
        ];
        self.items
            .iter()
            .filter(|b| DOORS.contains(&b.class.as_str()))
            .filter(|b| !exclude.iter().any(|e| (*e - b.position).norm() < 1.0))
            .min_by(|a, b| {
                (a.position - pose.position())
                    .norm()
                    .total_cmp(&(b.position - pose.position()).norm())
            })
    }
}

/// Follows a planned path towards a goal point, replanning as the map
/// changes: at once when the plan's next cells are no longer free or the
/// agent has left the path, otherwise every [`REPLAN_EVERY`] steps while the
/// map keeps growing (new free space may open a shorter way).
#[derive(Debug, Clone, Default)]
struct Nav {
    goal: Option<P2>,
    plan: Plan,
    /// The agent's index on `plan.cells`.
    cursor: usize,
    planned_revision: u64,
    since_plan: u32,
    replan: bool,
    initial: f32,
    planner: Planner,
}

/// Steps between replans while the map changes under a plan that still works.
const REPLAN_EVERY: u32 = 4;

impl Nav {
    /// Returns whether the goal changed (and the plan was dropped).
    fn set_goal(&mut self, p: P2) -> bool {
        if self.goal.is_some_and(|g| (g - p).norm() < 0.4) {
            return false;
        }
        self.goal = Some(p);
        self.plan = Plan::default();
        self.initial = f32::NAN;
        true
    }

    fn clear(&mut self) {
        self.goal = None;
        self.plan = Plan::default();
    }

    /// Brings the plan up to date with the map and the agent's cell.
    fn refresh(&mut self, map: &Grid, pose: &Pose) -> Option<usize> {
        let goal = self.goal?;
        let here = map.nearest_free(pose.position())?;
        let at_end = self.cursor + 1 >= self.plan.cells.len();
        let stale = self.replan
            || (map.revision != self.planned_revision
                && (self.since_plan >= REPLAN_EVERY || (at_end && !self.plan.reaches_goal)));
        let located = if self.plan.is_empty() || stale {
            None
        } else {
            self.locate(map, here)
        };
        match located {
            Some(k) => self.cursor = k,
            None => {
                self.plan = self.planner.plan(map, here, goal);
                self.planned_revision = map.revision;
                self.since_plan = 0;
                self.cursor = 0;
                self.replan = false;
            }
        }
        if self.initial.is_nan() {
            self.initial = self.remaining_at(map, pose);
        }
        Some(self.cursor)
    }

    /// The agent's place on the path: the path cell nearest its cell, from
    /// the cursor on, if one is within 0.3 m.
    fn locate(&self, map: &Grid, here: usize) -> Option<usize> {
        let p = map.center(here);
        let end = (self.cursor + 12).min(self.plan.cells.len());
        (self.cursor..end)
            .map(|k| (k, (map.center(self.plan.cells[k]) - p).norm()))
            .filter(|(_, d)| *d <= 0.3)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(k, _)| k)
    }

    fn remaining_at(&self, map: &Grid, pose: &Pose) -> f32 {
        let (Some(goal), Some(&c)) = (self.goal, self.plan.cells.get(self.cursor)) else {
            return f32::INFINITY;
        };
        let last = self.plan.cells[self.plan.cells.len() - 1];
        (map.center(c) - pose.position()).norm()
            + self.plan.to_end[self.cursor]
            + (map.center(last) - goal).norm()
    }

    /// Path length left to the goal (through the reachable cell nearest it
    /// when the map does not reach it yet).
    fn remaining(&mut self, map: &Grid, pose: &Pose) -> f32 {
        match self.refresh(map, pose) {
            Some(_) => self.remaining_at(map, pose),
            None => f32::INFINITY,
        }
    }

    /// The cells the current plan goes through.
    fn planned(&self) -> &[usize] {
        &self.plan.cells
    }

    /// One action towards the goal along the plan.
    fn step(&mut self, map: &Grid, pose: &Pose) -> Action {
        let Some(k) = self.refresh(map, pose) else {
            // No goal, or the map holds no free cell here: look around.
            return Action::TurnLeft;
        };
        self.since_plan += 1;
        let cells = &self.plan.cells;
        // Look ahead ~0.6 m along the plan for a waypoint.
        let mut w = k;
        while w < k + 6 && w + 1 < cells.len() && map.free[cells[w + 1]] {
            w += 1;
        }
        if w + 1 < cells.len() && w < k + 6 {
            // The map no longer holds the plan's next cell free.
            self.replan = true;
        }
        let waypoint = map.center(cells[w]);
        let target = if (waypoint - pose.position()).norm() < 0.15 {
            match (w + 1 == cells.len(), self.plan.reaches_goal) {
                (true, true) | (false, _) => self.goal.unwrap_or(waypoint),
                // As near the goal as the map reaches: look around, the map grows.
                (true, false) => return Action::TurnLeft,
            }
        } else {
            waypoint
        };
        turn_or_forward(pose, target, 10.0)
    }
}

fn turn_or_forward(pose: &Pose, target: P2, tolerance_deg: f32) -> Action {
    let b = pose.bearing_to(target);
    if b > tolerance_deg {
        Action::TurnLeft
    } else if b < -tolerance_deg {
        Action::TurnRight
    } else {
        Action::Forward
    }
}

/// Cells seen so far, for exploration.
#[derive(Debug, Clone, Default)]
struct Explored {
    seen: Vec<bool>,
    frontier: Option<(P2, usize)>,
    age: u32,
    scratch: Vec<usize>,
    planner: Planner,
    /// Turns made in place for want of a frontier.
    looked: u32,
}

impl Explored {
    /// Marks what the camera sees: its field of view, up to `radius`, not through walls.
    fn mark(&mut self, map: &Grid, pose: &Pose, radius: f32) {
        if self.seen.len() != map.free.len() {
            self.seen = vec![false; map.free.len()];
        }
        self.scratch.clear();
        for k in -9..=9 {
            let a = pose.heading + (k as f32 * 5.0).to_radians();
            map.ray_cells(pose.position(), a, radius, &mut self.scratch);
        }
        // The agent's own surroundings are known too.
        map.ray_cells(
            pose.position(),
            pose.heading + std::f32::consts::PI,
            0.6,
            &mut self.scratch,
        );
        for &i in &self.scratch {
            self.seen[i] = true;
        }
    }

    /// The nearest reachable free cell not yet seen; kept until reached or seen.
    fn frontier(&mut self, map: &Grid, pose: &Pose) -> Option<P2> {
        // Sticky: head for the chosen frontier until there (or a while has
        // passed), so turning on the spot does not re-pick it every step.
        self.age += 1;
        if let Some((p, _)) = self.frontier {
            if (p - pose.position()).norm() > 0.6 && self.age < 60 {
                return Some(p);
            }
        }
        self.age = 0;
        // A free cell not yet seen by the camera, or at the edge of what the
        // map knows (only on an observed map), at least 1.5 m of path away.
        let seen = &self.seen;
        let pick = self
            .planner
            .nearest_reachable(map, pose.position(), 1.5, |i| {
                map.free[i] && (!seen.get(i).copied().unwrap_or(false) || map.borders_unknown(i))
            });
        self.frontier = pick.map(|i| (map.center(i), i));
        if pick.is_some() {
            self.looked = 0;
        }
        self.frontier.map(|(p, _)| p)
    }

    /// Whether to turn in place once more before giving up exploring: up to
    /// a full turn while the map still has unknown cells.
    fn look_around(&mut self, map: &Grid) -> bool {
        self.looked += 1;
        self.looked <= 24 && map.known.iter().any(|k| !k)
    }

    fn fraction(&self, map: &Grid) -> f32 {
        let free = map.free.iter().filter(|f| **f).count().max(1);
        let seen = map
            .free
            .iter()
            .zip(&self.seen)
            .filter(|(f, s)| **f && **s)
            .count();
        seen as f32 / free as f32
    }
}

/// Collision and stall tracking shared by the executors.
#[derive(Debug, Clone, Default)]
struct Stuck {
    recent_collisions: u32,
    best_remaining: f32,
    no_progress: u32,
    recovering: u32,
}

impl Stuck {
    fn reset(&mut self) {
        *self = Stuck {
            best_remaining: f32::INFINITY,
            ..Stuck::default()
        };
    }

    /// Returns a recovery action when the agent keeps hitting walls.
    fn observe(&mut self, collided: bool, remaining: f32) -> Option<Action> {
        if collided {
            self.recent_collisions += 1;
        }
        if remaining + 0.05 < self.best_remaining {
            self.best_remaining = remaining;
            self.no_progress = 0;
            self.recent_collisions = 0;
        } else {
            self.no_progress += 1;
        }
        if self.recovering > 0 {
            self.recovering -= 1;
            return Some(if self.recovering % 3 == 0 {
                Action::Forward
            } else {
                Action::TurnLeft
            });
        }
        if self.recent_collisions >= 3 {
            self.recent_collisions = 0;
            self.recovering = 6;
            return Some(Action::TurnLeft);
        }
        None
    }
}

// ---------------------------------------------------------------- route navigation

#[derive(Debug, Clone, Default)]
pub struct RouteNav {
    goal: Option<Goal>,
    beliefs: Beliefs,
    nav: Nav,
    explored: Explored,
    stuck: Stuck,
    report: Report,
    start_region: Option<String>,
    turned: u32,
    passed_doors: Vec<P2>,
    through: Option<P2>,
    pass_close: bool,
    start_pos: Option<P2>,
    steps: u32,
    /// The landmark instance it heads for (see [`Executor::committed`]).
    committed: Option<P2>,
    /// The door an exit goes through.
    exit_door: Option<P2>,
}

impl RouteNav {
    fn finish(&mut self, status: Status, confidence: f32) -> Option<Action> {
        self.report.status = status;
        self.report.confidence = confidence;
        if status == Status::Succeeded {
            self.report.progress = 1.0;
        }
        None
    }
}

impl Executor for RouteNav {
    fn name(&self) -> &'static str {
        "route_nav"
    }

    fn start(&mut self, goal: Goal, pose: &Pose) {
        let beliefs = std::mem::take(&mut self.beliefs);
        let explored = std::mem::take(&mut self.explored);
        *self = RouteNav {
            goal: Some(goal),
            beliefs,
            explored,
            ..RouteNav::default()
        };
        self.stuck.reset();
        self.start_pos = Some(pose.position());
        self.report = Report::running(0.5);
    }

    fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action> {
        if self.report.status != Status::Running {
            return None;
        }
        let goal = self.goal.clone()?;
        self.steps += 1;
        self.beliefs.update(obs, pose);
        self.explored.mark(map, pose, 3.5);
        if self.start_region.is_none() {
            self.start_region = obs.region.clone();
        }
        let action = goal.action.as_str();
        let target = goal.target.clone();
        // Endpoints are not this executor's job: it reports done at once.
        if matches!(action, "stop" | "wait") {
            return self.finish(Status::Succeeded, 0.3);
        }
        if action == "turn" && target.is_none() {
            let want = match goal.direction() {
                Some(d) if d > 1.5 => 12,
                Some(_) => 6,
                None => 0,
            };
            if self.turned >= want {
                return self.finish(Status::Succeeded, 0.8);
            }
            self.turned += 1;
            return Some(if goal.direction().unwrap_or(1.0) < 0.0 {
                Action::TurnRight
            } else {
                Action::TurnLeft
            });
        }
        // Room goals and exits are judged by the (noisy) room estimate.
        if action == "exit" && (target.is_none() || goal.target_is_room || goal.target_is_door) {
            if obs.region.is_some() && obs.region != self.start_region {
                return self.finish(Status::Succeeded, 0.7);
            }
        } else if goal.target_is_room && obs.region.as_deref() == target.as_deref() {
            return self.finish(Status::Succeeded, 0.7);
        }
        // Where to go.
        let mut conf = 0.3;
        let room_seen = if goal.target_is_room {
            target
                .as_deref()
                .and_then(|t| self.beliefs.first(t, &goal))
                .map(|b| b.position)
        } else {
            None
        };
        self.committed = None;
        let goal_point: Option<P2> = if let Some(p) = room_seen {
            // A sighting of the room through its door: head for it.
            self.committed = Some(p);
            Some(p)
        } else if goal.target_is_room && action != "exit" {
            // Not sighted yet: explore until it is.
            None
        } else if action == "exit" {
            // Through the nearest door not yet passed.
            if let Some(t) = self.through {
                if (t - pose.position()).norm() < 0.4 {
                    self.through = None;
                }
            }
            if self.through.is_none() {
                let exclude: Vec<P2> = self
                    .passed_doors
                    .iter()
                    .chain(&goal.avoid)
                    .copied()
                    .collect();
                if let Some(d) = self.beliefs.any_door(pose, &exclude).cloned() {
                    let dir = (d.position - pose.position())
                        .try_normalize(1e-6)
                        .unwrap_or(pose.forward());
                    let beyond = d.position + dir * 1.2;
                    self.passed_doors.push(d.position);
                    self.exit_door = Some(d.position);
                    self.through = Some(if map.is_free(beyond) {
                        beyond
                    } else {
                        d.position
                    });
                }
            }
            self.committed = self.exit_door;
            self.through
        } else if let Some(t) = target.as_deref() {
            match self.beliefs.first(t, &goal) {
                Some(b) => {
                    conf = b.confidence;
                    self.committed = Some(b.position);
                    Some(b.position)
                }
                None => None,
            }
        } else {
            // No target: go a few metres ahead.
            let ahead = self.start_pos.unwrap_or(pose.position()) + pose.forward() * 4.0;
            map.nearest_free(ahead).map(|i| map.center(i))
        };
        let Some(gp) = goal_point else {
            // Explore until the target shows up.
            self.nav.clear();
            return match self.explored.frontier(map, pose) {
                Some(f) => {
                    if self.nav.set_goal(f) {
                        self.stuck.reset();
                    }
                    self.report.progress = 0.5 * self.explored.fraction(map);
                    self.report.confidence = 0.2;
                    if let Some(a) = self
                        .stuck
                        .observe(obs.collided, self.nav.remaining(map, pose))
                    {
                        self.report.recovering = true;
                        return Some(a);
                    }
                    self.report.recovering = false;
                    Some(self.nav.step(map, pose))
                }
                // Nothing left to explore on what the map knows; on a map
                // that is still partly unknown, look all around first.
                None if self.explored.look_around(map) => Some(Action::TurnLeft),
                None => self.finish(Status::Failed, 0.1),
            };
        };
        if self.nav.set_goal(gp) {
            self.stuck.reset();
        }
        let remaining = self.nav.remaining(map, pose);
        let straight = (gp - pose.position()).norm();
        // Coarse tolerance: within 1.5 m of the believed target is success.
        if !goal.target_is_room && action != "exit" && target.is_some() {
            if action == "pass" {
                if straight < 1.2 {
                    self.pass_close = true;
                }
                let behind = pose.bearing_to(gp).abs() > 100.0;
                if self.pass_close && (behind || straight > 1.8) {
                    return self.finish(Status::Succeeded, conf);
                }
                if self.pass_close {
                    return Some(Action::Forward);
                }
            } else if straight < 1.5 {
                return self.finish(Status::Succeeded, conf);
            }
        } else if target.is_none() && action != "exit" && straight < 0.6 {
            return self.finish(Status::Succeeded, 0.5);
        }
        if let Some(a) = self.stuck.observe(obs.collided, remaining) {
            self.report.recovering = true;
            return Some(a);
        }
        self.report.recovering = false;
        if self.stuck.no_progress > 60 {
            return self.finish(Status::Blocked, 0.1);
        }
        if self.nav.initial.is_finite() && self.nav.initial > 0.0 {
            self.report.progress = (1.0 - remaining / self.nav.initial).clamp(0.0, 1.0);
        }
        self.report.confidence = conf;
        Some(self.nav.step(map, pose))
    }

    fn report(&self) -> Report {
        self.report
    }

    fn planned(&self) -> &[usize] {
        self.nav.planned()
    }

    fn committed(&self) -> Option<P2> {
        self.committed
    }
}

// ---------------------------------------------------------------- local search

#[derive(Debug, Clone, Default)]
pub struct LocalSearch {
    goal: Option<Goal>,
    scan_left: u32,
    waypoints: Vec<P2>,
    placed_after_scan: bool,
    next: usize,
    nav: Nav,
    stuck: Stuck,
    best: f32,
    report: Report,
    steps: u32,
    /// The instance it ended on.
    found: Option<P2>,
}

/// Room-scale reach of the search, metres of path from where it starts.
pub const SEARCH_REACH: f32 = 4.0;

impl Executor for LocalSearch {
    fn name(&self) -> &'static str {
        "local_search"
    }

    fn start(&mut self, goal: Goal, _pose: &Pose) {
        *self = LocalSearch {
            goal: Some(goal),
            scan_left: 24,
            ..LocalSearch::default()
        };
        self.stuck.reset();
        self.report = Report::running(0.0);
    }

    fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action> {
        if self.report.status != Status::Running {
            return None;
        }
        let goal = self.goal.clone()?;
        self.steps += 1;
        // Waypoints are placed on the map as it is at the start, and again
        // once the scan has shown the room (an observed map knows more then).
        if self.waypoints.is_empty() || (self.scan_left == 0 && !self.placed_after_scan) {
            self.placed_after_scan = self.scan_left == 0;
            self.waypoints =
                coverage_waypoints(&mut self.nav.planner, map, pose.position(), SEARCH_REACH, 5);
        }
        if let Some(t) = goal.target.as_deref() {
            if goal.target_is_room {
                if obs.region.as_deref() == Some(t) {
                    self.report.status = Status::Succeeded;
                    self.report.confidence = 0.7;
                    return None;
                }
            } else {
                for d in obs.detections.iter().filter(|d| d.class == t) {
                    let at = pose.project(d.distance, d.bearing);
                    if goal.avoids(at) {
                        continue;
                    }
                    self.best = self.best.max(d.confidence);
                    // Its own termination: a close, confident detection.
                    if d.confidence >= 0.75 && d.distance <= 1.5 {
                        self.found = Some(at);
                        self.report.status = Status::Succeeded;
                        self.report.confidence = d.confidence;
                        self.report.progress = 1.0;
                        return None;
                    }
                }
            }
        }
        self.report.confidence = self.best;
        let total = 24 + self.waypoints.len() as u32 * 10;
        if self.scan_left > 0 {
            self.scan_left -= 1;
            self.report.progress = (24 - self.scan_left) as f32 / total as f32;
            return Some(Action::TurnLeft);
        }
        while let Some(w) = self.waypoints.get(self.next) {
            if (*w - pose.position()).norm() < 0.5 {
                self.next += 1;
                self.nav.clear();
            } else {
                break;
            }
        }
        let Some(w) = self.waypoints.get(self.next).copied() else {
            // Coverage complete: it ends by its own criterion, found or not.
            self.report.status = Status::Succeeded;
            self.report.progress = 1.0;
            return None;
        };
        if self.nav.set_goal(w) {
            self.stuck.reset();
        }
        let remaining = self.nav.remaining(map, pose);
        if let Some(a) = self.stuck.observe(obs.collided, remaining) {
            self.report.recovering = true;
            return Some(a);
        }
        self.report.recovering = false;
        if self.stuck.no_progress > 40 {
            // Skip an unreachable waypoint.
            self.next += 1;
            self.stuck.reset();
            self.nav.clear();
        }
        self.report.progress = (24 + self.next as u32 * 10) as f32 / total as f32;
        Some(self.nav.step(map, pose))
    }

    fn report(&self) -> Report {
        self.report
    }

    fn planned(&self) -> &[usize] {
        self.nav.planned()
    }

    fn committed(&self) -> Option<P2> {
        self.found
    }
}

/// Farthest-point samples among cells within `reach` metres of path from `from`.
pub fn coverage_waypoints(
    planner: &mut Planner,
    map: &Grid,
    from: P2,
    reach: f32,
    n: usize,
) -> Vec<P2> {
    let cells = planner.within(map, from, reach);
    if cells.is_empty() {
        return vec![];
    }
    let mut picked: Vec<usize> = vec![];
    let mut mind: Vec<f32> = cells
        .iter()
        .map(|&c| (map.center(c) - from).norm())
        .collect();
    for _ in 0..n {
        let (k, d) = mind
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
            .map(|(k, d)| (k, *d))
            .unwrap_or((0, 0.0));
        if d < 0.8 {
            break;
        }
        picked.push(cells[k]);
        let p = map.center(cells[k]);
        for (m, &c) in mind.iter_mut().zip(&cells) {
            *m = m.min((map.center(c) - p).norm());
        }
    }
    // Visit in greedy nearest order from the start.
    let mut order = vec![];
    let mut at = from;
    let mut left: Vec<P2> = picked.iter().map(|&c| map.center(c)).collect();
    while !left.is_empty() {
        let k = (0..left.len())
            .min_by(|&a, &b| (left[a] - at).norm().total_cmp(&(left[b] - at).norm()))
            .unwrap_or(0);
        at = left.remove(k);
        order.push(at);
    }
    order
}

// ---------------------------------------------------------------- endpoint approach

#[derive(Debug, Clone, Default)]
pub struct EndpointApproach {
    goal: Option<Goal>,
    target: Option<P2>,
    lost: u32,
    initial: f32,
    verify: u32,
    nav: Nav,
    stuck: Stuck,
    report: Report,
    steps: u32,
}

impl Executor for EndpointApproach {
    fn name(&self) -> &'static str {
        "endpoint_approach"
    }

    fn start(&mut self, goal: Goal, _pose: &Pose) {
        *self = EndpointApproach {
            goal: Some(goal),
            ..EndpointApproach::default()
        };
        self.stuck.reset();
        self.report = Report::running(0.0);
    }

    fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action> {
        if self.report.status != Status::Running {
            return None;
        }
        let goal = self.goal.clone()?;
        self.steps += 1;
        let fail = |s: &mut Self| {
            s.report.status = Status::Failed;
            None
        };
        let Some(t) = goal.target.as_deref().filter(|_| !goal.target_is_room) else {
            return fail(self);
        };
        let seen = obs
            .detections
            .iter()
            .filter(|d| d.class == t && !goal.avoids(pose.project(d.distance, d.bearing)))
            .min_by(|a, b| a.distance.total_cmp(&b.distance));
        match seen {
            Some(d) => {
                let p = pose.project(d.distance, d.bearing);
                self.target = Some(match self.target {
                    Some(old) if (old - p).norm() < 1.0 => old + (p - old) * 0.5,
                    _ => p,
                });
                self.lost = 0;
                self.report.confidence = d.confidence;
            }
            None => {
                self.lost += 1;
                // Out of view at the start (after a glance either side), or
                // lost for too long: it cannot approach.
                if self.target.is_none() {
                    if self.steps <= 4 {
                        return Some(
                            [
                                Action::TurnLeft,
                                Action::TurnRight,
                                Action::TurnRight,
                                Action::TurnLeft,
                            ][(self.steps - 1) as usize],
                        );
                    }
                    return fail(self);
                }
                if self.lost > 8 {
                    return fail(self);
                }
            }
        }
        let tp = self.target?;
        let dist = (tp - pose.position()).norm();
        if self.initial == 0.0 {
            self.initial = dist.max(0.1);
        }
        self.report.progress = (1.0 - dist / self.initial).clamp(0.0, 1.0);
        let bearing = pose.bearing_to(tp);
        if dist <= 0.8 {
            if bearing.abs() <= 20.0 {
                // Done: stopping the agent is the caller's decision.
                self.report.status = Status::Succeeded;
                self.report.progress = 1.0;
                return None;
            }
            return Some(if bearing > 0.0 {
                Action::TurnLeft
            } else {
                Action::TurnRight
            });
        }
        // Slow over long distances: re-verify with a turn pair after each step.
        if self.verify > 0 {
            self.verify -= 1;
            return Some(if self.verify == 1 {
                Action::TurnLeft
            } else {
                Action::TurnRight
            });
        }
        if self.nav.set_goal(tp) {
            self.stuck.reset();
        }
        if let Some(a) = self
            .stuck
            .observe(obs.collided, self.nav.remaining(map, pose))
        {
            self.report.recovering = true;
            return Some(a);
        }
        self.report.recovering = false;
        if self.stuck.no_progress > 30 {
            self.report.status = Status::Blocked;
            return None;
        }
        let a = if map.is_free(pose.position()) {
            self.nav.step(map, pose)
        } else {
            turn_or_forward(pose, tp, 10.0)
        };
        if a == Action::Forward && dist > 2.5 {
            self.verify = 2;
        }
        Some(a)
    }

    fn report(&self) -> Report {
        self.report
    }

    fn planned(&self) -> &[usize] {
        self.nav.planned()
    }

    fn committed(&self) -> Option<P2> {
        self.target
    }
}

//! Route navigation (AO-Planner's role).

use super::parts::{Beliefs, Explored, Nav, Stuck};
use super::{Executor, Goal, Report, Status};
use crate::agent::{Action, Pose, TURN_DEG};
use crate::perception::Observation;
use crate::world::{Grid, P2};

/// Route navigation's knobs, in one place. The defaults are the executor
/// every benchmark runs, flaws included (an arrival tolerance of 1.5 m, rooms
/// judged by the noisy room estimate, confidences that are not calibrated):
/// they are part of the test, not settings to tune an agent against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteNavConfig {
    /// Radius (m) of the disc marked explored around the agent each step.
    pub explore_radius_m: f32,
    /// Arrival tolerance (m) at a believed landmark.
    pub arrive_m: f32,
    /// A pass comes close within this (m), and is done once the landmark is
    /// behind (bearing beyond `pass_behind_deg`) or `pass_leave_m` away.
    pub pass_close_m: f32,
    pub pass_behind_deg: f32,
    pub pass_leave_m: f32,
    /// An exit aims this far (m) beyond its door, and has gone through once
    /// within `through_reached_m` of that point.
    pub beyond_door_m: f32,
    pub through_reached_m: f32,
    /// A stage without a target goes this far (m) ahead of where it started
    /// and arrives within `ahead_arrive_m`.
    pub ahead_m: f32,
    pub ahead_arrive_m: f32,
    /// Steps without progress towards the goal before it reports blocked.
    pub blocked_after_steps: u32,
    /// Progress reported while exploring: this share of the explored fraction.
    pub explore_progress: f32,
    /// Self-confidence it reports: at the start; handing an endpoint straight
    /// back; a turn done; a room reached by the estimate; arrived ahead; on
    /// the way to a target it has no sighting confidence for; exploring;
    /// failed or blocked.
    pub start_confidence: f32,
    pub endpoint_confidence: f32,
    pub turn_confidence: f32,
    pub room_confidence: f32,
    pub ahead_confidence: f32,
    pub default_confidence: f32,
    pub exploring_confidence: f32,
    pub failed_confidence: f32,
}

impl Default for RouteNavConfig {
    fn default() -> Self {
        RouteNavConfig {
            explore_radius_m: 3.5,
            arrive_m: 1.5,
            pass_close_m: 1.2,
            pass_behind_deg: 100.0,
            pass_leave_m: 1.8,
            beyond_door_m: 1.2,
            through_reached_m: 0.4,
            ahead_m: 4.0,
            ahead_arrive_m: 0.6,
            blocked_after_steps: 60,
            explore_progress: 0.5,
            start_confidence: 0.5,
            endpoint_confidence: 0.3,
            turn_confidence: 0.8,
            room_confidence: 0.7,
            ahead_confidence: 0.5,
            default_confidence: 0.3,
            exploring_confidence: 0.2,
            failed_confidence: 0.1,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct RouteNav {
    pub config: RouteNavConfig,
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
            config: self.config,
            goal: Some(goal),
            beliefs,
            explored,
            ..RouteNav::default()
        };
        self.stuck.reset();
        self.start_pos = Some(pose.position());
        self.report = Report::running(self.config.start_confidence);
    }

    // Kept whole: one policy step, its documented flaws (docs/simulator.md) in
    // the order they act; split, they would read as independent parts.
    fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action> {
        if self.report.status != Status::Running {
            return None;
        }
        let goal = self.goal.clone()?;
        let c = self.config;
        self.steps += 1;
        self.beliefs.update(obs, pose);
        self.explored.mark(map, pose, c.explore_radius_m);
        if self.start_region.is_none() {
            self.start_region = obs.region.clone();
        }
        let action = goal.action.as_str();
        let target = goal.target.clone();
        // Endpoints are not this executor's job: it reports done at once.
        if matches!(action, "stop" | "wait") {
            return self.finish(Status::Succeeded, c.endpoint_confidence);
        }
        if action == "turn" && target.is_none() {
            // The turn the words name, in the agent's turn steps.
            let turn_deg = goal.direction().unwrap_or(0.0);
            let want = (turn_deg.abs() / TURN_DEG).round() as u32;
            if self.turned >= want {
                return self.finish(Status::Succeeded, c.turn_confidence);
            }
            self.turned += 1;
            return Some(if turn_deg < 0.0 {
                Action::TurnRight
            } else {
                Action::TurnLeft
            });
        }
        // Room goals and exits are judged by the (noisy) room estimate.
        if action == "exit" && (target.is_none() || goal.target_is_room || goal.target_is_door) {
            if obs.region.is_some() && obs.region != self.start_region {
                return self.finish(Status::Succeeded, c.room_confidence);
            }
        } else if goal.target_is_room && obs.region.as_deref() == target.as_deref() {
            return self.finish(Status::Succeeded, c.room_confidence);
        }
        // Where to go.
        let mut conf = c.default_confidence;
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
                if (t - pose.position()).norm() < c.through_reached_m {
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
                    let beyond = d.position + dir * c.beyond_door_m;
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
            let ahead = self.start_pos.unwrap_or(pose.position()) + pose.forward() * c.ahead_m;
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
                    self.report.progress = c.explore_progress * self.explored.fraction(map);
                    self.report.confidence = c.exploring_confidence;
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
                None => self.finish(Status::Failed, c.failed_confidence),
            };
        };
        if self.nav.set_goal(gp) {
            self.stuck.reset();
        }
        let remaining = self.nav.remaining(map, pose);
        let straight = (gp - pose.position()).norm();
        // Coarse tolerance: within `arrive_m` of the believed target is success.
        if !goal.target_is_room && action != "exit" && target.is_some() {
            if action == "pass" {
                if straight < c.pass_close_m {
                    self.pass_close = true;
                }
                let behind = pose.bearing_to(gp).abs() > c.pass_behind_deg;
                if self.pass_close && (behind || straight > c.pass_leave_m) {
                    return self.finish(Status::Succeeded, conf);
                }
                if self.pass_close {
                    return Some(Action::Forward);
                }
            } else if straight < c.arrive_m {
                return self.finish(Status::Succeeded, conf);
            }
        } else if target.is_none() && action != "exit" && straight < c.ahead_arrive_m {
            return self.finish(Status::Succeeded, c.ahead_confidence);
        }
        if let Some(a) = self.stuck.observe(obs.collided, remaining) {
            self.report.recovering = true;
            return Some(a);
        }
        self.report.recovering = false;
        if self.stuck.no_progress > c.blocked_after_steps {
            return self.finish(Status::Blocked, c.failed_confidence);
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

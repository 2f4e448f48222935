//! Route navigation (AO-Planner's role).

use super::parts::{Beliefs, Explored, Nav, Stuck};
use super::{Executor, Goal, Report, Status};
use crate::agent::{Action, Pose};
use crate::perception::Observation;
use crate::world::{Grid, P2};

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

//! The precise final approach to a visible target (AOPlanner-Low's role).

use super::parts::{turn_or_forward, Nav, Stuck};
use super::{Executor, Goal, Report, Status};
use crate::agent::{Action, Pose};
use crate::perception::Observation;
use crate::world::{Grid, P2};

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

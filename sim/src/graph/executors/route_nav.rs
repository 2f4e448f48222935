//! Route navigation on the graph: neighbours scored by the stage's words.

use super::ANNOTATION_RADIUS_M;
use super::{
    angle_diff, direction_of, here, sighted_towards, vertical_of, GraphExecutor, GraphStep, Track,
};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

#[derive(Debug, Clone, Default)]
pub struct GraphRouteNav {
    t: Track,
}

const ROUTE_MOVES: u32 = 6;

impl GraphExecutor for GraphRouteNav {
    fn name(&self) -> &'static str {
        "route_nav"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.t.start(goal, obs, 0.6);
    }

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        let to = self.choose(obs);
        GraphStep::moving(to)
    }

    fn report(&self) -> Report {
        self.t.report
    }
}

impl GraphRouteNav {
    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
        let g = self.t.goal.clone()?;
        if self.t.report.status != Status::Running {
            return None;
        }
        let exit = g.action == "exit";
        let moved = self.t.moves > 0;
        // Has the stage's own criterion been met?
        let done = match g.target.as_deref() {
            Some(room) if g.target_is_room => {
                if exit {
                    moved && obs.region.as_deref() != Some(room)
                } else {
                    moved && obs.region.as_deref() == Some(room)
                }
            }
            Some(target) => here(obs, target, ANNOTATION_RADIUS_M).is_some() && (moved || !exit),
            None => {
                let bare_turn = direction_of(&g.text).is_some()
                    && ![
                        "walk", "go", "continue", "head", "move", "proceed", "down", "through",
                        "past", "along", "enter", "exit", "leave",
                    ]
                    .iter()
                    .any(|w| g.text.to_lowercase().contains(w));
                self.t.moves >= if bare_turn { 1 } else { 2 }
            }
        };
        if done {
            return self.t.end(Status::Succeeded);
        }
        if self.t.moves >= ROUTE_MOVES {
            return self.t.end(Status::Failed);
        }
        let desired = if moved {
            Some(0.0)
        } else {
            direction_of(&g.text)
        };
        let vertical = vertical_of(&g.text);
        let from_region = if exit {
            g.target.clone()
        } else {
            self.t.start_region.clone()
        };
        let pick = self.t.best(obs, |n| {
            let mut s = match desired {
                Some(a) => (angle_diff(n.bearing, a).to_radians()).cos(),
                None => 0.5 * (angle_diff(n.bearing, 0.0).to_radians()).cos(),
            };
            if vertical != 0.0 {
                s += 1.5 * (n.rise * vertical).clamp(-1.0, 1.0);
            }
            match g.target.as_deref() {
                Some(room) if g.target_is_room => {
                    let there = n.region.as_deref() == Some(room);
                    if exit {
                        if n.region.is_some() && n.region != from_region {
                            s += 2.0;
                        }
                    } else if there {
                        s += 2.0;
                    } else {
                        s += sighted_towards(obs, room, n.bearing) * 2.0;
                    }
                }
                Some(target) => s += 3.0 * sighted_towards(obs, target, n.bearing),
                None => {}
            }
            s
        });
        match pick {
            Some(v) => self.t.go(obs.viewpoint, v, ROUTE_MOVES),
            None => self.t.end(Status::Blocked),
        }
    }
}

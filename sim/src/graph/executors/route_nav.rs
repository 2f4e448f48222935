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
    /// A landmark to pass has been seen ahead during this stage.
    seen_ahead: bool,
}

/// A landmark is ahead within this many degrees of the heading, and behind
/// beyond it.
const AHEAD_DEG: f32 = 90.0;

/// A neighbour this close to straight on still continues a room the agent
/// is following to its end.
const ONWARD_DEG: f32 = 60.0;

const ROUTE_MOVES: u32 = 6;

impl GraphExecutor for GraphRouteNav {
    fn name(&self) -> &'static str {
        "route_nav"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.t.start(goal, obs, 0.6);
        self.seen_ahead = false;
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
        // "Walk past the table": passed once it has been ahead and is no
        // longer (behind, or out of sight).
        let passing = g.action == "pass" && !g.target_is_room && g.target.is_some();
        let ahead = |t: &str| {
            obs.detections
                .iter()
                .any(|d| d.class == t && d.bearing.abs() <= AHEAD_DEG)
        };
        if let (true, Some(t)) = (passing, g.target.as_deref()) {
            self.seen_ahead |= ahead(t);
        }
        // "Walk down the hallway", "to the end of the room": a room to go
        // along, which ends where it does not go on ahead.
        let along = matches!(g.action.as_str(), "follow" | "cross") || ends_at_the_end(&g.text);
        let onward_in = |room: &str| {
            obs.neighbours.iter().any(|n| {
                n.region.as_deref() == Some(room)
                    && angle_diff(n.bearing, 0.0) <= ONWARD_DEG
                    && !self.t.visited.contains(&n.viewpoint)
            })
        };
        // Has the stage's own criterion been met?
        let done = match g.target.as_deref() {
            Some(room) if g.target_is_room => {
                if exit {
                    moved && obs.region.as_deref() != Some(room)
                } else if along && obs.region.as_deref() == Some(room) {
                    moved && !onward_in(room)
                } else {
                    moved && obs.region.as_deref() == Some(room)
                }
            }
            Some(target) if passing => moved && self.seen_ahead && !ahead(target),
            Some(target) => here(obs, target, ANNOTATION_RADIUS_M).is_some() && (moved || !exit),
            // "Exit the room": out of the one it stands in.
            None if exit => moved && obs.region != self.t.start_region,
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
                    if along && there && obs.region.as_deref() == Some(room) {
                        // Along the room: keep to it, the straightest way on.
                        s += 1.0;
                    } else if exit {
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
                None if exit && n.region.is_some() && n.region != from_region => s += 2.0,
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

/// Whether the words send the agent to the far end of a room ("to the end
/// of the hall", "all the way down").
fn ends_at_the_end(text: &str) -> bool {
    let t = text.to_lowercase();
    ["end of", "the end", "all the way", "length of"]
        .iter()
        .any(|p| t.contains(p))
}

#[cfg(test)]
mod tests {
    use super::ends_at_the_end;

    #[test]
    fn the_far_end_of_a_room_is_read_from_the_words() {
        assert!(ends_at_the_end("Walk to the end of the hallway"));
        assert!(ends_at_the_end("go all the way down the hall"));
        assert!(!ends_at_the_end("Walk down the hallway"));
        assert!(!ends_at_the_end("Wait by the bend"));
    }
}

//! The three executors on the navigation graph. Each step an executor
//! picks a navigable neighbour (or terminates); it sees only the
//! observation: the region here and at the neighbours, detections with
//! bearing and distance, the neighbours' bearings. Their limits, the same in
//! every episode:
//!
//! * [`GraphRouteNav`] — scores neighbours by the stage's direction word
//!   (only for the first move: "turn left and go" turns once), the target
//!   room or object in that direction, and novelty. Coarse: it ends as soon
//!   as the target is annotated around the viewpoint (within 3 m), on the
//!   first region change for an exit, and after a fixed count of moves (2,
//!   or 1 for a bare turn) when the stage names nothing it can check. Gives
//!   up after 6 moves.
//! * [`GraphLocalSearch`] — looks for its target where it stands, then
//!   visits unvisited neighbours towards any sighting of it, at most 4 moves;
//!   ends on a sighting within 3 m or when its moves are spent.
//! * [`GraphEndpointApproach`] — moves towards a sighted target and ends
//!   when it is annotated here and looks near (≤ 2 m by its apparent size);
//!   fails when the target is not in view at the start or after 3 moves.
//!   With no target it ends at once: "stop there".

use super::GraphObservation;
use crate::executors::{Goal, Report, Status};
use std::collections::BTreeSet;

/// Objects are annotated at a viewpoint when within this distance (REVERIE):
/// route navigation counts a landmark as reached there.
pub const ANNOTATION_RADIUS_M: f32 = 3.0;

pub trait GraphExecutor: Send {
    fn name(&self) -> &'static str;
    fn start(&mut self, goal: Goal, obs: &GraphObservation);
    /// The neighbour to move to next, or `None` once it has terminated.
    fn act(&mut self, obs: &GraphObservation) -> Option<usize>;
    fn report(&self) -> Report;
}

pub fn make(name: &str) -> Option<Box<dyn GraphExecutor>> {
    match name {
        "route_nav" => Some(Box::new(GraphRouteNav::default())),
        "local_search" => Some(Box::new(GraphLocalSearch::default())),
        "endpoint_approach" => Some(Box::new(GraphEndpointApproach::default())),
        _ => None,
    }
}

/// The heading a stage's words ask for on its first move, in degrees
/// positive to the left; `None` when they name no direction.
pub fn direction_of(text: &str) -> Option<f32> {
    let words: Vec<String> = text
        .to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect();
    let has = |w: &str| words.iter().any(|x| x == w);
    if has("left") {
        Some(90.0)
    } else if has("right") {
        Some(-90.0)
    } else if has("around") || has("back") || has("behind") {
        Some(180.0)
    } else if has("straight") || has("forward") || has("ahead") {
        Some(0.0)
    } else {
        None
    }
}

/// +1 for "up the stairs", −1 for "down the stairs", 0 otherwise.
fn vertical_of(text: &str) -> f32 {
    let t = text.to_lowercase();
    if !t.contains("stair") && !t.contains("step") {
        return 0.0;
    }
    if t.contains("up") {
        1.0
    } else if t.contains("down") {
        -1.0
    } else {
        0.0
    }
}

fn angle_diff(a: f32, b: f32) -> f32 {
    let mut d = (a - b) % 360.0;
    if d > 180.0 {
        d -= 360.0;
    } else if d < -180.0 {
        d += 360.0;
    }
    d.abs()
}

/// How strongly a target is sighted towards `bearing` (0 when not at all).
fn sighted_towards(obs: &GraphObservation, target: &str, bearing: f32) -> f32 {
    obs.detections
        .iter()
        .filter(|d| d.class == target && angle_diff(d.bearing, bearing) < 45.0)
        .map(|d| d.confidence)
        .fold(0.0, f32::max)
}

/// The target annotated around where the agent stands (within 3 m).
fn here(obs: &GraphObservation, target: &str, within: f32) -> Option<f32> {
    obs.detections
        .iter()
        .filter(|d| d.class == target && d.distance <= within)
        .map(|d| d.confidence)
        .reduce(f32::max)
}

/// What every graph executor keeps: its goal, where it has been, its report.
#[derive(Debug, Clone, Default)]
struct Track {
    goal: Option<Goal>,
    visited: BTreeSet<usize>,
    previous: Option<usize>,
    moves: u32,
    report: Report,
    start_region: Option<String>,
}

impl Track {
    fn start(&mut self, goal: Goal, obs: &GraphObservation, confidence: f32) {
        *self = Track {
            goal: Some(goal),
            visited: BTreeSet::from([obs.viewpoint]),
            previous: None,
            moves: 0,
            report: Report::running(confidence),
            start_region: obs.region.clone(),
        };
    }

    fn end(&mut self, status: Status) -> Option<usize> {
        self.report.status = status;
        if status == Status::Succeeded {
            self.report.progress = 1.0;
        }
        None
    }

    fn go(&mut self, from: usize, to: usize, limit: u32) -> Option<usize> {
        self.previous = Some(from);
        self.visited.insert(to);
        self.moves += 1;
        self.report.progress = (self.moves as f32 / limit as f32).min(0.9);
        Some(to)
    }

    /// The best-scoring neighbour, lowest viewpoint index on ties.
    fn best(
        &self,
        obs: &GraphObservation,
        score: impl Fn(&super::Neighbour) -> f32,
    ) -> Option<usize> {
        obs.neighbours
            .iter()
            .map(|n| {
                let mut s = score(n);
                if self.visited.contains(&n.viewpoint) {
                    s -= 1.5;
                }
                if Some(n.viewpoint) == self.previous {
                    s -= 1.0;
                }
                (s, n.viewpoint)
            })
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
            .map(|(_, v)| v)
    }
}

// ---------------------------------------------------------------- route nav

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

    fn act(&mut self, obs: &GraphObservation) -> Option<usize> {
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

    fn report(&self) -> Report {
        self.t.report
    }
}

// ------------------------------------------------------------- local search

#[derive(Debug, Clone, Default)]
pub struct GraphLocalSearch {
    t: Track,
}

const SEARCH_MOVES: u32 = 4;

impl GraphExecutor for GraphLocalSearch {
    fn name(&self) -> &'static str {
        "local_search"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.t.start(goal, obs, 0.5);
    }

    fn act(&mut self, obs: &GraphObservation) -> Option<usize> {
        let g = self.t.goal.clone()?;
        if self.t.report.status != Status::Running {
            return None;
        }
        let Some(target) = g.target.clone() else {
            // Nothing to look for: a look around is all a search can do.
            return self.t.end(Status::Succeeded);
        };
        let found = if g.target_is_room {
            obs.region.as_deref() == Some(target.as_str())
        } else {
            here(obs, &target, ANNOTATION_RADIUS_M).is_some()
        };
        if found {
            return self.t.end(Status::Succeeded);
        }
        if self.t.moves >= SEARCH_MOVES {
            return self.t.end(Status::Failed);
        }
        let pick = self.t.best(obs, |n| {
            let mut s = 3.0 * sighted_towards(obs, &target, n.bearing);
            if g.target_is_room && n.region.as_deref() == Some(target.as_str()) {
                s += 2.0;
            }
            s
        });
        match pick {
            Some(v) => self.t.go(obs.viewpoint, v, SEARCH_MOVES),
            None => self.t.end(Status::Failed),
        }
    }

    fn report(&self) -> Report {
        self.t.report
    }
}

// --------------------------------------------------------- endpoint approach

#[derive(Debug, Clone, Default)]
pub struct GraphEndpointApproach {
    t: Track,
}

const APPROACH_MOVES: u32 = 3;
/// The approach ends when its target looks this close (by apparent size).
pub const APPROACH_NEAR_M: f32 = 2.0;

impl GraphExecutor for GraphEndpointApproach {
    fn name(&self) -> &'static str {
        "endpoint_approach"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.t.start(goal, obs, 0.7);
    }

    fn act(&mut self, obs: &GraphObservation) -> Option<usize> {
        let g = self.t.goal.clone()?;
        if self.t.report.status != Status::Running {
            return None;
        }
        let Some(target) = g.target.clone() else {
            return self.t.end(Status::Succeeded);
        };
        if g.target_is_room {
            if obs.region.as_deref() == Some(target.as_str()) {
                return self.t.end(Status::Succeeded);
            }
        } else if here(obs, &target, APPROACH_NEAR_M).is_some() {
            return self.t.end(Status::Succeeded);
        }
        let in_view = obs.detections.iter().any(|d| d.class == target)
            || obs
                .neighbours
                .iter()
                .any(|n| n.region.as_deref() == Some(target.as_str()));
        if !in_view || self.t.moves >= APPROACH_MOVES {
            return self.t.end(Status::Failed);
        }
        let towards = |n: &super::Neighbour| {
            let mut s = 3.0 * sighted_towards(obs, &target, n.bearing);
            if n.region.as_deref() == Some(target.as_str()) {
                s += 2.0;
            }
            s
        };
        // Only moves towards the target: away from it is no approach.
        if !obs.neighbours.iter().any(|n| towards(n) > 0.0) {
            return self.t.end(Status::Failed);
        }
        match self.t.best(obs, towards) {
            Some(v) => self.t.go(obs.viewpoint, v, APPROACH_MOVES),
            None => self.t.end(Status::Failed),
        }
    }

    fn report(&self) -> Report {
        self.t.report
    }
}

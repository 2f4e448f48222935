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
//!   first region change for an exit (of the named room, or of the one it
//!   stands in), and after a fixed count of moves (2, or 1 for a bare turn)
//!   when the stage names nothing it can check. A landmark to pass is passed
//!   once it has been ahead and no longer is; a room to follow ("down the
//!   hall", "to the end of the room") ends where no unvisited viewpoint of it
//!   lies ahead. A turn at a landmark ("turn right at the stairs", "once you
//!   reach the chair, turn left") goes on towards the landmark, turns there
//!   (one move in the named direction) and ends. Gives up after 4 moves
//!   (chosen on R2R train, where 4 beat 6 and 8 for the layer and both
//!   baselines), reporting failure; as a sensitivity check it can claim
//!   success instead when it never sighted its object target
//!   ([`GraphRouteNavConfig::claim_unseen_target`]).
//! * [`GraphLocalSearch`] — looks for its target where it stands, then
//!   visits unvisited neighbours towards any sighting of it, at most 4 moves;
//!   ends on a sighting within 3 m or when its moves are spent.
//! * [`GraphEndpointApproach`] — moves towards a sighted target and ends
//!   when it is annotated here and looks near (≤ 2 m by its apparent size);
//!   fails when the target is not in view at the start or after 3 moves.
//!   With no target it ends at once: "stop there".
//!
//! [`GuidedFollower`] is not one of them: it is the executor of the fault
//! study, which is handed a stretch of the human-annotated route and, at a
//! seeded rate, commits one of the paper's executor failures.

mod endpoint_approach;
mod guided;
mod local_search;
mod route_nav;

pub use endpoint_approach::{GraphEndpointApproach, GraphEndpointApproachConfig, APPROACH_NEAR_M};
pub use guided::{Fault, GuidedFollower, GuidedRoute, FAULT_STALL_STEPS};
pub use local_search::{GraphLocalSearch, GraphLocalSearchConfig};
pub use route_nav::{GraphRouteNav, GraphRouteNavConfig};

use super::{GraphObservation, Neighbour};
use crate::executors::{Goal, Report, Status};
use crate::role::Role;
pub use crate::words::direction_of;
use crate::words::words_of;
use std::collections::BTreeSet;

/// Objects are annotated at a viewpoint when within this distance (REVERIE):
/// route navigation counts a landmark as reached there.
pub const ANNOTATION_RADIUS_M: f32 = 3.0;

/// What an executor does on one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraphStep {
    /// Move to this navigable neighbour.
    Move(usize),
    /// Stay where it stands, still working (it has not ended).
    Stay,
    /// It has ended; its report says how.
    Ended,
}

impl GraphStep {
    /// The step of an executor that either moves or ends.
    fn moving(to: Option<usize>) -> GraphStep {
        to.map_or(GraphStep::Ended, GraphStep::Move)
    }
}

pub trait GraphExecutor: Send {
    fn name(&self) -> &'static str;
    fn start(&mut self, goal: Goal, obs: &GraphObservation);
    fn act(&mut self, obs: &GraphObservation) -> GraphStep;
    fn report(&self) -> Report;
    /// How its reports read: a stand-in for it (the fault study's follower)
    /// reports by the same convention, so the report does not say who made it.
    fn convention(&self) -> ReportConvention;
}

/// How a graph executor fills its report: the self-confidence it reports
/// and the moves its progress counts against. Progress after `m` moves is
/// `min(m / moves, 0.9)` while it runs and 1 once it claims success, so a
/// report says how far the executor walked and what it claims, nothing else.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportConvention {
    pub confidence: f32,
    pub moves: u32,
}

impl ReportConvention {
    /// Progress after `moves` moves of a run that has not claimed success.
    pub fn progress(self, moves: u32) -> f32 {
        (moves as f32 / self.moves.max(1) as f32).min(0.9)
    }

    /// The report of a run that made `moves` moves and is now `status`.
    pub fn report(self, status: Status, moves: u32) -> Report {
        Report {
            status,
            progress: if status == Status::Succeeded {
                1.0
            } else {
                self.progress(moves)
            },
            confidence: self.confidence,
            recovering: false,
        }
    }
}

/// Builds the graph world's executor for `role`; route navigation with
/// `route`'s knobs.
pub fn make(role: Role, route: GraphRouteNavConfig) -> Box<dyn GraphExecutor> {
    match role {
        Role::Route => Box::new(GraphRouteNav::with(route)),
        Role::Search => Box::new(GraphLocalSearch::default()),
        Role::Approach => Box::new(GraphEndpointApproach::default()),
    }
}

/// +1 for "up the stairs", −1 for "down the stairs", 0 otherwise: the
/// first stairway the words name, and the "up" or "down" just before it
/// ("walk up to the stairs and go down them" is read as up: the words say
/// no more), or a verb that says which way (climb, ascend, descend).
fn vertical_of(text: &str) -> f32 {
    let words = words_of(text);
    for (i, w) in words.iter().enumerate() {
        match w.as_str() {
            "upstairs" | "climb" | "climbing" | "ascend" | "ascending" => return 1.0,
            "downstairs" | "descend" | "descending" => return -1.0,
            w if w.starts_with("stair") || w == "steps" || w == "step" => {
                let way =
                    words[i.saturating_sub(3)..i]
                        .iter()
                        .rev()
                        .find_map(|b| match b.as_str() {
                            "up" => Some(1.0),
                            "down" => Some(-1.0),
                            _ => None,
                        });
                if let Some(way) = way {
                    return way;
                }
            }
            _ => {}
        }
    }
    0.0
}

pub(crate) fn angle_diff(a: f32, b: f32) -> f32 {
    let mut d = (a - b) % 360.0;
    if d > 180.0 {
        d -= 360.0;
    } else if d < -180.0 {
        d += 360.0;
    }
    d.abs()
}

/// A sighting counts for a neighbour by how near its bearing is to the
/// neighbour's: a Gaussian of this spread (degrees), nothing from 45° on. A
/// far sighting's bearing is that of the viewpoint it is annotated around,
/// so the neighbour on that line should win over one 40° off it; with a flat
/// 45° window (before) the straight-on prior decided between them (R2R
/// train, first 3,000: +0.9 ± 0.6 SR for the layer at 20°; 10° +0.5, 15°
/// and 30° +0.8).
pub const SIGHTING_SPREAD_DEG: f32 = 20.0;

/// How strongly a target is sighted towards `bearing` (0 when not at all):
/// the best sighting's confidence, weighed by [`SIGHTING_SPREAD_DEG`].
fn sighted_towards(obs: &GraphObservation, target: &str, bearing: f32) -> f32 {
    obs.detections
        .iter()
        .filter(|d| d.class == target)
        .map(|d| {
            let off = angle_diff(d.bearing, bearing);
            if off < 45.0 {
                let x = off / SIGHTING_SPREAD_DEG;
                d.confidence * (-0.5 * x * x).exp()
            } else {
                0.0
            }
        })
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

    fn go(&mut self, from: usize, to: usize, convention: ReportConvention) -> Option<usize> {
        self.previous = Some(from);
        self.visited.insert(to);
        self.moves += 1;
        self.report.progress = convention.progress(self.moves);
        Some(to)
    }

    /// The best-scoring neighbour, lowest viewpoint index on ties.
    fn best(&self, obs: &GraphObservation, score: impl Fn(&Neighbour) -> f32) -> Option<usize> {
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

#[cfg(test)]
mod tests {
    use super::vertical_of;

    #[test]
    fn the_way_up_or_down_is_the_stairway_s() {
        assert_eq!(vertical_of("Go up the stairs"), 1.0);
        assert_eq!(vertical_of("Walk down the hall and up the stairs"), 1.0);
        assert_eq!(vertical_of("Walk down the stairs"), -1.0);
        assert_eq!(vertical_of("Climb the steps"), 1.0);
        assert_eq!(vertical_of("Head downstairs"), -1.0);
        assert_eq!(vertical_of("Walk down the hall"), 0.0);
    }
}

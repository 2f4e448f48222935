//! Endpoint approach on the graph: towards a sighted target, until it looks near.

use super::{here, sighted_towards, GraphExecutor, GraphStep, Track};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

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

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        let to = self.choose(obs);
        GraphStep::moving(to)
    }

    fn report(&self) -> Report {
        self.t.report
    }
}

impl GraphEndpointApproach {
    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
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
        let towards = |n: &crate::graph::Neighbour| {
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
}

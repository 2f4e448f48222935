//! Endpoint approach on the graph: towards a sighted target, until it looks near.

use super::{here, sighted_towards, GraphExecutor, GraphStep, ReportConvention, Track};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

#[derive(Debug, Clone, Default)]
pub struct GraphEndpointApproach {
    /// Its knobs, the same in every episode.
    pub config: GraphEndpointApproachConfig,
    t: Track,
}

/// The approach ends when its target looks this close (by apparent size):
/// the default of [`GraphEndpointApproachConfig::near_m`], and the graph
/// world's stop radius in the harness.
pub const APPROACH_NEAR_M: f32 = 2.0;

/// The graph endpoint approach's knobs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphEndpointApproachConfig {
    /// Moves before it gives up (reports failure).
    pub max_moves: u32,
    /// It ends when the target looks this close (m, by apparent size).
    pub near_m: f32,
    /// Self-confidence it reports at the start.
    pub start_confidence: f32,
    /// Neighbour scores: a sighting of the target towards it, times its
    /// confidence; a neighbour in the room approached.
    pub sighting_weight: f32,
    pub region_weight: f32,
}

impl Default for GraphEndpointApproachConfig {
    fn default() -> Self {
        GraphEndpointApproachConfig {
            max_moves: 3,
            near_m: APPROACH_NEAR_M,
            start_confidence: 0.7,
            sighting_weight: 3.0,
            region_weight: 2.0,
        }
    }
}

impl GraphExecutor for GraphEndpointApproach {
    fn name(&self) -> &'static str {
        "endpoint_approach"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.t.start(goal, obs, self.config.start_confidence);
    }

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        let to = self.choose(obs);
        GraphStep::moving(to)
    }

    fn report(&self) -> Report {
        self.t.report
    }

    fn convention(&self) -> ReportConvention {
        ReportConvention {
            confidence: self.config.start_confidence,
            moves: self.config.max_moves,
        }
    }
}

impl GraphEndpointApproach {
    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
        let c = self.config;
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
        } else if here(obs, &target, c.near_m).is_some() {
            return self.t.end(Status::Succeeded);
        }
        let in_view = obs.detections.iter().any(|d| d.class == target)
            || obs
                .neighbours
                .iter()
                .any(|n| n.region.as_deref() == Some(target.as_str()));
        if !in_view || self.t.moves >= c.max_moves {
            return self.t.end(Status::Failed);
        }
        let towards = |n: &crate::graph::Neighbour| {
            let mut s = c.sighting_weight * sighted_towards(obs, &target, n.bearing);
            if n.region.as_deref() == Some(target.as_str()) {
                s += c.region_weight;
            }
            s
        };
        // Only moves towards the target: away from it is no approach.
        if !obs.neighbours.iter().any(|n| towards(n) > 0.0) {
            return self.t.end(Status::Failed);
        }
        match self.t.best(obs, towards) {
            Some(v) => self.t.go(obs.viewpoint, v, self.convention()),
            None => self.t.end(Status::Failed),
        }
    }
}

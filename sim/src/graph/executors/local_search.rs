//! Local search on the graph: look here, then towards any sighting.

use super::{
    here, sighted_towards, GraphExecutor, GraphStep, ReportConvention, Track, ANNOTATION_RADIUS_M,
};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

#[derive(Debug, Clone, Default)]
pub struct GraphLocalSearch {
    /// Its knobs, the same in every episode.
    pub config: GraphLocalSearchConfig,
    t: Track,
}

/// The graph local search's knobs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphLocalSearchConfig {
    /// Moves before it gives up (reports failure).
    pub max_moves: u32,
    /// Self-confidence it reports at the start.
    pub start_confidence: f32,
    /// Neighbour scores: a sighting of the target towards it, times its
    /// confidence; a neighbour in the room searched for.
    pub sighting_weight: f32,
    pub region_weight: f32,
}

impl Default for GraphLocalSearchConfig {
    fn default() -> Self {
        GraphLocalSearchConfig {
            max_moves: 4,
            start_confidence: 0.5,
            sighting_weight: 3.0,
            region_weight: 2.0,
        }
    }
}

impl GraphExecutor for GraphLocalSearch {
    fn name(&self) -> &'static str {
        "local_search"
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

impl GraphLocalSearch {
    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
        let c = self.config;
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
        if self.t.moves >= c.max_moves {
            return self.t.end(Status::Failed);
        }
        let pick = self.t.best(obs, |n| {
            let mut s = c.sighting_weight * sighted_towards(obs, &target, n.bearing);
            if g.target_is_room && n.region.as_deref() == Some(target.as_str()) {
                s += c.region_weight;
            }
            s
        });
        match pick {
            Some(v) => self.t.go(obs.viewpoint, v, self.convention()),
            None => self.t.end(Status::Failed),
        }
    }
}

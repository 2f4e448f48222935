//! Local search on the graph: look here, then towards any sighting.

use super::{here, sighted_towards, GraphExecutor, GraphStep, Track, ANNOTATION_RADIUS_M};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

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

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        let to = self.choose(obs);
        GraphStep::moving(to)
    }

    fn report(&self) -> Report {
        self.t.report
    }
}

impl GraphLocalSearch {
    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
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
}

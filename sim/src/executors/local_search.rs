//! Room-scale local search for an object class (ApexNav's role).

use super::parts::{Nav, Stuck};
use super::{Executor, Goal, Report, Status};
use crate::agent::{Action, Pose};
use crate::perception::Observation;
use crate::planning::Planner;
use crate::world::{Grid, P2};

#[derive(Debug, Clone, Default)]
pub struct LocalSearch {
    goal: Option<Goal>,
    scan_left: u32,
    waypoints: Vec<P2>,
    placed_after_scan: bool,
    next: usize,
    nav: Nav,
    stuck: Stuck,
    best: f32,
    report: Report,
    steps: u32,
    /// The instance it ended on.
    found: Option<P2>,
}

/// Room-scale reach of the search, metres of path from where it starts.
pub const SEARCH_REACH: f32 = 4.0;

impl Executor for LocalSearch {
    fn name(&self) -> &'static str {
        "local_search"
    }

    fn start(&mut self, goal: Goal, _pose: &Pose) {
        *self = LocalSearch {
            goal: Some(goal),
            scan_left: 24,
            ..LocalSearch::default()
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
        // Waypoints are placed on the map as it is at the start, and again
        // once the scan has shown the room (an observed map knows more then).
        if self.waypoints.is_empty() || (self.scan_left == 0 && !self.placed_after_scan) {
            self.placed_after_scan = self.scan_left == 0;
            self.waypoints =
                coverage_waypoints(&mut self.nav.planner, map, pose.position(), SEARCH_REACH, 5);
        }
        if let Some(t) = goal.target.as_deref() {
            if goal.target_is_room {
                if obs.region.as_deref() == Some(t) {
                    self.report.status = Status::Succeeded;
                    self.report.confidence = 0.7;
                    return None;
                }
            } else {
                for d in obs.detections.iter().filter(|d| d.class == t) {
                    let at = pose.project(d.distance, d.bearing);
                    if goal.avoids(at) {
                        continue;
                    }
                    self.best = self.best.max(d.confidence);
                    // Its own termination: a close, confident detection.
                    if d.confidence >= 0.75 && d.distance <= 1.5 {
                        self.found = Some(at);
                        self.report.status = Status::Succeeded;
                        self.report.confidence = d.confidence;
                        self.report.progress = 1.0;
                        return None;
                    }
                }
            }
        }
        self.report.confidence = self.best;
        let total = 24 + self.waypoints.len() as u32 * 10;
        if self.scan_left > 0 {
            self.scan_left -= 1;
            self.report.progress = (24 - self.scan_left) as f32 / total as f32;
            return Some(Action::TurnLeft);
        }
        while let Some(w) = self.waypoints.get(self.next) {
            if (*w - pose.position()).norm() < 0.5 {
                self.next += 1;
                self.nav.clear();
            } else {
                break;
            }
        }
        let Some(w) = self.waypoints.get(self.next).copied() else {
            // Coverage complete: it ends by its own criterion, found or not.
            self.report.status = Status::Succeeded;
            self.report.progress = 1.0;
            return None;
        };
        if self.nav.set_goal(w) {
            self.stuck.reset();
        }
        let remaining = self.nav.remaining(map, pose);
        if let Some(a) = self.stuck.observe(obs.collided, remaining) {
            self.report.recovering = true;
            return Some(a);
        }
        self.report.recovering = false;
        if self.stuck.no_progress > 40 {
            // Skip an unreachable waypoint.
            self.next += 1;
            self.stuck.reset();
            self.nav.clear();
        }
        self.report.progress = (24 + self.next as u32 * 10) as f32 / total as f32;
        Some(self.nav.step(map, pose))
    }

    fn report(&self) -> Report {
        self.report
    }

    fn planned(&self) -> &[usize] {
        self.nav.planned()
    }

    fn committed(&self) -> Option<P2> {
        self.found
    }
}

/// Farthest-point samples among cells within `reach` metres of path from `from`.
pub fn coverage_waypoints(
    planner: &mut Planner,
    map: &Grid,
    from: P2,
    reach: f32,
    n: usize,
) -> Vec<P2> {
    let cells = planner.within(map, from, reach);
    if cells.is_empty() {
        return vec![];
    }
    let mut picked: Vec<usize> = vec![];
    let mut mind: Vec<f32> = cells
        .iter()
        .map(|&c| (map.center(c) - from).norm())
        .collect();
    for _ in 0..n {
        let (k, d) = mind
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
            .map(|(k, d)| (k, *d))
            .unwrap_or((0, 0.0));
        if d < 0.8 {
            break;
        }
        picked.push(cells[k]);
        let p = map.center(cells[k]);
        for (m, &c) in mind.iter_mut().zip(&cells) {
            *m = m.min((map.center(c) - p).norm());
        }
    }
    // Visit in greedy nearest order from the start.
    let mut order = vec![];
    let mut at = from;
    let mut left: Vec<P2> = picked.iter().map(|&c| map.center(c)).collect();
    while !left.is_empty() {
        let k = (0..left.len())
            .min_by(|&a, &b| (left[a] - at).norm().total_cmp(&(left[b] - at).norm()))
            .unwrap_or(0);
        at = left.remove(k);
        order.push(at);
    }
    order
}

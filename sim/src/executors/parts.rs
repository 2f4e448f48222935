//! What the executors share: remembered detections in world coordinates,
//! a path follower over the executor's map, the explored-space bookkeeping
//! that finds frontiers, and stuck detection.

use super::Goal;
use crate::agent::{Action, Pose};
use crate::perception::Observation;
use crate::planning::{Plan, Planner};
use crate::world::{Grid, P2};

/// A remembered detection in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Belief {
    pub(super) class: String,
    pub(super) position: P2,
    pub(super) confidence: f32,
    pub(super) first_seen: u32,
    pub(super) last_seen: u32,
}

#[derive(Debug, Clone, Default)]
pub(super) struct Beliefs {
    pub(super) items: Vec<Belief>,
    pub(super) clock: u32,
}

impl Beliefs {
    pub(super) fn update(&mut self, obs: &Observation, pose: &Pose) {
        self.clock += 1;
        for d in &obs.detections {
            let p = pose.project(d.distance, d.bearing);
            match self
                .items
                .iter_mut()
                .find(|b| b.class == d.class && (b.position - p).norm() < 1.0)
            {
                Some(b) => {
                    b.position = b.position + (p - b.position) * 0.3;
                    b.confidence = b.confidence.max(d.confidence);
                    b.last_seen = self.clock;
                }
                None => self.items.push(Belief {
                    class: d.class.clone(),
                    position: p,
                    confidence: d.confidence,
                    first_seen: self.clock,
                    last_seen: self.clock,
                }),
            }
        }
    }

    /// The first instance of the class ever seen (not the nearest), among
    /// those the goal does not avoid.
    pub(super) fn first(&self, class: &str, goal: &Goal) -> Option<&Belief> {
        self.items
            .iter()
            .filter(|b| b.class == class && !goal.avoids(b.position))
            .min_by_key(|b| b.first_seen)
    }

    pub(super) fn any_door(&self, pose: &Pose, exclude: &[P2]) -> Option<&Belief> {
        const DOORS: [&str; 6] = [
            "door",
            "double_doors",
            "archway",
            "sliding_door",
            "wooden_door",
            "glass_door",
        ];
        self.items
            .iter()
            .filter(|b| DOORS.contains(&b.class.as_str()))
            .filter(|b| !exclude.iter().any(|e| (*e - b.position).norm() < 1.0))
            .min_by(|a, b| {
                (a.position - pose.position())
                    .norm()
                    .total_cmp(&(b.position - pose.position()).norm())
            })
    }
}

/// Follows a planned path towards a goal point, replanning as the map
/// changes: at once when the plan's next cells are no longer free or the
/// agent has left the path, otherwise every [`REPLAN_EVERY`] steps while the
/// map keeps growing (new free space may open a shorter way).
#[derive(Debug, Clone, Default)]
pub(super) struct Nav {
    pub(super) goal: Option<P2>,
    pub(super) plan: Plan,
    /// The agent's index on `plan.cells`.
    pub(super) cursor: usize,
    pub(super) planned_revision: u64,
    pub(super) since_plan: u32,
    pub(super) replan: bool,
    pub(super) initial: f32,
    pub(super) planner: Planner,
}

/// Steps between replans while the map changes under a plan that still works.
pub(super) const REPLAN_EVERY: u32 = 4;

impl Nav {
    /// Returns whether the goal changed (and the plan was dropped).
    pub(super) fn set_goal(&mut self, p: P2) -> bool {
        if self.goal.is_some_and(|g| (g - p).norm() < 0.4) {
            return false;
        }
        self.goal = Some(p);
        self.plan = Plan::default();
        self.initial = f32::NAN;
        true
    }

    pub(super) fn clear(&mut self) {
        self.goal = None;
        self.plan = Plan::default();
    }

    /// Brings the plan up to date with the map and the agent's cell.
    pub(super) fn refresh(&mut self, map: &Grid, pose: &Pose) -> Option<usize> {
        let goal = self.goal?;
        let here = map.nearest_free(pose.position())?;
        let at_end = self.cursor + 1 >= self.plan.cells.len();
        let stale = self.replan
            || (map.revision != self.planned_revision
                && (self.since_plan >= REPLAN_EVERY || (at_end && !self.plan.reaches_goal)));
        let located = if self.plan.is_empty() || stale {
            None
        } else {
            self.locate(map, here)
        };
        match located {
            Some(k) => self.cursor = k,
            None => {
                self.plan = self.planner.plan(map, here, goal);
                self.planned_revision = map.revision;
                self.since_plan = 0;
                self.cursor = 0;
                self.replan = false;
            }
        }
        if self.initial.is_nan() {
            self.initial = self.remaining_at(map, pose);
        }
        Some(self.cursor)
    }

    /// The agent's place on the path: the path cell nearest its cell, from
    /// the cursor on, if one is within 0.3 m.
    pub(super) fn locate(&self, map: &Grid, here: usize) -> Option<usize> {
        let p = map.center(here);
        let end = (self.cursor + 12).min(self.plan.cells.len());
        (self.cursor..end)
            .map(|k| (k, (map.center(self.plan.cells[k]) - p).norm()))
            .filter(|(_, d)| *d <= 0.3)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(k, _)| k)
    }

    pub(super) fn remaining_at(&self, map: &Grid, pose: &Pose) -> f32 {
        let (Some(goal), Some(&c)) = (self.goal, self.plan.cells.get(self.cursor)) else {
            return f32::INFINITY;
        };
        let last = self.plan.cells[self.plan.cells.len() - 1];
        (map.center(c) - pose.position()).norm()
            + self.plan.to_end[self.cursor]
            + (map.center(last) - goal).norm()
    }

    /// Path length left to the goal (through the reachable cell nearest it
    /// when the map does not reach it yet).
    pub(super) fn remaining(&mut self, map: &Grid, pose: &Pose) -> f32 {
        match self.refresh(map, pose) {
            Some(_) => self.remaining_at(map, pose),
            None => f32::INFINITY,
        }
    }

    /// The cells the current plan goes through.
    pub(super) fn planned(&self) -> &[usize] {
        &self.plan.cells
    }

    /// One action towards the goal along the plan.
    pub(super) fn step(&mut self, map: &Grid, pose: &Pose) -> Action {
        let Some(k) = self.refresh(map, pose) else {
            // No goal, or the map holds no free cell here: look around.
            return Action::TurnLeft;
        };
        self.since_plan += 1;
        let cells = &self.plan.cells;
        // Look ahead ~0.6 m along the plan for a waypoint.
        let mut w = k;
        while w < k + 6 && w + 1 < cells.len() && map.free[cells[w + 1]] {
            w += 1;
        }
        if w + 1 < cells.len() && w < k + 6 {
            // The map no longer holds the plan's next cell free.
            self.replan = true;
        }
        let waypoint = map.center(cells[w]);
        let target = if (waypoint - pose.position()).norm() < 0.15 {
            match (w + 1 == cells.len(), self.plan.reaches_goal) {
                (true, true) | (false, _) => self.goal.unwrap_or(waypoint),
                // As near the goal as the map reaches: look around, the map grows.
                (true, false) => return Action::TurnLeft,
            }
        } else {
            waypoint
        };
        turn_or_forward(pose, target, 10.0)
    }
}

pub(super) fn turn_or_forward(pose: &Pose, target: P2, tolerance_deg: f32) -> Action {
    let b = pose.bearing_to(target);
    if b > tolerance_deg {
        Action::TurnLeft
    } else if b < -tolerance_deg {
        Action::TurnRight
    } else {
        Action::Forward
    }
}

/// Cells seen so far, for exploration.
#[derive(Debug, Clone, Default)]
pub(super) struct Explored {
    pub(super) seen: Vec<bool>,
    pub(super) frontier: Option<(P2, usize)>,
    pub(super) age: u32,
    pub(super) scratch: Vec<usize>,
    pub(super) planner: Planner,
    /// Turns made in place for want of a frontier.
    pub(super) looked: u32,
}

impl Explored {
    /// Marks what the camera sees: its field of view, up to `radius`, not through walls.
    pub(super) fn mark(&mut self, map: &Grid, pose: &Pose, radius: f32) {
        if self.seen.len() != map.free.len() {
            self.seen = vec![false; map.free.len()];
        }
        self.scratch.clear();
        for k in -9..=9 {
            let a = pose.heading + (k as f32 * 5.0).to_radians();
            map.ray_cells(pose.position(), a, radius, &mut self.scratch);
        }
        // The agent's own surroundings are known too.
        map.ray_cells(
            pose.position(),
            pose.heading + std::f32::consts::PI,
            0.6,
            &mut self.scratch,
        );
        for &i in &self.scratch {
            self.seen[i] = true;
        }
    }

    /// The nearest reachable free cell not yet seen; kept until reached or seen.
    pub(super) fn frontier(&mut self, map: &Grid, pose: &Pose) -> Option<P2> {
        // Sticky: head for the chosen frontier until there (or a while has
        // passed), so turning on the spot does not re-pick it every step.
        self.age += 1;
        if let Some((p, _)) = self.frontier {
            if (p - pose.position()).norm() > 0.6 && self.age < 60 {
                return Some(p);
            }
        }
        self.age = 0;
        // A free cell not yet seen by the camera, or at the edge of what the
        // map knows (only on an observed map), at least 1.5 m of path away.
        let seen = &self.seen;
        let pick = self
            .planner
            .nearest_reachable(map, pose.position(), 1.5, |i| {
                map.free[i] && (!seen.get(i).copied().unwrap_or(false) || map.borders_unknown(i))
            });
        self.frontier = pick.map(|i| (map.center(i), i));
        if pick.is_some() {
            self.looked = 0;
        }
        self.frontier.map(|(p, _)| p)
    }

    /// Whether to turn in place once more before giving up exploring: up to
    /// a full turn while the map still has unknown cells.
    pub(super) fn look_around(&mut self, map: &Grid) -> bool {
        self.looked += 1;
        self.looked <= 24 && map.known.iter().any(|k| !k)
    }

    pub(super) fn fraction(&self, map: &Grid) -> f32 {
        let free = map.free.iter().filter(|f| **f).count().max(1);
        let seen = map
            .free
            .iter()
            .zip(&self.seen)
            .filter(|(f, s)| **f && **s)
            .count();
        seen as f32 / free as f32
    }
}

/// Collision and stall tracking shared by the executors.
#[derive(Debug, Clone, Default)]
pub(super) struct Stuck {
    pub(super) recent_collisions: u32,
    pub(super) best_remaining: f32,
    pub(super) no_progress: u32,
    pub(super) recovering: u32,
}

impl Stuck {
    pub(super) fn reset(&mut self) {
        *self = Stuck {
            best_remaining: f32::INFINITY,
            ..Stuck::default()
        };
    }

    /// Returns a recovery action when the agent keeps hitting walls.
    pub(super) fn observe(&mut self, collided: bool, remaining: f32) -> Option<Action> {
        if collided {
            self.recent_collisions += 1;
        }
        if remaining + 0.05 < self.best_remaining {
            self.best_remaining = remaining;
            self.no_progress = 0;
            self.recent_collisions = 0;
        } else {
            self.no_progress += 1;
        }
        if self.recovering > 0 {
            self.recovering -= 1;
            return Some(if self.recovering % 3 == 0 {
                Action::Forward
            } else {
                Action::TurnLeft
            });
        }
        if self.recent_collisions >= 3 {
            self.recent_collisions = 0;
            self.recovering = 6;
            return Some(Action::TurnLeft);
        }
        None
    }
}

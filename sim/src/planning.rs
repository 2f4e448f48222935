//! Path planning on a [`Grid`] for the executors: A* from the agent to a
//! goal, and Dijkstra searches that stop as soon as they have their answer.
//!
//! Why not one distance field per goal, as before: an executor whose map grows
//! every step (the observed map, [`crate::mapping`]) must replan often, and a
//! whole-house Dijkstra per replan made planning 85% of a benchmark's time.
//! A* expands a corridor around the path instead, and when the goal is not
//! reachable on what the map knows, it returns the path to the reachable cell
//! nearest the goal, so the agent walks towards it and sees more.
//!
//! Scratch arrays carry a generation stamp, so a search costs what it expands,
//! not the size of the map.

use crate::world::{Grid, P2};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A planned path over free cells, from the agent's cell onwards.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Cell indices, the agent's cell first; consecutive cells are neighbours.
    pub cells: Vec<usize>,
    /// Path length in metres from each cell to the last one.
    pub to_end: Vec<f32>,
    /// Whether the last cell is the goal's cell (otherwise the reachable cell
    /// nearest the goal).
    pub reaches_goal: bool,
}

impl Plan {
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// Reusable search state.
#[derive(Debug, Clone, Default)]
pub struct Planner {
    cost: Vec<f32>,
    parent: Vec<u32>,
    stamp: Vec<u32>,
    closed: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<Item>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Item {
    key: f32,
    cell: usize,
}
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on the key; ties to the lower index, for determinism.
        o.key.total_cmp(&self.key).then(o.cell.cmp(&self.cell))
    }
}

const NONE: u32 = u32::MAX;

/// Shortest free-space distances from `from` to every cell of `grid`
/// (Dijkstra; infinite where no free path leads).
pub fn distance_field(grid: &Grid, from: P2) -> Vec<f32> {
    let mut dist = vec![f32::INFINITY; grid.free.len()];
    Planner::default().visit_by_distance(grid, from, |i, d| {
        dist[i] = d;
        true
    });
    dist
}

impl Planner {
    fn begin(&mut self, n: usize) {
        if self.stamp.len() != n {
            self.cost = vec![f32::INFINITY; n];
            self.parent = vec![NONE; n];
            self.stamp = vec![0; n];
            self.closed = vec![0; n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.closed.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        self.heap.clear();
    }

    fn cost(&self, i: usize) -> f32 {
        if self.stamp[i] == self.generation {
            self.cost[i]
        } else {
            f32::INFINITY
        }
    }

    fn relax(&mut self, i: usize, cost: f32, parent: u32, key: f32) {
        if cost < self.cost(i) {
            self.stamp[i] = self.generation;
            self.cost[i] = cost;
            self.parent[i] = parent;
            self.heap.push(Item { key, cell: i });
        }
    }

    fn close(&mut self, i: usize) -> bool {
        if self.closed[i] == self.generation {
            return false;
        }
        self.closed[i] = self.generation;
        true
    }

    /// The shortest free path from `from` (a free cell) to `goal`'s nearest
    /// free cell; if that cell cannot be reached on this map (or there is none
    /// within 4 m of the goal), the path to the reachable cell nearest `goal`.
    pub fn plan(&mut self, map: &Grid, from: usize, goal: P2) -> Plan {
        self.begin(map.free.len());
        let target = map.nearest_free(goal);
        let aim = target.map(|t| map.center(t)).unwrap_or(goal);
        let h = |i: usize| (map.center(i) - aim).norm();
        self.relax(from, 0.0, NONE, h(from));
        let mut best = (h(from), from);
        let mut reached = None;
        while let Some(Item { cell, .. }) = self.heap.pop() {
            if !self.close(cell) {
                continue;
            }
            if Some(cell) == target {
                reached = Some(cell);
                break;
            }
            let hc = h(cell);
            if hc < best.0 {
                best = (hc, cell);
            }
            let g = self.cost[cell];
            for (j, len) in map.neighbours(cell) {
                if self.closed[j] != self.generation {
                    let nj = g + len;
                    self.relax(j, nj, cell as u32, nj + h(j));
                }
            }
        }
        let end = reached.unwrap_or(best.1);
        let mut cells = vec![end];
        while let Some(&c) = cells.last() {
            match self.parent[c] {
                NONE => break,
                p => cells.push(p as usize),
            }
        }
        cells.reverse();
        let total = self.cost[end];
        let to_end = cells.iter().map(|&c| total - self.cost[c]).collect();
        Plan {
            cells,
            to_end,
            reaches_goal: reached.is_some(),
        }
    }

    /// The nearest cell (by free path from `from`) that satisfies `wanted`,
    /// at least `min_dist` metres of path away; ties to the lower index.
    pub fn nearest_reachable(
        &mut self,
        map: &Grid,
        from: P2,
        min_dist: f32,
        wanted: impl Fn(usize) -> bool,
    ) -> Option<usize> {
        let mut found = None;
        self.visit_by_distance(map, from, |i, d| {
            if d > min_dist && wanted(i) {
                found = Some(i);
                return false;
            }
            true
        });
        found
    }

    /// Every free cell within `reach` metres of free path from `from`.
    pub fn within(&mut self, map: &Grid, from: P2, reach: f32) -> Vec<usize> {
        let mut out = vec![];
        self.visit_by_distance(map, from, |i, d| {
            if d > reach {
                return false;
            }
            out.push(i);
            true
        });
        out.sort_unstable();
        out
    }

    /// Dijkstra from the free cell nearest `from`, calling `visit` on each
    /// reachable cell with its distance, nearest first, until it returns false.
    pub fn visit_by_distance(
        &mut self,
        map: &Grid,
        from: P2,
        mut visit: impl FnMut(usize, f32) -> bool,
    ) {
        self.begin(map.free.len());
        let Some(s) = map.nearest_free(from) else {
            return;
        };
        let d0 = (map.center(s) - from).norm();
        self.relax(s, d0, NONE, d0);
        while let Some(Item { cell, key }) = self.heap.pop() {
            if !self.close(cell) {
                continue;
            }
            if !visit(cell, key) {
                return;
            }
            for (j, len) in map.neighbours(cell) {
                if self.closed[j] != self.generation {
                    self.relax(j, key + len, cell as u32, key + len);
                }
            }
        }
    }
}

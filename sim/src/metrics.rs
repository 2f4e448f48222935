//! R2R-CE metrics, evaluated against geodesic (free-space) distance to the
//! goal, computed once per goal.
//!
//! * **NE** — navigation error: geodesic distance from the final position to
//!   the goal (m), measured from the nearest free cell that can reach the goal.
//! * **SR** — success, as R2R-CE (Habitat's `Success`): the agent called STOP
//!   with NE ≤ 3 m. A run that ends on the budget is a failure wherever it is.
//! * **OSR** — oracle success: the trajectory came within 3 m at some step.
//! * **SPL** — success weighted by path length: S · L / max(P, L), L the
//!   geodesic start–goal distance, P the length actually travelled.
//! * **Progress** — normalised reduction of distance to goal, (d₀ − d_T)/d₀, clipped to [0, 1].
//! * **Steps** — actions taken (≤ the 500-step budget).
//! * **End SR** — the terminal-pose variant: NE ≤ 3 m at the end, stopped or
//!   not. Reported beside SR so the gap (budget-outs that drifted near the goal)
//!   is visible; never the headline.
//! * **Outcome** — from what the agent did, not geometry alone: success;
//!   *wrong stop* (stopped more than 3 m away after declaring the terminal
//!   stage met: it believed it had arrived); *early stop* (stopped more than
//!   3 m away without the terminal stage met: it gave up or ran out of plan);
//!   *budget* (never stopped). See `docs/metrics.md`.

use crate::world::{World, P2};
use serde::{Deserialize, Serialize};

pub const SUCCESS_RADIUS: f32 = 3.0;

/// How an episode ended, as the agent reports it: the evaluator never guesses
/// intent from geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// STOP called with the terminal stage declared met (the agent believed
    /// it had arrived).
    Arrived,
    /// STOP called without the terminal stage met (gave up, out of plan).
    GaveUp,
    /// Never stopped: the step budget ran out.
    Budget,
}

impl Termination {
    pub fn stopped(self) -> bool {
        self != Termination::Budget
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Success,
    WrongStop,
    EarlyStop,
    Budget,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Infinite when the final position's nearest free cell cannot reach the
    /// goal; JSON writes that as `null`, and reads `null` back as infinite.
    #[serde(deserialize_with = "infinite_if_null")]
    pub ne: f32,
    /// STOP called within 3 m (R2R-CE).
    pub success: bool,
    /// Within 3 m at the end, stopped or not (the terminal-pose variant).
    pub end_success: bool,
    pub oracle_success: bool,
    pub spl: f32,
    pub progress: f32,
    pub steps: u32,
    pub path_length: f32,
    #[serde(deserialize_with = "infinite_if_null")]
    pub reference_length: f32,
    pub outcome: Outcome,
}

/// Geodesic distances to one goal, and the reference path from the start.
#[derive(Debug, Clone)]
pub struct Evaluator {
    pub goal: P2,
    field: Vec<f32>,
    grid: crate::world::Grid,
    pub reference: Vec<P2>,
    pub reference_length: f32,
}

impl Evaluator {
    pub fn new(world: &World, start: P2, goal: P2) -> Evaluator {
        let field = crate::planning::distance_field(&world.grid, goal);
        let mut e = Evaluator {
            goal,
            field,
            grid: world.grid.clone(),
            reference: vec![],
            reference_length: 0.0,
        };
        e.reference = e.shortest_path(start);
        e.reference_length = e.geodesic(start);
        e
    }

    /// Geodesic distance from `p` to the goal, through the nearest free cell
    /// that can reach it (a pocket cut off by furniture does not count);
    /// infinite only when no such cell is near.
    pub fn geodesic(&self, p: P2) -> f32 {
        match self.grid.nearest_where(p, |i| self.field[i].is_finite()) {
            Some(i) => self.field[i] + (self.grid.center(i) - p).norm(),
            None => f32::INFINITY,
        }
    }

    /// Downhill along the field from `p`: the shortest free path to the goal.
    pub fn shortest_path(&self, p: P2) -> Vec<P2> {
        let mut out = vec![p];
        let Some(mut cur) = self.grid.nearest_free(p) else {
            return out;
        };
        for _ in 0..self.field.len() {
            out.push(self.grid.center(cur));
            let next = self
                .grid
                .neighbours(cur)
                .min_by(|a, b| self.field[a.0].total_cmp(&self.field[b.0]));
            match next {
                Some((j, _)) if self.field[j] < self.field[cur] => cur = j,
                _ => break,
            }
        }
        out.push(self.goal);
        out
    }

    pub fn evaluate(
        &self,
        path: &[(f32, f32)],
        termination: Termination,
        steps: u32,
    ) -> EpisodeMetrics {
        let pts: Vec<P2> = path.iter().map(|(x, y)| P2::new(*x, *y)).collect();
        let end = pts.last().copied().unwrap_or(self.goal);
        let start = pts.first().copied().unwrap_or(end);
        let ne = self.geodesic(end);
        let end_success = ne <= SUCCESS_RADIUS;
        let success = end_success && termination.stopped();
        let oracle_success = pts.iter().any(|p| self.geodesic(*p) <= SUCCESS_RADIUS);
        let path_length: f32 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let l = self.geodesic(start);
        let spl = if success {
            l / path_length.max(l).max(1e-6)
        } else {
            0.0
        };
        let progress = if l > 0.0 && l.is_finite() {
            ((l - ne) / l).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let outcome = match termination {
            _ if success => Outcome::Success,
            Termination::Arrived => Outcome::WrongStop,
            Termination::GaveUp => Outcome::EarlyStop,
            Termination::Budget => Outcome::Budget,
        };
        EpisodeMetrics {
            ne,
            success,
            end_success,
            oracle_success,
            spl,
            progress,
            steps,
            path_length,
            reference_length: l,
            outcome,
        }
    }
}

/// Means over episodes, as the papers' tables report them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Summary {
    pub episodes: usize,
    pub sr: f64,
    pub end_sr: f64,
    pub osr: f64,
    pub spl: f64,
    pub ne: f64,
    pub progress: f64,
    pub steps: f64,
    pub wrong_stop: f64,
    pub early_stop: f64,
    pub budget: f64,
}

pub fn summarise(ms: &[EpisodeMetrics]) -> Summary {
    let n = ms.len();
    if n == 0 {
        return Summary::default();
    }
    let mean = |f: &dyn Fn(&EpisodeMetrics) -> f64| ms.iter().map(f).sum::<f64>() / n as f64;
    Summary {
        episodes: n,
        sr: mean(&|m| m.success as u8 as f64),
        end_sr: mean(&|m| m.end_success as u8 as f64),
        osr: mean(&|m| m.oracle_success as u8 as f64),
        spl: mean(&|m| m.spl as f64),
        ne: finite_mean(ms.iter().map(|m| m.ne)),
        progress: mean(&|m| m.progress as f64),
        steps: mean(&|m| m.steps as f64),
        wrong_stop: mean(&|m| (m.outcome == Outcome::WrongStop) as u8 as f64),
        early_stop: mean(&|m| (m.outcome == Outcome::EarlyStop) as u8 as f64),
        budget: mean(&|m| (m.outcome == Outcome::Budget) as u8 as f64),
    }
}

/// Mean of the finite values. With NE measured from the nearest cell that
/// reaches the goal, an infinite NE means a goal no cell nearby reaches: left
/// out rather than counted as 0 (which would flatter the run).
fn finite_mean(xs: impl Iterator<Item = f32>) -> f64 {
    let (sum, n) = xs
        .filter(|x| x.is_finite())
        .fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

fn infinite_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::INFINITY))
}

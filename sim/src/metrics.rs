//! R2R-CE metrics, evaluated against geodesic (free-space) distance to the
//! goal, computed once per goal.
//!
//! * **NE** — navigation error: geodesic distance from the final position to the goal (m).
//! * **SR** — success: NE ≤ 3 m at the end (stop or budget).
//! * **OSR** — oracle success: the trajectory came within 3 m at some step.
//! * **SPL** — success weighted by path length: S · L / max(P, L), L the
//!   geodesic start–goal distance, P the length actually travelled.
//! * **Progress** — normalised reduction of distance to goal, (d₀ − d_T)/d₀, clipped to [0, 1].
//! * **Steps** — actions taken (≤ the 500-step budget).
//! * **Outcome** — success; *wrong stop* (stopped more than 3 m away after
//!   covering at least 80% of the reference path: it went the distance but
//!   stopped at the wrong place); *early stop* (stopped more than 3 m away
//!   before 80% of the reference path); *budget* (never stopped).

use crate::world::{World, P2};
use serde::{Deserialize, Serialize};

pub const SUCCESS_RADIUS: f32 = 3.0;
pub const EARLY_FRACTION: f32 = 0.8;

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
    pub success: bool,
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
        let field = world.grid.distance_field(goal);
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

    /// Geodesic distance from `p` to the goal (infinite when unreachable).
    pub fn geodesic(&self, p: P2) -> f32 {
        match self.grid.nearest_free(p) {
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

    /// Fraction of the reference path covered at its closest point to `p`.
    pub fn reference_fraction(&self, p: P2) -> f32 {
        let mut best = (f32::INFINITY, 0.0f32);
        let mut along = 0.0f32;
        for w in self.reference.windows(2) {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let len = ab.norm();
            let t = if len > 1e-6 {
                ((p - a).dot(&ab) / (len * len)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * t - p).norm();
            if d < best.0 {
                best = (d, along + t * len);
            }
            along += len;
        }
        if along <= 0.0 {
            1.0
        } else {
            best.1 / along
        }
    }

    pub fn evaluate(&self, path: &[(f32, f32)], stopped: bool, steps: u32) -> EpisodeMetrics {
        let pts: Vec<P2> = path.iter().map(|(x, y)| P2::new(*x, *y)).collect();
        let end = pts.last().copied().unwrap_or(self.goal);
        let start = pts.first().copied().unwrap_or(end);
        let ne = self.geodesic(end);
        let success = ne <= SUCCESS_RADIUS;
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
        let outcome = if success {
            Outcome::Success
        } else if !stopped {
            Outcome::Budget
        } else if self.reference_fraction(end) < EARLY_FRACTION {
            Outcome::EarlyStop
        } else {
            Outcome::WrongStop
        };
        EpisodeMetrics {
            ne,
            success,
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
        osr: mean(&|m| m.oracle_success as u8 as f64),
        spl: mean(&|m| m.spl as f64),
        ne: mean(&|m| if m.ne.is_finite() { m.ne as f64 } else { 0.0 }),
        progress: mean(&|m| m.progress as f64),
        steps: mean(&|m| m.steps as f64),
        wrong_stop: mean(&|m| (m.outcome == Outcome::WrongStop) as u8 as f64),
        early_stop: mean(&|m| (m.outcome == Outcome::EarlyStop) as u8 as f64),
        budget: mean(&|m| (m.outcome == Outcome::Budget) as u8 as f64),
    }
}

fn infinite_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::INFINITY))
}

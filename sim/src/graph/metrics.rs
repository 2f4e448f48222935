//! R2R's metrics on the navigation graph, distances geodesic over navigable
//! edges (Anderson et al. 2018; nDTW and SDTW from Ilharco et al. 2019).
//!
//! * **SR** — STOP called at a viewpoint within 3 m (geodesic) of the goal;
//!   a run that spends its move limit fails wherever it is.
//! * **OSR** — some visited viewpoint was within 3 m.
//! * **NE** — geodesic distance from the final viewpoint to the goal.
//! * **TL** — trajectory length: the edges walked (m).
//! * **SPL** — S · L / max(TL, L), L the geodesic start–goal distance.
//! * **nDTW** — exp(−DTW(R, Q) / (|R| · 3 m)), the trajectory Q against the
//!   reference path R with geodesic distance as the cost.
//! * **SDTW** — nDTW of successful runs, 0 otherwise.
//! * **Moves** — navigable edges taken; **steps** also count steps in place.

use super::data::Building;
use crate::metrics::{Outcome, Termination, SUCCESS_RADIUS};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraphMetrics {
    pub success: bool,
    pub oracle_success: bool,
    #[serde(deserialize_with = "infinite_if_null")]
    pub ne: f32,
    pub tl: f32,
    pub spl: f32,
    pub ndtw: f32,
    pub sdtw: f32,
    pub moves: u32,
    pub steps: u32,
    #[serde(deserialize_with = "infinite_if_null")]
    pub reference_length: f32,
    pub outcome: Outcome,
}

fn infinite_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::INFINITY))
}

/// Dynamic time warping of `query` against `reference` with geodesic cost.
pub fn dtw(b: &Building, reference: &[usize], query: &[usize]) -> f32 {
    let (n, m) = (reference.len(), query.len());
    let mut prev = vec![f32::INFINITY; m + 1];
    prev[0] = 0.0;
    let mut cur = vec![f32::INFINITY; m + 1];
    for &r in reference {
        cur[0] = f32::INFINITY;
        for (j, &q) in query.iter().enumerate() {
            let best = prev[j + 1].min(cur[j]).min(prev[j]);
            cur[j + 1] = b.geodesic(r, q) + best;
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    if n == 0 || m == 0 {
        return f32::INFINITY;
    }
    prev[m]
}

pub fn ndtw(b: &Building, reference: &[usize], query: &[usize]) -> f32 {
    let d = dtw(b, reference, query);
    if !d.is_finite() {
        return 0.0;
    }
    (-d / (reference.len() as f32 * SUCCESS_RADIUS)).exp()
}

/// Scores a trajectory (`path`: viewpoints from the start, as walked).
pub fn evaluate(
    b: &Building,
    reference: &[usize],
    path: &[usize],
    termination: Termination,
    steps: u32,
) -> GraphMetrics {
    let start = path.first().or(reference.first()).copied().unwrap_or(0);
    let end = path.last().copied().unwrap_or(start);
    let goal = *reference.last().unwrap_or(&start);
    let ne = b.geodesic(end, goal);
    let near = ne <= SUCCESS_RADIUS;
    let success = termination.stopped() && near;
    let tl: f32 = path.windows(2).map(|w| b.euclidean(w[0], w[1])).sum();
    let reference_length = b.geodesic(start, goal);
    let spl = if success {
        reference_length / tl.max(reference_length).max(1e-6)
    } else {
        0.0
    };
    let n = ndtw(b, reference, path);
    let outcome = match (success, termination) {
        (true, _) => Outcome::Success,
        (false, Termination::Arrived) => Outcome::WrongStop,
        (false, Termination::GaveUp) => Outcome::EarlyStop,
        (false, Termination::Budget) => Outcome::Budget,
    };
    GraphMetrics {
        success,
        oracle_success: path.iter().any(|&v| b.geodesic(v, goal) <= SUCCESS_RADIUS),
        ne,
        tl,
        spl,
        ndtw: n,
        sdtw: if success { n } else { 0.0 },
        moves: path.len().saturating_sub(1) as u32,
        steps,
        reference_length,
        outcome,
    }
}

/// Means over runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct GraphSummary {
    pub episodes: usize,
    pub sr: f64,
    pub osr: f64,
    pub spl: f64,
    pub ne: f64,
    pub tl: f64,
    pub ndtw: f64,
    pub sdtw: f64,
    pub moves: f64,
    pub wrong_stop: f64,
    pub early_stop: f64,
    pub budget: f64,
}

pub fn summarise(ms: &[GraphMetrics]) -> GraphSummary {
    let n = ms.len();
    if n == 0 {
        return GraphSummary::default();
    }
    let mean = |f: &dyn Fn(&GraphMetrics) -> f64| ms.iter().map(f).sum::<f64>() / n as f64;
    let finite: Vec<f64> = ms
        .iter()
        .map(|m| m.ne as f64)
        .filter(|x| x.is_finite())
        .collect();
    GraphSummary {
        episodes: n,
        sr: mean(&|m| m.success as u8 as f64),
        osr: mean(&|m| m.oracle_success as u8 as f64),
        spl: mean(&|m| m.spl as f64),
        ne: if finite.is_empty() {
            0.0
        } else {
            finite.iter().sum::<f64>() / finite.len() as f64
        },
        tl: mean(&|m| m.tl as f64),
        ndtw: mean(&|m| m.ndtw as f64),
        sdtw: mean(&|m| m.sdtw as f64),
        moves: mean(&|m| m.moves as f64),
        wrong_stop: mean(&|m| (m.outcome == Outcome::WrongStop) as u8 as f64),
        early_stop: mean(&|m| (m.outcome == Outcome::EarlyStop) as u8 as f64),
        budget: mean(&|m| (m.outcome == Outcome::Budget) as u8 as f64),
    }
}

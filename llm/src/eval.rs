//! The LLM path measured on FGR2R instructions, as the offline
//! instantiator is (`contextflow::instantiate::eval`).

use crate::client::{LlmInstantiator, Source};
use contextflow::instantiate::eval::{matched, reference_boundaries, span_boundaries, Example};
use contextflow::instantiate::offline::OfflineInstantiator;
use serde::Serialize;

/// The LLM path on a sample of the instructions: how many replies checked
/// directly, after repair, or fell back, and the boundary F1 of what the
/// path produced (stage spans against FGR2R, as for the offline figures).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LlmEvalReport {
    pub instructions: usize,
    pub direct: usize,
    pub repaired: usize,
    pub fallback: usize,
    pub cached: usize,
    /// Boundary F1 over every output of the path (fallbacks included).
    pub boundary_f1: f64,
    /// Boundary F1 over the outputs the model produced (no fallbacks).
    pub boundary_f1_llm_only: f64,
    pub fallback_reasons: Vec<String>,
}

pub fn evaluate_llm(
    examples: &[Example],
    llm: &LlmInstantiator,
    offline: &OfflineInstantiator,
    mut progress: impl FnMut(usize, usize),
) -> LlmEvalReport {
    let mut r = LlmEvalReport {
        instructions: examples.len(),
        ..LlmEvalReport::default()
    };
    let (mut tp, mut np, mut ng) = (0, 0, 0);
    let (mut tp2, mut np2, mut ng2) = (0, 0, 0);
    for (i, ex) in examples.iter().enumerate() {
        progress(i + 1, examples.len());
        let out = llm.instantiate(&ex.instruction, offline);
        let pred = span_boundaries(&out.workflow, &ex.instruction);
        let gold = reference_boundaries(ex);
        let m = matched(&pred, &gold, 1);
        tp += m;
        np += pred.len();
        ng += gold.len();
        let from_model = match &out.source {
            Source::Llm { repairs: 0 } => {
                r.direct += 1;
                true
            }
            Source::Llm { .. } => {
                r.repaired += 1;
                true
            }
            Source::Cache => {
                r.cached += 1;
                true
            }
            Source::Fallback { reason } => {
                r.fallback += 1;
                if r.fallback_reasons.len() < 10 {
                    r.fallback_reasons.push(reason.chars().take(160).collect());
                }
                false
            }
        };
        if from_model {
            tp2 += m;
            np2 += pred.len();
            ng2 += gold.len();
        }
    }
    let f1 = |tp: usize, np: usize, ng: usize| {
        let p = if np == 0 { 0.0 } else { tp as f64 / np as f64 };
        let rc = if ng == 0 { 0.0 } else { tp as f64 / ng as f64 };
        if p + rc == 0.0 {
            0.0
        } else {
            2.0 * p * rc / (p + rc)
        }
    };
    r.boundary_f1 = f1(tp, np, ng);
    r.boundary_f1_llm_only = f1(tp2, np2, ng2);
    r
}

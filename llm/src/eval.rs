//! The LLM path measured on FGR2R instructions beside the offline
//! instantiator on the same instructions, both scored from their workflows
//! alone ([`contextflow::instantiate::eval::score_workflow`]).

use crate::client::{LlmInstantiator, Source};
use contextflow::instantiate::eval::{score_workflow, Example, WorkflowScore};
use contextflow::instantiate::OfflineInstantiator;
use serde::Serialize;
use std::time::Instant;

/// The LLM path on a sample of the instructions.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LlmEvalReport {
    pub instructions: usize,
    /// The structured-output mode the requests carried.
    pub structured: String,
    /// Replies that checked on the first turn, after repair turns, or not
    /// at all (the offline instantiator took over).
    pub direct: usize,
    pub repaired: usize,
    pub fallback: usize,
    pub cached: usize,
    /// Every output of the path (fallbacks included).
    pub path: WorkflowScore,
    pub boundary_f1: f64,
    pub landmark_recall: f64,
    /// Only the instructions the model's reply was used for, and the
    /// offline instantiator on those same instructions.
    pub model: WorkflowScore,
    pub boundary_f1_model: f64,
    pub landmark_recall_model: f64,
    pub offline_same: WorkflowScore,
    pub boundary_f1_offline_same: f64,
    pub landmark_recall_offline_same: f64,
    /// The offline instantiator on every sampled instruction.
    pub offline: WorkflowScore,
    pub boundary_f1_offline: f64,
    pub landmark_recall_offline: f64,
    /// Wall-clock seconds per instruction (all turns): median and max.
    pub seconds_median: f64,
    pub seconds_max: f64,
    /// Tokens of the first request (system prompt and instruction) and of
    /// the replies, mean per instruction, as the server counted them.
    pub prompt_tokens_mean: f64,
    pub completion_tokens_mean: f64,
    pub fallback_reasons: Vec<String>,
}

/// `examples` through `llm` (falling back to `offline`) and through
/// `offline` alone; `progress` gets (done, total, seconds of the last).
pub fn evaluate_llm(
    examples: &[Example],
    llm: &LlmInstantiator,
    offline: &OfflineInstantiator,
    mut progress: impl FnMut(usize, usize, f64),
) -> LlmEvalReport {
    let mut r = LlmEvalReport {
        instructions: examples.len(),
        ..LlmEvalReport::default()
    };
    let mut seconds = vec![];
    let (mut prompt, mut completion, mut counted) = (0u64, 0u64, 0u64);
    for (i, ex) in examples.iter().enumerate() {
        let t = Instant::now();
        let out = llm.instantiate(&ex.instruction, offline);
        let s = t.elapsed().as_secs_f64();
        seconds.push(s);
        progress(i + 1, examples.len(), s);
        r.structured = out.structured.name().to_string();
        if let Some(first) = out.turns.first() {
            prompt += first.prompt_tokens.unwrap_or(0);
            completion += out
                .turns
                .iter()
                .map(|t| t.completion_tokens.unwrap_or(0))
                .sum::<u64>();
            counted += 1;
        }
        let score = score_workflow(ex, &out.workflow, llm.onto);
        r.path.add(score);
        let off = offline
            .instantiate(&ex.instruction)
            .map(|o| score_workflow(ex, &o.workflow, llm.onto))
            .unwrap_or_default();
        r.offline.add(off);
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
                    r.fallback_reasons.push(reason.chars().take(200).collect());
                }
                false
            }
        };
        if from_model {
            r.model.add(score);
            r.offline_same.add(off);
        }
    }
    r.boundary_f1 = r.path.boundary_f1();
    r.landmark_recall = r.path.landmark_recall();
    r.boundary_f1_model = r.model.boundary_f1();
    r.landmark_recall_model = r.model.landmark_recall();
    r.boundary_f1_offline_same = r.offline_same.boundary_f1();
    r.landmark_recall_offline_same = r.offline_same.landmark_recall();
    r.boundary_f1_offline = r.offline.boundary_f1();
    r.landmark_recall_offline = r.offline.landmark_recall();
    seconds.sort_by(f64::total_cmp);
    r.seconds_median = seconds.get(seconds.len() / 2).copied().unwrap_or(0.0);
    r.seconds_max = seconds.last().copied().unwrap_or(0.0);
    if counted > 0 {
        r.prompt_tokens_mean = prompt as f64 / counted as f64;
        r.completion_tokens_mean = completion as f64 / counted as f64;
    }
    r
}

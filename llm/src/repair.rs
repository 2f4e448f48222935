//! Repair through the model: the instruction is sent again with what the
//! episode has learned, and the checked reply's stages from the repair's
//! start replace the suffix. Any failure (transport, a reply that does not
//! check, a reply whose stages do not cover the suffix's span) falls back to
//! the offline re-reading, and the repair event says why.

use crate::client::{LlmConfig, LlmInstantiator, Source};
use contextflow::instantiate::{learned, suffix_from, Reinstantiate};
use contextflow::instantiate::{OfflineInstantiator, Reach};
use contextflow::runtime::{RepairContext, Rewrite, SuffixRepairer};
use contextflow::Engine;
use contextflow::Workflow;

/// A [`SuffixRepairer`] that asks an OpenAI-compatible server.
#[derive(Debug, Clone)]
pub struct LlmRepairer {
    pub cfg: LlmConfig,
    /// The reach of the offline fallback.
    pub reach: Reach,
}

impl SuffixRepairer for LlmRepairer {
    fn repair(&self, engine: &Engine, wf: &Workflow, ctx: &RepairContext) -> Rewrite {
        let offline = || Reinstantiate { reach: self.reach }.repair(engine, wf, ctx);
        let Some(instruction) = wf.instruction.as_deref() else {
            return offline();
        };
        let llm = LlmInstantiator::new(self.cfg.clone(), &engine.schema, &engine.ontology);
        let fallback =
            OfflineInstantiator::new(&engine.schema, &engine.ontology).with_reach(self.reach);
        let lessons = learned(engine, &ctx.lessons);
        let out = llm.instantiate_noted(instruction, &note(engine, wf, ctx), &fallback, &lessons);
        let from_model = match &out.source {
            Source::Fallback { reason } => Err(reason.clone()),
            Source::Cache => Ok("cached".to_string()),
            Source::Llm { repairs } => Ok(format!("{repairs} repair turn(s)")),
        }
        .and_then(|how| {
            suffix_from(wf, ctx.from, &out.workflow)
                .map(|stages| (stages, how))
                .map_err(|e| format!("the model's stages do not cover the suffix: {e}"))
        });
        let why = match from_model {
            Ok((stages, how)) => {
                return Rewrite {
                    stages,
                    how: format!("the model re-read the instruction ({how})"),
                }
            }
            Err(why) => why,
        };
        let r = offline();
        Rewrite {
            how: format!("{}; the model was not used: {why}", r.how),
            ..r
        }
    }
}

/// What the request says besides the instruction: the stages kept, and what failed.
pub fn note(engine: &Engine, wf: &Workflow, ctx: &RepairContext) -> String {
    let mut s = String::from("This is a repair of a workflow that is already running.\n");
    if ctx.from > 0 {
        let kept: Vec<&str> = wf.stages[..ctx.from]
            .iter()
            .map(|s| s.goal.as_str())
            .collect();
        s.push_str(&format!(
            "Completed and kept: {}. Write the stages again anyway; only those from \"{}\" on are used.\n",
            kept.join("; "),
            wf.stages[ctx.from].goal
        ));
    }
    for l in &ctx.lessons {
        let what: Vec<&str> = l
            .contradicted
            .iter()
            .map(|&c| engine.ontology.name(c))
            .collect();
        let goal = wf
            .stages
            .iter()
            .find(|s| s.id == l.stage)
            .map_or(l.stage.as_str(), |s| s.goal.as_str());
        s.push_str(&format!(
            "At \"{goal}\" (step {}){}{}.\n",
            l.step,
            if what.is_empty() {
                " the stage failed".to_string()
            } else {
                format!(" perception contradicted {}", what.join(", "))
            },
            l.carrier
                .map(|e| format!(" while {} carried it", engine.executor_name(e)))
                .unwrap_or_default()
        ));
    }
    s.push_str("Where a failed clause names another landmark, make that the target; put carriers that failed there last.");
    s
}

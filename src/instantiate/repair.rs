//! Repair by re-reading: a [`SuffixRepairer`] that instantiates the
//! workflow's instruction again with what the episode has learned (a failed
//! clause's contradicted target set aside where the clause names another
//! landmark of its kind, the carriers that failed there put last, an endpoint
//! whose approach failed through two repairs taken at the route's tolerance)
//! and keeps the stages from the repair's start on. What a re-read changes
//! shows in the repair's plan diff; a stage the lessons do not touch reads as
//! before.

use super::offline::{Learned, OfflineInstantiator, Reach};
use crate::contract::{Stage, Workflow};
use crate::decide::Engine;
use crate::runtime::planner::{Lesson, ReSearch, RepairContext, Rewrite, SuffixRepairer};

/// Re-reads the instruction with the offline instantiator (the default
/// repairer of the harness and the CLI). A workflow that is not the offline
/// reading of its instruction (authored, or from the LLM) is re-searched
/// instead: re-reading would replace contracts someone chose.
#[derive(Debug, Clone, Copy, Default)]
pub struct Reinstantiate {
    /// The reach the workflow was instantiated with.
    pub reach: Reach,
}

impl SuffixRepairer for Reinstantiate {
    fn repair(&self, engine: &Engine, wf: &Workflow, ctx: &RepairContext) -> Rewrite {
        match self.reread(engine, wf, ctx) {
            Ok(r) => r,
            Err(why) => {
                let r = ReSearch.repair(engine, wf, ctx);
                Rewrite {
                    how: format!("{} ({why})", r.how),
                    ..r
                }
            }
        }
    }
}

impl Reinstantiate {
    fn reread(
        &self,
        engine: &Engine,
        wf: &Workflow,
        ctx: &RepairContext,
    ) -> Result<Rewrite, String> {
        let instruction = wf
            .instruction
            .as_deref()
            .ok_or("the workflow carries no instruction to re-read")?;
        let again = OfflineInstantiator::new(&engine.schema, &engine.ontology)
            .with_reach(self.reach)
            .instantiate_learned(instruction, &learned(engine, &ctx.lessons))
            .map_err(|d| crate::diag::render_all(&d))?
            .workflow;
        if !same_reading(&again, wf) {
            return Err("the workflow is not the offline reading of its instruction".into());
        }
        Ok(Rewrite {
            stages: suffix_from(wf, ctx.from, &again)?,
            how: describe(engine, &ctx.lessons),
        })
    }
}

/// The lessons in the instantiator's terms: by clause span, with executor names.
pub fn learned(engine: &Engine, lessons: &[Lesson]) -> Learned {
    let mut out = Learned::default();
    for l in lessons {
        let Some(span) = l.span else { continue };
        let c = out.at_mut(span);
        c.repairs += 1;
        for &label in &l.contradicted {
            if !c.contradicted.contains(&label) {
                c.contradicted.push(label);
            }
        }
        if let Some(e) = l.carrier {
            c.failed_carriers.push(engine.executor_name(e).to_string());
        }
    }
    out
}

/// The stages of `new` that replace `old.stages[from..]`: those whose span
/// starts where stage `from`'s does, or later.
pub fn suffix_from(old: &Workflow, from: usize, new: &Workflow) -> Result<Vec<Stage>, String> {
    let stage = old
        .stages
        .get(from)
        .ok_or("the repair starts past the last stage")?;
    let (start, _) = stage
        .span
        .ok_or_else(|| format!("stage {} has no span of the instruction", stage.id))?;
    let mut out = vec![];
    for s in &new.stages {
        match s.span {
            Some((a, _)) if a >= start => out.push(s.clone()),
            Some(_) => {}
            None => return Err(format!("the re-read stage {} has no span", s.id)),
        }
    }
    if out.is_empty() {
        return Err(format!("the re-reading has no stage from byte {start} on"));
    }
    Ok(out)
}

/// Same stages by span and goal, which lessons never change: `b` is an
/// offline reading of its instruction, as `a` is.
fn same_reading(a: &Workflow, b: &Workflow) -> bool {
    a.stages.len() == b.stages.len()
        && a.stages
            .iter()
            .zip(&b.stages)
            .all(|(x, y)| x.span == y.span && x.goal == y.goal)
}

/// One line for the repair event: what the re-reading went by.
fn describe(engine: &Engine, lessons: &[Lesson]) -> String {
    let mut by_stage: Vec<(String, Vec<String>, usize)> = vec![];
    for l in lessons {
        let names = l
            .contradicted
            .iter()
            .map(|&c| engine.ontology.name(c).to_string());
        match by_stage.iter_mut().find(|(s, ..)| *s == l.stage) {
            Some((_, labels, n)) => {
                labels.extend(names);
                *n += 1;
            }
            None => by_stage.push((l.stage.clone(), names.collect(), 1)),
        }
    }
    let parts: Vec<String> = by_stage
        .into_iter()
        .map(|(stage, mut labels, n)| {
            labels.sort();
            labels.dedup();
            let what = if labels.is_empty() {
                "failed".to_string()
            } else {
                format!("{} contradicted", labels.join(", "))
            };
            format!("{stage}: {what} ({n}x)")
        })
        .collect();
    format!(
        "re-read the instruction with what failed ({})",
        parts.join("; ")
    )
}

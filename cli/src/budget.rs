//! `contextflow budget-outs`: why the runs that never stopped did not, read
//! from their decision traces.
//!
//! A run that never completed its stop stage ran out of steps. Each such run is
//! put in one class by where it ended and what its last stage shows:
//!
//! * ended before the stop stage, its carrier **stalled** — fitness under
//!   the rules' own unfitness threshold ([`unfit_threshold`]: the `<` test on
//!   fitness of the row that transfers an unfit carrier) on most of the
//!   stage's last records, with no other carrier to hand the stage to;
//! * ended before the stop stage, its **handoff never held** otherwise (the
//!   carrier ended and was run again, repairs restarted it);
//! * ended on the stop stage with its **target never seen** there;
//! * ended on the stop stage with the target **seen, never confirmed** (the
//!   endpoint evidence, close and confident enough, never held).
//!
//! Beside each class: how many of its runs had the final stage's goal truly
//! met at some step (the `goal_met` annotation: the evidence was there to be
//! had, or not), and the repairs and promotions per run.

use crate::error::CmdResult;
use contextflow::diag::{Diagnostic, SourceFile};
use contextflow::lang::CmpOp;
use contextflow::lang::{Evidence, Val};
use contextflow::project::Project;
use contextflow::rules::{CondSpec, UpdateSpec};
use contextflow::runtime::trace::TraceRecord;
use contextflow::Workflow;
use contextflow::{Engine, UpdateKind};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Fitness under which a carrier counts as making no progress: the
/// threshold of the first row that transfers on a `<` (or `<=`) test of a
/// factor reading the packet's fitness (`executor_unfit` in the default
/// rules). `None` when the rules have no such row.
pub fn unfit_threshold(engine: &Engine) -> Option<f64> {
    let fitness = engine.schema.bindings.fitness;
    let table = &engine.table;
    table
        .rows
        .iter()
        .filter(|r| matches!(r.update, UpdateSpec::Transfer))
        .flat_map(|r| &r.conds)
        .find_map(|(f, spec)| match spec {
            CondSpec::Cmp(CmpOp::Lt | CmpOp::Le, v, _)
                if table.factors[*f].ir.reads_slot(fitness) =>
            {
                Some(*v)
            }
            _ => None,
        })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Stalled,
    HandoffNeverHeld,
    TargetNeverSeen,
    SeenNeverConfirmed,
}

impl Class {
    fn text(self) -> (&'static str, &'static str) {
        match self {
            Class::Stalled => (
                "before the stop stage",
                "its carrier stalled, no other to take it",
            ),
            Class::HandoffNeverHeld => ("before the stop stage", "its handoff never held"),
            Class::TargetNeverSeen => ("on the stop stage", "the target was never seen there"),
            Class::SeenNeverConfirmed => {
                ("on the stop stage", "the target was seen, never confirmed")
            }
        }
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    runs: u32,
    goal_met: u32,
    repairs: u32,
    promotions: u32,
}

/// One budget-out: its class, whether the last stage's goal was ever truly
/// met, and its repairs and promotions.
fn classify(
    wf: &Workflow,
    engine: &Engine,
    unfit: Option<f64>,
    records: &[TraceRecord],
    packets: &[Evidence],
) -> Option<(Class, bool, u32, u32)> {
    let last = records.last()?;
    let final_stage = last.active.clone()?;
    let count = |k: UpdateKind| records.iter().filter(|r| r.update.kind() == k).count() as u32;
    let (repairs, promotions) = (count(UpdateKind::Repair), count(UpdateKind::Promote));
    // The final stage's last stretch: the records since it last became active.
    let tail: Vec<(&TraceRecord, &Evidence)> = records
        .iter()
        .zip(packets)
        .rev()
        .take_while(|(r, _)| r.active.as_deref() == Some(final_stage.as_str()))
        .collect();
    let goal_met = tail
        .iter()
        .any(|(r, _)| r.annotation.goal_met == Some(true));
    let b = &engine.schema.bindings;
    let terminal = wf.stages.last().is_some_and(|s| s.id == final_stage);
    let class = if terminal {
        let target = wf.stages.last().and_then(|s| s.target);
        let visible = |ev: &Evidence| match (ev.slots.get(b.anchors.slot), target) {
            (Some(Val::Map(entries)), Some(t)) => entries.iter().any(|e| {
                e.label == t && matches!(e.fields.get(b.anchors.visible), Some(Val::Bool(true)))
            }),
            _ => false,
        };
        let seen = records
            .iter()
            .zip(packets)
            .filter(|(r, _)| r.active.as_deref() == Some(final_stage.as_str()))
            .any(|(_, ev)| visible(ev));
        if seen {
            Class::SeenNeverConfirmed
        } else {
            Class::TargetNeverSeen
        }
    } else {
        let unfit = tail
            .iter()
            .filter(|(_, ev)| match (ev.slots.get(b.fitness), unfit) {
                (Some(Val::Num(f)), Some(u)) => *f < u,
                _ => false,
            })
            .count();
        if 2 * unfit > tail.len() {
            Class::Stalled
        } else {
            Class::HandoffNeverHeld
        }
    };
    Some((class, goal_met, repairs, promotions))
}

pub fn cmd_budget_outs(project: &Project, paths: &[PathBuf], list: bool) -> CmdResult {
    let engine = project.engine(None)?;
    let unfit = unfit_threshold(&engine);
    let (schema, onto) = (&engine.schema, &engine.ontology);
    let files = crate::handoffs::trace_files(paths)?;
    let mut by: BTreeMap<Class, Tally> = BTreeMap::new();
    let mut lines = vec![];
    let mut stopped = 0;
    for f in &files {
        let trace = crate::report::load_trace(f)?;
        let parse = |dsl: &str, what: &str| {
            Workflow::from_source(
                &SourceFile::new(format!("{} ({what})", f.display()), dsl),
                schema,
                onto,
            )
        };
        if trace
            .records
            .iter()
            .any(|r| r.update.kind() == UpdateKind::Complete)
        {
            stopped += 1;
            continue;
        }
        // The workflow the run ended with: repairs may have rewritten it.
        let wf = match trace
            .records
            .iter()
            .rev()
            .find_map(|r| r.workflow_after.as_deref())
        {
            Some(after) => parse(after, "last repair")?,
            None => parse(&trace.header.workflow, "header")?,
        };
        // Each packet read back through the schema, as the engine reads it.
        let name = f.display().to_string();
        let packets = trace
            .records
            .iter()
            .map(|r| r.evidence(&name, schema, onto))
            .collect::<Result<Vec<_>, Vec<Diagnostic>>>()?;
        let Some((class, met, repairs, promotions)) =
            classify(&wf, &engine, unfit, &trace.records, &packets)
        else {
            continue;
        };
        let t = by.entry(class).or_default();
        t.runs += 1;
        t.goal_met += u32::from(met);
        t.repairs += repairs;
        t.promotions += promotions;
        if list {
            lines.push(format!(
                "{}  {}: {}{}",
                f.display(),
                class.text().0,
                class.text().1,
                if met {
                    " (goal truly met at some step)"
                } else {
                    ""
                }
            ));
        }
    }
    let outs: u32 = by.values().map(|t| t.runs).sum();
    println!(
        "{} traces: {stopped} stopped, {outs} ran out of steps\n",
        files.len()
    );
    println!(
        "| ended | why | runs | share | goal met at some step | repairs / run | promotions / run |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|");
    for (class, t) in &by {
        let (at, why) = class.text();
        let per = |x: u32| x as f64 / t.runs.max(1) as f64;
        println!(
            "| {at} | {why} | {} | {:.1}% | {} | {:.1} | {:.1} |",
            t.runs,
            100.0 * t.runs as f64 / outs.max(1) as f64,
            t.goal_met,
            per(t.repairs),
            per(t.promotions)
        );
    }
    if outs == 0 {
        println!("| – | no run ran out of steps | 0 | – | – | – | – |");
    }
    if list && !lines.is_empty() {
        println!();
        for l in lines {
            println!("{l}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The threshold is the rules', not a copy: an edit moves it, and rules
    /// without an unfitness row have none.
    #[test]
    fn the_unfit_threshold_is_read_from_the_rules() {
        let project = Project::locate(None);
        let engine = project.engine(None).expect("default rules");
        assert_eq!(unfit_threshold(&engine), Some(0.35));
        let text = std::fs::read_to_string(
            project
                .root
                .as_ref()
                .expect("the repository")
                .join("rules/default.yaml"),
        )
        .unwrap();
        let dir = std::env::temp_dir().join(format!("cf-unfit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let edited = dir.join("edited.yaml");
        std::fs::write(&edited, text.replace("\"< 0.35\"", "\"< 0.5\"")).unwrap();
        let engine = project.engine(Some(&edited)).expect("edited rules");
        assert_eq!(unfit_threshold(&engine), Some(0.5));
        let start = text.find("  - id: executor_unfit").unwrap();
        let end = start + text[start..].find("\n\n").unwrap() + 2;
        let without = dir.join("without.yaml");
        std::fs::write(&without, format!("{}{}", &text[..start], &text[end..])).unwrap();
        let engine = project
            .engine(Some(&without))
            .expect("rules without the row");
        assert_eq!(unfit_threshold(&engine), None);
        std::fs::remove_dir_all(&dir).ok();
    }
}

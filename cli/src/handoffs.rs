//! `contextflow handoffs`: which rule rows hand on stages whose goal was not
//! truly achieved, read from the decision traces of a benchmark run.
//!
//! The harness writes into every record's annotation whether the active
//! stage's goal was truly met (`goal_met`, the simulator's judgement; the
//! engine never reads it). A `promote` record with `goal_met: false` is an
//! unsupported handoff. Each stage of a trace is counted once, on its first
//! handoff, and stops are not handoffs (the bench judges them apart, as
//! *Unsupp. stop*): the benchmark's audit counts the same way, so the totals
//! equal its figures.

use crate::error::{fail, CmdResult};
use contextflow::diag::{RunCode, SourceFile};
use contextflow::project::Project;
use contextflow::UpdateKind;
use contextflow::Workflow;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Default, Clone, Copy)]
struct Count {
    handoffs: u32,
    unsupported: u32,
}

/// The decision traces among `paths`: files named outright, and the
/// `*.jsonl` traces under directories (a bench's `episodes.jsonl` excluded).
pub fn trace_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, Vec<contextflow::diag::Diagnostic>> {
    let mut files = vec![];
    for p in paths {
        if p.is_dir() {
            let mut under = vec![];
            contextflow::project::walk(p, &mut under);
            files.extend(under.into_iter().filter(|f| {
                f.extension().is_some_and(|x| x == "jsonl")
                    && f.file_name() != Some("episodes.jsonl".as_ref())
            }));
        } else {
            // A file named outright is read as a trace (and a missing one
            // is reported by name).
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err(fail(
            RunCode::NoTraces,
            "no decision traces found (run `contextflow bench --traces contextflow` and pass its --out directory)",
        ));
    }
    Ok(files)
}

pub fn cmd_handoffs(project: &Project, paths: &[PathBuf]) -> CmdResult {
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let files = trace_files(paths)?;
    let mut by: BTreeMap<(String, String), Count> = BTreeMap::new();
    let mut unjudged = 0u32;
    for f in &files {
        let trace = crate::report::load_trace(f)?;
        let wf = Workflow::from_source(
            &SourceFile::new(f.display().to_string(), trace.header.workflow.clone()),
            &schema,
            &onto,
        )?;
        let action = |id: &str| {
            wf.stages
                .iter()
                .find(|s| s.id == id)
                .and_then(|s| s.action.clone())
                .unwrap_or_else(|| "-".into())
        };
        let mut judged: BTreeSet<String> = BTreeSet::new();
        for r in &trace.records {
            // Stops are judged apart (as in the bench).
            if r.update.kind() != UpdateKind::Promote {
                continue;
            }
            let Some(active) = &r.active else { continue };
            if !judged.insert(active.clone()) {
                continue;
            }
            let Some(met) = r.annotation.goal_met else {
                unjudged += 1;
                continue;
            };
            let c = by
                .entry((r.fired.clone().unwrap_or_default(), action(active)))
                .or_default();
            c.handoffs += 1;
            if !met {
                c.unsupported += 1;
            }
        }
    }
    let mut rows: Vec<_> = by.into_iter().collect();
    rows.sort_by(|a, b| b.1.handoffs.cmp(&a.1.handoffs).then(a.0.cmp(&b.0)));
    let total = rows.iter().fold(Count::default(), |t, (_, c)| Count {
        handoffs: t.handoffs + c.handoffs,
        unsupported: t.unsupported + c.unsupported,
    });
    let pct = |c: &Count| 100.0 * c.unsupported as f64 / c.handoffs.max(1) as f64;
    println!(
        "{} traces; first handoff of each stage, judged against the simulator's truth\n",
        files.len()
    );
    println!("| row | stage action | handoffs | unsupported | rate |");
    println!("|---|---|---:|---:|---:|");
    for ((row, action), c) in &rows {
        println!(
            "| {row} | {action} | {} | {} | {:.1}% |",
            c.handoffs,
            c.unsupported,
            pct(c)
        );
    }
    println!(
        "| **all** | | {} | {} | {:.1}% |",
        total.handoffs,
        total.unsupported,
        pct(&total)
    );
    if unjudged > 0 {
        println!("\n{unjudged} handoffs of stages that name nothing checkable are not judged.");
    }
    Ok(ExitCode::SUCCESS)
}

//! `contextflow budget-outs`: why the runs that never stopped did not, read
//! from their decision traces.
//!
//! A run that never completed its stop stage ran out of steps. Each such run is
//! put in one class by where it ended and what its last stage shows:
//!
//! * ended before the stop stage, its carrier **stalled** — fitness under
//!   [`UNFIT`] on most of the stage's last records, with no other carrier to
//!   hand the stage to;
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
use contextflow::contract::Workflow;
use contextflow::decide::UpdateKind;
use contextflow::diag::SourceFile;
use contextflow::ontology::Ontology;
use contextflow::project::Project;
use contextflow::runtime::trace::TraceRecord;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Fitness under which a carrier counts as making no progress (the
/// `executor_unfit` row's threshold in the default rules).
pub const UNFIT: f64 = 0.35;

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
    onto: &Ontology,
    records: &[TraceRecord],
) -> Option<(Class, bool, u32, u32)> {
    let last = records.last()?;
    let final_stage = last.active.clone()?;
    let count = |k: UpdateKind| records.iter().filter(|r| r.update.kind() == k).count() as u32;
    let (repairs, promotions) = (count(UpdateKind::Repair), count(UpdateKind::Promote));
    // The final stage's last stretch: the records since it last became active.
    let tail: Vec<&TraceRecord> = records
        .iter()
        .rev()
        .take_while(|r| r.active.as_deref() == Some(final_stage.as_str()))
        .collect();
    let goal_met = tail.iter().any(|r| r.annotation.goal_met == Some(true));
    let terminal = wf.stages.last().is_some_and(|s| s.id == final_stage);
    let class = if terminal {
        let target = wf
            .stages
            .last()
            .and_then(|s| s.target)
            .map(|t| onto.name(t));
        let seen = records
            .iter()
            .filter(|r| r.active.as_deref() == Some(final_stage.as_str()))
            .any(|r| {
                target.is_some_and(|t| r.packet["anchors"][t]["visible"].as_bool() == Some(true))
            });
        if seen {
            Class::SeenNeverConfirmed
        } else {
            Class::TargetNeverSeen
        }
    } else {
        let unfit = tail
            .iter()
            .filter(|r| r.packet["fitness"].as_f64().is_some_and(|f| f < UNFIT))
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
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let files = crate::handoffs::trace_files(paths)?;
    let mut by: BTreeMap<Class, Tally> = BTreeMap::new();
    let mut lines = vec![];
    let mut stopped = 0;
    for f in &files {
        let trace = crate::report::load_trace(f)?;
        let parse = |dsl: &str, what: &str| {
            Workflow::from_source(
                &SourceFile::new(format!("{} ({what})", f.display()), dsl),
                &schema,
                &onto,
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
        let Some((class, met, repairs, promotions)) = classify(&wf, &onto, &trace.records) else {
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

//! Replay: re-decide every recorded packet of a trace with the current
//! (possibly edited) rules, in the workflow state it was recorded in, and
//! report which steps now decide differently. Used to gate rule edits.

use super::belief::StageBelief;
use super::trace::{Trace, TraceHeader, TraceRecord};
use crate::contract::Workflow;
use crate::decide::{Engine, UpdateRecord};
use crate::diag::{Diagnostic, RunCode, SourceFile};
use serde::Serialize;

/// A recorded decision that the current rules would take differently.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// The step it was recorded at.
    pub step: u32,
    /// The stage active then.
    pub active: Option<String>,
    /// The row that fired when it was recorded.
    pub old_row: Option<String>,
    /// The row that fires now.
    pub new_row: Option<String>,
    /// The update recorded.
    pub old_update: UpdateRecord,
    /// The update the current rules choose.
    pub new_update: UpdateRecord,
    /// The recorded update as one-line text.
    pub old_text: String,
    /// The new update as one-line text.
    pub new_text: String,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Decisions replayed.
    pub records: usize,
    /// (line, bytes present) of a record cut off at the end of the file.
    pub truncated: Option<(usize, usize)>,
    /// The first [`MAX_CHANGES_LISTED`] changed decisions.
    pub changes: Vec<Change>,
    /// How many decisions changed in all.
    pub changed: usize,
    /// The rule sets the trace was decided with, in order: one, unless the
    /// rules were reloaded while it was recorded.
    pub segments: Vec<RulesSegment>,
    /// The stage belief recomputed from the header's parameters and each
    /// record's packet (none when the trace was recorded without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub belief: Option<BeliefCheck>,
}

/// A run of records decided with one rule set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RulesSegment {
    /// The rule set's digest (none in traces before version 4).
    pub digest: Option<String>,
    /// The step of its first record.
    pub first_step: u32,
    /// Its records.
    pub records: usize,
    /// How many of them the rules replayed with decide differently.
    pub changed: usize,
    /// It is the rule set replayed with (same digest).
    pub replayed_with: bool,
}

/// The stage belief as a replay recomputed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct BeliefCheck {
    /// Records whose belief was recomputed and compared.
    pub records: usize,
    /// How many of them the recomputation does not reproduce exactly (0:
    /// the belief replays byte for byte).
    pub differ: usize,
    /// The step of the first that differs.
    pub first_differing_step: Option<u32>,
}

/// Changed decisions a report lists; the rest are counted in `changed`.
pub const MAX_CHANGES_LISTED: usize = 10_000;

/// Replays a trace held in memory.
pub fn replay(
    engine: &Engine,
    trace: &Trace,
    trace_name: &str,
) -> Result<ReplayReport, Vec<Diagnostic>> {
    let mut report = replay_records(
        engine,
        &trace.header,
        trace.records.iter().cloned().map(Ok),
        trace_name,
    )?;
    report.truncated = trace.truncated;
    Ok(report)
}

/// Replays a stream of records (`trace::open`): memory stays that of one
/// record and the listed changes, whatever the trace's length.
pub fn replay_stream<R: std::io::BufRead>(
    engine: &Engine,
    mut stream: super::trace::TraceStream<R>,
    trace_name: &str,
) -> Result<ReplayReport, Vec<Diagnostic>> {
    let header = stream.header.clone();
    let mut report = replay_records(engine, &header, stream.by_ref(), trace_name)?;
    report.truncated = stream.truncated;
    Ok(report)
}

fn replay_records(
    engine: &Engine,
    header: &TraceHeader,
    records: impl Iterator<Item = Result<TraceRecord, Diagnostic>>,
    trace_name: &str,
) -> Result<ReplayReport, Vec<Diagnostic>> {
    let parse_wf = |dsl: &str, what: &str| {
        Workflow::from_source(
            &SourceFile::new(format!("{trace_name} ({what})"), dsl),
            &engine.schema,
            &engine.ontology,
        )
    };
    let mut wf = parse_wf(&header.workflow, "header workflow")?;
    let mut changes = vec![];
    let mut changed = 0;
    let mut count = 0;
    let mut segments: Vec<RulesSegment> = vec![];
    let mut belief = header
        .belief
        .clone()
        .map(|cfg| StageBelief::new(cfg, &engine.schema, &wf));
    let mut check = belief.as_ref().map(|_| BeliefCheck::default());
    for (i, r) in records.enumerate() {
        let r = r.map_err(|d| vec![d])?;
        count += 1;
        if segments.last().is_none_or(|s| s.digest != r.digest) {
            segments.push(RulesSegment {
                replayed_with: r.digest.as_deref() == Some(engine.table.digest.as_str()),
                digest: r.digest.clone(),
                first_step: r.step,
                records: 0,
                changed: 0,
            });
        }
        let segment = segments.last_mut().expect("pushed above");
        segment.records += 1;
        for st in &r.state {
            let Some(s) = wf.stages.iter_mut().find(|s| s.id == st.id) else {
                return Err(vec![Diagnostic::error(
                    RunCode::Trace,
                    format!("record {} names unknown stage `{}`", i + 1, st.id),
                )
                .in_file(trace_name)
                .expected("stages of the trace's workflow")]);
            };
            s.status = st.status;
            s.refined = st.refined;
        }
        let ev = r.evidence(trace_name, &engine.schema, &engine.ontology)?;
        let view = belief.as_mut().map(|b| b.update(&wf, &ev).clone());
        if let (Some(c), Some(v)) = (check.as_mut(), &view) {
            c.records += 1;
            if r.belief.as_deref() != Some(v.p.as_slice()) {
                c.differ += 1;
                c.first_differing_step.get_or_insert(r.step);
            }
        }
        let d = engine.decide_with(&wf, &ev, view.as_ref());
        let new_row = d.row.map(|k| engine.table.rows[k].id.clone());
        let new_update = engine.record(&d.update, &wf);
        if new_row != r.fired || new_update != r.update {
            changed += 1;
            segment.changed += 1;
        }
        if (new_row != r.fired || new_update != r.update) && changes.len() < MAX_CHANGES_LISTED {
            changes.push(Change {
                step: r.step,
                active: r.active.clone(),
                old_row: r.fired.clone(),
                new_row,
                old_text: r.update.to_string(),
                new_text: new_update.to_string(),
                old_update: r.update.clone(),
                new_update,
            });
        }
        if let Some(after) = &r.workflow_after {
            wf = parse_wf(after, &format!("workflow after step {}", r.step))?;
        }
    }
    Ok(ReplayReport {
        records: count,
        truncated: None,
        changes,
        changed,
        segments,
        belief: check,
    })
}

/// Side-by-side text rendering of a replay report.
pub fn render(report: &ReplayReport) -> String {
    let mut s = String::new();
    if report.changed == 0 {
        s.push_str(&format!(
            "{} decision(s) replayed: none changed\n",
            report.records
        ));
    } else {
        let w = report
            .changes
            .iter()
            .map(|c| c.old_row.as_deref().unwrap_or("-").len())
            .max()
            .unwrap_or(3)
            .max(8);
        s.push_str(&format!(
            "{:>6}  {:<8}  {:<w$}  {}\n",
            "step", "stage", "old row", "new row"
        ));
        for c in &report.changes {
            s.push_str(&format!(
                "{:>6}  {:<8}  {:<w$}  {}\n{:>6}  {:<8}  {:<w$}  {}\n",
                c.step,
                c.active.as_deref().unwrap_or("-"),
                c.old_row.as_deref().unwrap_or("-"),
                c.new_row.as_deref().unwrap_or("-"),
                "",
                "",
                c.old_text,
                c.new_text,
            ));
        }
        if report.changed > report.changes.len() {
            s.push_str(&format!(
                "(the first {} changes are listed)\n",
                report.changes.len()
            ));
        }
        s.push_str(&format!(
            "{} of {} decision(s) would change\n",
            report.changed, report.records
        ));
    }
    if report.segments.len() > 1 {
        s.push_str(&format!(
            "the rules were reloaded while the trace was recorded: {} rule sets\n",
            report.segments.len()
        ));
        for seg in &report.segments {
            s.push_str(&format!(
                "  from step {:>5}  rules {}  {} decision(s), {} would change{}\n",
                seg.first_step,
                seg.digest.as_deref().unwrap_or("(unnamed)"),
                seg.records,
                seg.changed,
                if seg.replayed_with {
                    "  (the rules replayed with)"
                } else {
                    ""
                }
            ));
        }
    }
    if let Some(b) = &report.belief {
        if b.differ == 0 {
            s.push_str(&format!(
                "stage belief recomputed on {} record(s): identical\n",
                b.records
            ));
        } else {
            s.push_str(&format!(
                "stage belief recomputed on {} record(s): {} differ, the first at step {}\n",
                b.records,
                b.differ,
                b.first_differing_step.unwrap_or(0)
            ));
        }
    }
    if let Some((line, bytes)) = report.truncated {
        s.push_str(&format!("note: the trace ends inside line {line} ({bytes} bytes); replayed up to the last whole record\n"));
    }
    s
}

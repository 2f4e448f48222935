//! Evidence sequences: hand-made (or exported) packets for a workflow, one
//! per step, as used by `contextflow follow` and the runtime's fixtures.
//!
//! ```json
//! { "workflow": "../../contracts/examples/sink_trace.cf",
//!   "description": "...",
//!   "packets": [ { "step": 3, "packet": { "region": "hallway", ... } } ] }
//! ```
//! `workflow` is relative to the sequence file. Packets are validated against
//! the schema with positions into this file.

use super::events::Packet;
use crate::decide::Engine;
use crate::diag::{Diagnostic, EvidenceCode, RunCode, SourceFile};
use crate::json::{self, JKind, JNode};
use std::path::{Path, PathBuf};

/// A sequence file, read and checked.
#[derive(Debug, Clone)]
pub struct EvidenceSequence {
    /// The contract file, resolved against the sequence file's folder.
    pub workflow: PathBuf,
    /// What the sequence shows.
    pub description: String,
    /// The packets, in order.
    pub packets: Vec<Packet>,
}

/// Reads a sequence file, every packet checked against `engine`'s schema;
/// errors point into the file.
// Kept whole: one pass over the sequence file, its errors in file order.
pub fn read(path: &Path, engine: &Engine) -> Result<EvidenceSequence, Vec<Diagnostic>> {
    let src = SourceFile::read(path).map_err(|d| vec![d])?;
    let root = json::parse(&src).map_err(|d| vec![d])?;
    let err = |n: &JNode, msg: &str, exp: &str| {
        vec![Diagnostic::error(RunCode::Sequence, msg.to_string())
            .at(&src, n.span.start, 1)
            .expected(exp.to_string())]
    };
    let JKind::Obj(entries) = &root.kind else {
        return Err(err(
            &root,
            "an evidence sequence must be a JSON object",
            "{\"workflow\": ..., \"packets\": [...]}",
        ));
    };
    let get = |k: &str| entries.iter().find(|(n, _, _)| n == k).map(|(_, _, v)| v);
    for (k, ks, _) in entries {
        if !["workflow", "description", "packets"].contains(&k.as_str()) {
            return Err(vec![Diagnostic::error(
                EvidenceCode::UnknownField,
                format!("unknown key `{k}` in an evidence sequence"),
            )
            .at(&src, ks.start, ks.len())
            .expected("workflow, description, packets")
            .maybe_help(crate::diag::did_you_mean(
                k,
                ["workflow", "description", "packets"],
            ))]);
        }
    }
    let workflow = match get("workflow").map(|n| &n.kind) {
        Some(JKind::Str(s)) => path.parent().unwrap_or(Path::new(".")).join(s),
        _ => {
            return Err(err(
                &root,
                "the sequence names no workflow",
                "\"workflow\": \"path/to/workflow.cf\"",
            ))
        }
    };
    let description = match get("description").map(|n| &n.kind) {
        Some(JKind::Str(s)) => s.clone(),
        _ => String::new(),
    };
    let Some(JNode {
        kind: JKind::Arr(items),
        ..
    }) = get("packets")
    else {
        return Err(err(
            &root,
            "the sequence has no `packets` list",
            "\"packets\": [{\"step\": 0, \"packet\": {...}}]",
        ));
    };
    let mut packets = vec![];
    let mut diags = vec![];
    let mut last_step: Option<u32> = None;
    for it in items {
        let JKind::Obj(fields) = &it.kind else {
            diags.extend(err(
                it,
                "each entry must be an object",
                "{\"step\": N, \"packet\": {...}}",
            ));
            continue;
        };
        let step = fields
            .iter()
            .find(|(k, _, _)| k == "step")
            .map(|(_, _, v)| v);
        let packet = fields
            .iter()
            .find(|(k, _, _)| k == "packet")
            .map(|(_, _, v)| v);
        let (
            Some(JNode {
                kind: JKind::Num(n),
                span,
            }),
            Some(p),
        ) = (step, packet)
        else {
            diags.extend(err(
                it,
                "entry needs `step` (a number) and `packet`",
                "{\"step\": N, \"packet\": {...}}",
            ));
            continue;
        };
        if n.fract() != 0.0 || *n < 0.0 || *n > u32::MAX as f64 {
            diags.push(
                Diagnostic::error(RunCode::Sequence, format!("step {n} is not a step number"))
                    .at(&src, span.start, span.len())
                    .expected("a whole number"),
            );
            continue;
        }
        let step = *n as u32;
        if last_step.is_some_and(|l| step <= l) {
            diags.push(
                Diagnostic::error(
                    RunCode::Sequence,
                    format!(
                        "step {step} does not follow step {}",
                        last_step.unwrap_or(0)
                    ),
                )
                .at(&src, span.start, span.len())
                .expected("increasing step numbers"),
            );
            continue;
        }
        last_step = Some(step);
        match crate::evidence::from_node(&src, p, &engine.schema, &engine.ontology) {
            Ok(evidence) => packets.push(Packet {
                step,
                evidence,
                cues: vec![],
            }),
            Err(d) => diags.extend(d),
        }
    }
    if diags.is_empty() {
        Ok(EvidenceSequence {
            workflow,
            description,
            packets,
        })
    } else {
        Err(diags)
    }
}

/// One decision of a followed sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FollowedStep {
    /// The packet's step.
    pub step: u32,
    /// The stage active when it was decided.
    pub active: Option<String>,
    /// The row that fired.
    pub fired: String,
    /// The update.
    pub update: crate::decide::UpdateRecord,
    /// What it changed in the plan, if anything.
    pub plan_diff: Option<super::planner::PlanDiff>,
}

/// Feeds every packet of the sequence to the session, stopping at `complete`.
pub fn follow<P: super::port::ExecutorPort>(
    session: &mut super::session::Session<'_, P>,
    seq: &EvidenceSequence,
) -> std::io::Result<Vec<FollowedStep>> {
    let mut rows = vec![];
    for p in &seq.packets {
        let wf = &session.planner.workflow;
        let active = wf.active().map(|k| wf.stages[k].id.clone());
        let o = session.decide_on(p.step, p)?;
        let engine = session.engine();
        rows.push(FollowedStep {
            step: p.step,
            active,
            fired: o
                .fired
                .map(|r| engine.table.rows[r].id.clone())
                .unwrap_or_else(|| "-".into()),
            update: engine.record(&o.update, &session.planner.workflow),
            plan_diff: o.diff.clone(),
        });
        if o.stop {
            break;
        }
    }
    Ok(rows)
}

/// A decision sequence as a text table, with each non-empty plan diff below
/// its step. Used by `follow` and the runtime snapshots.
pub fn render(rows: &[FollowedStep]) -> String {
    let mut s = String::new();
    let fw = rows.iter().map(|r| r.fired.len()).max().unwrap_or(5).max(5);
    s.push_str(&format!(
        "{:>5}  {:<6}  {:<fw$}  update\n",
        "step", "stage", "row"
    ));
    for r in rows {
        s.push_str(&format!(
            "{:>5}  {:<6}  {:<fw$}  {}\n",
            r.step,
            r.active.as_deref().unwrap_or("-"),
            r.fired,
            r.update
        ));
        if let Some(d) = r.plan_diff.as_ref().filter(|d| !d.is_empty()) {
            let pad = " ".repeat(17 + fw);
            if !d.retained_prefix.is_empty() {
                s.push_str(&format!("{pad}kept: {}\n", d.retained_prefix.join(", ")));
            }
            if !d.revised_suffix.is_empty() {
                s.push_str(&format!("{pad}revised: {}\n", d.revised_suffix.join(", ")));
            }
            for c in &d.changes {
                s.push_str(&format!(
                    "{pad}{}.{}: {} -> {}\n",
                    c.stage, c.field, c.before, c.after
                ));
            }
            if let Some(r) = &d.reassigned {
                s.push_str(&format!(
                    "{pad}{} carrier: {} -> {}\n",
                    r.stage, r.from, r.to
                ));
            }
        }
    }
    s
}

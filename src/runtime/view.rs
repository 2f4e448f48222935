//! What a board shows at each recorded step, derived from a decision trace
//! alone: the instruction with the active stage's span, the active contract
//! with each part of its conditions marked as holding or missing on that
//! step's evidence, memory, evidence, executor, factors, rows tried, the
//! update with its explanation and the plan diff. The terminal board and the
//! HTML report both render these; neither re-derives anything.

use crate::contract::{Condition, StageStatus, Workflow};
use crate::decide::{Engine, UpdateKind};
use crate::diag::{Diagnostic, SourceFile};
use crate::lang::{Expr, ExprKind};
use crate::rules::Interpreter;
use crate::rules::{HitPolicy, RuleSet};
use crate::runtime::trace::{Trace, TraceHeader, TraceRecord};
use serde::Serialize;
use serde_json::Value;
use std::collections::HashMap;

/// One conjunct of a condition and whether it held.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Part {
    /// The conjunct as written.
    pub text: String,
    /// Whether it held on the step's evidence.
    pub holds: bool,
}

/// The active stage's contract as the board shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContractView {
    /// Its id.
    pub id: String,
    /// Its goal.
    pub goal: String,
    /// Its action.
    pub action: Option<String>,
    /// The stop stage.
    pub terminal: bool,
    /// Whether a refine update has sharpened it.
    pub refined: bool,
    /// Its carriers, by name.
    pub carriers: Vec<String>,
    /// Its expected evidence, conjunct by conjunct.
    pub expected: Vec<Part>,
    /// Its handoff, conjunct by conjunct.
    pub handoff: Vec<Part>,
    /// Its refine requirement, conjunct by conjunct.
    pub refine: Vec<Part>,
}

/// Everything the board shows at one recorded step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepView {
    /// The session's step.
    pub step: u32,
    /// The step the packet describes.
    pub packet_step: u32,
    /// Byte span of the active stage in the instruction.
    pub span: Option<(usize, usize)>,
    /// Every stage: (id, status).
    pub stages: Vec<(String, StageStatus)>,
    /// The active contract.
    pub contract: Option<ContractView>,
    /// The memory cues, as text.
    pub memory: Vec<String>,
    /// The packet's fields: (path, value).
    pub evidence: Vec<(String, String)>,
    /// The executor carrying the stage.
    pub executor: Option<String>,
    /// Its reported status.
    pub executor_status: String,
    /// Rule factors: (name, value).
    pub factors: Vec<(String, String)>,
    /// (row, matched, failed conditions)
    pub rows: Vec<(String, bool, Vec<String>)>,
    /// The row that fired.
    pub fired: Option<String>,
    /// The update's kind.
    pub update: UpdateKind,
    /// The update in one line (`promote S1 -> S2`).
    pub update_text: String,
    /// The fired row's explanation.
    pub explanation: String,
    /// Stages a repair kept.
    pub retained: Vec<String>,
    /// Stages a repair rewrote.
    pub revised: Vec<String>,
    /// The stage activated, if one was.
    pub activated: Option<String>,
    /// A transfer: (stage, from, to).
    pub reassigned: Option<(String, String, String)>,
    /// Each field changed: (stage, field, before, after).
    pub changes: Vec<(String, String, String, String)>,
    /// Whatever pose the caller annotated: x, y, heading (degrees).
    pub pose: Option<[f64; 3]>,
    /// The stage belief after this packet: P(stage in progress) per stage,
    /// in the order of `stages` (none in traces recorded without one).
    pub belief: Option<Vec<f64>>,
}

/// A whole trace as board steps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoardView {
    /// The instruction.
    pub instruction: String,
    /// The rule set's name.
    pub rules: String,
    /// The header's run metadata.
    pub meta: Value,
    /// One view per record.
    pub steps: Vec<StepView>,
}

fn conjuncts(e: &Expr) -> Vec<&Expr> {
    match &e.kind {
        ExprKind::And(parts) => parts.iter().collect(),
        _ => vec![e],
    }
}

fn short(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.fract() != 0.0 => format!("{x:.2}"),
            _ => n.to_string(),
        },
        Value::Null => "–".into(),
        other => other.to_string(),
    }
}

/// Builds step views record by record (a live board feeds it as the trace is written).
pub struct BoardBuilder<'e> {
    engine: &'e Engine,
    name: String,
    workflow: Workflow,
    no_rules: RuleSet,
}

impl<'e> BoardBuilder<'e> {
    /// Fails only on a header whose workflow does not check against the
    /// engine's schema and ontology.
    pub fn new(
        engine: &'e Engine,
        header: &TraceHeader,
        name: &str,
    ) -> Result<Self, Vec<Diagnostic>> {
        Ok(BoardBuilder {
            engine,
            name: name.to_string(),
            workflow: parse_workflow(engine, &header.workflow, name, "header workflow")?,
            no_rules: RuleSet {
                name: String::new(),
                sources: vec![],
                hit_policy: HitPolicy::First,
                factors: vec![],
                rows: vec![],
                costs: None,
            },
        })
    }

    /// The next record's view (records must come in trace order: a repair's
    /// workflow carries forward).
    // Kept whole: one record replayed into the view in trace order.
    pub fn push(&mut self, r: &TraceRecord) -> Result<StepView, Vec<Diagnostic>> {
        let engine = self.engine;
        let wf = &mut self.workflow;
        let interp = Interpreter::new(&self.no_rules, &engine.schema, &engine.ontology);
        let ctx = HashMap::new();
        let parts = |c: &Condition, packet: &Value| -> Vec<Part> {
            conjuncts(&c.expr)
                .into_iter()
                .map(|e| Part {
                    text: e.render(),
                    holds: interp.eval(e, packet, &ctx).truthy(),
                })
                .collect()
        };
        for st in &r.state {
            if let Some(s) = wf.stages.iter_mut().find(|s| s.id == st.id) {
                s.status = st.status;
                s.refined = st.refined;
            }
        }
        let active = r
            .active
            .as_ref()
            .and_then(|a| wf.stages.iter().find(|s| &s.id == a));
        let contract = active.map(|s| ContractView {
            id: s.id.clone(),
            goal: s.goal.clone(),
            action: s.action.clone(),
            terminal: s.terminal,
            refined: s.refined,
            carriers: s
                .carriers
                .iter()
                .map(|&c| engine.executor_name(c).to_string())
                .collect(),
            expected: s
                .expected
                .as_ref()
                .map(|c| parts(c, &r.packet))
                .unwrap_or_default(),
            handoff: parts(&s.handoff, &r.packet),
            refine: s
                .refine
                .as_ref()
                .map(|c| parts(c, &r.packet))
                .unwrap_or_default(),
        });
        let span = active.and_then(|s| s.span);
        let mut evidence = vec![];
        if let Some(m) = r.packet.as_object() {
            for (k, v) in m {
                match v {
                    Value::Object(inner) => {
                        for (k2, v2) in inner {
                            evidence.push((format!("{k}.{k2}"), short(v2)));
                        }
                    }
                    Value::Array(items) => evidence.push((
                        k.clone(),
                        items.iter().map(short).collect::<Vec<_>>().join("; "),
                    )),
                    v => evidence.push((k.clone(), short(v))),
                }
            }
        }
        let diff = &r.plan_diff;
        let b = &engine.schema.bindings;
        let executor_status = engine.schema.slots[b.executor_status.slot]
            .path
            .split('.')
            .fold(&r.packet, |v, key| &v[key]);
        let view = StepView {
            step: r.step,
            packet_step: r.packet_step,
            span,
            stages: r.state.iter().map(|s| (s.id.clone(), s.status)).collect(),
            contract,
            memory: r
                .memory
                .iter()
                .map(|c| format!("step {} {}: {}", c.step, c.kind.name(), c.text))
                .collect(),
            evidence,
            executor: r.executor.clone(),
            executor_status: short(executor_status),
            factors: r
                .factors
                .iter()
                .map(|(k, v)| (k.clone(), v.short()))
                .collect(),
            rows: r
                .rows_tried
                .iter()
                .map(|t| (t.row.clone(), t.matched, t.failed.clone()))
                .collect(),
            fired: r.fired.clone(),
            update: r.update.kind(),
            update_text: r.update.to_string(),
            explanation: r.explanation.clone(),
            retained: diff.retained_prefix.clone(),
            revised: diff.revised_suffix.clone(),
            activated: diff.activated.clone(),
            reassigned: diff
                .reassigned
                .as_ref()
                .map(|r| (r.stage.clone(), r.from.clone(), r.to.clone())),
            changes: diff
                .changes
                .iter()
                .map(|c| {
                    (
                        c.stage.clone(),
                        c.field.name().to_string(),
                        c.before.clone(),
                        c.after.clone(),
                    )
                })
                .collect(),
            pose: r.annotation.pose,
            belief: r.belief.clone(),
        };
        if let Some(after) = &r.workflow_after {
            *wf = parse_workflow(
                engine,
                after,
                &self.name,
                &format!("workflow after step {}", r.step),
            )?;
        }
        Ok(view)
    }
}

fn parse_workflow(
    engine: &Engine,
    dsl: &str,
    name: &str,
    what: &str,
) -> Result<Workflow, Vec<Diagnostic>> {
    Workflow::from_source(
        &SourceFile::new(format!("{name} ({what})"), dsl),
        &engine.schema,
        &engine.ontology,
    )
}

/// Every step's view of a whole trace.
pub fn board(engine: &Engine, trace: &Trace, name: &str) -> Result<BoardView, Vec<Diagnostic>> {
    let mut b = BoardBuilder::new(engine, &trace.header, name)?;
    let steps = trace
        .records
        .iter()
        .map(|r| b.push(r))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BoardView {
        instruction: trace.header.instruction.clone().unwrap_or_default(),
        rules: trace.header.rules.clone(),
        meta: trace.header.meta.clone(),
        steps,
    })
}

//! One decision: packet + workflow state → factor values → fired row →
//! resolved scoped update, with everything needed to explain it.

use crate::contract::{StageStatus, Workflow};
use crate::diag::Diagnostic;
use crate::lang::{Context, CtxVar, Evidence, Val};
use crate::lang::{Schema, Type};
use crate::ontology::{LabelId, Ontology};
use crate::rules::{compile, DecisionTable, FactorKind, FactorValues};
use crate::rules::{PromoteTarget, RepairScope, RepairStart, RuleSet, UpdateSpec};
use crate::runtime::belief::BeliefView;

mod explain;
mod update;

pub use explain::{Decision, Explained, FactorReport, FactorValue, RowTrial};
pub use update::{Update, UpdateKind, UpdateRecord};

/// Schema, ontology and compiled table: everything a decision needs.
#[derive(Debug, Clone)]
pub struct Engine {
    /// The evidence schema packets are read against.
    pub schema: Schema,
    /// The labels contracts, rules and packets name.
    pub ontology: Ontology,
    /// The rules, compiled: factors and rows, tried first to last.
    pub table: DecisionTable,
    /// Warnings the compiler raised (errors prevent construction).
    pub warnings: Vec<Diagnostic>,
}

impl Engine {
    /// Compiles `rules` against the schema and ontology; the errors are
    /// every one the compiler found (warnings are kept in
    /// [`Engine::warnings`]).
    pub fn new(
        schema: Schema,
        ontology: Ontology,
        rules: &RuleSet,
    ) -> Result<Engine, Vec<Diagnostic>> {
        let compiled = compile(rules, &schema, &ontology);
        match compiled.table {
            Some(table) => Ok(Engine {
                schema,
                ontology,
                table,
                warnings: compiled.diagnostics,
            }),
            None => Err(compiled.diagnostics),
        }
    }

    /// Compiles `rules` against this engine's schema and ontology and, when
    /// they compile, swaps the new table in (with its warnings); when they
    /// do not, the table in force stays and the errors are returned. `Ok`
    /// says whether the table's behaviour changed (its digest).
    pub fn reload(&mut self, rules: &RuleSet) -> Result<bool, Vec<Diagnostic>> {
        let compiled = compile(rules, &self.schema, &self.ontology);
        let Some(table) = compiled.table else {
            return Err(compiled.diagnostics);
        };
        let changed = table.digest != self.table.digest;
        self.table = table;
        self.warnings = compiled.diagnostics;
        Ok(changed)
    }

    /// The executor the packet says carries the active stage.
    pub fn current_executor(&self, ev: &Evidence) -> Option<u32> {
        match ev.slots.get(self.schema.bindings.executor_kind) {
            Some(Val::Sym(s)) => Some(*s),
            _ => None,
        }
    }

    /// Whether perception has nothing on `label`: no tracked anchor and not
    /// the current region. A handoff on such a target can be neither
    /// supported nor contradicted by what the agent perceives (the monitor's
    /// `contradicted` set is no perception: it names the target of a stage
    /// that failed twice).
    pub fn unseen(&self, label: LabelId, ev: &Evidence) -> bool {
        let b = &self.schema.bindings;
        let tracked = match ev.slots.get(b.anchors.slot) {
            Some(Val::Map(entries)) => entries.iter().any(|e| e.label == label),
            _ => false,
        };
        let here = matches!(ev.slots.get(b.region), Some(Val::Sym(r)) if *r == label);
        !tracked && !here
    }

    /// The active stage expects to be in the room the completed stage before
    /// it entered, and the agent is in neither (the search failing in the
    /// hallway after "enter the kitchen": the kitchen is part of what
    /// failed). A passed landmark behind the agent is no such loss.
    fn room_lost(&self, wf: &Workflow, k: usize, ev: &Evidence, cx: &Context) -> bool {
        let region = self.schema.bindings.region;
        let in_room = |c: &crate::contract::Condition| c.ir.reads_slot(region);
        let st = &wf.stages[k];
        let lost = st
            .expected
            .as_ref()
            .is_some_and(|e| in_room(e) && !e.ir.eval_bool(ev, cx));
        lost && k.checked_sub(1).map(|j| &wf.stages[j]).is_some_and(|p| {
            p.status.is_complete() && in_room(&p.handoff) && !p.handoff.ir.eval_bool(ev, cx)
        })
    }

    /// Computes the engine context variables for the active stage, without
    /// a stage belief (its variables read 0).
    pub fn context(&self, wf: &Workflow, ev: &Evidence) -> Context {
        self.context_with(wf, ev, None)
    }

    /// Computes the engine context variables for the active stage, the
    /// belief's among them when there is one.
    pub fn context_with(
        &self,
        wf: &Workflow,
        ev: &Evidence,
        belief: Option<&BeliefView>,
    ) -> Context {
        let mut cx = Context::default();
        // Without a belief nothing is held back: a row that waits for the
        // belief to agree decides as it did before there was one.
        let (done, downstream, entropy) = match belief {
            Some(b) => (b.done_p, b.downstream_p, b.entropy),
            None => (1.0, 1.0, 0.0),
        };
        cx.set_num(CtxVar::ActiveDoneP, done);
        cx.set_num(CtxVar::DownstreamP, downstream);
        cx.set_num(CtxVar::BeliefEntropy, entropy);
        let declared = || {
            let e = self.current_executor(ev)? as usize;
            Some(self.schema.executors.get(e)?.reliability)
        };
        let trust = match belief {
            Some(b) => b.trust,
            None => declared().unwrap_or(crate::lang::DEFAULT_RELIABILITY),
        };
        cx.set_num(CtxVar::ExecutorTrust, trust);
        let Some(k) = wf.active() else {
            return cx;
        };
        let st = &wf.stages[k];
        let handoff = st.handoff.ir.eval_bool(ev, &cx);
        let refinement = st.refine.as_ref().is_some_and(|r| r.ir.eval_bool(ev, &cx));
        let expected = match &st.expected {
            Some(e) => e.ir.eval_bool(ev, &cx),
            None => handoff,
        };
        let exec = self.current_executor(ev);
        let pending = |j: &usize| wf.stages[*j].status == StageStatus::Pending;
        let supported = (k + 1..wf.stages.len()).filter(pending).find(|&j| {
            wf.stages[j]
                .expected
                .as_ref()
                .is_some_and(|e| e.ir.eval_bool(ev, &cx))
        });
        let down_handoff = (k + 1..wf.stages.len())
            .filter(pending)
            .any(|j| wf.stages[j].handoff.ir.eval_bool(ev, &cx));
        cx.set_bool(
            CtxVar::ActiveHandoff,
            handoff && (!st.refined || refinement),
        );
        cx.set_bool(CtxVar::ActiveExpected, expected);
        cx.set_bool(CtxVar::ActiveRefinement, refinement);
        cx.set_bool(CtxVar::ActiveRefined, st.refined);
        cx.set_bool(CtxVar::ActiveCanRefine, st.refine.is_some() && !st.refined);
        cx.set_bool(CtxVar::ActiveTerminal, st.terminal);
        cx.set_bool(
            CtxVar::ActiveCarrierOk,
            exec.is_some_and(|e| st.carriers.contains(&e)),
        );
        cx.set_bool(
            CtxVar::ActiveHasAlternative,
            st.carriers.iter().any(|c| Some(*c) != exec),
        );
        cx.set_bool(CtxVar::DownstreamExpected, supported.is_some());
        cx.set_bool(CtxVar::DownstreamHandoff, down_handoff);
        cx.set_bool(
            CtxVar::DownstreamPastExit,
            supported.is_some_and(|j| behind_an_exit(wf, j, ev, &cx)),
        );
        cx.set_bool(CtxVar::ActiveRoomLost, self.room_lost(wf, k, ev, &cx));
        cx.set_bool(
            CtxVar::ActiveTargetUnseen,
            st.target.is_some_and(|t| self.unseen(t, ev)),
        );
        cx.set_num(CtxVar::ActiveIndex, k as f64);
        cx.set_num(CtxVar::WorkflowRemaining, (wf.stages.len() - k - 1) as f64);
        cx
    }

    /// The per-step decision (without a stage belief).
    pub fn decide(&self, wf: &Workflow, ev: &Evidence) -> Decision {
        self.decide_with(wf, ev, None)
    }

    /// The per-step decision, with what the stage belief says.
    pub fn decide_with(
        &self,
        wf: &Workflow,
        ev: &Evidence,
        belief: Option<&BeliefView>,
    ) -> Decision {
        let mut fv = FactorValues::default();
        let (row, update, context) = self.decide_into(wf, ev, belief, &mut fv);
        Decision {
            row,
            update,
            context,
            factors: fv,
        }
    }

    /// Allocation-light form of [`Engine::decide_with`] reusing `fv`.
    pub fn decide_into(
        &self,
        wf: &Workflow,
        ev: &Evidence,
        belief: Option<&BeliefView>,
        fv: &mut FactorValues,
    ) -> (Option<usize>, Update, Context) {
        let cx = self.context_with(wf, ev, belief);
        self.table.factor_values_into(ev, &cx, fv);
        let row = self.table.select(fv);
        let update = match row {
            Some(r) => self.resolve(&self.table.rows[r].update, wf, ev, &cx),
            None => Update::Continue,
        };
        (row, update, cx)
    }

    /// Turns a row's update spec into a concrete update for this workflow.
    /// An update that cannot apply (no later stage to promote to, no other
    /// carrier) degrades to `continue` rather than corrupting the plan.
    pub fn resolve(&self, spec: &UpdateSpec, wf: &Workflow, ev: &Evidence, cx: &Context) -> Update {
        let Some(k) = wf.active() else {
            return Update::Continue;
        };
        let st = &wf.stages[k];
        match spec {
            UpdateSpec::Continue => Update::Continue,
            UpdateSpec::Refine => match &st.refine {
                Some(r) if !st.refined => Update::Refine {
                    stage: k,
                    fields: r.mentions.clone(),
                },
                _ => Update::Continue,
            },
            UpdateSpec::Transfer => {
                let from = self.current_executor(ev);
                match st.carriers.iter().copied().find(|c| Some(*c) != from) {
                    Some(to) => Update::Transfer { stage: k, from, to },
                    None => Update::Continue,
                }
            }
            UpdateSpec::Promote { target } => {
                let supported: Vec<usize> = (k + 1..wf.stages.len())
                    .filter(|&j| wf.stages[j].status == StageStatus::Pending)
                    .filter(|&j| match &wf.stages[j].expected {
                        Some(e) => e.ir.eval_bool(ev, cx),
                        None => wf.stages[j].handoff.ir.eval_bool(ev, cx),
                    })
                    .collect();
                let to = match target {
                    PromoteTarget::Next => (k + 1 < wf.stages.len()).then_some(k + 1),
                    PromoteTarget::Supported => supported.first().copied(),
                    // The furthest this side of an exit not yet made (see
                    // `downstream.past_exit`): past one, every stage is.
                    PromoteTarget::FurthestSupported => supported
                        .iter()
                        .copied()
                        .take_while(|&j| !behind_an_exit(wf, j, ev, cx))
                        .last(),
                };
                match to {
                    Some(to) => Update::Promote { from: k, to },
                    None if st.terminal && matches!(target, PromoteTarget::Next) => {
                        Update::Complete { stage: k }
                    }
                    None => Update::Continue,
                }
            }
            UpdateSpec::Repair { scope, start } => match scope {
                RepairScope::Suffix => Update::Repair {
                    from: match start {
                        RepairStart::Active => k,
                        // A row chose it; with no stage before, the active one.
                        RepairStart::Previous => k.saturating_sub(1),
                    },
                    scope: *scope,
                },
                RepairScope::Global => Update::Repair {
                    from: 0,
                    scope: *scope,
                },
            },
            UpdateSpec::Complete => Update::Complete { stage: k },
        }
    }

    /// The schema's name of executor `e` (`?` out of range).
    pub fn executor_name(&self, e: u32) -> &str {
        self.schema
            .executors
            .get(e as usize)
            .map(|x| x.name.as_str())
            .unwrap_or("?")
    }

    /// Factor `i`'s value in `fv`, typed.
    pub fn factor_value(&self, fv: &FactorValues, i: usize) -> FactorValue {
        match self.table.factors[i].kind {
            FactorKind::Bool => FactorValue::Bool(fv.bools[i]),
            FactorKind::Num => FactorValue::Num(fv.nums[i]),
        }
    }

    /// The full explanation of a decision (recomputed from its inputs).
    pub fn explain(&self, wf: &Workflow, ev: &Evidence, d: &Decision) -> Explained {
        let fv = &d.factors;
        let factors: Vec<FactorReport> = (0..self.table.factors.len())
            .map(|i| FactorReport {
                name: self.table.factors[i].name.clone(),
                value: self.factor_value(fv, i),
                source: self.table.factors[i].source.clone(),
            })
            .collect();
        let context = CtxVar::ALL
            .iter()
            .map(|v| FactorReport {
                name: v.path().to_string(),
                value: match v.ty() {
                    Type::Bool => FactorValue::Bool(d.context.get_bool(*v)),
                    _ => FactorValue::Num(d.context.nums[v.index()]),
                },
                source: v.doc().to_string(),
            })
            .collect();
        let rows_tried = self.rows_tried(d.row, fv);
        let explanation = self.explanation(wf, ev, d);
        Explained {
            active: wf.active().map(|k| wf.stages[k].id.clone()),
            executor: self
                .current_executor(ev)
                .map(|e| self.executor_name(e).to_string()),
            context,
            factors,
            rows_tried,
            fired: d.row.map(|r| self.table.rows[r].id.clone()),
            update: self.record(&d.update, wf),
            explanation,
        }
    }

    /// Each row tried, in order, up to the one that fired (every row when
    /// none did), with the conditions that failed. A function of the
    /// factor values alone: a trace writes it only when they change.
    pub fn rows_tried(&self, fired: Option<usize>, fv: &FactorValues) -> Vec<RowTrial> {
        let Some(last_row) = self.table.rows.len().checked_sub(1) else {
            return vec![];
        };
        (0..=fired.unwrap_or(last_row).min(last_row))
            .map(|r| {
                let failed = self.table.failed_conditions(r, fv);
                RowTrial {
                    row: self.table.rows[r].id.clone(),
                    matched: failed.is_empty(),
                    failed,
                }
            })
            .collect()
    }

    /// The fired row's explanation, its placeholders filled from the
    /// workflow the decision was taken in.
    pub fn explanation(&self, wf: &Workflow, ev: &Evidence, d: &Decision) -> String {
        match d.row {
            Some(r) => self.render_template(&self.table.rows[r].explain, wf, ev, d),
            None => "no row matched; continuing".into(),
        }
    }

    fn render_template(&self, t: &str, wf: &Workflow, ev: &Evidence, d: &Decision) -> String {
        let mut out = String::new();
        let mut rest = t;
        let active = wf.active();
        while let Some(open) = rest.find('{') {
            out.push_str(&rest[..open]);
            let after = &rest[open + 1..];
            let Some(close) = after.find('}') else {
                out.push_str(&rest[open..]);
                return out;
            };
            let name = &after[..close];
            let sid = |i: usize| {
                wf.stages
                    .get(i)
                    .map(|s| s.id.clone())
                    .unwrap_or_else(|| "-".into())
            };
            let v = match name {
                "active" => active.map(sid).unwrap_or_else(|| "-".into()),
                "goal" => active
                    .map(|k| wf.stages[k].goal.clone())
                    .unwrap_or_else(|| "-".into()),
                "executor" => self
                    .current_executor(ev)
                    .map(|e| self.executor_name(e).to_string())
                    .unwrap_or_else(|| "none".into()),
                "next" => active.map(|k| sid(k + 1)).unwrap_or_else(|| "-".into()),
                "target" => match &d.update {
                    Update::Promote { to, .. } => sid(*to),
                    Update::Transfer { to, .. } => self.executor_name(*to).to_string(),
                    Update::Repair { from, .. } => sid(*from),
                    Update::Refine { fields, .. } => fields.join(", "),
                    Update::Complete { stage } => sid(*stage),
                    Update::Continue => "-".into(),
                },
                f => match self.table.factor(f) {
                    Some(i) => match self.factor_value(&d.factors, i) {
                        FactorValue::Num(x) if x.is_finite() => crate::lang::ast::fmt_num(x),
                        FactorValue::Num(x) if x.is_nan() => "null".into(),
                        FactorValue::Num(x) => if x > 0.0 { "\"inf\"" } else { "\"-inf\"" }.into(),
                        FactorValue::Bool(b) => b.to_string(),
                    },
                    None => format!("{{{f}}}"),
                },
            };
            out.push_str(&v);
            rest = &after[close + 1..];
        }
        out.push_str(rest);
        out
    }
}

impl Engine {
    /// The update's outside form: stage ids and executor names.
    pub fn record(&self, u: &Update, wf: &Workflow) -> UpdateRecord {
        let sid = |i: usize| {
            wf.stages
                .get(i)
                .map(|s| s.id.clone())
                .unwrap_or_else(|| format!("#{i}"))
        };
        match u {
            Update::Continue => UpdateRecord::Continue,
            Update::Refine { stage, fields } => UpdateRecord::Refine {
                stage: sid(*stage),
                fields: fields.clone(),
            },
            Update::Transfer { stage, from, to } => UpdateRecord::Transfer {
                stage: sid(*stage),
                from: from.map(|f| self.executor_name(f).to_string()),
                to: self.executor_name(*to).to_string(),
            },
            Update::Promote { from, to } => UpdateRecord::Promote {
                from: sid(*from),
                to: sid(*to),
            },
            Update::Repair { from, scope } => UpdateRecord::Repair {
                from: sid(*from),
                scope: *scope,
                kept: *from,
            },
            Update::Complete { stage } => UpdateRecord::Complete { stage: sid(*stage) },
        }
    }
}

/// Whether stage `j` lies beyond an exit that has not happened — one still
/// ahead, or skipped by a promotion, whose handoff fails on this evidence (the
/// agent is still in the room) — out of a room of the same kind that the route
/// later enters again: "exit the bedroom … into the bedroom and stop at the
/// mirror". Being in a bedroom then says nothing for stage `j` (it is the one
/// to leave), so its evidence must not promote the frontier past the exit.
pub fn behind_an_exit(wf: &Workflow, j: usize, ev: &Evidence, cx: &Context) -> bool {
    (0..j).any(|i| {
        let exit = &wf.stages[i];
        exit.action.as_deref() == Some("exit")
            && exit.status != StageStatus::Done
            && exit.target.is_some()
            && wf.stages[i + 1..=j].iter().any(|s| s.target == exit.target)
            && !exit.handoff.ir.eval_bool(ev, cx)
    })
}

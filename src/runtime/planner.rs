//! The planner holds the workflow and applies scoped updates. Each update
//! yields a [`PlanDiff`]: what was kept, what was revised, what was activated
//! or reassigned. Invariants (tested): a suffix repair never alters a completed
//! prefix stage, a transfer never changes a goal, a promotion never moves the
//! frontier backwards.

use super::events::{PlanView, StageEvent};
use super::port::StageGoal;
use crate::contract::{Condition, Stage, StageStatus, Workflow};
use crate::decide::{Engine, Update, UpdateKind};
use crate::ontology::LabelId;
use crate::rules::RepairScope;
use serde::{Deserialize, Serialize};

/// Which part of a stage an update changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageField {
    /// Its status.
    Status,
    /// Its goal text.
    Goal,
    /// Its handoff condition.
    Handoff,
    /// Its carriers.
    Carriers,
    /// Whether it is refined.
    Refined,
    /// The fields a refinement sharpened.
    RefinedFields,
    /// The landmark the stage is about (a repair re-read the clause).
    Target,
    /// The stage's expected evidence.
    Expected,
    /// A stage a repair added or dropped (its re-reading split the span differently).
    Stage,
}

impl StageField {
    /// Its name in plan diffs (`refined_fields`).
    pub fn name(self) -> &'static str {
        match self {
            StageField::Status => "status",
            StageField::Goal => "goal",
            StageField::Handoff => "handoff",
            StageField::Carriers => "carriers",
            StageField::Refined => "refined",
            StageField::RefinedFields => "refined_fields",
            StageField::Target => "target",
            StageField::Expected => "expected",
            StageField::Stage => "stage",
        }
    }
}

impl std::fmt::Display for StageField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One field of one stage, before and after an update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageChange {
    /// The stage's id.
    pub stage: String,
    /// The field.
    pub field: StageField,
    /// Its value before, rendered.
    pub before: String,
    /// Its value after, rendered.
    pub after: String,
}

/// A stage handed to another executor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reassignment {
    /// The stage's id.
    pub stage: String,
    /// The executor it leaves (`none` when none was assigned).
    pub from: String,
    /// The executor it goes to.
    pub to: String,
}

/// What one update changed in the plan: the trace's `plan_diff`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PlanDiff {
    /// The update's kind.
    pub kind: UpdateKind,
    /// Stages kept exactly as they were (the validated prefix for a repair).
    pub retained_prefix: Vec<String>,
    /// Stages rewritten by a repair.
    pub revised_suffix: Vec<String>,
    /// Every field changed.
    pub changes: Vec<StageChange>,
    /// The stage that became active, if one did.
    pub activated: Option<String>,
    /// A transfer, or a promotion or repair that changes carrier.
    pub reassigned: Option<Reassignment>,
}

impl PlanDiff {
    /// Nothing changed (a `continue`).
    pub fn is_empty(&self) -> bool {
        self.changes.is_empty() && self.activated.is_none() && self.reassigned.is_none()
    }
}

/// What the port should do after an update.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PortAction {
    /// Nothing: the executor goes on.
    None,
    /// Start (or restart with a new goal) this executor.
    Assign {
        /// The executor (schema index).
        executor: u32,
        /// What it is to do.
        goal: StageGoal,
    },
    /// Stop the episode (the workflow is complete).
    Stop,
}

/// What applying an update did: the diff, the port's instruction, the
/// stage events for the monitor, and whether the episode stops.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Applied {
    /// The plan diff.
    pub diff: PlanDiff,
    /// What the port is to do.
    pub port: PortAction,
    /// What happened to stages, for the monitor.
    pub stage_events: Vec<StageEvent>,
    /// The workflow is complete.
    pub stop: bool,
}

/// What an episode learned from one repair: the stage that failed, the
/// labels the monitor reported as contradicted there, and its carrier then.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lesson {
    /// When the repair was made.
    pub step: u32,
    /// Id of the stage that was active when the contradiction fired.
    pub stage: String,
    /// That stage's span of the instruction, if it has one.
    pub span: Option<(usize, usize)>,
    /// The labels the monitor reported contradicted there.
    pub contradicted: Vec<LabelId>,
    /// The executor carrying the stage then.
    pub carrier: Option<u32>,
}

/// Why a suffix is being repaired, for whatever rewrites it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairContext {
    /// When the repair is made.
    pub step: u32,
    /// First stage to rewrite (0 for a global repair).
    pub from: usize,
    /// Every lesson of the episode so far, this repair's last.
    pub lessons: Vec<Lesson>,
}

impl RepairContext {
    /// The executor carrying the stage that failed, this time.
    pub fn failed_carrier(&self) -> Option<u32> {
        self.lessons.last().and_then(|l| l.carrier)
    }
}

/// A rewritten suffix and how it was made (for the trace's repair event).
#[derive(Debug, Clone, PartialEq)]
pub struct Rewrite {
    /// The new suffix, its last stage terminal.
    pub stages: Vec<Stage>,
    /// How it was made, in words (the trace's repair summary).
    pub how: String,
}

/// Rewrites the unsupported suffix `wf.stages[ctx.from..]`. The planner keeps
/// the prefix, gives the new stages unique ids and makes the first active;
/// a rewrite that is empty or does not end on a terminal stage is refused
/// and [`ReSearch`] used instead.
///
/// [`crate::instantiate::repair::Reinstantiate`] re-reads the instruction
/// with the episode's lessons (the default of the harness and the CLI);
/// the LLM crate has one that asks the model.
pub trait SuffixRepairer: Send + Sync {
    /// The new suffix for `wf.stages[ctx.from..]`.
    fn repair(&self, engine: &Engine, wf: &Workflow, ctx: &RepairContext) -> Rewrite;
}

/// Re-search the contradicted stage: same goal and conditions, a different
/// carrier first (when there is one), refinements cleared, the rest pending.
/// The content does not change: the fallback when nothing can re-read the
/// instruction.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReSearch;

impl SuffixRepairer for ReSearch {
    fn repair(&self, _engine: &Engine, wf: &Workflow, ctx: &RepairContext) -> Rewrite {
        let mut stages = restart(&wf.stages[ctx.from..]);
        if let Some(first) = stages.first_mut() {
            if first.carriers.len() > 1 && ctx.failed_carrier() == first.carriers.first().copied() {
                first.carriers.rotate_left(1);
            }
        }
        Rewrite {
            stages,
            how: "re-searched with the same contracts".into(),
        }
    }
}

/// The stages again from the first: it active, the rest pending, refinements cleared.
fn restart(stages: &[Stage]) -> Vec<Stage> {
    stages
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut s = s.clone();
            s.refined = false;
            s.status = if i == 0 {
                StageStatus::Active
            } else {
                StageStatus::Pending
            };
            s
        })
        .collect()
}

/// Holds the workflow and applies scoped updates to it, as plan diffs.
pub struct Planner {
    /// The workflow, with its stages' statuses.
    pub workflow: Workflow,
    /// The executor carrying the active stage.
    pub assignment: Option<u32>,
    repairer: Box<dyn SuffixRepairer>,
    /// What the episode's repairs have learned, oldest first.
    pub lessons: Vec<Lesson>,
}

impl Planner {
    /// A planner starting `workflow`'s active stage with its first carrier;
    /// repairs re-search ([`ReSearch`]) until [`Planner::with_repairer`].
    pub fn new(workflow: Workflow) -> Planner {
        let assignment = workflow
            .active()
            .and_then(|k| workflow.stages[k].carriers.first().copied());
        Planner {
            workflow,
            assignment,
            repairer: Box::new(ReSearch),
            lessons: vec![],
        }
    }

    /// Uses `r` to rewrite suffixes.
    pub fn with_repairer(mut self, r: Box<dyn SuffixRepairer>) -> Planner {
        self.repairer = r;
        self
    }

    /// Stage `k`'s goal as an executor is given it.
    pub fn goal(&self, k: usize) -> StageGoal {
        let s = &self.workflow.stages[k];
        StageGoal {
            stage: k,
            goal: s.goal.clone(),
            action: s.action.clone(),
            target: s.target,
            span: s.span,
        }
    }

    /// What the monitor needs of the plan.
    pub fn view(&self) -> PlanView {
        let wf = &self.workflow;
        PlanView {
            active: wf.active(),
            target: wf.active().and_then(|k| wf.stages[k].target),
            stage_labels: wf.stages.iter().map(|s| stage_labels(s, 0)).collect(),
        }
    }

    /// Applies one update. `handoff_held` says whether the active stage's
    /// handoff condition held (a promotion then closes it as done, not partial).
    pub fn apply(
        &mut self,
        engine: &Engine,
        update: &Update,
        handoff_held: bool,
        step: u32,
        contradicted: &[LabelId],
    ) -> Applied {
        let mut a = Applied {
            diff: PlanDiff {
                kind: update.kind(),
                ..PlanDiff::default()
            },
            port: PortAction::None,
            stage_events: vec![],
            stop: false,
        };
        match update {
            Update::Continue => {}
            Update::Refine { stage, fields } => self.refine(*stage, fields, &mut a),
            Update::Transfer { stage, to, .. } => self.transfer(engine, *stage, *to, &mut a),
            Update::Promote { from, to } => self.promote(engine, *from, *to, handoff_held, &mut a),
            Update::Repair { from, scope } => {
                self.repair(engine, *from, *scope, step, contradicted, &mut a)
            }
            Update::Complete { stage } => self.complete(*stage, &mut a),
        }
        a
    }

    /// The active stage's handoff now also needs its `refine` clause.
    fn refine(&mut self, stage: usize, fields: &[String], a: &mut Applied) {
        let s = &mut self.workflow.stages[stage];
        if let Some(r) = &s.refine {
            a.diff.changes.push(StageChange {
                stage: s.id.clone(),
                field: StageField::Handoff,
                before: s.handoff.source.clone(),
                after: format!("{} and ({})", s.handoff.source, r.source),
            });
            a.diff.changes.push(StageChange {
                stage: s.id.clone(),
                field: StageField::RefinedFields,
                before: String::new(),
                after: fields.join(", "),
            });
            s.refined = true;
        }
    }

    /// Same stage and goal, another carrier.
    fn transfer(&mut self, engine: &Engine, stage: usize, to: u32, a: &mut Applied) {
        let from = self.assignment;
        self.assignment = Some(to);
        let id = self.workflow.stages[stage].id.clone();
        a.diff.reassigned = Some(Reassignment {
            stage: id,
            from: carrier_name(engine, from),
            to: carrier_name(engine, Some(to)),
        });
        a.port = PortAction::Assign {
            executor: to,
            goal: self.goal(stage),
        };
    }

    /// Stages `from..to` close (done if the handoff held, else partial) and
    /// `to` becomes active with its first carrier.
    fn promote(
        &mut self,
        engine: &Engine,
        from: usize,
        to: usize,
        handoff_held: bool,
        a: &mut Applied,
    ) {
        for j in from..to {
            let s = &mut self.workflow.stages[j];
            let (status, reason) = if j == from && handoff_held {
                (StageStatus::Done, "handoff condition held".to_string())
            } else {
                (
                    StageStatus::Partial,
                    format!(
                        "skipped: stage {} already supported by live evidence",
                        to + 1
                    ),
                )
            };
            a.diff.changes.push(StageChange {
                stage: s.id.clone(),
                field: StageField::Status,
                before: s.status.name().into(),
                after: status.name().into(),
            });
            s.status = status;
            a.stage_events.push(StageEvent::Completed {
                stage: j,
                id: s.id.clone(),
                status,
                reason,
            });
        }
        let s = &mut self.workflow.stages[to];
        a.diff.changes.push(StageChange {
            stage: s.id.clone(),
            field: StageField::Status,
            before: s.status.name().into(),
            after: "active".into(),
        });
        s.status = StageStatus::Active;
        a.diff.activated = Some(s.id.clone());
        a.diff.retained_prefix = self.workflow.stages[..to]
            .iter()
            .map(|s| s.id.clone())
            .collect();
        let before = self.assignment;
        let exec = self.workflow.stages[to].carriers.first().copied();
        self.assignment = exec;
        if before != exec {
            a.diff.reassigned = Some(Reassignment {
                stage: self.workflow.stages[to].id.clone(),
                from: carrier_name(engine, before),
                to: carrier_name(engine, exec),
            });
        }
        a.stage_events.push(StageEvent::Activated { stage: to });
        if let Some(e) = exec {
            a.port = PortAction::Assign {
                executor: e,
                goal: self.goal(to),
            };
        }
    }

    /// The suffix from `from` (or, for a global repair, the whole workflow)
    /// is rewritten by the repairer; the prefix before it is kept exactly.
    fn repair(
        &mut self,
        engine: &Engine,
        from: usize,
        scope: RepairScope,
        step: u32,
        contradicted: &[LabelId],
        a: &mut Applied,
    ) {
        let start = match scope {
            RepairScope::Suffix => from,
            RepairScope::Global => 0,
        };
        let failing = self.workflow.active().unwrap_or(from);
        let stage = &self.workflow.stages[failing];
        self.lessons.push(Lesson {
            step,
            stage: stage.id.clone(),
            span: stage.span,
            contradicted: contradicted.to_vec(),
            carrier: self.assignment,
        });
        let ctx = RepairContext {
            step,
            from: start,
            lessons: self.lessons.clone(),
        };
        let mut rewrite = self.repairer.repair(engine, &self.workflow, &ctx);
        if let Err(why) = acceptable(&rewrite.stages) {
            let fallback = ReSearch.repair(engine, &self.workflow, &ctx);
            rewrite = Rewrite {
                stages: fallback.stages,
                how: format!("{} (the rewrite was refused: {why})", fallback.how),
            };
        }
        let mut new_suffix = rewrite.stages;
        let old_suffix = &self.workflow.stages[start..];
        let prefix = &self.workflow.stages[..start];
        renumber(prefix, old_suffix, &mut new_suffix);
        for (i, s) in new_suffix.iter_mut().enumerate() {
            s.refined = false;
            s.status = if i == 0 {
                StageStatus::Active
            } else {
                StageStatus::Pending
            };
        }
        a.diff.retained_prefix = prefix.iter().map(|s| s.id.clone()).collect();
        for (k, new) in new_suffix.iter().enumerate() {
            a.diff.revised_suffix.push(new.id.clone());
            let fields = match old_suffix.get(k) {
                Some(old) => stage_fields(old, new, engine),
                None => vec![(StageField::Stage, String::new(), new.goal.clone())],
            };
            for (field, before, after) in fields {
                a.diff.changes.push(StageChange {
                    stage: new.id.clone(),
                    field,
                    before,
                    after,
                });
            }
        }
        for old in old_suffix.iter().skip(new_suffix.len()) {
            a.diff.changes.push(StageChange {
                stage: old.id.clone(),
                field: StageField::Stage,
                before: old.goal.clone(),
                after: String::new(),
            });
        }
        let summary = match scope {
            RepairScope::Suffix => format!(
                "kept {} prefix stage(s), revised {} from {}: {}",
                start,
                new_suffix.len(),
                self.workflow.stages[from].id,
                rewrite.how
            ),
            RepairScope::Global => {
                format!("replanned all {} stages: {}", new_suffix.len(), rewrite.how)
            }
        };
        self.workflow.stages.truncate(start);
        self.workflow.stages.extend(new_suffix);
        let active = start;
        a.diff.activated = Some(self.workflow.stages[active].id.clone());
        let before = self.assignment;
        let exec = self.workflow.stages[active].carriers.first().copied();
        self.assignment = exec;
        if before != exec {
            a.diff.reassigned = Some(Reassignment {
                stage: self.workflow.stages[active].id.clone(),
                from: carrier_name(engine, before),
                to: carrier_name(engine, exec),
            });
        }
        a.stage_events.push(StageEvent::Repaired {
            stage: active,
            scope,
            summary,
        });
        if let Some(e) = exec {
            a.port = PortAction::Assign {
                executor: e,
                goal: self.goal(active),
            };
        }
    }

    /// The terminal stage is accepted: done, and the agent stops.
    fn complete(&mut self, stage: usize, a: &mut Applied) {
        let s = &mut self.workflow.stages[stage];
        a.diff.changes.push(StageChange {
            stage: s.id.clone(),
            field: StageField::Status,
            before: s.status.name().into(),
            after: "done".into(),
        });
        s.status = StageStatus::Done;
        a.diff.retained_prefix = self.workflow.stages.iter().map(|s| s.id.clone()).collect();
        a.stage_events.push(StageEvent::Completed {
            stage,
            id: self.workflow.stages[stage].id.clone(),
            status: StageStatus::Done,
            reason: "endpoint evidence held".into(),
        });
        a.port = PortAction::Stop;
        a.stop = true;
    }
}

/// Why a rewritten suffix cannot replace the old one, if it cannot.
fn acceptable(stages: &[Stage]) -> Result<(), String> {
    match stages.last() {
        None => Err("it has no stages".into()),
        Some(last) if !last.terminal => Err("it does not end on a terminal stage".into()),
        Some(_) if stages[..stages.len() - 1].iter().any(|s| s.terminal) => {
            Err("a terminal stage is not last".into())
        }
        Some(_) => Ok(()),
    }
}

/// Stage ids stay those of the stages replaced when the rewrite has as many;
/// otherwise they continue the prefix's numbering. Either way no id repeats
/// one of the prefix, so traces and replays can name every stage.
fn renumber(prefix: &[Stage], old: &[Stage], new: &mut [Stage]) {
    let taken = |id: &str, new: &[Stage], k: usize| {
        prefix.iter().any(|s| s.id == id) || new[..k].iter().any(|s| s.id == id)
    };
    for k in 0..new.len() {
        let mut id = if new.len() == old.len() {
            old[k].id.clone()
        } else {
            format!("S{}", prefix.len() + k + 1)
        };
        while taken(&id, new, k) {
            id.push('r');
        }
        new[k].id = id;
    }
}

fn carrier_name(engine: &Engine, e: Option<u32>) -> String {
    e.map(|e| engine.executor_name(e).to_string())
        .unwrap_or_else(|| "none".into())
}

/// Labels a stage mentions (target and condition arguments), for discoveries.
fn stage_labels(s: &Stage, _depth: usize) -> Vec<LabelId> {
    let mut out: Vec<LabelId> = s.target.into_iter().collect();
    for c in [Some(&s.handoff), s.expected.as_ref(), s.refine.as_ref()]
        .into_iter()
        .flatten()
    {
        collect_labels(&c.ir, &mut out);
    }
    out.sort_unstable();
    out.dedup();
    out
}

fn collect_labels(ir: &crate::lang::eval::Ir, out: &mut Vec<LabelId>) {
    use crate::lang::eval::Ir;
    match ir {
        Ir::AnchorSeen { label, .. }
        | Ir::AnchorNum { label, .. }
        | Ir::Near { label, .. }
        | Ir::SetHas { label, .. } => out.push(*label),
        Ir::Not(e) => collect_labels(e, out),
        Ir::And(es) | Ir::Or(es) => es.iter().for_each(|e| collect_labels(e, out)),
        Ir::CmpNum(_, a, b) | Ir::CmpSym(_, a, b) | Ir::CmpBool(_, a, b) => {
            collect_labels(a, out);
            collect_labels(b, out);
        }
        _ => {}
    }
}

fn stage_fields(old: &Stage, new: &Stage, engine: &Engine) -> Vec<(StageField, String, String)> {
    let mut out = vec![];
    let names = |s: &Stage| {
        s.carriers
            .iter()
            .map(|c| engine.executor_name(*c))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if old.status != new.status {
        out.push((
            StageField::Status,
            old.status.name().into(),
            new.status.name().into(),
        ));
    }
    if old.carriers != new.carriers {
        out.push((StageField::Carriers, names(old), names(new)));
    }
    if old.goal != new.goal {
        out.push((StageField::Goal, old.goal.clone(), new.goal.clone()));
    }
    if old.target != new.target {
        let name = |t: Option<LabelId>| {
            t.map(|t| engine.ontology.name(t).to_string())
                .unwrap_or_default()
        };
        out.push((StageField::Target, name(old.target), name(new.target)));
    }
    let source = |c: &Option<Condition>| c.as_ref().map(|c| c.source.clone()).unwrap_or_default();
    if source(&old.expected) != source(&new.expected) {
        out.push((
            StageField::Expected,
            source(&old.expected),
            source(&new.expected),
        ));
    }
    if old.handoff.source != new.handoff.source {
        out.push((
            StageField::Handoff,
            old.handoff.source.clone(),
            new.handoff.source.clone(),
        ));
    }
    if old.refined != new.refined {
        out.push((
            StageField::Refined,
            old.refined.to_string(),
            new.refined.to_string(),
        ));
    }
    out
}

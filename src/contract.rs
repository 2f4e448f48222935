//! Stage contracts `C = <g, h, v, x, s>` and the workflow `W = (C1..Cn)`,
//! checked and compiled from the contract DSL (`contracts/*.cf`).

use crate::diag::{did_you_mean, CheckCode, Diagnostic, SourceFile};
use crate::lang::ast::{quote, Expr, Name, StageAst};
use crate::lang::check::Scope;
use crate::lang::eval::Ir;
use crate::lang::parse::parse_workflow;
use crate::lang::Schema;
use crate::ontology::{LabelId, Ontology};
use serde::Serialize;

/// Where a stage stands in the workflow (the DSL's `status`, the board's
/// row colour). Exactly one stage is `Active` while the workflow runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StageStatus {
    /// Not reached yet.
    Pending,
    /// The stage in progress: its handoff is what the table tests.
    Active,
    /// Handed on with its handoff grounded (or completed at the endpoint).
    Done,
    /// Closed without its own handoff holding: skipped over by a stage
    /// lock, or advanced on an executor's word.
    Partial,
    /// Rewritten by a repair. Accepted in the DSL for hand-written
    /// workflows; the planner records its repairs in the plan diff instead.
    Repaired,
    /// Given up on. Accepted in the DSL; the planner never sets it (a run
    /// that fails ends with the stage active).
    Failed,
}

impl StageStatus {
    /// The DSL spelling of each status, in declaration order.
    pub const NAMES: [&'static str; 6] =
        ["pending", "active", "done", "partial", "repaired", "failed"];

    /// The status a DSL word names, if any.
    pub fn parse(s: &str) -> Option<StageStatus> {
        Some(match s {
            "pending" => StageStatus::Pending,
            "active" => StageStatus::Active,
            "done" => StageStatus::Done,
            "partial" => StageStatus::Partial,
            "repaired" => StageStatus::Repaired,
            "failed" => StageStatus::Failed,
            _ => return None,
        })
    }

    /// The DSL spelling (`pending`, `active`, …).
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Completed stages form the validated prefix.
    pub fn is_complete(self) -> bool {
        matches!(self, StageStatus::Done | StageStatus::Partial)
    }
}

impl std::fmt::Display for StageStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Stage actions the instantiator emits and executors understand.
pub const ACTIONS: [&str; 11] = [
    "exit", "enter", "go_to", "pass", "follow", "turn", "search", "approach", "stop", "wait",
    "cross",
];

/// A checked condition: its source text (for boards and traces) and compiled form.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Condition {
    /// The condition as the DSL renders it (normalised spacing).
    pub source: String,
    /// The compiled form the decision path evaluates.
    #[serde(skip)]
    pub ir: Ir,
    /// The checked syntax tree, kept for the reference interpreter.
    #[serde(skip)]
    pub expr: Expr,
    /// Fields and calls the condition reads, e.g. `confidence(sink)`.
    pub mentions: Vec<String>,
}

impl Condition {
    /// A condition from its checked tree and the code compiled from it.
    pub fn new(expr: &Expr, ir: Ir) -> Self {
        let mut mentions = vec![];
        expr.mentions(&mut mentions);
        mentions.dedup();
        Condition {
            source: expr.render(),
            ir,
            expr: expr.clone(),
            mentions,
        }
    }
}

/// One stage contract `C = <g, h, v, x, s>`: goal, handoff, expected
/// evidence, carriers and status, as checked against the schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stage {
    /// The stage's name in the workflow (`S1`, `reach_sink`), unique in it.
    pub id: String,
    /// The goal in words (the instruction's clause for instantiated stages).
    pub goal: String,
    /// What the executor is to do: one of [`ACTIONS`].
    pub action: Option<String>,
    /// The ontology label the stage is about (the room or object).
    pub target: Option<LabelId>,
    /// Byte range of the instruction this stage came from.
    pub span: Option<(usize, usize)>,
    /// The stop stage: its handoff holding completes the workflow.
    pub terminal: bool,
    /// Evidence that the stage is on track (in view); candidates for a
    /// stage lock when it holds for a later stage.
    pub expected: Option<Condition>,
    /// When the stage is done and the next may begin (`h`).
    pub handoff: Condition,
    /// A sharper requirement a `refine` update adds to the handoff.
    pub refine: Option<Condition>,
    /// Compatible executors (indices into the schema's executors), preferred first.
    pub carriers: Vec<u32>,
    /// Where the stage stands.
    pub status: StageStatus,
    /// Set by a `refine` update: the handoff now also needs `refine`.
    pub refined: bool,
}

/// The workflow `W = (C1..Cn)`: stage contracts in order, the last one
/// terminal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Workflow {
    /// The name after `workflow` in the DSL.
    pub name: String,
    /// The instruction the stages were instantiated from, when known.
    pub instruction: Option<String>,
    /// The stages in the order they are to be done.
    pub stages: Vec<Stage>,
}

impl Workflow {
    /// Reads, parses and checks a contract file.
    pub fn load(
        path: &std::path::Path,
        schema: &Schema,
        onto: &Ontology,
    ) -> Result<Workflow, Vec<Diagnostic>> {
        let src = SourceFile::read(path).map_err(|d| vec![d])?;
        Workflow::from_source(&src, schema, onto)
    }

    /// Parses and checks contract DSL already read; every error found is
    /// returned, located in `src`.
    pub fn from_source(
        src: &SourceFile,
        schema: &Schema,
        onto: &Ontology,
    ) -> Result<Workflow, Vec<Diagnostic>> {
        let ast = parse_workflow(src).map_err(|d| vec![d])?;
        let scope = Scope {
            schema,
            ontology: onto,
            allow_context: false,
        };
        let mut diags = vec![];
        let mut stages: Vec<Stage> = vec![];
        let mut ids: std::collections::HashMap<&str, &Name> = std::collections::HashMap::new();
        if ast.stages.is_empty() {
            diags.push(
                Diagnostic::error(
                    CheckCode::EmptyWorkflow,
                    format!("workflow `{}` has no stages", ast.name.text),
                )
                .at(src, ast.name.span.start, ast.name.span.len())
                .expected("at least one `stage NAME { ... }`"),
            );
        }
        for (i, st) in ast.stages.iter().enumerate() {
            if let Some(prev) = ids.get(st.id.text.as_str()) {
                let (l, c) = src.line_col(prev.span.start);
                diags.push(
                    Diagnostic::error(
                        CheckCode::Duplicate,
                        format!("stage `{}` is declared twice", st.id.text),
                    )
                    .at(src, st.id.span.start, st.id.span.len())
                    .expected("a unique stage id")
                    .help(format!("first declared at {}:{l}:{c}", src.name)),
                );
            }
            ids.entry(&st.id.text).or_insert(&st.id);
            if st.terminal && i + 1 != ast.stages.len() {
                diags.push(
                    Diagnostic::error(
                        CheckCode::TerminalNotLast,
                        format!("terminal stage `{}` is not the last stage", st.id.text),
                    )
                    .at(src, st.span.start, "terminal".len())
                    .expected("the terminal (stop) stage at the end of the workflow"),
                );
            }
            if let Some(s) = check_stage(src, &scope, st, ast.instruction.as_deref(), &mut diags) {
                stages.push(s);
            }
        }
        if let Some(last) = ast.stages.last() {
            if !last.terminal {
                diags.push(
                    Diagnostic::error(CheckCode::NoTerminal, "the workflow has no terminal stage")
                        .at(src, last.span.start, "stage".len())
                        .expected("`terminal stage ...` as the last stage, carrying the stop cue"),
                );
            }
        }
        let active: Vec<&Stage> = stages
            .iter()
            .filter(|s| s.status == StageStatus::Active)
            .collect();
        if active.len() > 1 {
            let st = &ast.stages[stages
                .iter()
                .position(|s| s.id == active[1].id)
                .unwrap_or(0)];
            diags.push(
                Diagnostic::error(
                    CheckCode::TwoActive,
                    format!(
                        "stages `{}` and `{}` are both active",
                        active[0].id, active[1].id
                    ),
                )
                .at(src, st.span.start, st.id.span.end - st.span.start)
                .expected("at most one active stage"),
            );
        }
        if !diags.is_empty() {
            return Err(diags);
        }
        let mut wf = Workflow {
            name: ast.name.text.clone(),
            instruction: ast.instruction.clone(),
            stages,
        };
        if !wf.stages.iter().any(|s| s.status == StageStatus::Active) {
            if let Some(s) = wf
                .stages
                .iter_mut()
                .find(|s| s.status == StageStatus::Pending)
            {
                s.status = StageStatus::Active;
            }
        }
        Ok(wf)
    }

    /// Index of the active stage, if the workflow is not finished.
    pub fn active(&self) -> Option<usize> {
        self.stages
            .iter()
            .position(|s| s.status == StageStatus::Active)
    }
}

// Kept whole: one pass over a stage's clauses, each checked in the scope the
// ones before it built.
fn check_stage(
    src: &SourceFile,
    scope: &Scope,
    st: &StageAst,
    instruction: Option<&str>,
    diags: &mut Vec<Diagnostic>,
) -> Option<Stage> {
    let before = diags.len();
    for d in &st.duplicates {
        diags.push(
            Diagnostic::error(
                CheckCode::Duplicate,
                format!("`{}` is given twice in stage `{}`", d.text, st.id.text),
            )
            .at(src, d.span.start, d.text.len())
            .expected("each clause once"),
        );
    }
    let mut cond = |e: &Option<Expr>| -> Option<Condition> {
        let e = e.as_ref()?;
        match scope.check_condition(src, e) {
            Ok(ir) => Some(Condition::new(e, ir)),
            Err(d) => {
                diags.push(d);
                None
            }
        }
    };
    let expected = cond(&st.expected);
    let handoff = cond(&st.handoff);
    let refine = cond(&st.refine);
    if st.handoff.is_none() {
        diags.push(
            Diagnostic::error(
                CheckCode::MissingClause,
                format!("stage `{}` has no handoff condition", st.id.text),
            )
            .at(src, st.id.span.start, st.id.span.len())
            .expected("`handoff <condition>;`"),
        );
    }
    if st.carriers.is_empty() {
        diags.push(
            Diagnostic::error(
                CheckCode::MissingClause,
                format!("stage `{}` names no carriers", st.id.text),
            )
            .at(src, st.id.span.start, st.id.span.len())
            .expected("`carriers route_nav, local_search`"),
        );
    }
    let mut carriers = vec![];
    for c in &st.carriers {
        match scope.schema.executor(&c.text) {
            Some(i) if carriers.contains(&(i as u32)) => diags.push(
                Diagnostic::error(
                    CheckCode::Duplicate,
                    format!("carrier `{}` is listed twice", c.text),
                )
                .at(src, c.span.start, c.span.len())
                .expected("distinct carriers"),
            ),
            Some(i) => carriers.push(i as u32),
            None => diags.push(
                Diagnostic::error(
                    CheckCode::UnknownExecutor,
                    format!("unknown executor `{}`", c.text),
                )
                .at(src, c.span.start, c.span.len())
                .expected("an executor declared in the evidence schema")
                .maybe_help(did_you_mean(
                    &c.text,
                    scope.schema.executors.iter().map(|e| e.name.as_str()),
                )),
            ),
        }
    }
    let status = match &st.status {
        None => StageStatus::Pending,
        Some(n) => match StageStatus::parse(&n.text) {
            Some(s) => s,
            None => {
                diags.push(
                    Diagnostic::error(
                        CheckCode::UnknownStatus,
                        format!("unknown stage status `{}`", n.text),
                    )
                    .at(src, n.span.start, n.span.len())
                    .expected(format!("one of {}", StageStatus::NAMES.join(", ")))
                    .maybe_help(did_you_mean(&n.text, StageStatus::NAMES)),
                );
                StageStatus::Pending
            }
        },
    };
    if let Some(a) = &st.action {
        if !ACTIONS.contains(&a.text.as_str()) {
            diags.push(
                Diagnostic::error(
                    CheckCode::UnknownAction,
                    format!("unknown action `{}`", a.text),
                )
                .at(src, a.span.start, a.span.len())
                .expected(format!("one of {}", ACTIONS.join(", ")))
                .maybe_help(did_you_mean(&a.text, ACTIONS)),
            );
        }
    }
    let target = match &st.target {
        None => None,
        Some(t) => match scope.ontology.lookup(&t.text) {
            Some(id) => Some(id),
            None => {
                diags.push(
                    Diagnostic::error(
                        CheckCode::UnknownLabel,
                        format!("unknown label `{}`", t.text),
                    )
                    .at(src, t.span.start, t.span.len())
                    .expected("a class of the label ontology (contracts/ontology.yaml)")
                    .maybe_help(scope.ontology.suggest(&t.text)),
                );
                None
            }
        },
    };
    let span = match &st.instruction_span {
        None => None,
        Some((a, b, sp)) => {
            let len = instruction.map(str::len);
            let ok = a <= b
                && len.is_none_or(|l| *b <= l)
                && instruction.is_none_or(|t| t.is_char_boundary(*a) && t.is_char_boundary(*b));
            if !ok {
                diags.push(
                    Diagnostic::error(
                        CheckCode::Span,
                        format!("span {a}..{b} is outside the instruction"),
                    )
                    .at(src, sp.start, sp.len())
                    .expected(format!("byte offsets within 0..{}", len.unwrap_or(0))),
                );
            }
            Some((*a, *b))
        }
    };
    if diags.len() > before {
        return None;
    }
    Some(Stage {
        id: st.id.text.clone(),
        goal: st
            .goal
            .clone()
            .unwrap_or_else(|| st.id.text.replace('_', " ")),
        action: st.action.as_ref().map(|a| a.text.clone()),
        target,
        span,
        terminal: st.terminal,
        expected,
        handoff: handoff?,
        refine,
        carriers,
        status,
        refined: false,
    })
}

impl Workflow {
    /// Prints the workflow back as contract DSL; `from_source` of the result
    /// gives the same workflow (runtime-only `refined` flags aside).
    pub fn to_dsl(&self, schema: &Schema, onto: &Ontology) -> String {
        let mut s = format!("workflow {} {{\n", self.name);
        if let Some(i) = &self.instruction {
            s.push_str(&format!("  instruction {}\n", quote(i)));
        }
        for st in &self.stages {
            s.push('\n');
            let kw = if st.terminal {
                "terminal stage"
            } else {
                "stage"
            };
            s.push_str(&format!("  {kw} {} {{\n", st.id));
            s.push_str(&format!("    goal {}\n", quote(&st.goal)));
            if let Some(a) = &st.action {
                s.push_str(&format!("    action {a}\n"));
            }
            if let Some(t) = st.target {
                s.push_str(&format!("    target {}\n", onto.name(t)));
            }
            if let Some((a, b)) = st.span {
                s.push_str(&format!("    span {a}..{b}\n"));
            }
            if let Some(e) = &st.expected {
                s.push_str(&format!("    expected {};\n", e.source));
            }
            s.push_str(&format!("    handoff {};\n", st.handoff.source));
            if let Some(r) = &st.refine {
                s.push_str(&format!("    refine {};\n", r.source));
            }
            let carriers: Vec<&str> = st
                .carriers
                .iter()
                .map(|c| {
                    schema
                        .executors
                        .get(*c as usize)
                        .map(|e| e.name.as_str())
                        .unwrap_or("?")
                })
                .collect();
            s.push_str(&format!("    carriers {}\n", carriers.join(", ")));
            s.push_str(&format!("    status {}\n", st.status.name()));
            s.push_str("  }\n");
        }
        s.push_str("}\n");
        s
    }
}

//! Rule files (YAML): named alignment factors and the decision table rows
//! that map factor conditions to a scoped update. See `rules/default.yaml`.
//!
//! This module holds the rule set's syntax tree; `load.rs` reads it from
//! YAML, keeping every position; [`compile`] turns it into a
//! [`DecisionTable`]; [`Interpreter`] is the reference it is tested against.
//! The modules are the crate's own: what embedders use is re-exported here.

pub(crate) mod ablation;
pub(crate) mod compile;
mod costs;
mod coverage;
pub(crate) mod interpret;
mod load;
pub(crate) mod table;

pub use ablation::Ablation;
pub use compile::{compile, compile_with, Compiled, TEMPLATE_VARS};
pub use costs::{Costs, THRESHOLDS};
pub use interpret::{IVal, Interpreter};
pub use load::{parse_cond, parse_cond_with, rule_files};
pub use table::{
    Atom, CompiledFactor, CompiledRow, DecisionTable, FactorKind, FactorValues, DENSE_ATOMS,
};

use crate::diag::{did_you_mean, Diagnostic, SourceFile};
use crate::lang::{CmpOp, Expr, Unit};
use serde::Serialize;

/// How a table picks among matching rows (the rule file's `hit_policy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum HitPolicy {
    /// The first matching row fires.
    First,
    /// At most one row may match any situation; overlaps are compile errors.
    Unique,
}

/// Where something was written: file index (into [`RuleSet::sources`]), line, column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Pos {
    /// Index into [`RuleSet::sources`].
    pub file: usize,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
}

/// A factor as written: a name for a DSL expression the rows test.
#[derive(Debug, Clone, Serialize)]
pub struct FactorDef {
    /// The key under `factors:`.
    pub name: String,
    /// The parsed expression.
    pub expr: Expr,
    /// The expression's text as written.
    pub source: String,
    /// Its `doc:` line, shown by `table` and the board.
    pub doc: Option<String>,
    /// Where the factor's key is.
    pub pos: Pos,
    /// Byte offset of the expression text in its file, when known exactly.
    #[serde(skip)]
    pub expr_offset: Option<usize>,
}

/// One cell of a row: a test on one factor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub enum CondSpec {
    /// A boolean factor must be `true` / `false`.
    Is(bool),
    /// A numeric factor compared with a threshold (`< 0.35`, `>= 2`,
    /// `<= 1.5m`).
    Cmp(CmpOp, f64, Option<Unit>),
}

impl CondSpec {
    /// The test as a rule file writes it (`true`, `>= 0.9`).
    pub fn render(&self) -> String {
        match self {
            CondSpec::Is(b) => b.to_string(),
            CondSpec::Cmp(op, v, u) => {
                let unit = match u {
                    Some(Unit::Metre) => "m",
                    Some(Unit::Degree) => "deg",
                    None => "",
                };
                format!("{} {}{unit}", op.symbol(), crate::lang::ast::fmt_num(*v))
            }
        }
    }

    /// Why the test fails on factor `name` whose value is `flag` (a bool
    /// factor) or `x` (a numeric one); `None` when it holds. Explanations,
    /// boards and the trace reader word a failed condition with this.
    pub fn failure(&self, name: &str, flag: bool, x: f64) -> Option<String> {
        match self {
            CondSpec::Is(b) => (flag != *b).then(|| format!("{name} is {flag}, row needs {b}")),
            s => (!s.holds_num(x)).then(|| {
                format!(
                    "{name} = {}, row needs {}",
                    crate::lang::ast::fmt_num(x),
                    s.render()
                )
            }),
        }
    }

    /// Whether a numeric test holds for `x` (a boolean test never does).
    pub fn holds_num(&self, x: f64) -> bool {
        match self {
            CondSpec::Cmp(op, v, _) => op.holds(x, *v),
            CondSpec::Is(_) => false,
        }
    }
}

/// One condition of a row as written: `factor: test`.
#[derive(Debug, Clone, Serialize)]
pub struct RowCond {
    /// The factor tested.
    pub factor: String,
    /// The test.
    pub spec: CondSpec,
    /// Position of the condition's value.
    pub pos: Pos,
    /// Its length in characters, for the caret.
    pub len: usize,
    /// Position of the factor name (the key).
    pub key_pos: Pos,
}

/// Which stage a `promote` activates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PromoteTarget {
    /// The stage after the active one (a normal handoff).
    Next,
    /// The nearest later stage whose expected evidence already holds.
    Supported,
    /// The furthest later stage whose expected evidence already holds, this
    /// side of an exit not yet made (`downstream.past_exit`).
    FurthestSupported,
}

/// How much of the plan a `repair` may rewrite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RepairScope {
    /// Keep the validated prefix; rewrite the active stage and what follows.
    Suffix,
    /// Rewrite the whole workflow (what a full replanner does).
    Global,
}

impl RepairScope {
    /// The rule files' spelling (`suffix`, `global`).
    pub fn name(self) -> &'static str {
        match self {
            RepairScope::Suffix => "suffix",
            RepairScope::Global => "global",
        }
    }
}

impl std::fmt::Display for RepairScope {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a suffix repair starts: the rule row says, from the context it
/// tested (`active.room_lost`), never code behind it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RepairStart {
    /// At the active stage.
    Active,
    /// At the stage before it (the room it entered is part of what failed).
    Previous,
}

/// A row's update as written, before it is resolved against a workflow
/// (which stage, which executor) into a [`crate::Update`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UpdateSpec {
    /// Go on as planned.
    Continue,
    /// Add the active stage's `refine` requirement to its handoff.
    Refine,
    /// Hand the active stage to another of its carriers.
    Transfer,
    /// Close the active stage and activate another.
    Promote {
        /// Which.
        target: PromoteTarget,
    },
    /// Rewrite the plan.
    Repair {
        /// How much of it.
        scope: RepairScope,
        /// From which stage a suffix repair starts.
        start: RepairStart,
    },
    /// Accept the terminal stage: stop.
    Complete,
}

impl UpdateSpec {
    /// The update's kind as rule files spell it (`promote`).
    pub fn kind(&self) -> &'static str {
        match self {
            UpdateSpec::Continue => "continue",
            UpdateSpec::Refine => "refine",
            UpdateSpec::Transfer => "transfer",
            UpdateSpec::Promote { .. } => "promote",
            UpdateSpec::Repair { .. } => "repair",
            UpdateSpec::Complete => "complete",
        }
    }

    /// The update with its parameter, as `table` prints it
    /// (`promote(supported)`, `repair(suffix)`).
    pub fn render(&self) -> String {
        match self {
            UpdateSpec::Promote { target } => format!(
                "promote({})",
                match target {
                    PromoteTarget::Next => "next",
                    PromoteTarget::Supported => "supported",
                    PromoteTarget::FurthestSupported => "furthest_supported",
                }
            ),
            UpdateSpec::Repair {
                start: RepairStart::Previous,
                ..
            } => "repair(suffix_from_previous)".into(),
            UpdateSpec::Repair { scope, .. } => format!("repair({scope})"),
            other => other.kind().to_string(),
        }
    }
}

/// A row as written: conditions on factors (those not named are don't
/// care), the update it fires and the explanation it gives.
#[derive(Debug, Clone, Serialize)]
pub struct RowDef {
    /// The row's `id`, unique in the rule set.
    pub id: String,
    /// Its conditions, in the order written.
    pub conds: Vec<RowCond>,
    /// What it fires.
    pub update: UpdateSpec,
    /// Its `explain` template (`{active}`, `{target}`, factor names).
    pub explain: String,
    /// Where the row begins.
    pub pos: Pos,
}

/// One or more rule files merged in name order.
#[derive(Debug, Clone)]
pub struct RuleSet {
    /// The first `name` a file gives (`rules` when none does).
    pub name: String,
    /// The files, in the order merged ([`Pos::file`] indexes them).
    pub sources: Vec<SourceFile>,
    /// The first file's hit policy (files of one set must agree).
    pub hit_policy: HitPolicy,
    /// Every file's factors.
    pub factors: Vec<FactorDef>,
    /// Every file's rows, in file order then as written.
    pub rows: Vec<RowDef>,
    /// What the mistakes cost (the first file that says), which sets the
    /// thresholds rows name (`">= promote"`).
    pub costs: Option<Costs>,
}

/// The six update kinds, as rule files spell them.
pub const UPDATE_KINDS: [&str; 6] = [
    "continue", "refine", "transfer", "promote", "repair", "complete",
];

impl RuleSet {
    /// A diagnostic at a recorded position.
    pub fn diag_at(&self, d: Diagnostic, pos: Pos, len: usize) -> Diagnostic {
        match self.sources.get(pos.file) {
            Some(src) => d.at_line_col(src, pos.line, pos.column, len),
            None => d,
        }
    }
}

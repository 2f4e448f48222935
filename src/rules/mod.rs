//! Rule files (YAML): named alignment factors and the decision table rows
//! that map factor conditions to a scoped update. See `rules/default.yaml`.
//!
//! This module holds the rule set's syntax tree; `load.rs` reads it from
//! YAML, keeping every position; [`compile`] turns it into a [`table`].

pub mod ablation;
pub mod compile;
mod coverage;
pub mod interpret;
mod load;
pub mod table;

pub use load::{parse_cond, rule_files};

use crate::diag::{did_you_mean, Diagnostic, SourceFile};
use crate::lang::ast::{CmpOp, Expr, Unit};
use serde::Serialize;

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
    pub file: usize,
    pub line: usize,
    pub column: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct FactorDef {
    pub name: String,
    pub expr: Expr,
    pub source: String,
    pub doc: Option<String>,
    pub pos: Pos,
    /// Byte offset of the expression text in its file, when known exactly.
    #[serde(skip)]
    pub expr_offset: Option<usize>,
}

/// One cell of a row: a test on one factor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub enum CondSpec {
    Is(bool),
    Cmp(CmpOp, f64, Option<Unit>),
}

impl CondSpec {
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

    pub fn holds_num(&self, x: f64) -> bool {
        match self {
            CondSpec::Cmp(op, v, _) => op.holds(x, *v),
            CondSpec::Is(_) => false,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct RowCond {
    pub factor: String,
    pub spec: CondSpec,
    /// Position of the condition's value.
    pub pos: Pos,
    /// Its length in characters, for the caret.
    pub len: usize,
    /// Position of the factor name (the key).
    pub key_pos: Pos,
}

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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RepairScope {
    /// Keep the validated prefix; rewrite the active stage and what follows.
    Suffix,
    /// Rewrite the whole workflow (what a full replanner does).
    Global,
}

impl RepairScope {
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UpdateSpec {
    Continue,
    Refine,
    Transfer,
    Promote {
        target: PromoteTarget,
    },
    Repair {
        scope: RepairScope,
        start: RepairStart,
    },
    Complete,
}

impl UpdateSpec {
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

#[derive(Debug, Clone, Serialize)]
pub struct RowDef {
    pub id: String,
    pub conds: Vec<RowCond>,
    pub update: UpdateSpec,
    pub explain: String,
    pub pos: Pos,
}

/// One or more rule files merged in name order.
#[derive(Debug, Clone)]
pub struct RuleSet {
    pub name: String,
    pub sources: Vec<SourceFile>,
    pub hit_policy: HitPolicy,
    pub factors: Vec<FactorDef>,
    pub rows: Vec<RowDef>,
}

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

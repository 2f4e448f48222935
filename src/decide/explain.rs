//! What a decision carries to explain itself: the factor values, the rows
//! tried, the row that fired and its filled-in explanation.

use crate::lang::Context;
use crate::rules::FactorValues;
use serde::{Deserialize, Serialize};

use super::{Update, UpdateRecord};

/// A factor's or context variable's value as reports and traces carry it:
/// integral numbers as integers, infinities as `"inf"` / `"-inf"`, NaN as
/// `null`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FactorValue {
    /// A condition's truth.
    Bool(bool),
    /// A number (a confidence, a count, a probability).
    Num(f64),
}

impl FactorValue {
    /// Compact text for boards: two decimals for fractions, `–` for NaN.
    pub fn short(self) -> String {
        match self {
            FactorValue::Bool(b) => b.to_string(),
            FactorValue::Num(x) if x.is_nan() => "–".into(),
            FactorValue::Num(x) if x.is_infinite() => if x > 0.0 { "inf" } else { "-inf" }.into(),
            FactorValue::Num(x) if integral(x) => (x as i64).to_string(),
            FactorValue::Num(x) if x.fract() != 0.0 => format!("{x:.2}"),
            FactorValue::Num(x) => serde_json::Number::from_f64(x)
                .map(|n| n.to_string())
                .unwrap_or_default(),
        }
    }
}

/// The value as JSON text (`true`, `3`, `0.7`, `"inf"`, `null`).
impl std::fmt::Display for FactorValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&serde_json::to_string(self).map_err(|_| std::fmt::Error)?)
    }
}

fn integral(x: f64) -> bool {
    x.is_finite() && x.fract() == 0.0 && x.abs() < 1e15
}

impl Serialize for FactorValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            FactorValue::Bool(b) => s.serialize_bool(b),
            FactorValue::Num(x) if integral(x) => s.serialize_i64(x as i64),
            FactorValue::Num(x) if x.is_finite() => s.serialize_f64(x),
            FactorValue::Num(x) if x.is_nan() => s.serialize_none(),
            FactorValue::Num(x) => s.serialize_str(if x > 0.0 { "inf" } else { "-inf" }),
        }
    }
}

impl<'de> Deserialize<'de> for FactorValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Bool(bool),
            Num(f64),
            Text(String),
            Null(()),
        }
        Ok(match Form::deserialize(d)? {
            Form::Bool(b) => FactorValue::Bool(b),
            Form::Num(x) => FactorValue::Num(x),
            Form::Null(()) => FactorValue::Num(f64::NAN),
            Form::Text(t) => match t.as_str() {
                "inf" => FactorValue::Num(f64::INFINITY),
                "-inf" => FactorValue::Num(f64::NEG_INFINITY),
                other => {
                    return Err(serde::de::Error::custom(format!(
                        "expected a bool, a number, `inf` or `-inf`, found `{other}`"
                    )))
                }
            },
        })
    }
}

/// The outcome of one decision, compact enough for the per-step path.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The row that fired (index into the table's rows); `None` when no
    /// row matched and the update is the table's default, `continue`.
    pub row: Option<usize>,
    /// The update, resolved against the workflow.
    pub update: Update,
    /// The engine context the factors were evaluated in.
    pub context: Context,
    /// Every factor's value.
    pub factors: FactorValues,
}

/// A factor or context variable with its value, for explanations.
#[derive(Debug, Clone, Serialize)]
pub struct FactorReport {
    /// Its name in the rule file (factors) or the context (`active.handoff`).
    pub name: String,
    /// Its value at this decision.
    pub value: FactorValue,
    /// The DSL expression it was computed from.
    pub source: String,
}

/// One row as the decision tried it.
#[derive(Debug, Clone, Serialize)]
pub struct RowTrial {
    /// The row's id.
    pub row: String,
    /// Whether every condition held (the first that does fires).
    pub matched: bool,
    /// Why it did not match: each failing condition.
    pub failed: Vec<String>,
}

/// A decision with its explanation, for `decide`, traces and boards.
#[derive(Debug, Clone, Serialize)]
pub struct Explained {
    /// The active stage's id.
    pub active: Option<String>,
    /// The executor carrying it.
    pub executor: Option<String>,
    /// The engine context variables.
    pub context: Vec<FactorReport>,
    /// The rule factors.
    pub factors: Vec<FactorReport>,
    /// The rows in order, up to and including the one that fired.
    pub rows_tried: Vec<RowTrial>,
    /// The id of the row that fired.
    pub fired: Option<String>,
    /// The update, by stage ids and executor names.
    pub update: UpdateRecord,
    /// The fired row's `explain` text with its placeholders filled in.
    pub explanation: String,
}

impl Explained {
    /// The explanation as text: context, factor values, each row tried and
    /// why it failed, the update and why (what `contextflow decide` prints).
    pub fn render(&self, workflow: &str) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "workflow {}  active stage {}  executor {}\n\n",
            workflow,
            self.active.as_deref().unwrap_or("(none)"),
            self.executor.as_deref().unwrap_or("(none)")
        ));
        s.push_str("CONTEXT\n");
        for c in &self.context {
            s.push_str(&format!("  {:<24} {}\n", c.name, c.value));
        }
        s.push_str("\nFACTORS\n");
        let w = self.factors.iter().map(|f| f.name.len()).max().unwrap_or(4);
        for f in &self.factors {
            s.push_str(&format!(
                "  {:<w$}  {:<7}  {}\n",
                f.name,
                f.value.to_string(),
                f.source
            ));
        }
        s.push_str("\nROWS TRIED\n");
        for r in &self.rows_tried {
            if r.matched {
                s.push_str(&format!("  ✔ {}  fired\n", r.row));
            } else {
                s.push_str(&format!("  ✘ {}  {}\n", r.row, r.failed.join("; ")));
            }
        }
        s.push_str(&format!("\nUPDATE  {}\n", self.update));
        s.push_str(&format!("WHY     {}\n", self.explanation));
        s
    }
}

//! Direct interpretation of a rule set: walks the parsed rule file, resolving
//! every name at decision time against evidence as JSON. It is the reference
//! the compiled table is tested against (same row for the same situation) and
//! the baseline its speed is measured against. Not used on the hot path.

use super::*;
use crate::lang::ExprKind;
use crate::lang::{Schema, Type};
use crate::ontology::Ontology;
use serde_json::Value;
use std::collections::HashMap;

/// A value as the interpreter computes it, by name rather than by slot.
#[derive(Debug, Clone, PartialEq)]
pub enum IVal {
    /// A truth value.
    Bool(bool),
    /// A number (metres and degrees as plain numbers).
    Num(f64),
    /// A symbol or label, by name.
    Sym(String),
    /// An absent field: every comparison with it is false.
    Missing,
}

impl IVal {
    /// Whether it is `true` (absent and non-boolean values are not).
    pub fn truthy(&self) -> bool {
        matches!(self, IVal::Bool(true))
    }
    fn num(&self) -> f64 {
        match self {
            IVal::Num(n) => *n,
            _ => f64::NAN,
        }
    }
}

/// The reference interpreter over one rule set.
pub struct Interpreter<'a> {
    /// The rule set as parsed (not compiled).
    pub rules: &'a RuleSet,
    /// The schema naming the fields the built-in functions read.
    pub schema: &'a Schema,
    /// The labels the expressions name.
    pub onto: &'a Ontology,
    names: Names<'a>,
}

/// The JSON names of the fields the built-in functions read (the schema's
/// bindings, by name: this interpreter reads evidence as JSON).
struct Names<'a> {
    anchors: &'a str,
    visible: &'a str,
    distance: &'a str,
    bearing: &'a str,
    confidence: &'a str,
    held: &'a str,
    discoveries: &'a str,
    remembered: &'a str,
    contradicted: &'a str,
}

impl<'a> Interpreter<'a> {
    /// An interpreter of `rules`, resolving names against `schema`.
    pub fn new(rules: &'a RuleSet, schema: &'a Schema, onto: &'a Ontology) -> Self {
        let b = &schema.bindings;
        let path = |slot: usize| schema.slots[slot].path.as_str();
        let field = |i: usize| schema.records[b.anchors.record].fields[i].name.as_str();
        Interpreter {
            rules,
            schema,
            onto,
            names: Names {
                anchors: path(b.anchors.slot),
                visible: field(b.anchors.visible),
                distance: field(b.anchors.distance),
                bearing: field(b.anchors.bearing),
                confidence: field(b.anchors.confidence),
                held: field(b.anchors.held),
                discoveries: path(b.discoveries),
                remembered: path(b.remembered),
                contradicted: path(b.contradicted),
            },
        }
    }

    /// The first row (in file order) whose conditions hold for these named factor values.
    pub fn select(&self, values: &HashMap<String, IVal>) -> Option<usize> {
        self.select_with(|name| values.get(name).cloned().unwrap_or(IVal::Missing))
    }

    fn select_with(&self, mut value: impl FnMut(&str) -> IVal) -> Option<usize> {
        'rows: for (i, r) in self.rules.rows.iter().enumerate() {
            for c in &r.conds {
                let v = value(&c.factor);
                let ok = match (&c.spec, &v) {
                    (CondSpec::Is(b), v) => v.truthy() == *b,
                    (spec, v) => spec.holds_num(v.num()),
                };
                if !ok {
                    continue 'rows;
                }
            }
            return Some(i);
        }
        None
    }

    /// A full decision: factors evaluated lazily from their syntax trees.
    pub fn decide(&self, evidence: &Value, ctx: &HashMap<String, IVal>) -> Option<usize> {
        let mut memo: HashMap<String, IVal> = HashMap::new();
        self.select_with(|name| {
            if let Some(v) = memo.get(name) {
                return v.clone();
            }
            let v = match self.rules.factors.iter().find(|f| f.name == name) {
                Some(f) => self.eval(&f.expr, evidence, ctx),
                None => IVal::Missing,
            };
            memo.insert(name.to_string(), v.clone());
            v
        })
    }

    /// `e`'s value on the JSON packet `ev` in context `ctx`.
    pub fn eval(&self, e: &Expr, ev: &Value, ctx: &HashMap<String, IVal>) -> IVal {
        match &e.kind {
            ExprKind::Bool(b) => IVal::Bool(*b),
            ExprKind::Number(n) | ExprKind::Quantity(n, _) => IVal::Num(*n),
            ExprKind::Str(s) => IVal::Sym(s.clone()),
            ExprKind::Path(p) => {
                let path = p.join(".");
                if let Some(v) = ctx.get(&path) {
                    return v.clone();
                }
                match self.schema.slot(&path) {
                    Some(_) => json_val(lookup(ev, p)),
                    // A bare identifier: a symbol, resolved in the comparison.
                    None => IVal::Sym(path),
                }
            }
            ExprKind::Not(x) => IVal::Bool(!self.eval(x, ev, ctx).truthy()),
            ExprKind::And(xs) => IVal::Bool(xs.iter().all(|x| self.eval(x, ev, ctx).truthy())),
            ExprKind::Or(xs) => IVal::Bool(xs.iter().any(|x| self.eval(x, ev, ctx).truthy())),
            ExprKind::Cmp(op, a, b) => {
                let (x, y) = (self.eval(a, ev, ctx), self.eval(b, ev, ctx));
                IVal::Bool(match (&x, &y) {
                    (IVal::Num(p), IVal::Num(q)) => op.holds(*p, *q),
                    (IVal::Missing, IVal::Num(q)) => op.holds(f64::NAN, *q),
                    (IVal::Num(p), IVal::Missing) => op.holds(*p, f64::NAN),
                    (IVal::Bool(p), IVal::Bool(q)) => match op {
                        CmpOp::Eq => p == q,
                        _ => p != q,
                    },
                    (IVal::Sym(p), IVal::Sym(q)) => {
                        let same = self.canonical(p) == self.canonical(q);
                        match op {
                            CmpOp::Eq => same,
                            _ => !same,
                        }
                    }
                    // Missing numbers compare false; a missing bool is false.
                    (IVal::Missing, IVal::Bool(q)) | (IVal::Bool(q), IVal::Missing) => match op {
                        CmpOp::Eq => !*q,
                        _ => *q,
                    },
                    _ => false,
                })
            }
            ExprKind::Call(f, _, args) => self.call(f, args, ev, ctx),
        }
    }

    fn canonical(&self, s: &str) -> String {
        match self.onto.lookup(s) {
            Some(id) => self.onto.name(id).to_string(),
            None => s.to_string(),
        }
    }

    fn anchor<'v>(&self, ev: &'v Value, label: &str) -> Option<&'v Value> {
        let want = self.canonical(label);
        ev.get(self.names.anchors)?
            .as_object()?
            .iter()
            .find(|(k, _)| self.canonical(k) == want)
            .map(|(_, v)| v)
    }

    fn call(&self, f: &str, args: &[Expr], ev: &Value, ctx: &HashMap<String, IVal>) -> IVal {
        let label_of = |e: &Expr| match &e.kind {
            ExprKind::Path(p) => p.join("."),
            _ => String::new(),
        };
        let in_set = |path: &str, label: &str| -> bool {
            let want = self.canonical(label);
            let mut v = ev;
            for p in path.split('.') {
                match v.get(p) {
                    Some(x) => v = x,
                    None => return false,
                }
            }
            v.as_array().is_some_and(|a| {
                a.iter()
                    .any(|x| x.as_str().is_some_and(|s| self.canonical(s) == want))
            })
        };
        let n = &self.names;
        match f {
            "seen" => {
                let a = self.anchor(ev, &label_of(&args[0]));
                IVal::Bool(
                    a.and_then(|a| a.get(n.visible))
                        .and_then(Value::as_bool)
                        .unwrap_or(false),
                )
            }
            "near" => {
                let a = self.anchor(ev, &label_of(&args[0]));
                let r = self.eval(&args[1], ev, ctx).num();
                let vis = a
                    .and_then(|a| a.get(n.visible))
                    .and_then(Value::as_bool)
                    .unwrap_or(false);
                let d = a.and_then(|a| a.get(n.distance)).and_then(Value::as_f64);
                IVal::Bool(vis && d.is_some_and(|d| d <= r))
            }
            "confidence" | "distance" | "bearing" | "held" => {
                let (field, absent) = match f {
                    "confidence" => (n.confidence, 0.0),
                    "distance" => (n.distance, f64::INFINITY),
                    "held" => (n.held, 0.0),
                    _ => (n.bearing, f64::NAN),
                };
                match self.anchor(ev, &label_of(&args[0])) {
                    Some(a) => IVal::Num(a.get(field).and_then(Value::as_f64).unwrap_or(absent)),
                    None => IVal::Num(absent),
                }
            }
            "discovered" => IVal::Bool(in_set(n.discoveries, &label_of(&args[0]))),
            "remembered" => IVal::Bool(in_set(n.remembered, &label_of(&args[0]))),
            "contradicted" => IVal::Bool(in_set(n.contradicted, &label_of(&args[0]))),
            "has" => {
                let set = label_of(&args[0]);
                IVal::Bool(in_set(&set, &label_of(&args[1])))
            }
            _ => IVal::Missing,
        }
    }

    /// Is this path a label/enum field (its JSON strings are symbols)?
    pub fn is_symbolic(&self, path: &str) -> bool {
        self.schema.slot(path).is_some_and(|i| {
            matches!(
                self.schema.slots[i].ty,
                Type::Label | Type::Executor | Type::Enum(_)
            )
        })
    }
}

fn lookup<'v>(ev: &'v Value, path: &[String]) -> Option<&'v Value> {
    let mut v = ev;
    for p in path {
        v = v.get(p)?;
    }
    Some(v)
}

fn json_val(v: Option<&Value>) -> IVal {
    match v {
        Some(Value::Bool(b)) => IVal::Bool(*b),
        Some(Value::Number(n)) => IVal::Num(n.as_f64().unwrap_or(f64::NAN)),
        Some(Value::String(s)) => IVal::Sym(s.clone()),
        _ => IVal::Missing,
    }
}

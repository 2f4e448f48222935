//! Type checking: an untyped [`Expr`] is checked against the evidence schema,
//! the label ontology and (in rule files) the engine's context variables, and
//! compiled into [`Ir`], a name-free form evaluated per packet.

use super::ast::*;
use super::eval::{Absent, CtxVar, Ir};
use super::schema::{Schema, Type};
use crate::diag::{did_you_mean, CheckCode, Diagnostic, SourceFile};
use crate::ontology::Ontology;

/// What an expression may refer to.
pub struct Scope<'a> {
    /// The fields and executors names resolve to.
    pub schema: &'a Schema,
    /// The labels names resolve to.
    pub ontology: &'a Ontology,
    /// Rule files may read `active.*`, `downstream.*`; contracts may not.
    pub allow_context: bool,
}

/// Built-in functions, for error messages and docs.
pub const FUNCTIONS: [(&str, &str); 10] = [
    ("seen", "seen(label) -> bool: the anchor is visible now"),
    (
        "held",
        "held(label) -> int: consecutive steps the anchor has been in view, 0 when not in view",
    ),
    (
        "near",
        "near(label, length) -> bool: visible and within the distance",
    ),
    (
        "confidence",
        "confidence(label) -> prob: tracked confidence, 0 when absent",
    ),
    (
        "distance",
        "distance(label) -> length: metres, infinite when absent",
    ),
    (
        "bearing",
        "bearing(label) -> angle: degrees, undefined (every comparison false) when absent",
    ),
    (
        "discovered",
        "discovered(label) -> bool: in the packet's discoveries",
    ),
    (
        "remembered",
        "remembered(label) -> bool: in long-term memory",
    ),
    (
        "contradicted",
        "contradicted(label) -> bool: its expected presence is contradicted",
    ),
    ("has", "has(set_field, label) -> bool: set membership"),
];

type Checked = Result<(Ir, Type), Diagnostic>;

impl<'a> Scope<'a> {
    fn err(&self, src: &SourceFile, span: Span, code: CheckCode, msg: String) -> Diagnostic {
        Diagnostic::error(code, msg).at(src, span.start, span.len())
    }

    /// Checks a boolean condition.
    pub fn check_condition(&self, src: &SourceFile, e: &Expr) -> Result<Ir, Diagnostic> {
        let (ir, ty) = self.check(src, e)?;
        if ty != Type::Bool {
            return Err(self
                .err(
                    src,
                    e.span,
                    CheckCode::Type,
                    format!(
                        "this condition is a {}, not a bool",
                        ty.describe(self.schema)
                    ),
                )
                .expected("a boolean condition")
                .help("compare it, e.g. `confidence(sink) >= 0.6`"));
        }
        Ok(ir)
    }

    /// Type-checks `e` and compiles it: its code and its type, or the
    /// located error.
    pub fn check(&self, src: &SourceFile, e: &Expr) -> Checked {
        match &e.kind {
            ExprKind::Bool(b) => Ok((Ir::Bool(*b), Type::Bool)),
            ExprKind::Number(n) => Ok((Ir::Num(*n), Type::Number)),
            ExprKind::Quantity(n, Unit::Metre) => Ok((Ir::Num(*n), Type::Length)),
            ExprKind::Quantity(n, Unit::Degree) => Ok((Ir::Num(*n), Type::Angle)),
            ExprKind::Str(_) => Err(self
                .err(
                    src,
                    e.span,
                    CheckCode::Type,
                    "strings cannot appear in conditions".into(),
                )
                .expected("a field, a label, a number or a call")
                .help("write labels bare: `region == hallway`")),
            ExprKind::Path(p) => self.check_path(src, e.span, p),
            ExprKind::Not(inner) => {
                let ir = self.check_condition(src, inner)?;
                Ok((Ir::Not(Box::new(ir)), Type::Bool))
            }
            ExprKind::And(parts) | ExprKind::Or(parts) => {
                let irs = parts
                    .iter()
                    .map(|p| self.check_condition(src, p))
                    .collect::<Result<Vec<_>, _>>()?;
                let ir = if matches!(e.kind, ExprKind::And(_)) {
                    Ir::And(irs.into_boxed_slice())
                } else {
                    Ir::Or(irs.into_boxed_slice())
                };
                Ok((ir, Type::Bool))
            }
            ExprKind::Cmp(op, a, b) => self.check_cmp(src, *op, a, b),
            ExprKind::Call(f, fspan, args) => self.check_call(src, e.span, f, *fspan, args),
        }
    }

    fn check_path(&self, src: &SourceFile, span: Span, p: &[String]) -> Checked {
        let path = p.join(".");
        if self.allow_context {
            if let Some(v) = CtxVar::from_path(&path) {
                return Ok((Ir::Ctx(v), v.ty()));
            }
        }
        if let Some(i) = self.schema.slot(&path) {
            let slot = &self.schema.slots[i];
            let ir =
                match &slot.ty {
                    Type::Bool => Ir::SlotBool(i as u16),
                    t if t.is_numeric() => Ir::SlotNum(i as u16),
                    t if t.is_symbolic() => Ir::SlotSym(i as u16),
                    Type::Text => {
                        return Err(self
                            .err(
                                src,
                                span,
                                CheckCode::Type,
                                format!("`{path}` is free text and cannot be tested"),
                            )
                            .expected("a bool, number, label or enum field"))
                    }
                    t => return Err(self
                        .err(
                            src,
                            span,
                            CheckCode::Type,
                            format!("`{path}` is a {}, not a value", t.describe(self.schema)),
                        )
                        .expected("a scalar field")
                        .help(match t {
                            Type::Map(_) => {
                                "read anchors with seen(x), near(x, d), confidence(x), distance(x)"
                                    .to_string()
                            }
                            _ => format!("test membership with has({path}, label)"),
                        })),
                };
            return Ok((ir, slot.ty.clone()));
        }
        // A record prefix, e.g. `executor`: say which fields exist.
        let prefix = format!("{path}.");
        let fields: Vec<&str> = self
            .schema
            .slot_paths()
            .filter(|s| s.starts_with(&prefix))
            .collect();
        if !fields.is_empty() {
            return Err(self
                .err(
                    src,
                    span,
                    CheckCode::Type,
                    format!("`{path}` is a record, not a value"),
                )
                .expected(format!("one of its fields: {}", fields.join(", "))));
        }
        let mut candidates: Vec<&str> = self.schema.slot_paths().collect();
        if self.allow_context {
            candidates.extend(CtxVar::ALL.iter().map(|v| v.path()));
        }
        let mut d = self
            .err(
                src,
                span,
                CheckCode::UnknownField,
                format!("unknown field `{path}`"),
            )
            .expected("a field of the evidence schema")
            .maybe_help(did_you_mean(&path, candidates.iter().copied()));
        if d.help.is_none() && p.len() == 1 && self.ontology.lookup(&path).is_some() {
            d = d.help(format!(
                "`{path}` is a label; test it with seen({path}) or compare `region == {path}`"
            ));
        }
        if d.help.is_none()
            && !self.allow_context
            && (path.starts_with("active.") || path.starts_with("downstream."))
        {
            d = d.help(
                "context variables such as `active.handoff` are only available in rule files",
            );
        }
        Err(d)
    }

    /// Resolves a bare identifier as a symbol of type `want`.
    fn symbol(&self, src: &SourceFile, e: &Expr, want: &Type) -> Result<Ir, Diagnostic> {
        let ExprKind::Path(p) = &e.kind else {
            return Err(self
                .err(
                    src,
                    e.span,
                    CheckCode::Type,
                    format!("expected a {} name here", want.describe(self.schema)),
                )
                .expected(format!("a bare {} name", want.describe(self.schema))));
        };
        let name = p.join(".");
        match want {
            Type::Label => self.label(src, e.span, &name),
            Type::Executor => match self.schema.executor(&name) {
                Some(i) => Ok(Ir::Sym(i as u32)),
                None => Err(self
                    .err(
                        src,
                        e.span,
                        CheckCode::UnknownExecutor,
                        format!("unknown executor `{name}`"),
                    )
                    .expected("an executor declared in the schema")
                    .maybe_help(did_you_mean(
                        &name,
                        self.schema.executors.iter().map(|x| x.name.as_str()),
                    ))),
            },
            Type::Enum(en) => match self.schema.enum_variant(*en, &name) {
                Some(i) => Ok(Ir::Sym(i as u32)),
                None => {
                    let decl = &self.schema.enums[*en];
                    Err(self
                        .err(
                            src,
                            e.span,
                            CheckCode::UnknownVariant,
                            format!("`{name}` is not a variant of {}", decl.name),
                        )
                        .expected(format!("one of {}", decl.variants.join(", ")))
                        .maybe_help(did_you_mean(
                            &name,
                            decl.variants.iter().map(String::as_str),
                        )))
                }
            },
            _ => unreachable!("symbol() is only called for symbolic types"),
        }
    }

    fn label(&self, src: &SourceFile, span: Span, name: &str) -> Result<Ir, Diagnostic> {
        match self.ontology.lookup(name) {
            Some(id) => Ok(Ir::Sym(id)),
            None => Err(self
                .err(
                    src,
                    span,
                    CheckCode::UnknownLabel,
                    format!("unknown label `{name}`"),
                )
                .expected("a class of the label ontology (contracts/ontology.yaml)")
                .maybe_help(self.ontology.suggest(name))),
        }
    }

    fn is_resolvable_path(&self, e: &Expr) -> bool {
        match &e.kind {
            ExprKind::Path(p) => {
                let path = p.join(".");
                self.schema.slot(&path).is_some()
                    || (self.allow_context && CtxVar::from_path(&path).is_some())
            }
            _ => true,
        }
    }

    fn check_cmp(&self, src: &SourceFile, op: CmpOp, a: &Expr, b: &Expr) -> Checked {
        // A bare identifier that is not a field names a symbol (label, enum
        // variant, executor) of the other side's type: `region == hallway`.
        let (a_sym, b_sym) = (!self.is_resolvable_path(a), !self.is_resolvable_path(b));
        let ((ia, ta), (ib, tb)) = match (a_sym, b_sym) {
            (false, true) => {
                let (ia, ta) = self.check(src, a)?;
                if !ta.is_symbolic() {
                    return Err(self
                        .check(src, b)
                        .expect_err("an unresolvable path is an error"));
                }
                let ib = self.symbol(src, b, &ta)?;
                ((ia, ta.clone()), (ib, ta))
            }
            (true, false) => {
                let (ib, tb) = self.check(src, b)?;
                if !tb.is_symbolic() {
                    return Err(self
                        .check(src, a)
                        .expect_err("an unresolvable path is an error"));
                }
                let ia = self.symbol(src, a, &tb)?;
                ((ia, tb.clone()), (ib, tb))
            }
            _ => (self.check(src, a)?, self.check(src, b)?),
        };
        if ta.is_numeric() && tb.is_numeric() {
            let dimensioned = |t: &Type| matches!(t, Type::Length | Type::Angle);
            if (dimensioned(&ta) || dimensioned(&tb)) && ta != tb {
                let (dim, plain_e) = if dimensioned(&ta) { (&ta, b) } else { (&tb, a) };
                let other = if dimensioned(&ta) { &tb } else { &ta };
                let example = if *dim == Type::Length {
                    "1.5m"
                } else {
                    "30deg"
                };
                return Err(self
                    .err(
                        src,
                        plain_e.span,
                        CheckCode::Type,
                        format!(
                            "cannot compare a {} with a {}",
                            dim.describe(self.schema),
                            other.describe(self.schema)
                        ),
                    )
                    .expected(format!(
                        "a {} such as `{example}`",
                        dim.describe(self.schema)
                    )));
            }
            for (t, e) in [(&ta, b), (&tb, a)] {
                if *t == Type::Prob {
                    if let ExprKind::Number(n) = e.kind {
                        if !(0.0..=1.0).contains(&n) {
                            return Err(self
                                .err(
                                    src,
                                    e.span,
                                    CheckCode::Range,
                                    format!("{} is not a probability", fmt_num(n)),
                                )
                                .expected("a number between 0 and 1"));
                        }
                    }
                }
            }
            return Ok((Ir::CmpNum(op, Box::new(ia), Box::new(ib)), Type::Bool));
        }
        self.finish_cmp(src, op, a.span.start, (ia, ta), (ib, tb))
    }

    fn finish_cmp(
        &self,
        src: &SourceFile,
        op: CmpOp,
        at: usize,
        (ia, ta): (Ir, Type),
        (ib, tb): (Ir, Type),
    ) -> Checked {
        if ta != tb {
            return Err(self
                .err(
                    src,
                    Span::new(at, at + 1),
                    CheckCode::Type,
                    format!(
                        "cannot compare a {} with a {}",
                        ta.describe(self.schema),
                        tb.describe(self.schema)
                    ),
                )
                .expected(format!("both sides of type {}", ta.describe(self.schema))));
        }
        let eq = match op {
            CmpOp::Eq => true,
            CmpOp::Ne => false,
            _ => {
                return Err(self
                    .err(
                        src,
                        Span::new(at, at + 1),
                        CheckCode::Type,
                        format!(
                            "`{}` orders numbers; a {} can only be tested with == or !=",
                            op.symbol(),
                            ta.describe(self.schema)
                        ),
                    )
                    .expected("`==` or `!=`"))
            }
        };
        let ir = match ta {
            Type::Bool => Ir::CmpBool(eq, Box::new(ia), Box::new(ib)),
            t if t.is_symbolic() => Ir::CmpSym(eq, Box::new(ia), Box::new(ib)),
            t => {
                return Err(self
                    .err(
                        src,
                        Span::new(at, at + 1),
                        CheckCode::Type,
                        format!("a {} cannot be compared", t.describe(self.schema)),
                    )
                    .expected("bool, number, label or enum operands"))
            }
        };
        Ok((ir, Type::Bool))
    }

    fn check_call(
        &self,
        src: &SourceFile,
        span: Span,
        f: &str,
        fspan: Span,
        args: &[Expr],
    ) -> Checked {
        let arity = match f {
            "seen" | "held" | "confidence" | "distance" | "bearing" | "discovered"
            | "remembered" | "contradicted" => 1,
            "near" | "has" => 2,
            _ => {
                return Err(self
                    .err(
                        src,
                        fspan,
                        CheckCode::UnknownFunction,
                        format!("unknown function `{f}`"),
                    )
                    .expected(format!(
                        "one of {}",
                        FUNCTIONS
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                    .maybe_help(did_you_mean(f, FUNCTIONS.iter().map(|(n, _)| *n))))
            }
        };
        let sig = FUNCTIONS
            .iter()
            .find(|(n, _)| *n == f)
            .map(|(_, s)| *s)
            .unwrap_or("");
        if args.len() != arity {
            return Err(self
                .err(
                    src,
                    span,
                    CheckCode::Arity,
                    format!("`{f}` takes {arity} argument(s), got {}", args.len()),
                )
                .expected(sig.split(':').next().unwrap_or(sig).to_string()));
        }
        match f {
            "seen" | "near" | "held" | "confidence" | "distance" | "bearing" => {
                let label = self.label_arg(src, f, &args[0])?;
                self.anchor_call(src, f, label, args)
            }
            "discovered" | "remembered" | "contradicted" => {
                let label = self.label_arg(src, f, &args[0])?;
                let b = &self.schema.bindings;
                let slot = match f {
                    "discovered" => b.discoveries,
                    "remembered" => b.remembered,
                    _ => b.contradicted,
                } as u16;
                Ok((Ir::SetHas { slot, label }, Type::Bool))
            }
            _ => self.has_call(src, f, args),
        }
    }

    /// The label a function's argument names.
    fn label_arg(&self, src: &SourceFile, f: &str, e: &Expr) -> Result<u32, Diagnostic> {
        match &e.kind {
            ExprKind::Path(p) => match self.label(src, e.span, &p.join("."))? {
                Ir::Sym(id) => Ok(id),
                _ => unreachable!(),
            },
            _ => Err(self
                .err(
                    src,
                    e.span,
                    CheckCode::Type,
                    format!("the argument of `{f}` must be a label"),
                )
                .expected("a class of the label ontology, e.g. `sink`")),
        }
    }

    /// `seen`, `near`, `held`, `confidence`, `distance`, `bearing`: readings
    /// of the anchor the label names (through the schema's anchor bindings).
    fn anchor_call(&self, src: &SourceFile, f: &str, label: u32, args: &[Expr]) -> Checked {
        let anchors = self.schema.bindings.anchors;
        let map = anchors.slot as u16;
        Ok(match f {
            "seen" => (
                Ir::AnchorSeen {
                    map,
                    label,
                    visible: anchors.visible as u16,
                },
                Type::Bool,
            ),
            "near" => {
                let (ir, t) = self.check(src, &args[1])?;
                let radius = match (ir, t) {
                    (Ir::Num(r), Type::Length) => r,
                    _ => {
                        return Err(self
                            .err(
                                src,
                                args[1].span,
                                CheckCode::Type,
                                "the radius of `near` must be a length literal".into(),
                            )
                            .expected("a length such as `1.5m`"))
                    }
                };
                (
                    Ir::Near {
                        map,
                        label,
                        visible: anchors.visible as u16,
                        distance: anchors.distance as u16,
                        radius,
                    },
                    Type::Bool,
                )
            }
            "held" => (
                Ir::AnchorNum {
                    map,
                    label,
                    field: anchors.held as u16,
                    absent: Absent::Zero,
                },
                Type::Int,
            ),
            "confidence" => (
                Ir::AnchorNum {
                    map,
                    label,
                    field: anchors.confidence as u16,
                    absent: Absent::Zero,
                },
                Type::Prob,
            ),
            "distance" => (
                Ir::AnchorNum {
                    map,
                    label,
                    field: anchors.distance as u16,
                    absent: Absent::Infinity,
                },
                Type::Length,
            ),
            _ => (
                Ir::AnchorNum {
                    map,
                    label,
                    field: anchors.bearing as u16,
                    absent: Absent::Undefined,
                },
                Type::Angle,
            ),
        })
    }

    /// `has(set, label)`: membership in a `set<label>` field.
    fn has_call(&self, src: &SourceFile, f: &str, args: &[Expr]) -> Checked {
        let ExprKind::Path(p) = &args[0].kind else {
            return Err(self
                .err(
                    src,
                    args[0].span,
                    CheckCode::Type,
                    "the first argument of `has` must be a set field".into(),
                )
                .expected("a `set<label>` field such as `discoveries`"));
        };
        let slot = self.label_set(src, args[0].span, "has", &p.join("."))?;
        let label = self.label_arg(src, f, &args[1])?;
        Ok((Ir::SetHas { slot, label }, Type::Bool))
    }

    fn label_set(
        &self,
        src: &SourceFile,
        at: Span,
        f: &str,
        path: &str,
    ) -> Result<u16, Diagnostic> {
        match self
            .schema
            .slot(path)
            .map(|i| (i, &self.schema.slots[i].ty))
        {
            Some((i, Type::Set(t))) if **t == Type::Label => Ok(i as u16),
            Some(_) => Err(self
                .err(
                    src,
                    at,
                    CheckCode::Type,
                    format!("`{path}` is not a set of labels"),
                )
                .expected("a `set<label>` field")),
            None => Err(self
                .err(
                    src,
                    at,
                    CheckCode::Schema,
                    format!("`{f}` needs the field `{path}: set<label>`"),
                )
                .expected("a `set<label>` field of the schema")
                .maybe_help(did_you_mean(path, self.schema.slot_paths()))),
        }
    }
}

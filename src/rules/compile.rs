//! Rule set → decision table, with static checks.
//!
//! Every distinct test a row makes (`handoff_met: true`, `fitness: < 0.35`) is
//! an *atom*, one bit of a `u64`. A row is a (care, want) mask pair
//! ([`super::table`]); the coverage checks run on the compiled rows
//! (`coverage.rs`).

use super::*;
use crate::diag::{ReadCode, RulesCode};
use crate::lang::check::Scope;
use crate::lang::{Schema, Type};
use crate::ontology::Ontology;

use super::coverage::{analyse, warn_empty_files};
use super::table::{Atom, CompiledFactor, CompiledRow, DecisionTable, FactorKind};

/// Placeholders an explanation may use besides factor names.
pub const TEMPLATE_VARS: [&str; 5] = ["active", "goal", "executor", "target", "next"];

/// What [`compile()`] gives: the table when there was no error, and every
/// diagnostic (errors and warnings) either way.
#[derive(Debug, Default)]
pub struct Compiled {
    /// The decision table; `None` on any error.
    pub table: Option<DecisionTable>,
    /// Errors and warnings, located in the rule files.
    pub diagnostics: Vec<Diagnostic>,
}

/// Compiles and runs every static check; the table is `None` on any error.
pub fn compile(rules: &RuleSet, schema: &Schema, onto: &Ontology) -> Compiled {
    compile_with(rules, schema, onto, true)
}

/// With `analyse: false` the coverage checks (unreachable, uncovered,
/// overlap) are skipped, so a table with shadowed rows still compiles; the
/// reference tests use this to compare semantics on arbitrary tables.
pub fn compile_with(
    rules: &RuleSet,
    schema: &Schema,
    onto: &Ontology,
    analyse_table: bool,
) -> Compiled {
    let mut diags = vec![];
    let scope = Scope {
        schema,
        ontology: onto,
        allow_context: true,
    };
    let factors = compile_factors(rules, &scope, &mut diags);
    let mut atoms: Vec<Atom> = vec![];
    let mut rows = vec![];
    for r in &rules.rows {
        if let Some(row) = compile_row(rules, r, &factors, &mut atoms, &mut diags) {
            rows.push(row);
        }
        check_template(rules, r, &factors, &mut diags);
    }
    if rows.is_empty() && diags.is_empty() {
        diags.push(
            Diagnostic::error(RulesCode::EmptyTable, "the rule set has no rows")
                .in_file(
                    rules
                        .sources
                        .first()
                        .map(|s| s.name.as_str())
                        .unwrap_or("rules"),
                )
                .expected("at least one entry under `rows:`"),
        );
    }
    if !diags.iter().any(Diagnostic::is_error) {
        warn_unused_factors(rules, &factors, &atoms, &mut diags);
    }
    let table = DecisionTable::new(rules.name.clone(), rules.hit_policy, factors, atoms, rows);
    if !diags.iter().any(Diagnostic::is_error) && analyse_table {
        warn_empty_files(rules, &mut diags);
        analyse(rules, &table, &mut diags);
    }
    let table = (!diags.iter().any(Diagnostic::is_error)).then_some(table);
    Compiled {
        table,
        diagnostics: diags,
    }
}

/// Type-checks every factor's expression; a factor must be bool or numeric.
fn compile_factors(
    rules: &RuleSet,
    scope: &Scope<'_>,
    diags: &mut Vec<Diagnostic>,
) -> Vec<CompiledFactor> {
    let mut factors = vec![];
    for f in &rules.factors {
        let src = &rules.sources[f.pos.file];
        let (ir, ty) = match scope.check(src, &f.expr) {
            Ok(x) => x,
            Err(d) => {
                diags.push(if f.expr_offset.is_some() {
                    d
                } else {
                    rules.diag_at(d, f.pos, f.name.len())
                });
                continue;
            }
        };
        let kind = match &ty {
            Type::Bool => FactorKind::Bool,
            t if t.is_numeric() => FactorKind::Num,
            t => {
                diags.push(
                    rules.diag_at(
                        Diagnostic::error(
                            RulesCode::Type,
                            format!("factor `{}` is a {}", f.name, t.describe(scope.schema)),
                        )
                        .expected("a bool or numeric factor")
                        .help("compare it in the expression, e.g. `region == hallway`"),
                        f.pos,
                        f.name.len(),
                    ),
                );
                continue;
            }
        };
        factors.push(CompiledFactor {
            name: f.name.clone(),
            kind,
            ty: ty.describe(scope.schema),
            source: f.source.clone(),
            doc: f.doc.clone(),
            ir,
        });
    }
    factors
}

/// One row as (care, want) masks over the atoms (new atoms are added);
/// `None` when any of its conditions is wrong (each reported).
fn compile_row(
    rules: &RuleSet,
    r: &RowDef,
    factors: &[CompiledFactor],
    atoms: &mut Vec<Atom>,
    diags: &mut Vec<Diagnostic>,
) -> Option<CompiledRow> {
    let mut care = 0u64;
    let mut want = 0u64;
    let mut conds = vec![];
    let mut ok = true;
    for c in &r.conds {
        let Some(fi) = factors.iter().position(|f| f.name == c.factor) else {
            ok = false;
            if !rules.factors.iter().any(|f| f.name == c.factor) {
                let names: Vec<&str> = rules.factors.iter().map(|f| f.name.as_str()).collect();
                diags.push(
                    rules.diag_at(
                        Diagnostic::error(
                            RulesCode::UnknownFactor,
                            format!("row `{}` tests unknown factor `{}`", r.id, c.factor),
                        )
                        .expected("a factor defined under `factors:`")
                        .maybe_help(did_you_mean(&c.factor, names)),
                        c.key_pos,
                        c.factor.chars().count(),
                    ),
                );
            }
            continue;
        };
        if let Err(d) = check_condition(rules, c, &factors[fi]) {
            diags.push(d);
            ok = false;
            continue;
        }
        let atom_spec = match c.spec {
            CondSpec::Is(_) => CondSpec::Is(true),
            s => s,
        };
        let ai = match atoms
            .iter()
            .position(|a| a.factor == fi && a.spec == atom_spec)
        {
            Some(i) => i,
            None => {
                atoms.push(Atom {
                    factor: fi,
                    spec: atom_spec,
                });
                atoms.len() - 1
            }
        };
        if ai >= 64 {
            // Said once, at the first test past the limit.
            if ai == 64 {
                diags.push(
                    rules.diag_at(
                        Diagnostic::error(
                            ReadCode::TooLarge,
                            "the table tests more than 64 distinct conditions",
                        )
                        .expected("at most 64 distinct factor tests"),
                        c.pos,
                        1,
                    ),
                );
            }
            ok = false;
            continue;
        }
        let bit = 1u64 << ai;
        if care & bit != 0 {
            diags.push(
                rules.diag_at(
                    Diagnostic::error(
                        RulesCode::Duplicate,
                        format!("row `{}` tests `{}` twice", r.id, c.factor),
                    )
                    .expected("one condition per factor"),
                    c.pos,
                    1,
                ),
            );
            ok = false;
        }
        care |= bit;
        if !matches!(c.spec, CondSpec::Is(false)) {
            want |= bit;
        }
        conds.push((fi, c.spec));
    }
    ok.then(|| CompiledRow {
        id: r.id.clone(),
        care,
        want,
        update: r.update,
        explain: r.explain.clone(),
        conds,
    })
}

/// A condition fits its factor: `true`/`false` for a bool factor, a
/// threshold in the factor's unit (and in 0..1 for a probability) for a
/// numeric one.
fn check_condition(rules: &RuleSet, c: &RowCond, f: &CompiledFactor) -> Result<(), Diagnostic> {
    match (f.kind, &c.spec) {
        (FactorKind::Bool, CondSpec::Cmp(..)) => Err(rules.diag_at(
            Diagnostic::error(
                RulesCode::Type,
                format!("`{}` is a bool factor; a threshold cannot apply", c.factor),
            )
            .expected("`true`, `false` or `-`"),
            c.pos,
            c.len,
        )),
        (FactorKind::Num, CondSpec::Is(_)) => Err(rules.diag_at(
            Diagnostic::error(
                RulesCode::Type,
                format!("`{}` is a {} factor; it needs a threshold", c.factor, f.ty),
            )
            .expected("a threshold such as `< 0.35` or `-`"),
            c.pos,
            c.len,
        )),
        (FactorKind::Num, CondSpec::Cmp(_, v, unit)) => {
            let want_unit = match f.ty.as_str() {
                "length" => Some(Unit::Metre),
                "angle" => Some(Unit::Degree),
                _ => None,
            };
            if *unit != want_unit {
                let exp = match want_unit {
                    Some(Unit::Metre) => "a length threshold such as `< 1.5m`",
                    Some(Unit::Degree) => "an angle threshold such as `< 30deg`",
                    None => "a plain number such as `< 0.35`",
                };
                return Err(rules.diag_at(
                    Diagnostic::error(
                        RulesCode::Type,
                        format!(
                            "threshold unit does not match the {} factor `{}`",
                            f.ty, c.factor
                        ),
                    )
                    .expected(exp),
                    c.pos,
                    1,
                ));
            }
            if f.ty == "prob" && !(0.0..=1.0).contains(v) {
                return Err(rules.diag_at(
                    Diagnostic::error(
                        RulesCode::Range,
                        format!("{} is not a probability", crate::lang::ast::fmt_num(*v)),
                    )
                    .expected("a threshold between 0 and 1"),
                    c.pos,
                    1,
                ));
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// A factor no row tests is a warning: it is computed for nothing.
fn warn_unused_factors(
    rules: &RuleSet,
    factors: &[CompiledFactor],
    atoms: &[Atom],
    diags: &mut Vec<Diagnostic>,
) {
    for (fi, f) in factors.iter().enumerate() {
        if !atoms.iter().any(|a| a.factor == fi) {
            let def = rules
                .factors
                .iter()
                .find(|d| d.name == f.name)
                .expect("compiled from a def");
            diags.push(
                rules.diag_at(
                    Diagnostic::warning(
                        RulesCode::UnusedFactor,
                        format!("factor `{}` is not tested by any row", f.name),
                    )
                    .expected("a row that tests it, or remove the factor"),
                    def.pos,
                    f.name.len(),
                ),
            );
        }
    }
}

fn check_template(
    rules: &RuleSet,
    r: &RowDef,
    factors: &[CompiledFactor],
    diags: &mut Vec<Diagnostic>,
) {
    let mut rest = r.explain.as_str();
    while let Some(open) = rest.find('{') {
        let after = &rest[open + 1..];
        let Some(close) = after.find('}') else {
            diags.push(
                rules.diag_at(
                    Diagnostic::error(
                        RulesCode::Template,
                        format!("row `{}`: unclosed `{{` in explanation", r.id),
                    )
                    .expected("`{name}` placeholders closed with `}`"),
                    r.pos,
                    r.id.len(),
                ),
            );
            return;
        };
        let name = &after[..close];
        if !factors.iter().any(|f| f.name == name) && !TEMPLATE_VARS.contains(&name) {
            let cands = factors.iter().map(|f| f.name.as_str()).chain(TEMPLATE_VARS);
            diags.push(
                rules.diag_at(
                    Diagnostic::error(
                        RulesCode::Template,
                        format!("row `{}`: unknown placeholder `{{{name}}}`", r.id),
                    )
                    .expected(format!(
                        "a factor name or one of {}",
                        TEMPLATE_VARS.join(", ")
                    ))
                    .maybe_help(did_you_mean(name, cands)),
                    r.pos,
                    r.id.len(),
                ),
            );
        }
        rest = &after[close + 1..];
    }
}

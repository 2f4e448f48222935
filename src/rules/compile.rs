//! Rule set → decision table, with static checks.
//!
//! Every distinct test a row makes (`handoff_met: true`, `fitness: < 0.35`) is
//! an *atom*, one bit of a `u64`. A row is a (care, want) mask pair; a
//! decision computes the factor values, sets the atom bits and, for tables of
//! up to [`DENSE_ATOMS`] atoms, reads the fired row from a precomputed array:
//! one load, whatever the number of rows.
//!
//! The checks enumerate every *consistent* factor situation (a numeric factor
//! contributes one case per interval between its thresholds), so "can never
//! fire", "no row covers" and "rows overlap" are exact, not heuristics.

use super::*;
use crate::lang::check::Scope;
use crate::lang::eval::{Context, Evidence, Ir};
use crate::lang::schema::{Schema, Type};
use crate::ontology::Ontology;

/// Tables with at most this many atoms get a dense lookup array.
pub const DENSE_ATOMS: usize = 16;
/// Exhaustive analysis is skipped above this many situations.
const MAX_SITUATIONS: u64 = 1 << 22;
/// Placeholders an explanation may use besides factor names.
pub const TEMPLATE_VARS: [&str; 5] = ["active", "goal", "executor", "target", "next"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FactorKind {
    Bool,
    Num,
}

#[derive(Debug, Clone, Serialize)]
pub struct CompiledFactor {
    pub name: String,
    pub kind: FactorKind,
    pub ty: String,
    pub source: String,
    pub doc: Option<String>,
    #[serde(skip)]
    pub ir: Ir,
}

#[derive(Debug, Clone, Serialize)]
pub struct Atom {
    pub factor: usize,
    pub spec: CondSpec,
}

#[derive(Debug, Clone, Serialize)]
pub struct CompiledRow {
    pub id: String,
    pub care: u64,
    pub want: u64,
    pub update: UpdateSpec,
    pub explain: String,
    /// (factor index, test) in the order written, for explanations.
    pub conds: Vec<(usize, CondSpec)>,
}

/// Factor values of one decision.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FactorValues {
    pub bools: Vec<bool>,
    pub nums: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct DecisionTable {
    pub name: String,
    pub hit_policy: HitPolicy,
    pub factors: Vec<CompiledFactor>,
    pub atoms: Vec<Atom>,
    pub rows: Vec<CompiledRow>,
    #[serde(skip)]
    dense: Option<Vec<u16>>,
}

const NO_ROW: u16 = u16::MAX;

#[derive(Debug, Default)]
pub struct Compiled {
    pub table: Option<DecisionTable>,
    pub diagnostics: Vec<Diagnostic>,
}

impl DecisionTable {
    /// Allocation-free variant for the per-step path.
    pub fn factor_values_into(&self, ev: &Evidence, cx: &Context, fv: &mut FactorValues) {
        fv.bools.resize(self.factors.len(), false);
        fv.nums.resize(self.factors.len(), f64::NAN);
        for (i, f) in self.factors.iter().enumerate() {
            match f.kind {
                FactorKind::Bool => fv.bools[i] = f.ir.eval_bool(ev, cx),
                FactorKind::Num => fv.nums[i] = f.ir.eval_num(ev, cx),
            }
        }
    }

    pub fn atom_bits(&self, fv: &FactorValues) -> u64 {
        let mut bits = 0u64;
        for (i, a) in self.atoms.iter().enumerate() {
            let on = match a.spec {
                CondSpec::Is(_) => fv.bools[a.factor],
                spec => spec.holds_num(fv.nums[a.factor]),
            };
            bits |= (on as u64) << i;
        }
        bits
    }

    /// The row that fires for these factor values, if any.
    pub fn select(&self, fv: &FactorValues) -> Option<usize> {
        self.select_bits(self.atom_bits(fv))
    }

    pub fn select_bits(&self, bits: u64) -> Option<usize> {
        if let Some(d) = &self.dense {
            let r = d[bits as usize];
            return (r != NO_ROW).then_some(r as usize);
        }
        self.rows.iter().position(|r| bits & r.care == r.want)
    }

    /// The conditions of `row` that fail for these values, rendered.
    pub fn failed_conditions(&self, row: usize, fv: &FactorValues) -> Vec<String> {
        let r = &self.rows[row];
        r.conds
            .iter()
            .filter(|(f, spec)| match spec {
                CondSpec::Is(b) => fv.bools[*f] != *b,
                s => !s.holds_num(fv.nums[*f]),
            })
            .map(|(f, spec)| {
                let name = &self.factors[*f].name;
                match spec {
                    CondSpec::Is(b) => format!("{name} is {}, row needs {b}", fv.bools[*f]),
                    s => format!(
                        "{name} = {}, row needs {}",
                        crate::lang::ast::fmt_num(fv.nums[*f]),
                        s.render()
                    ),
                }
            })
            .collect()
    }

    pub fn factor(&self, name: &str) -> Option<usize> {
        self.factors.iter().position(|f| f.name == name)
    }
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
                            "type",
                            format!("factor `{}` is a {}", f.name, t.describe(schema)),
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
            ty: ty.describe(schema),
            source: f.source.clone(),
            doc: f.doc.clone(),
            ir,
        });
    }
    let factor_ok = |name: &str| rules.factors.iter().any(|f| f.name == name);
    let mut atoms: Vec<Atom> = vec![];
    let mut rows = vec![];
    for r in &rules.rows {
        let mut care = 0u64;
        let mut want = 0u64;
        let mut conds = vec![];
        let mut ok = true;
        for c in &r.conds {
            let Some(fi) = factors.iter().position(|f| f.name == c.factor) else {
                ok = false;
                if !factor_ok(&c.factor) {
                    let names: Vec<&str> = rules.factors.iter().map(|f| f.name.as_str()).collect();
                    diags.push(
                        rules.diag_at(
                            Diagnostic::error(
                                "unknown-factor",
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
            let f = &factors[fi];
            match (f.kind, &c.spec) {
                (FactorKind::Bool, CondSpec::Cmp(..)) => {
                    diags.push(
                        rules.diag_at(
                            Diagnostic::error(
                                "type",
                                format!(
                                    "`{}` is a bool factor; a threshold cannot apply",
                                    c.factor
                                ),
                            )
                            .expected("`true`, `false` or `-`"),
                            c.pos,
                            c.len,
                        ),
                    );
                    ok = false;
                    continue;
                }
                (FactorKind::Num, CondSpec::Is(_)) => {
                    diags.push(
                        rules.diag_at(
                            Diagnostic::error(
                                "type",
                                format!(
                                    "`{}` is a {} factor; it needs a threshold",
                                    c.factor, f.ty
                                ),
                            )
                            .expected("a threshold such as `< 0.35` or `-`"),
                            c.pos,
                            c.len,
                        ),
                    );
                    ok = false;
                    continue;
                }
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
                        diags.push(
                            rules.diag_at(
                                Diagnostic::error(
                                    "type",
                                    format!(
                                        "threshold unit does not match the {} factor `{}`",
                                        f.ty, c.factor
                                    ),
                                )
                                .expected(exp),
                                c.pos,
                                1,
                            ),
                        );
                        ok = false;
                        continue;
                    }
                    if f.ty == "prob" && !(0.0..=1.0).contains(v) {
                        diags.push(
                            rules.diag_at(
                                Diagnostic::error(
                                    "range",
                                    format!(
                                        "{} is not a probability",
                                        crate::lang::ast::fmt_num(*v)
                                    ),
                                )
                                .expected("a threshold between 0 and 1"),
                                c.pos,
                                1,
                            ),
                        );
                        ok = false;
                        continue;
                    }
                }
                _ => {}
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
                                "too-large",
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
            let value = !matches!(c.spec, CondSpec::Is(false));
            if care & bit != 0 {
                diags.push(
                    rules.diag_at(
                        Diagnostic::error(
                            "duplicate",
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
            if value {
                want |= bit;
            }
            conds.push((fi, c.spec));
        }
        check_template(rules, r, &factors, &mut diags);
        if ok {
            rows.push(CompiledRow {
                id: r.id.clone(),
                care,
                want,
                update: r.update,
                explain: r.explain.clone(),
                conds,
            });
        }
    }
    if rows.is_empty() && diags.is_empty() {
        diags.push(
            Diagnostic::error("empty-table", "the rule set has no rows")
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
                            "unused-factor",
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
    let mut table = DecisionTable {
        name: rules.name.clone(),
        hit_policy: rules.hit_policy,
        factors,
        atoms,
        rows,
        dense: None,
    };
    if diags.iter().any(Diagnostic::is_error) {
        return Compiled {
            table: None,
            diagnostics: diags,
        };
    }
    if analyse_table {
        warn_empty_files(rules, &mut diags);
        analyse(rules, &table, &mut diags);
    }
    if table.atoms.len() <= DENSE_ATOMS {
        let n = 1usize << table.atoms.len();
        let mut dense = vec![NO_ROW; n];
        for (bits, slot) in dense.iter_mut().enumerate() {
            if let Some(r) = table
                .rows
                .iter()
                .position(|r| bits as u64 & r.care == r.want)
            {
                *slot = r as u16;
            }
        }
        table.dense = Some(dense);
    }
    let table = (!diags.iter().any(Diagnostic::is_error)).then_some(table);
    Compiled {
        table,
        diagnostics: diags,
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
                        "template",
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
                        "template",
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

/// Per factor, the atom bit patterns of each consistent case, with a label.
fn factor_cases(table: &DecisionTable) -> Vec<Vec<(u64, String)>> {
    table
        .factors
        .iter()
        .enumerate()
        .map(|(fi, f)| {
            let mine: Vec<(usize, &Atom)> = table
                .atoms
                .iter()
                .enumerate()
                .filter(|(_, a)| a.factor == fi)
                .collect();
            match f.kind {
                FactorKind::Bool => {
                    let bit = mine.first().map(|(i, _)| 1u64 << i).unwrap_or(0);
                    if bit == 0 {
                        vec![(0, format!("{}=any", f.name))]
                    } else {
                        vec![
                            (0, format!("{} = false", f.name)),
                            (bit, format!("{} = true", f.name)),
                        ]
                    }
                }
                FactorKind::Num => {
                    let mut ts: Vec<f64> = mine
                        .iter()
                        .filter_map(|(_, a)| match a.spec {
                            CondSpec::Cmp(_, v, _) => Some(v),
                            _ => None,
                        })
                        .collect();
                    ts.sort_by(f64::total_cmp);
                    ts.dedup();
                    // One representative point per interval, labelled as the interval.
                    let name = &f.name;
                    let n = |x: f64| crate::lang::ast::fmt_num(x);
                    let mut points: Vec<(f64, String)> = vec![];
                    match (ts.first(), ts.last()) {
                        (Some(&lo), Some(&hi)) => {
                            points.push((lo - 1.0, format!("{name} < {}", n(lo))));
                            for w in ts.windows(2) {
                                points.push((w[0], format!("{name} = {}", n(w[0]))));
                                points.push((
                                    (w[0] + w[1]) / 2.0,
                                    format!("{} < {name} < {}", n(w[0]), n(w[1])),
                                ));
                            }
                            points.push((hi, format!("{name} = {}", n(hi))));
                            points.push((hi + 1.0, format!("{name} > {}", n(hi))));
                        }
                        _ => points.push((0.0, format!("{name}=any"))),
                    }
                    points
                        .into_iter()
                        .map(|(x, label)| {
                            let bits = mine
                                .iter()
                                .filter(|(_, a)| a.spec.holds_num(x))
                                .fold(0u64, |b, (i, _)| b | (1u64 << i));
                            (bits, label)
                        })
                        .collect()
                }
            }
        })
        .collect()
}

/// A file of a rule set that declares nothing is almost always a mistake
/// (an unsaved editor buffer, a file meant for another directory).
fn warn_empty_files(rules: &RuleSet, diags: &mut Vec<Diagnostic>) {
    for (fi, src) in rules.sources.iter().enumerate() {
        let used = rules.factors.iter().any(|f| f.pos.file == fi)
            || rules.rows.iter().any(|r| r.pos.file == fi);
        if !used {
            diags.push(
                Diagnostic::warning(
                    "empty-rule-file",
                    format!("rule file `{}` declares no factors and no rows", src.name),
                )
                .in_file(&src.name)
                .expected("`factors:` or `rows:` in every file of a rule set")
                .help("remove the file from the rule set's directory, or fill it"),
            );
        }
    }
}

fn analyse(rules: &RuleSet, table: &DecisionTable, diags: &mut Vec<Diagnostic>) {
    let cases = factor_cases(table);
    let total = cases
        .iter()
        .try_fold(1u64, |acc, c| acc.checked_mul(c.len() as u64));
    let Some(total) = total.filter(|t| *t <= MAX_SITUATIONS) else {
        diags.push(
            Diagnostic::warning(
                "analysis-skipped",
                "the table is too large to check exhaustively",
            )
            .in_file(&rules.sources[0].name)
            .expected(format!("at most {MAX_SITUATIONS} factor situations")),
        );
        return;
    };
    let n_rows = table.rows.len();
    let mut fires = vec![false; n_rows];
    // For each row: which earlier rows took the situations it matches.
    let mut shadowed_by: Vec<Vec<usize>> = vec![vec![]; n_rows];
    let mut gap: Option<Vec<usize>> = None;
    let mut gaps = 0u64;
    let mut overlap: Vec<(usize, usize, Vec<usize>)> = vec![];
    let mut idx = vec![0usize; cases.len()];
    for _ in 0..total {
        let bits = idx.iter().zip(&cases).fold(0u64, |b, (i, c)| b | c[*i].0);
        let mut first: Option<usize> = None;
        for (ri, r) in table.rows.iter().enumerate() {
            if bits & r.care != r.want {
                continue;
            }
            match first {
                None => {
                    first = Some(ri);
                    fires[ri] = true;
                }
                Some(f) => {
                    if !shadowed_by[ri].contains(&f) {
                        shadowed_by[ri].push(f);
                    }
                    if table.hit_policy == HitPolicy::Unique
                        && table.rows[f].update != r.update
                        && !overlap.iter().any(|(a, b, _)| (*a, *b) == (f, ri))
                    {
                        overlap.push((f, ri, idx.clone()));
                    }
                }
            }
        }
        if first.is_none() {
            gaps += 1;
            if gap.is_none() {
                gap = Some(idx.clone());
            }
        }
        // Mixed-radix increment.
        for (d, i) in idx.iter_mut().enumerate() {
            *i += 1;
            if *i < cases[d].len() {
                break;
            }
            *i = 0;
        }
    }
    let situation = |idx: &[usize]| -> String {
        idx.iter()
            .zip(&cases)
            .filter(|(_, c)| c.len() > 1)
            .map(|(i, c)| c[*i].1.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let defs: std::collections::HashMap<&str, &super::RowDef> =
        rules.rows.iter().map(|r| (r.id.as_str(), r)).collect();
    let row_def = |id: &str| *defs.get(id).expect("row compiled from a def");
    for (ri, r) in table.rows.iter().enumerate() {
        if !fires[ri] {
            let by: Vec<String> = shadowed_by[ri]
                .iter()
                .map(|&o| format!("`{}`", table.rows[o].id))
                .collect();
            let def = row_def(&r.id);
            let msg = if by.is_empty() {
                format!(
                    "row `{}` can never fire: its conditions contradict each other",
                    r.id
                )
            } else {
                format!(
                    "row `{}` can never fire: every situation it matches is taken by {}",
                    r.id,
                    by.join(", ")
                )
            };
            diags.push(
                rules.diag_at(
                    Diagnostic::error("unreachable-row", msg)
                        .expected("a row that some situation reaches first")
                        .help("move it above the rows that cover it, or narrow them"),
                    def.pos,
                    r.id.len(),
                ),
            );
        }
    }
    if let Some(g) = gap {
        let first = rules.rows.first().map(|r| r.pos).unwrap_or_default();
        diags.push(
            rules.diag_at(
                Diagnostic::error(
                    "uncovered",
                    format!(
                        "{gaps} factor situation(s) match no row, e.g. {}",
                        situation(&g)
                    ),
                )
                .expected("a row for every situation")
                .help("add a final catch-all row with no `when:` (e.g. `update: continue`)"),
                first,
                1,
            ),
        );
    }
    for (a, b, idx) in overlap {
        let def = row_def(&table.rows[b].id);
        diags.push(
            rules.diag_at(
                Diagnostic::error(
                    "overlap",
                    format!(
                        "rows `{}` and `{}` both match {} but choose different updates ({} vs {})",
                        table.rows[a].id,
                        table.rows[b].id,
                        situation(&idx),
                        table.rows[a].update.render(),
                        table.rows[b].update.render()
                    ),
                )
                .expected("disjoint rows under `hit_policy: unique`")
                .help("make the conditions exclusive, or use `hit_policy: first`"),
                def.pos,
                table.rows[b].id.len(),
            ),
        );
    }
}

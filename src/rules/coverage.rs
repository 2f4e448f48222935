//! The exact static checks of a compiled table: every consistent factor
//! situation is enumerated (a numeric factor contributes one case per
//! interval between its thresholds), so "can never fire", "no row covers" and
//! "rows overlap" are exact, not heuristics.

use super::table::{Atom, DecisionTable, FactorKind};
use super::*;

/// Exhaustive analysis is skipped above this many situations.
const MAX_SITUATIONS: u64 = 1 << 22;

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
pub(super) fn warn_empty_files(rules: &RuleSet, diags: &mut Vec<Diagnostic>) {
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

pub(super) fn analyse(rules: &RuleSet, table: &DecisionTable, diags: &mut Vec<Diagnostic>) {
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

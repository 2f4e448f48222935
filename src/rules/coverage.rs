//! The exact static checks of a compiled table: "can never fire", "no row
//! covers" and "rows overlap", decided on the rows' condition cubes.
//!
//! A *situation* picks one consistent case per factor (a numeric factor has
//! one case per interval between its thresholds, and one per threshold). The
//! situations a row matches form a *cube*: per factor, the set of cases its
//! conditions accept. The situations where a row fires are its cube minus the
//! cubes of the rows above it; the uncovered ones are the whole space minus
//! every cube (one sweep down the rows computes both). Both are computed as lists of disjoint cubes (the "sharp"
//! operation), so their emptiness, their size and their first situation in
//! enumeration order are exact without visiting one situation at a time: the
//! default table is checked in microseconds, and a table of 40 tests in well
//! under a second, where enumerating its 2^40 situations never could. The
//! diagnostics are those an exhaustive enumeration gives, down to the example
//! situation each names (`reference` in the tests below is that enumeration,
//! and the property test holds the two together).

use super::table::{Atom, DecisionTable, FactorKind};
use super::*;
use crate::diag::RulesCode;

/// Disjoint cubes one region may be split into before the analysis gives
/// up with a warning. Real tables stay orders of magnitude below it; only
/// adversarial ones (many rows of independent conditions) come near.
const MAX_PIECES: usize = 1 << 17;

/// A set of case indices of one factor. A numeric factor with all 64
/// atoms as thresholds has 129 cases, hence three words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct CaseSet([u64; 3]);

impl CaseSet {
    const EMPTY: CaseSet = CaseSet([0; 3]);

    fn insert(&mut self, i: usize) {
        self.0[i / 64] |= 1 << (i % 64);
    }
    fn and(self, o: CaseSet) -> CaseSet {
        CaseSet([self.0[0] & o.0[0], self.0[1] & o.0[1], self.0[2] & o.0[2]])
    }
    fn and_not(self, o: CaseSet) -> CaseSet {
        CaseSet([
            self.0[0] & !o.0[0],
            self.0[1] & !o.0[1],
            self.0[2] & !o.0[2],
        ])
    }
    fn is_empty(self) -> bool {
        self.0 == [0; 3]
    }
    fn len(self) -> u32 {
        self.0.iter().map(|w| w.count_ones()).sum()
    }
    /// The smallest case index (the set is not empty).
    fn first(self) -> usize {
        let w = self.0.iter().position(|w| *w != 0).unwrap_or(0);
        w * 64 + self.0[w].trailing_zeros() as usize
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

/// The situation space: the factors with more than one case (the others
/// are the same in every situation), in declaration order. The first of
/// them varies fastest in enumeration order.
struct Space {
    cases: Vec<Vec<(u64, String)>>,
    /// Per factor, the bits of its atoms.
    masks: Vec<u64>,
    /// Indices into `cases` of the factors that vary; when none does, one
    /// single-case factor stands in, so every cube has a set to hold.
    dims: Vec<usize>,
}

impl Space {
    fn new(table: &DecisionTable) -> Space {
        let mut cases = factor_cases(table);
        let mut masks: Vec<u64> = (0..cases.len())
            .map(|f| {
                table
                    .atoms
                    .iter()
                    .enumerate()
                    .filter(|(_, a)| a.factor == f)
                    .fold(0, |m, (i, _)| m | 1 << i)
            })
            .collect();
        let mut dims: Vec<usize> = (0..cases.len()).filter(|&f| cases[f].len() > 1).collect();
        if dims.is_empty() {
            cases.push(vec![(0, String::new())]);
            masks.push(0);
            dims.push(cases.len() - 1);
        }
        Space { cases, masks, dims }
    }

    fn width(&self) -> usize {
        self.dims.len()
    }

    /// Does case `i` of factor `f` satisfy the row's tests on `f`?
    fn accepts(&self, f: usize, i: usize, care: u64, want: u64) -> bool {
        let m = self.masks[f] & care;
        self.cases[f][i].0 & m == want & m
    }

    /// The cube of situations a row matches (empty when its conditions
    /// contradict each other).
    fn row_cube(&self, care: u64, want: u64) -> Region {
        let constant_ok = (0..self.cases.len())
            .filter(|f| self.cases[*f].len() == 1)
            .all(|f| self.accepts(f, 0, care, want));
        let cube: Vec<CaseSet> = self
            .dims
            .iter()
            .map(|&f| {
                let mut set = CaseSet::EMPTY;
                for i in 0..self.cases[f].len() {
                    if self.accepts(f, i, care, want) {
                        set.insert(i);
                    }
                }
                set
            })
            .collect();
        if !constant_ok || cube.iter().any(|s| s.is_empty()) {
            return Region::empty(self.width());
        }
        Region {
            width: self.width(),
            sets: cube,
        }
    }

    fn full(&self) -> Region {
        let sets = self
            .dims
            .iter()
            .map(|&f| {
                let mut s = CaseSet::EMPTY;
                (0..self.cases[f].len()).for_each(|i| s.insert(i));
                s
            })
            .collect();
        Region {
            width: self.width(),
            sets,
        }
    }

    /// A situation (case index per dimension) as text, naming the factors
    /// that vary.
    fn describe(&self, idx: &[usize]) -> String {
        self.dims
            .iter()
            .zip(idx)
            .filter(|(&f, _)| self.cases[f].len() > 1)
            .map(|(&f, &i)| self.cases[f][i].1.clone())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The region grew past [`MAX_PIECES`] disjoint cubes.
struct TooLarge;

/// A set of situations as disjoint cubes, stored flat: cube `k` is
/// `sets[k * width .. (k + 1) * width]` (the width is at least one).
#[derive(Clone)]
struct Region {
    width: usize,
    sets: Vec<CaseSet>,
}

impl Region {
    fn empty(width: usize) -> Region {
        Region {
            width,
            sets: vec![],
        }
    }

    fn cubes(&self) -> std::slice::Chunks<'_, CaseSet> {
        self.sets.chunks(self.width)
    }

    fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// How many situations it holds.
    fn count(&self) -> u128 {
        self.cubes()
            .map(|c| {
                c.iter()
                    .fold(1u128, |n, s| n.saturating_mul(u128::from(s.len())))
            })
            .fold(0, u128::saturating_add)
    }

    /// Removes cube `b` from every piece: a piece that meets it splits,
    /// factor by factor, into the parts outside it.
    fn subtract(&mut self, b: &Region) -> Result<(), TooLarge> {
        let Some(b) = b.cubes().next() else {
            return Ok(());
        };
        let w = self.width;
        let mut out: Vec<CaseSet> = Vec::with_capacity(self.sets.len());
        let mut rest: Vec<CaseSet> = vec![CaseSet::EMPTY; w];
        for a in self.sets.chunks(w) {
            if a.iter().zip(b).any(|(x, y)| x.and(*y).is_empty()) {
                out.extend_from_slice(a);
                continue;
            }
            rest.copy_from_slice(a);
            for i in 0..w {
                let outside = rest[i].and_not(b[i]);
                if !outside.is_empty() {
                    let at = out.len();
                    out.extend_from_slice(&rest);
                    out[at + i] = outside;
                    rest[i] = rest[i].and(b[i]);
                }
            }
            if out.len() > MAX_PIECES * w {
                return Err(TooLarge);
            }
        }
        self.sets = out;
        Ok(())
    }

    /// The part of the region inside cube `b`.
    fn intersect(&self, b: &Region) -> Region {
        let mut out = Region::empty(self.width);
        if let Some(b) = b.cubes().next() {
            for a in self.cubes() {
                let at = out.sets.len();
                out.sets.extend(a.iter().zip(b).map(|(x, y)| x.and(*y)));
                if out.sets[at..].iter().any(|s| s.is_empty()) {
                    out.sets.truncate(at);
                }
            }
        }
        out
    }

    /// The first situation in enumeration order (the first dimension is
    /// the least significant digit).
    fn first(&self) -> Option<Vec<usize>> {
        self.cubes()
            .map(|c| c.iter().map(|s| s.first()).collect::<Vec<usize>>())
            .min_by(|a, b| a.iter().rev().cmp(b.iter().rev()))
    }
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
                    RulesCode::EmptyRuleFile,
                    format!("rule file `{}` declares no factors and no rows", src.name),
                )
                .in_file(&src.name)
                .expected("`factors:` or `rows:` in every file of a rule set")
                .help("remove the file from the rule set's directory, or fill it"),
            );
        }
    }
}

/// What the analysis found, before it is worded.
#[derive(Debug, PartialEq)]
struct Findings {
    /// Per row: does some situation reach it first?
    fires: Vec<bool>,
    /// Per unreachable row: the rows that take its situations, in the order
    /// their first such situation comes.
    shadowed_by: Vec<Vec<usize>>,
    /// How many situations match no row, and the first of them.
    gaps: u128,
    first_gap: Option<Vec<usize>>,
    /// Under `unique`: (first row, later row, first situation both match
    /// with the first firing), in order of that situation.
    overlaps: Vec<(usize, usize, Vec<usize>)>,
}

fn find(space: &Space, table: &DecisionTable) -> Result<Findings, TooLarge> {
    let cubes: Vec<Region> = table
        .rows
        .iter()
        .map(|r| space.row_cube(r.care, r.want))
        .collect();
    let n = cubes.len();
    // One sweep down the rows: `uncovered` is what no row above has taken,
    // so where a row fires is its cube inside it; what is left at the end
    // is what no row covers.
    let mut uncovered = space.full();
    let mut firing: Vec<Region> = Vec::with_capacity(n);
    for cube in &cubes {
        firing.push(uncovered.intersect(cube));
        if !uncovered.is_empty() {
            uncovered.subtract(cube)?;
        }
    }
    let fires: Vec<bool> = firing.iter().map(|f| !f.is_empty()).collect();
    let shadowed_by = (0..n)
        .map(|r| {
            if fires[r] {
                return vec![];
            }
            let mut by: Vec<(Vec<usize>, usize)> = (0..r)
                .filter(|&q| fires[q])
                .filter_map(|q| firing[q].intersect(&cubes[r]).first().map(|s| (s, q)))
                .collect();
            by.sort_by(|a, b| a.0.iter().rev().cmp(b.0.iter().rev()));
            by.into_iter().map(|(_, q)| q).collect()
        })
        .collect();
    let gap = uncovered;
    let mut overlaps = vec![];
    if table.hit_policy == HitPolicy::Unique {
        for (f, fired_here) in firing.iter().enumerate() {
            for (later, cube) in cubes.iter().enumerate().skip(f + 1) {
                if table.rows[f].update == table.rows[later].update {
                    continue;
                }
                if let Some(s) = fired_here.intersect(cube).first() {
                    overlaps.push((f, later, s));
                }
            }
        }
        overlaps.sort_by(|a, b| a.2.iter().rev().cmp(b.2.iter().rev()).then(a.1.cmp(&b.1)));
    }
    Ok(Findings {
        fires,
        shadowed_by,
        gaps: gap.count(),
        first_gap: gap.first(),
        overlaps,
    })
}

pub(super) fn analyse(rules: &RuleSet, table: &DecisionTable, diags: &mut Vec<Diagnostic>) {
    let space = Space::new(table);
    let Ok(found) = find(&space, table) else {
        diags.push(
            Diagnostic::warning(RulesCode::AnalysisSkipped, "the table is too large to check exactly")
                .in_file(&rules.sources[0].name)
                .expected(format!(
                    "rows whose conditions split the situations into at most {MAX_PIECES} disjoint cubes"
                )),
        );
        return;
    };
    report(rules, table, &space, found, diags);
}

fn report(
    rules: &RuleSet,
    table: &DecisionTable,
    space: &Space,
    found: Findings,
    diags: &mut Vec<Diagnostic>,
) {
    let defs: std::collections::HashMap<&str, &super::RowDef> =
        rules.rows.iter().map(|r| (r.id.as_str(), r)).collect();
    let row_def = |id: &str| *defs.get(id).expect("row compiled from a def");
    for (ri, r) in table.rows.iter().enumerate() {
        if !found.fires[ri] {
            let by: Vec<String> = found.shadowed_by[ri]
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
                    Diagnostic::error(RulesCode::UnreachableRow, msg)
                        .expected("a row that some situation reaches first")
                        .help("move it above the rows that cover it, or narrow them"),
                    def.pos,
                    r.id.len(),
                ),
            );
        }
    }
    if let Some(g) = &found.first_gap {
        let first = rules.rows.first().map(|r| r.pos).unwrap_or_default();
        diags.push(
            rules.diag_at(
                Diagnostic::error(
                    RulesCode::Uncovered,
                    format!(
                        "{} factor situation(s) match no row, e.g. {}",
                        found.gaps,
                        space.describe(g)
                    ),
                )
                .expected("a row for every situation")
                .help("add a final catch-all row with no `when:` (e.g. `update: continue`)"),
                first,
                1,
            ),
        );
    }
    for (a, b, idx) in &found.overlaps {
        let def = row_def(&table.rows[*b].id);
        diags.push(
            rules.diag_at(
                Diagnostic::error(
                    RulesCode::Overlap,
                    format!(
                        "rows `{}` and `{}` both match {} but choose different updates ({} vs {})",
                        table.rows[*a].id,
                        table.rows[*b].id,
                        space.describe(idx),
                        table.rows[*a].update.render(),
                        table.rows[*b].update.render()
                    ),
                )
                .expected("disjoint rows under `hit_policy: unique`")
                .help("make the conditions exclusive, or use `hit_policy: first`"),
                def.pos,
                table.rows[*b].id.len(),
            ),
        );
    }
}

#[cfg(test)]
#[path = "coverage_reference.rs"]
mod reference;

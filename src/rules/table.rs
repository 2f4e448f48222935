//! The compiled decision table at run time: factor values for one packet,
//! the atom bits they set, and the fired row — for tables of up to
//! [`DENSE_ATOMS`] atoms one load from a precomputed array, whatever the
//! number of rows. [`super::compile`] builds it.

use super::*;
use crate::lang::eval::{Context, Evidence, Ir};

/// Tables with at most this many atoms get a dense lookup array.
pub const DENSE_ATOMS: usize = 19;

/// Whether a factor is tested as a truth value or against thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FactorKind {
    /// Rows test it `true` / `false`.
    Bool,
    /// Rows compare it with thresholds.
    Num,
}

/// A factor, type-checked and compiled.
#[derive(Debug, Clone, Serialize)]
pub struct CompiledFactor {
    /// Its name in the rule file.
    pub name: String,
    /// Boolean or numeric.
    pub kind: FactorKind,
    /// Its type as the checker inferred it (`bool`, `prob`, `length`).
    pub ty: String,
    /// The expression as written.
    pub source: String,
    /// Its `doc:` line.
    pub doc: Option<String>,
    /// The compiled expression.
    #[serde(skip)]
    pub ir: Ir,
}

/// One distinct test on one factor (`executor_fitness < 0.35`): a bit of
/// the table's situation word. Rows testing the same thing share it.
#[derive(Debug, Clone, Serialize)]
pub struct Atom {
    /// The factor tested (index into the factors).
    pub factor: usize,
    /// The test.
    pub spec: CondSpec,
}

/// A row as the table tries it: the atoms it cares about and the values it
/// wants them to have.
#[derive(Debug, Clone, Serialize)]
pub struct CompiledRow {
    /// The row's id.
    pub id: String,
    /// One bit per atom the row tests.
    pub care: u64,
    /// The bits it needs set among those it cares about (a `false` test
    /// wants its bit clear).
    pub want: u64,
    /// What it fires.
    pub update: UpdateSpec,
    /// Its explanation template.
    pub explain: String,
    /// (factor index, test) in the order written, for explanations.
    pub conds: Vec<(usize, CondSpec)>,
}

/// Factor values of one decision.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FactorValues {
    /// Per factor, its truth (meaningful for boolean factors).
    pub bools: Vec<bool>,
    /// Per factor, its number (meaningful for numeric factors).
    pub nums: Vec<f64>,
}

/// The compiled rules: factors, the atoms rows test, rows in order, and for
/// small tables the fired row of every situation precomputed.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionTable {
    /// The rule set's name.
    pub name: String,
    /// How matching rows are picked.
    pub hit_policy: HitPolicy,
    /// The factors, in the order written.
    pub factors: Vec<CompiledFactor>,
    /// The distinct tests rows make (at most 64).
    pub atoms: Vec<Atom>,
    /// The rows, in the order tried.
    pub rows: Vec<CompiledRow>,
    /// What identifies this table's behaviour: a hash of its factors, atoms
    /// and rows as compiled (not of the files' text, so a comment or a
    /// reformatting leaves it alone). Traces name the table each decision
    /// was taken with by it; hot reload compares it.
    pub digest: String,
    #[serde(skip)]
    dense: Option<Vec<u16>>,
}

/// 64-bit FNV-1a over the table's compiled form as JSON, in hex: stable
/// across runs, platforms and builds (std's hashers promise none of that).
fn digest_of(
    hit_policy: &HitPolicy,
    factors: &[CompiledFactor],
    atoms: &[Atom],
    rows: &[CompiledRow],
) -> String {
    struct Fnv(u64);
    impl std::io::Write for Fnv {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            for b in buf {
                self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
            }
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    // Serialising plain data into a hasher cannot fail.
    let _ = serde_json::to_writer(&mut h, &(hit_policy, factors, atoms, rows));
    format!("{:016x}", h.0)
}

/// A dense slot no row covers.
const NO_ROW: u16 = u16::MAX;

impl DecisionTable {
    /// A table of these rows; tables of up to [`DENSE_ATOMS`] atoms get the
    /// precomputed lookup of the first row matching each atom pattern.
    pub(super) fn new(
        name: String,
        hit_policy: HitPolicy,
        factors: Vec<CompiledFactor>,
        atoms: Vec<Atom>,
        rows: Vec<CompiledRow>,
    ) -> DecisionTable {
        let dense = (atoms.len() <= DENSE_ATOMS).then(|| dense_lookup(atoms.len(), &rows));
        let digest = digest_of(&hit_policy, &factors, &atoms, &rows);
        DecisionTable {
            name,
            hit_policy,
            factors,
            atoms,
            rows,
            digest,
            dense,
        }
    }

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

    /// The situation word: bit `i` set when atom `i` holds for `fv`.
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

    /// The row that fires in situation `bits` ([`DecisionTable::atom_bits`]).
    pub fn select_bits(&self, bits: u64) -> Option<usize> {
        if let Some(d) = &self.dense {
            let r = d[bits as usize];
            return (r != NO_ROW).then_some(r as usize);
        }
        self.rows.iter().position(|r| bits & r.care == r.want)
    }

    /// The conditions of `row` that fail for these values, rendered.
    pub fn failed_conditions(&self, row: usize, fv: &FactorValues) -> Vec<String> {
        self.rows[row]
            .conds
            .iter()
            .filter_map(|(f, spec)| spec.failure(&self.factors[*f].name, fv.bools[*f], fv.nums[*f]))
            .collect()
    }

    /// The index of the factor called `name`.
    pub fn factor(&self, name: &str) -> Option<usize> {
        self.factors.iter().position(|f| f.name == name)
    }
}

/// The first matching row of every atom pattern. Patterns are filled as
/// the leaves of a binary tree over the atoms, lowest atom first (rows
/// number their atoms in the order they first test them, so the early,
/// decisive rows test the low ones): each node narrows the set of rows
/// still matching (a bitset) by the rows its atom's value allows, and a
/// node whose first remaining row tests none of the atoms not yet fixed
/// fills all its patterns with that row at once.
fn dense_lookup(n_atoms: usize, rows: &[CompiledRow]) -> Vec<u16> {
    let words = rows.len().div_ceil(64).max(1);
    // allow[atom][value]: the rows whose test on that atom the value passes.
    let allow: Vec<[Vec<u64>; 2]> = (0..n_atoms)
        .map(|a| {
            let bit = 1u64 << a;
            [false, true].map(|on| {
                let mut set = vec![0u64; words];
                for (r, row) in rows.iter().enumerate() {
                    if row.care & bit == 0 || (row.want & bit != 0) == on {
                        set[r / 64] |= 1 << (r % 64);
                    }
                }
                set
            })
        })
        .collect();
    // scratch[level]: the rows matching the atoms below `level` as fixed.
    let mut scratch = vec![vec![0u64; words]; n_atoms + 1];
    for r in 0..rows.len() {
        scratch[0][r / 64] |= 1 << (r % 64);
    }
    let mut out = vec![NO_ROW; 1usize << n_atoms];
    let cares: Vec<u64> = rows.iter().map(|r| r.care).collect();
    Fill {
        n_atoms,
        allow: &allow,
        cares: &cares,
        out: &mut out,
    }
    .node(0, &mut scratch, 0);
    out
}

struct Fill<'a> {
    n_atoms: usize,
    allow: &'a [[Vec<u64>; 2]],
    cares: &'a [u64],
    out: &'a mut [u16],
}

impl Fill<'_> {
    /// Fills the patterns whose atoms below `level` are those of `base`,
    /// where the rows in `scratch[level]` still match.
    fn node(&mut self, level: usize, scratch: &mut [Vec<u64>], base: usize) {
        let set = &scratch[level];
        let first = set
            .iter()
            .position(|w| *w != 0)
            .map(|w| w * 64 + set[w].trailing_zeros() as usize);
        let Some(r) = first else {
            return; // already NO_ROW
        };
        if level == self.n_atoms || self.cares[r] >> level == 0 {
            for high in 0..1usize << (self.n_atoms - level) {
                self.out[base | high << level] = r as u16;
            }
            return;
        }
        for on in [false, true] {
            let (upto, above) = scratch.split_at_mut(level + 1);
            let allowed = &self.allow[level][on as usize];
            for ((next, acc), a) in above[0].iter_mut().zip(&upto[level]).zip(allowed) {
                *next = acc & a;
            }
            self.node(level + 1, scratch, base | (on as usize) << level);
        }
    }
}

impl DecisionTable {
    /// The table as text: factors, then a grid of rows (`·` = don't care)
    /// with the update each fires, and a legend of the numbered factor
    /// columns (what `contextflow table` prints).
    pub fn render(&self) -> String {
        let t = self;
        let mut s = String::new();
        s.push_str(&format!(
            "decision table `{}`: hit policy {:?}, {} factors, {} atoms, {} rows\n\n",
            t.name,
            t.hit_policy,
            t.factors.len(),
            t.atoms.len(),
            t.rows.len()
        ));
        s.push_str("FACTORS\n");
        let w = t.factors.iter().map(|f| f.name.len()).max().unwrap_or(4);
        for f in &t.factors {
            let kind = match f.kind {
                FactorKind::Bool => "bool".to_string(),
                FactorKind::Num => f.ty.clone(),
            };
            s.push_str(&format!("  {:<w$}  {:<6}  {}\n", f.name, kind, f.source));
        }
        s.push_str("\nROWS (first match fires)\n");
        let headers: Vec<&str> = t.factors.iter().map(|f| f.name.as_str()).collect();
        // A grid, factor columns in declaration order; `·` is don't care.
        let idw = t.rows.iter().map(|r| r.id.len()).max().unwrap_or(2).max(2);
        let cells: Vec<Vec<String>> = t
            .rows
            .iter()
            .map(|r| {
                (0..t.factors.len())
                    .map(|fi| match r.conds.iter().find(|(f, _)| *f == fi) {
                        Some((_, spec)) => spec.render(),
                        None => "·".into(),
                    })
                    .collect()
            })
            .collect();
        let colw: Vec<usize> = (0..headers.len())
            .map(|c| {
                cells
                    .iter()
                    .map(|r| r[c].chars().count())
                    .max()
                    .unwrap_or(1)
                    .max(3)
            })
            .collect();
        // Column headers are numbered; the legend maps numbers to factors.
        s.push_str(&format!("  {:>2}  {:<idw$}", "#", "row"));
        for (c, wc) in colw.iter().enumerate() {
            s.push_str(&format!("  {:^wc$}", format!("f{}", c + 1)));
        }
        s.push_str("  update\n");
        for (i, (r, row)) in t.rows.iter().zip(&cells).enumerate() {
            s.push_str(&format!("  {:>2}  {:<idw$}", i + 1, r.id));
            for (c, wc) in colw.iter().enumerate() {
                let pad = wc - row[c].chars().count();
                s.push_str(&format!(
                    "  {}{}{}",
                    " ".repeat(pad / 2),
                    row[c],
                    " ".repeat(pad - pad / 2)
                ));
            }
            s.push_str(&format!("  {}\n", r.update.render()));
        }
        s.push_str("\n  legend: ");
        let legend: Vec<String> = headers
            .iter()
            .enumerate()
            .map(|(i, h)| format!("f{}={h}", i + 1))
            .collect();
        s.push_str(&legend.join(", "));
        s.push('\n');
        s
    }
}

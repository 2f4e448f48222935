//! The compiled decision table at run time: factor values for one packet,
//! the atom bits they set, and the fired row — for tables of up to
//! [`DENSE_ATOMS`] atoms one load from a precomputed array, whatever the
//! number of rows. [`super::compile`] builds it.

use super::*;
use crate::lang::eval::{Context, Evidence, Ir};

/// Tables with at most this many atoms get a dense lookup array.
pub const DENSE_ATOMS: usize = 16;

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
        let dense = (atoms.len() <= DENSE_ATOMS).then(|| {
            (0..1u64 << atoms.len())
                .map(|bits| {
                    rows.iter()
                        .position(|r| bits & r.care == r.want)
                        .map_or(NO_ROW, |r| r as u16)
                })
                .collect()
        });
        DecisionTable {
            name,
            hit_policy,
            factors,
            atoms,
            rows,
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

//! Ablations: the same rule set with one kind of scoped update taken away,
//! for measuring what each update is worth. An ablation rewrites the rows'
//! updates before compilation, so the ablated engine is an ordinary engine
//! (its traces replay, its table prints) and the rule files stay the only
//! source of the mapping.

use super::{PromoteTarget, RepairScope, RepairStart, RuleSet, UpdateSpec};

/// One of the paper's ablations: a rule set with one update kind taken
/// out, derived from the rules rather than written as a second file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ablation {
    /// Evidence-based promotion (stage lock) becomes `continue`; promotion on
    /// a held handoff stays, or no stage could ever end.
    NoPromote,
    /// Executor transfer becomes `continue`: the first carrier keeps the stage.
    NoTransfer,
    /// Refinement becomes `continue`: handoffs are never sharpened.
    NoRefine,
    /// Suffix repair becomes global repair: the validated prefix is replanned too.
    GlobalRepair,
}

impl Ablation {
    /// Every ablation, in the order reports list them.
    pub const ALL: [Ablation; 4] = [
        Ablation::NoPromote,
        Ablation::NoTransfer,
        Ablation::NoRefine,
        Ablation::GlobalRepair,
    ];

    /// The agent's name in benchmarks (`no-promote`).
    pub fn name(self) -> &'static str {
        match self {
            Ablation::NoPromote => "no-promote",
            Ablation::NoTransfer => "no-transfer",
            Ablation::NoRefine => "no-refine",
            Ablation::GlobalRepair => "global-repair",
        }
    }

    /// Rewrites `rules` in place; returns how many rows changed.
    pub fn apply(self, rules: &mut RuleSet) -> usize {
        let mut changed = 0;
        for row in &mut rules.rows {
            let new = match (self, &row.update) {
                (Ablation::NoPromote, UpdateSpec::Promote { target })
                    if *target != PromoteTarget::Next =>
                {
                    Some(UpdateSpec::Continue)
                }
                (Ablation::NoTransfer, UpdateSpec::Transfer) => Some(UpdateSpec::Continue),
                (Ablation::NoRefine, UpdateSpec::Refine) => Some(UpdateSpec::Continue),
                (
                    Ablation::GlobalRepair,
                    UpdateSpec::Repair {
                        scope: RepairScope::Suffix,
                        ..
                    },
                ) => Some(UpdateSpec::Repair {
                    scope: RepairScope::Global,
                    start: RepairStart::Active,
                }),
                _ => None,
            };
            if let Some(u) = new {
                row.explain = format!(
                    "[{} ablation: was {}] {}",
                    self.name(),
                    row.update.render(),
                    row.explain
                );
                row.update = u;
                changed += 1;
            }
        }
        rules.name = format!("{}+{}", rules.name, self.name());
        changed
    }
}

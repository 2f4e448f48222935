//! How an aligned agent's repairs rewrite the unsupported suffix: a run
//! setting, the same for every aligned agent of a run.

use contextflow::instantiate::Reach;
use contextflow::instantiate::Reinstantiate;
use contextflow::runtime::{ReSearch, SuffixRepairer};
use std::sync::Arc;

/// Makes a repairer for a world's reach (one per episode).
pub type MakeRepairer = Arc<dyn Fn(Reach) -> Box<dyn SuffixRepairer> + Send + Sync>;

#[derive(Clone, Default)]
pub enum Repairs {
    /// Re-read the instruction with what the episode learned (the default).
    #[default]
    Reread,
    /// Restart the same contracts with the failed carrier rotated: the
    /// repairs before re-reading, kept for comparison.
    ReSearch,
    /// Another repairer (the LLM's, which the harness does not link).
    Other { name: String, make: MakeRepairer },
}

impl Repairs {
    /// `reread` or `research`; other repairers are built by their crate.
    pub fn parse(s: &str) -> Result<Repairs, String> {
        match s {
            "reread" => Ok(Repairs::Reread),
            "research" => Ok(Repairs::ReSearch),
            other => Err(format!(
                "unknown repair `{other}`; expected reread (the default), research or llm"
            )),
        }
    }

    pub fn name(&self) -> &str {
        match self {
            Repairs::Reread => "reread",
            Repairs::ReSearch => "research",
            Repairs::Other { name, .. } => name,
        }
    }

    pub fn repairer(&self, reach: Reach) -> Box<dyn SuffixRepairer> {
        match self {
            Repairs::Reread => Box::new(Reinstantiate { reach }),
            Repairs::ReSearch => Box::new(ReSearch),
            Repairs::Other { make, .. } => make(reach),
        }
    }
}

impl std::fmt::Debug for Repairs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

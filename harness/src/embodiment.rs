//! The one seam between the agents' loop and a world: what a body must do
//! for the harness to drive it, the houses and the navigation graphs alike.

use crate::audit::Truth;
use contextflow::runtime::{Embodied, ExecStatus};

/// What an agent's loop drives: a body in a world, its perception, and the
/// executors behind the engine's port ([`Embodied`], what a session drives),
/// plus what only the harness may know. The houses and the navigation graphs
/// each implement it once; the agents' logic (`episode::drive`) is written
/// once for both.
pub trait Embodiment: Embodied {
    /// Perceives where the body is now, without turning it into the
    /// engine's terms (the baselines read no evidence).
    fn perceive(&mut self);
    /// The landmark instance the current executor committed to is not used
    /// again by any executor this episode (a stage failed on it).
    fn exclude_committed(&mut self);
    /// The truth where the body is, for judging handoffs ([`crate::audit::StageAudit`]);
    /// the engine never reads it.
    fn truth(&self) -> Truth;
    /// What the world knows of the current executor's report: only the
    /// fault study's followers are known ([`ExecutorTruth`]); the oracle
    /// monitor reads it, nothing else does.
    fn executor_truth(&self) -> Option<ExecutorTruth> {
        None
    }
    /// Whether this world knows its executors' truth at all (a run of the
    /// fault study).
    fn tells_executor_truth(&self) -> bool {
        false
    }
}

/// The truth of the current executor, where the world knows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExecutorTruth {
    /// What it reports now.
    pub status: ExecStatus,
    /// Whether this run of it commits a fault.
    pub faulty: bool,
}

//! The one seam between the agents' loop and a world: what a body must do
//! for the harness to drive it, the houses and the navigation graphs alike.

use crate::audit::Truth;
use contextflow::runtime::Embodied;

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
}

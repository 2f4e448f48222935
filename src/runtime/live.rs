//! Rules that change while an agent runs.
//!
//! A [`super::session::Session`] holds its engine as an [`EngineRef`]:
//! borrowed, as the benchmark's many short episodes do, or shared, as a
//! service's sessions do. A [`LiveEngine`] is the engine in force for many
//! sessions at once; publishing a new one swaps it as a whole, and each
//! session that follows it ([`super::session::Session::follow`]) picks the
//! new one up between two decisions, never during one. Only the decision
//! table changes on a reload: the schema and ontology the sessions'
//! workflows were checked against stay, so every workflow stays valid.

use crate::decide::Engine;
use crate::diag::Diagnostic;
use crate::rules::RuleSet;
use std::ops::Deref;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// How a session holds the engine that decides for it.
#[derive(Debug, Clone)]
pub enum EngineRef<'e> {
    /// Borrowed from the caller, who keeps it alive longer than the session.
    Borrowed(&'e Engine),
    /// Shared with other sessions (and with a [`LiveEngine`]).
    Shared(Arc<Engine>),
}

impl Deref for EngineRef<'_> {
    type Target = Engine;
    fn deref(&self) -> &Engine {
        match self {
            EngineRef::Borrowed(e) => e,
            EngineRef::Shared(e) => e,
        }
    }
}

impl<'e> From<&'e Engine> for EngineRef<'e> {
    fn from(e: &'e Engine) -> Self {
        EngineRef::Borrowed(e)
    }
}

impl From<Arc<Engine>> for EngineRef<'_> {
    fn from(e: Arc<Engine>) -> Self {
        EngineRef::Shared(e)
    }
}

impl From<Engine> for EngineRef<'_> {
    fn from(e: Engine) -> Self {
        EngineRef::Shared(Arc::new(e))
    }
}

/// The engine in force, shared by every session that follows it and
/// replaced as a whole by [`LiveEngine::reload`] or [`LiveEngine::publish`].
/// Cloning gives another handle on the same engine.
#[derive(Debug, Clone)]
pub struct LiveEngine {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    current: Mutex<Arc<Engine>>,
    /// Counts publications, so a session sees a swap with one atomic load
    /// per decision instead of taking the lock.
    generation: AtomicU64,
}

impl LiveEngine {
    /// Starts with `engine` in force.
    pub fn new(engine: impl Into<Arc<Engine>>) -> Self {
        LiveEngine {
            inner: Arc::new(Inner {
                current: Mutex::new(engine.into()),
                generation: AtomicU64::new(0),
            }),
        }
    }

    /// The engine in force now.
    pub fn current(&self) -> Arc<Engine> {
        // A panic while the lock was held cannot leave a half-written Arc.
        self.inner
            .current
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// How many engines have been published since [`LiveEngine::new`].
    pub fn generation(&self) -> u64 {
        self.inner.generation.load(Ordering::Acquire)
    }

    /// Puts `engine` in force. It must share the schema and ontology of the
    /// engine it replaces (a session's workflow was checked against them);
    /// [`LiveEngine::reload`] guarantees that.
    pub fn publish(&self, engine: impl Into<Arc<Engine>>) {
        let engine = engine.into();
        let mut current = self
            .inner
            .current
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        *current = engine;
        self.inner.generation.fetch_add(1, Ordering::Release);
    }

    /// Compiles `rules` against the engine in force's schema and ontology
    /// and, when they compile, publishes the result ([`Engine::reload`]);
    /// otherwise the engine in force stays and the errors are returned.
    /// `Ok` says whether the table's behaviour changed (its digest); an
    /// unchanged table is not published.
    pub fn reload(&self, rules: &RuleSet) -> Result<bool, Vec<Diagnostic>> {
        let mut next = Engine::clone(&self.current());
        let changed = next.reload(rules)?;
        if changed {
            self.publish(next);
        }
        Ok(changed)
    }
}

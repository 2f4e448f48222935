//! ContextFlow: an inspectable task-state alignment engine for long-horizon
//! embodied agents.
//!
//! The pipeline mirrors a policy language: **parse** the authored files
//! (pest DSL for the evidence schema and stage contracts, YAML for rules),
//! **check** them against the schema and label ontology, **compile** the rules
//! into a decision table, and **evaluate** it per evidence packet. The engine
//! knows nothing of any simulator, and carries no network stack (the LLM
//! instantiator is the `contextflow-llm` crate).
//!
//! What an embedder needs is re-exported here:
//!
//! * load a project and check it — [`Project`], [`check`];
//! * compile rules into a decision engine — [`RuleSet`], [`compile`],
//!   [`Engine`];
//! * one decision, explained — [`Engine::decide`], [`Engine::explain`],
//!   [`Update`], [`UpdateRecord`];
//! * run a session between a planner and executors — [`Session`],
//!   [`SessionConfig`], [`ExecutorPort`], [`Embodied`];
//! * read a decision trace and replay it against edited rules — [`Trace`],
//!   [`replay`];
//! * change the rules while agents run — [`Engine::reload`], [`LiveEngine`],
//!   [`RuleWatch`], [`Session::follow`].
//!
//! The stage contracts ([`Workflow`], [`Stage`]), the decision ([`Engine`])
//! and the label ontology ([`Ontology`]) are here too. The public modules
//! below are each a face over private modules of their own, grouped as the
//! pipeline is; other crates import through them, never deeper:
//!
//! * [`lang`] — syntax, schema, bindings, type checking, compiled expressions
//! * [`evidence`] — evidence packets read from and written to JSON
//! * [`rules`] — rule files, the decision-table compiler, the reference interpreter
//! * [`instantiate`] — instructions into contracts, offline, and its FGR2R measurement
//! * [`runtime`] — port, memory, monitor, planner, session, traces, replay, board views
//! * [`project`] — locating authored data and running `check`
//! * [`diag`], [`limits`] — diagnostics with source spans; every reader's limits

// Diagnostics travel on the cold path only; boxing them would complicate
// every constructor for no measurable gain.
#![allow(clippy::result_large_err)]
// Everything public is documented, field by field (CI's clippy runs with
// -D warnings, so an undocumented item fails it).
#![warn(missing_docs)]

pub(crate) mod contract;
pub(crate) mod decide;
pub mod diag;
pub mod evidence;
pub mod instantiate;
mod json;
pub mod lang;
pub mod limits;
pub(crate) mod ontology;
pub mod project;
pub mod rules;
pub mod runtime;
mod yamlx;

pub use contract::{Condition, Stage, StageStatus, Workflow, ACTIONS};
pub use decide::{
    behind_an_exit, Decision, Engine, Explained, FactorReport, FactorValue, RowTrial, Update,
    UpdateKind, UpdateRecord,
};
pub use diag::{Diagnostic, SourceFile};
pub use lang::Schema;
pub use ontology::{normalise, LabelClass, LabelId, LabelKind, Ontology};
pub use project::{check, Project};
pub use rules::{compile, RuleSet};
pub use runtime::replay::{replay, ReplayReport};
pub use runtime::trace::{Trace, TraceHeader, TraceRecord};
pub use runtime::{
    Embodied, EngineRef, ExecStatus, ExecutorPort, ExecutorReport, LiveEngine, Reload,
    ReloadOutcome, RuleWatch, RunEnd, Session, SessionConfig, StageGoal,
};

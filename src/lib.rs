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
//! The modules below hold the rest, grouped as the pipeline is:
//!
//! * [`lang`] — syntax, schema, bindings, type checking, compiled expressions
//! * [`contract`] — stage contracts and workflows
//! * [`evidence`] — evidence packets read from and written to JSON
//! * [`rules`] — rule files, the decision-table compiler, the reference interpreter
//! * [`decide`] — one decision with its explanation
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

pub mod contract;
pub mod decide;
pub mod diag;
pub mod evidence;
pub mod instantiate;
mod json;
pub mod lang;
pub mod limits;
pub mod ontology;
pub mod project;
pub mod rules;
pub mod runtime;
mod yamlx;

pub use contract::{Stage, StageStatus, Workflow};
pub use decide::{Decision, Engine, Explained, Update, UpdateKind, UpdateRecord};
pub use diag::{Diagnostic, SourceFile};
pub use lang::schema::Schema;
pub use ontology::Ontology;
pub use project::{check, Project};
pub use rules::compile::compile;
pub use rules::RuleSet;
pub use runtime::live::{EngineRef, LiveEngine};
pub use runtime::port::{Embodied, ExecStatus, ExecutorPort, ExecutorReport, StageGoal};
pub use runtime::replay::{replay, ReplayReport};
pub use runtime::session::{RunEnd, Session, SessionConfig};
pub use runtime::trace::{Trace, TraceHeader, TraceRecord};
pub use runtime::watch::{Reload, ReloadOutcome, RuleWatch};

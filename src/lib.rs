//! ContextFlow: an inspectable task-state alignment engine for long-horizon
//! embodied agents.
//!
//! The pipeline mirrors a policy language: **parse** the authored files
//! (pest DSL for the evidence schema and stage contracts, YAML for rules),
//! **check** them against the schema and label ontology, **compile** the rules
//! into a decision table, and **evaluate** it per evidence packet.
//!
//! * [`lang`] — syntax, schema, type checking, compiled expressions
//! * [`contract`] — stage contracts and workflows
//! * [`rules`] — rule files, the decision-table compiler, the reference interpreter
//! * [`decide`] — one decision with its explanation
//! * [`project`] — locating authored data and running `check`
//!
//! The engine knows nothing of any simulator.

// Diagnostics travel on the cold path only; boxing them would complicate
// every constructor for no measurable gain.
#![allow(clippy::result_large_err)]

pub mod contract;
pub mod decide;
pub mod diag;
pub mod evidence;
pub mod instantiate;
pub mod json;
pub mod lang;
pub mod limits;
pub mod ontology;
pub mod project;
pub mod rules;
pub mod runtime;
pub mod yamlx;

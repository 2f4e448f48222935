//! Contract instantiation: instruction → workflow of stage contracts.
//!
//! * [`offline`] — the embedded default: deterministic, no network
//! * [`reading`] — what an instantiator decides (clauses, actions, targets),
//!   the JSON schema and grammar a model's reply is held to, and its parser
//! * [`repair`] — repairs that re-read the instruction with what an episode learned
//! * [`eval`] — measuring stage splits, landmarks and stop cues against FGR2R
//!
//! The LLM instantiator lives in its own crate, `contextflow-llm` (`llm/`),
//! so the engine carries no network stack.
//!
//! Every instantiator's output is contract DSL text that must parse and
//! type-check like any authored file.

mod directive;
pub mod eval;
pub mod offline;
pub mod reading;
pub mod repair;
pub mod text;

//! Contract instantiation: instruction → workflow of stage contracts.
//!
//! * `offline` — the embedded default, [`OfflineInstantiator`]: deterministic, no network
//! * [`reading`] — what an instantiator decides (clauses, actions, targets),
//!   the JSON schema and grammar a model's reply is held to, and its parser
//! * `repair` — repairs that re-read the instruction with what an episode
//!   learned ([`Reinstantiate`])
//! * [`eval`] — measuring stage splits, landmarks and stop cues against FGR2R
//!
//! The LLM instantiator lives in its own crate, `contextflow-llm` (`llm/`),
//! so the engine carries no network stack.
//!
//! Every instantiator's output is contract DSL text that must parse and
//! type-check like any authored file.

//!
//! `eval` and `reading` are public namespaces (`eval::load`,
//! `reading::parse_reply`); the other modules are the crate's own, and
//! what embedders use of them is re-exported here.

mod directive;
pub mod eval;
pub(crate) mod offline;
pub mod reading;
pub(crate) mod repair;
pub(crate) mod text;

pub use offline::{
    Action, Clause, ClauseLesson, Instantiated, Landmark, Learned, OfflineInstantiator, Reach,
    Relation, MODIFIERS,
};
pub use repair::{learned, suffix_from, Reinstantiate};
pub use text::{lemma, tokenize, words, Token};

//! The LLM path of contract instantiation, kept out of the engine so that
//! `contextflow` builds as a library without any network stack: a client of
//! any OpenAI-compatible chat endpoint whose untrusted replies are parsed,
//! type-checked and repaired, falling back to the offline instantiator
//! ([`client`]), and its measurement on FGR2R ([`eval`]).

pub mod client;
pub mod eval;

pub use client::{extract_dsl, LlmConfig, LlmInstantiator, LlmOutcome, Source};
pub use eval::{evaluate_llm, LlmEvalReport};

//! The LLM path of contract instantiation, kept out of the engine so that
//! `contextflow` builds as a library without any network stack: a client of
//! any OpenAI-compatible chat endpoint whose untrusted replies are parsed,
//! held to a schema or grammar, built into contracts by the offline builder, checked and repaired, falling back to the offline instantiator
//! ([`client`]), its measurement on FGR2R ([`eval`]), and repairs that ask
//! the model to re-read the instruction ([`repair`]).

pub mod client;
pub mod eval;
pub mod repair;

pub use client::{extract_json, LlmConfig, LlmInstantiator, LlmOutcome, Source, Structured};
pub use eval::{evaluate_llm, LlmEvalReport};
pub use repair::LlmRepairer;

//! LLM replies, untrusted: a chat-completions body (or, failing that, the
//! bytes as the message content) through DSL extraction and the contract
//! checker, as the LLM instantiator does before it accepts a workflow. Any
//! panic is a bug.
#![no_main]

mod common;

use common::*;

use contextflow::contract::Workflow;
use contextflow::diag::SourceFile;
use contextflow_llm::extract_dsl;
use libfuzzer_sys::fuzz_target;

const INSTRUCTION: &str = "exit the closet, go straight to the double doors, turn right, and find the nearest sink";

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let content = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v["choices"][0]["message"]["content"].as_str().map(str::to_string))
        .unwrap_or_else(|| text.to_string());
    let dsl = extract_dsl(&content, INSTRUCTION);
    let (schema, onto) = defaults();
    if let Err(ds) = Workflow::from_source(&SourceFile::new("<llm reply>", dsl), schema, onto) {
        let _ = contextflow::diag::render_all(&ds);
    }
});

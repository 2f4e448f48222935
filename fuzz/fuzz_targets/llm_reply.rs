//! LLM replies, untrusted: a chat-completions body (or, failing that, the
//! bytes as the message content) through JSON extraction, the reading's
//! parser and the contract builder, as the LLM instantiator does before it
//! accepts a workflow. Any panic, or a reading that parses and then builds
//! contracts that do not check, is a bug.
#![no_main]

mod common;

use common::*;

use contextflow::diag::SourceFile;
use contextflow::instantiate::{Learned, OfflineInstantiator};
use contextflow::instantiate::reading::parse_reply;
use contextflow_llm::extract_json;
use libfuzzer_sys::fuzz_target;

const INSTRUCTION: &str = "exit the closet, go straight to the double doors, turn right, and find the nearest sink";

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let content = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v["choices"][0]["message"]["content"].as_str().map(str::to_string))
        .unwrap_or_else(|| text.to_string());
    let reply = SourceFile::new("<llm reply>", extract_json(&content).to_string());
    let (schema, onto) = defaults();
    match parse_reply(&reply, INSTRUCTION, schema, onto) {
        Ok(clauses) => {
            let built = OfflineInstantiator::new(schema, onto).build(INSTRUCTION, clauses, &Learned::default());
            assert!(built.is_ok(), "a reading that parses must build contracts that check");
        }
        Err(ds) => {
            let _ = contextflow::diag::render_all(&ds);
        }
    }
});

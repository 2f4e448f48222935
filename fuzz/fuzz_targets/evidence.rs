//! Evidence packets against the shipped schema, differentially: the serde
//! fast path and the positioned reader must agree on every input (the same
//! packet, or the positioned reader's errors). Any panic or disagreement is
//! a bug.
#![no_main]

mod common;

use common::*;

use contextflow::diag::SourceFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let (schema, onto) = defaults();
    let fast = contextflow::evidence::from_str("fuzz.json", text, schema, onto);
    let slow = contextflow::evidence::positioned(&SourceFile::new("fuzz.json", text), schema, onto);
    assert_eq!(fast, slow, "the two evidence readers disagree");
    if let Err(ds) = slow {
        let _ = contextflow::diag::render_all(&ds);
    }
});

//! Decision traces: arbitrary bytes read as a trace stream and replayed
//! against the embedded rules. Any panic is a bug.
#![no_main]

mod common;

use common::*;

use contextflow::runtime::{replay, trace};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(stream) = trace::TraceStream::new("fuzz.jsonl", data) {
        match replay::replay_stream(engine(), stream, "fuzz.jsonl") {
            Ok(r) => {
                let _ = replay::render(&r);
            }
            Err(ds) => {
                let _ = contextflow::diag::render_all(&ds);
            }
        }
    }
});

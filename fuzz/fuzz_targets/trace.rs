//! Decision traces: arbitrary bytes read as a trace stream and replayed
//! against the embedded rules. Any panic is a bug.
#![no_main]

use contextflow::project::Project;
use contextflow::runtime::{replay, trace};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn engine() -> &'static contextflow::decide::Engine {
    static E: OnceLock<contextflow::decide::Engine> = OnceLock::new();
    E.get_or_init(|| Project { root: None }.engine(None).expect("embedded engine"))
}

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

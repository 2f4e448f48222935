//! The service's message handler as a client drives it: the input is a
//! connection's bytes, split into lines by the server's own line reader and
//! answered message by message, on an open connection or on one that must
//! say `hello` with the token first (the first byte chooses). Contract paths
//! resolve in the repository; traces are refused (no trace folder), so the
//! refusals are fuzzed too.
//!
//! Checked on every input: nothing panics; every line written is one JSON
//! object; an open connection answers every message with exactly one
//! reply; a gated one answers one refusal at most before the right
//! `hello`, then closes.
#![no_main]

mod common;

use common::*;

use contextflow::LiveEngine;
use contextflow_serve::auth::Token;
use contextflow_serve::files::Files;
use contextflow_serve::transport::{serve_stream, Gate, Limits, Untimed};
use contextflow_serve::Shared;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

const TOKEN: &str = "0123456789abcdef0123456789abcdef";

fn shared() -> &'static Shared {
    static S: OnceLock<Shared> = OnceLock::new();
    S.get_or_init(|| {
        let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        Shared {
            live: LiveEngine::new(engine().clone()),
            reloads: std::sync::Mutex::new(vec![]),
            files: Files::new(Some(&repo), &[], None).expect("the repository"),
            token: Some(Token::new(TOKEN).expect("token")),
        }
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, bytes)) = data.split_first() else { return };
    let gate = if first & 1 == 1 { Gate::Hello } else { Gate::Open };
    let limits = Limits { max_message: 4096, ..Limits::default() };
    let mut out = Vec::new();
    serve_stream(shared(), "fuzz".into(), Untimed(bytes), &mut out, &limits, gate, false)
        .expect("in-memory streams do not fail");
    let text = std::str::from_utf8(&out).expect("replies are UTF-8");
    let replies: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("every reply line is JSON"))
        .collect();
    assert!(replies.iter().all(serde_json::Value::is_object));
    // The messages the server saw: lines that are not blank once their
    // line end is gone (a last line without newline counts).
    let messages = bytes
        .split(|b| *b == b'\n')
        .enumerate()
        .filter(|(i, l)| {
            let is_last = *i == bytes.split(|b| *b == b'\n').count() - 1;
            !(is_last && l.is_empty()) && !l.iter().all(u8::is_ascii_whitespace)
        })
        .count();
    match gate {
        Gate::Open => assert_eq!(replies.len(), messages, "one reply per message"),
        Gate::Hello => {
            let opened = replies.first().is_some_and(|r| r["op"] == "hello" && r["ok"] == true);
            if !opened {
                assert!(replies.len() <= 1, "answered before hello: {replies:?}");
                assert!(replies.iter().all(|r| r["ok"] == false), "{replies:?}");
            }
        }
    }
});

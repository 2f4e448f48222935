//! Feeds arbitrary bytes to every parser and checker: expressions, the
//! evidence schema, stage contracts, the ontology, rule files (parsed and
//! compiled) and evidence JSON. Any panic is a bug.
//!
//! Run from `fuzz/`: `mkdir -p corpus/parse_all && RUSTC_BOOTSTRAP=1 cargo fuzz run
//! parse_all corpus/parse_all seeds -- -max_total_time=120` (new inputs go to the
//! first directory; `seeds/` holds the shipped files).
//! (cargo-fuzz needs nightly flags; RUSTC_BOOTSTRAP enables them on stable.)
#![no_main]

mod common;

use common::*;

use contextflow::Workflow;
use contextflow::diag::SourceFile;
use contextflow::rules::compile;
use contextflow::rules::RuleSet;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let (schema, onto) = defaults();
    let src = SourceFile::new("fuzz", text);
    let _ = contextflow::lang::parse_expr(&src, text, 0);
    let _ = contextflow::lang::Schema::from_source(&src);
    let _ = Workflow::from_source(&src, schema, onto);
    let _ = contextflow::Ontology::from_source(&src);
    let _ = contextflow::evidence::from_source(&src, schema, onto);
    if let Ok(rs) = RuleSet::from_sources(vec![src.clone()]) {
        for d in compile(&rs, schema, onto).diagnostics {
            let _ = d.to_string();
        }
    }
});

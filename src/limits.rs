//! What every reader accepts, stated once. Input past a limit is refused
//! with a located diagnostic before it is allocated or walked, so one bad
//! recording cannot take down the machine that replays it. The figures are
//! far above anything authored or recorded in normal use (see the
//! adversarial-size suite, `scripts/adversarial.sh`).
//!
//! This module depends on nothing: readers (and `diag`, which words the
//! "too large" diagnostic) depend on it.

/// Authored files: schema, ontology, contracts, rule files, scenes, splits.
pub const MAX_SOURCE_BYTES: u64 = 16 << 20;
/// One evidence packet.
pub const MAX_PACKET_BYTES: u64 = 64 << 20;
/// One line (record) of a decision trace; the trace itself is streamed and
/// has no length limit.
pub const MAX_TRACE_LINE_BYTES: usize = 64 << 20;
/// One instruction given to an instantiator: 100x R2R's longest. Its
/// workflow is about 14x its size in contract DSL, parsed and checked again.
pub const MAX_INSTRUCTION_BYTES: usize = 128 << 10;
/// Nesting of JSON arrays and objects.
pub const MAX_JSON_DEPTH: usize = 64;
/// Rows in one rule set.
pub const MAX_RULE_ROWS: usize = 100_000;
/// Diagnostics of one kind a reader keeps; the rest are counted.
pub const MAX_DIAGNOSTICS_PER_KIND: usize = 1_000;
/// Diagnostics of one kind that search for a "did you mean" hint.
pub const MAX_HINTS_PER_KIND: usize = 100;

/// A byte count for people: `12.3 MiB`.
pub fn bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

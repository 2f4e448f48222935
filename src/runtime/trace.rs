//! The decision trace: the audit log, one JSON record per decision, written
//! line by line and flushed, so a crash loses at most the record being
//! written. The first line is a header carrying the workflow as contract DSL;
//! each record carries the workflow state it was decided in, so a trace can be
//! replayed against edited rules (see [`super::replay`]).

use crate::diag::{Diagnostic, SourceFile};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::io::Write;

pub const TRACE_FORMAT: &str = "contextflow-trace";
pub const TRACE_VERSION: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    pub format: String,
    pub version: u32,
    /// The initial workflow, as contract DSL.
    pub workflow: String,
    pub instruction: Option<String>,
    /// Name of the rule set that decided.
    pub rules: String,
    pub latency: u32,
    /// Free-form run metadata (episode, agent, seed...).
    #[serde(default)]
    pub meta: Value,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageState {
    pub id: String,
    pub status: String,
    pub refined: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowTrialRecord {
    pub row: String,
    pub matched: bool,
    pub failed: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRecord {
    pub v: u32,
    pub step: u32,
    /// The step whose events the packet summarises (`step - latency`).
    pub packet_step: u32,
    /// Workflow state the decision was taken in.
    pub state: Vec<StageState>,
    pub active: Option<String>,
    pub executor: Option<String>,
    pub packet: Value,
    pub memory: Vec<Value>,
    pub context: Value,
    pub factors: Value,
    pub rows_tried: Vec<RowTrialRecord>,
    pub fired: Option<String>,
    pub update: Value,
    pub update_text: String,
    pub explanation: String,
    pub plan_diff: Value,
    pub executor_after: Option<String>,
    /// The whole workflow after a repair rewrote it, as contract DSL.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workflow_after: Option<String>,
    /// What the caller attached for viewers (the harness: the agent's pose).
    #[serde(default, skip_serializing_if = "Value::is_null")]
    pub annotation: Value,
}

/// Writes a trace: the header at creation, then one flushed line per record.
pub struct TraceWriter<W: Write> {
    out: W,
    records: usize,
}

impl<W: Write> TraceWriter<W> {
    pub fn new(mut out: W, header: &TraceHeader) -> std::io::Result<Self> {
        serde_json::to_writer(&mut out, header)?;
        out.write_all(b"\n")?;
        out.flush()?;
        Ok(TraceWriter { out, records: 0 })
    }

    /// Continues a trace whose header has been written already.
    pub fn resume(out: W) -> Self {
        TraceWriter { out, records: 0 }
    }

    pub fn record(&mut self, r: &TraceRecord) -> std::io::Result<()> {
        let mut line = serde_json::to_vec(r)?;
        line.push(b'\n');
        // One write per record: a reader never sees half of an earlier one.
        self.out.write_all(&line)?;
        self.out.flush()?;
        self.records += 1;
        Ok(())
    }

    pub fn records(&self) -> usize {
        self.records
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    pub header: TraceHeader,
    pub records: Vec<TraceRecord>,
    /// Set when the file ends inside a record (a crash mid-write): the
    /// 1-based line and how many bytes of it were present.
    pub truncated: Option<(usize, usize)>,
}

/// Reads a trace, accepting a last line cut off mid-record.
pub fn read(src: &SourceFile) -> Result<Trace, Diagnostic> {
    let text = &src.text;
    let mut lines: Vec<(usize, &str)> = vec![];
    let mut start = 0;
    for (i, b) in text.bytes().enumerate() {
        if b == b'\n' {
            lines.push((start, &text[start..i]));
            start = i + 1;
        }
    }
    let tail = &text[start..];
    let Some(&(_, first)) = lines.first() else {
        return Err(
            Diagnostic::error("trace", "the trace has no complete header line")
                .at(src, 0, 1)
                .expected(format!("a `{TRACE_FORMAT}` header line")),
        );
    };
    let header: TraceHeader =
        serde_json::from_str(first).map_err(|e| json_error(src, 0, &e, "the trace header"))?;
    if header.format != TRACE_FORMAT {
        return Err(Diagnostic::error(
            "trace",
            format!("not a ContextFlow trace (format `{}`)", header.format),
        )
        .at(src, 0, 1)
        .expected(format!("format `{TRACE_FORMAT}`")));
    }
    if header.version != TRACE_VERSION {
        return Err(Diagnostic::error(
            "trace",
            format!("trace version {} is not supported", header.version),
        )
        .at(src, 0, 1)
        .expected(format!("version {TRACE_VERSION}")));
    }
    let mut records = vec![];
    for &(off, line) in &lines[1..] {
        if line.trim().is_empty() {
            continue;
        }
        let r: TraceRecord =
            serde_json::from_str(line).map_err(|e| json_error(src, off, &e, "a trace record"))?;
        records.push(r);
    }
    let truncated = if tail.trim().is_empty() {
        None
    } else {
        match serde_json::from_str::<TraceRecord>(tail) {
            // A complete record whose newline was lost is still whole.
            Ok(r) => {
                records.push(r);
                None
            }
            Err(_) => Some((lines.len() + 1, tail.len())),
        }
    };
    Ok(Trace {
        header,
        records,
        truncated,
    })
}

fn json_error(src: &SourceFile, line_off: usize, e: &serde_json::Error, what: &str) -> Diagnostic {
    let (line, _) = src.line_col(line_off);
    let col = e.column().max(1);
    let offset = src.offset_of(line, col).max(line_off);
    let msg = e.to_string();
    let msg = msg.split(" at line").next().unwrap_or(&msg).to_string();
    Diagnostic::error("trace", format!("cannot read {what}: {msg}"))
        .at(src, offset, 1)
        .expected(format!("{what} as one JSON object per line"))
}

/// Creates a trace file (and its directory) with its header written: the
/// writer a session records into.
pub fn create_file(
    path: &std::path::Path,
    header: &TraceHeader,
) -> std::io::Result<TraceWriter<Box<dyn Write + Send>>> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let f = std::fs::File::create(path)?;
    TraceWriter::new(Box::new(std::io::BufWriter::new(f)), header)
}

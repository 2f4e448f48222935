//! The decision trace: the audit log, one JSON record per decision, written
//! line by line and flushed ([`TraceWriter`](super::TraceWriter)), so a crash loses at
//! most the record being written. The first line is a header carrying the
//! workflow as contract DSL; each record carries the workflow state it was
//! decided in, so a trace can be replayed against edited rules (see
//! [`super::replay`]). On disk a record leaves out what the record before
//! it said; read back, every record is whole.

// A record's annotation is the runtime's shared vocabulary (events.rs).
pub use super::events::Annotation;
use super::events::CueKind;
use super::planner::PlanDiff;
use crate::contract::StageStatus;
use crate::decide::{FactorValue, UpdateRecord};
use crate::diag::{Diagnostic, ReadCode, RunCode, SourceFile};
use crate::rules::CondSpec;
use crate::rules::DecisionTable;
use crate::runtime::belief::BeliefConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// The header's `format`: what marks a file as a decision trace.
pub const TRACE_FORMAT: &str = "contextflow-trace";
/// 2: typed records (stage statuses, updates with `kept`, plan diffs with a
/// `reassigned` object, typed memory cues and annotation; no `update_text`).
/// 3: a record leaves out `state`, `packet`, `memory`, `context`,
/// `factors` and `explanation` when they equal the last record's (readers
/// carry them forward), and `rows_tried` always: the header lists the
/// table's rows (`rows`) and readers word the rows tried from the factors.
/// 4: the header names the rule set's digest (`digest`); a record decided
/// with another table than the record before it (a hot reload) says so in
/// `rules` (name, digest, rows), and from it on readers word the rows tried
/// from those rows.
pub const TRACE_VERSION: u32 = 4;

/// The oldest version this reader reads: a version 2 record is a version 3
/// record with every field present.
pub const OLDEST_TRACE_VERSION: u32 = 2;

/// The first line of a trace: what was run, with which rules and settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    /// [`TRACE_FORMAT`].
    pub format: String,
    /// The trace version it was written in ([`TRACE_VERSION`]).
    pub version: u32,
    /// The initial workflow, as contract DSL.
    pub workflow: String,
    /// The instruction, when there is one.
    pub instruction: Option<String>,
    /// Name of the rule set that decided.
    pub rules: String,
    /// The monitor's latency (steps) the run had.
    pub latency: u32,
    /// Free-form run metadata (episode, agent, seed...).
    #[serde(default)]
    pub meta: Value,
    /// The decision table's rows and their tests, from which the reader
    /// words each record's `rows_tried` (a function of the factor values
    /// alone). Since version 3; version 2 wrote `rows_tried` out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<Vec<RowTests>>,
    /// The digest of the rule set the first decision was taken with
    /// ([`DecisionTable::digest`]). Since version 4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digest: Option<String>,
    /// The stage belief's parameters, when the session ran one
    /// ([`StageBelief`](crate::runtime::StageBelief)): a replay recomputes the belief with
    /// them and checks it against each record's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belief: Option<BeliefConfig>,
}

/// The rule set a record was decided with, written in the first record
/// decided with it when it is not the one before (a hot reload).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RulesChange {
    /// The rule set's name.
    pub name: String,
    /// Its digest ([`DecisionTable::digest`]).
    pub digest: String,
    /// Its rows, from which readers word `rows_tried` from here on.
    pub rows: Vec<RowTests>,
}

/// One row of the decision table, as a trace header carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowTests {
    /// The row's id.
    pub id: String,
    /// (factor, test) in the order written.
    pub tests: Vec<(String, CondSpec)>,
}

impl RowTests {
    /// The rows of a compiled table.
    pub fn of(table: &DecisionTable) -> Vec<RowTests> {
        table
            .rows
            .iter()
            .map(|r| RowTests {
                id: r.id.clone(),
                tests: r
                    .conds
                    .iter()
                    .map(|(f, spec)| (table.factors[*f].name.clone(), *spec))
                    .collect(),
            })
            .collect()
    }
}

/// Each row tried up to the fired one (every row when none fired), worded
/// from the factor values as [`crate::decide::Engine::rows_tried`] words
/// them; `Err` names a factor the record does not give or a fired row the
/// header does not list.
fn rows_tried(
    rows: &[RowTests],
    factors: &BTreeMap<String, FactorValue>,
    fired: Option<&str>,
) -> Result<Vec<RowTrialRecord>, String> {
    let last = match fired {
        Some(id) => rows
            .iter()
            .position(|r| r.id == id)
            .ok_or_else(|| format!("the fired row `{id}` is not among the header's rows"))?,
        None => rows.len().saturating_sub(1),
    };
    rows.iter()
        .take(last + 1)
        .map(|r| {
            let failed = r
                .tests
                .iter()
                .map(|(name, spec)| {
                    let (flag, x) = match factors.get(name) {
                        Some(FactorValue::Bool(b)) => (*b, f64::NAN),
                        Some(FactorValue::Num(x)) => (false, *x),
                        None => return Err(format!("the record gives no factor `{name}`")),
                    };
                    Ok(spec.failure(name, flag, x))
                })
                .filter_map(Result::transpose)
                .collect::<Result<Vec<String>, String>>()?;
            Ok(RowTrialRecord {
                row: r.id.clone(),
                matched: failed.is_empty(),
                failed,
            })
        })
        .collect()
}

/// A stage's state in a record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageState {
    /// Its id.
    pub id: String,
    /// Its status.
    pub status: StageStatus,
    /// Whether a refine update has sharpened it.
    pub refined: bool,
}

/// A row as a record's decision tried it ([`crate::decide::RowTrial`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowTrialRecord {
    /// The row's id.
    pub row: String,
    /// Whether every condition held.
    pub matched: bool,
    /// The conditions that failed, worded.
    pub failed: Vec<String>,
}

/// A memory cue attached to the packet, with its label by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueRecord {
    /// What it recalls.
    pub kind: CueKind,
    /// When it was recorded.
    pub step: u32,
    /// The stage it is about.
    pub stage: Option<usize>,
    /// The label it is about, by name.
    pub label: Option<String>,
    /// In words.
    pub text: String,
}

impl Annotation {
    /// Nothing attached (the record leaves the field out).
    pub fn is_empty(&self) -> bool {
        self.pose.is_none()
            && self.viewpoint.is_none()
            && self.true_place.is_none()
            && self.goal_met.is_none()
    }
}

/// One decision, as a line of the trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRecord {
    /// The version it was written in.
    pub v: u32,
    /// The session's step.
    pub step: u32,
    /// The step whose events the packet summarises (`step - latency`).
    pub packet_step: u32,
    /// Workflow state the decision was taken in.
    pub state: Vec<StageState>,
    /// The active stage's id.
    pub active: Option<String>,
    /// The executor carrying it.
    pub executor: Option<String>,
    /// The evidence packet in its JSON form (`evidence::to_json`): its fields
    /// are the schema's, so it is read back through the schema
    /// (`evidence::from_str`), not through a Rust type.
    pub packet: Value,
    /// The memory cues attached to the packet.
    pub memory: Vec<CueRecord>,
    /// Engine context variables by path (`active.handoff`).
    pub context: BTreeMap<String, FactorValue>,
    /// Rule factors by name.
    pub factors: BTreeMap<String, FactorValue>,
    /// The rows tried, up to the one that fired.
    pub rows_tried: Vec<RowTrialRecord>,
    /// The row that fired.
    pub fired: Option<String>,
    /// The update.
    pub update: UpdateRecord,
    /// The fired row's explanation.
    pub explanation: String,
    /// What the update changed in the plan.
    pub plan_diff: PlanDiff,
    /// The executor carrying the active stage after the update.
    pub executor_after: Option<String>,
    /// The whole workflow after a repair rewrote it, as contract DSL.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workflow_after: Option<String>,
    #[serde(default, skip_serializing_if = "Annotation::is_empty")]
    /// What the host attached for viewers.
    pub annotation: Annotation,
    /// The digest of the rule set that decided (none in traces before
    /// version 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digest: Option<String>,
    /// P(stage j is in progress) per stage, by the stage belief, after this
    /// record's packet (none without a belief).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belief: Option<Vec<f64>>,
}

impl TraceRecord {
    /// The record's packet read back through `schema`, as the engine reads
    /// one; errors are located at `name (step N)`.
    pub fn evidence(
        &self,
        name: &str,
        schema: &crate::lang::Schema,
        onto: &crate::ontology::Ontology,
    ) -> Result<crate::lang::Evidence, Vec<Diagnostic>> {
        let text = serde_json::to_string(&self.packet).unwrap_or_default();
        crate::evidence::from_str(&format!("{name} (step {})", self.step), &text, schema, onto)
    }
}

/// A record as it is on disk: since version 3 the fields that repeat the
/// record before are left out.
#[derive(Deserialize)]
struct StoredRecord {
    v: u32,
    step: u32,
    packet_step: u32,
    state: Option<Vec<StageState>>,
    active: Option<String>,
    executor: Option<String>,
    packet: Option<Value>,
    memory: Option<Vec<CueRecord>>,
    context: Option<BTreeMap<String, FactorValue>>,
    factors: Option<BTreeMap<String, FactorValue>>,
    rows_tried: Option<Vec<RowTrialRecord>>,
    fired: Option<String>,
    update: UpdateRecord,
    explanation: Option<String>,
    plan_diff: PlanDiff,
    executor_after: Option<String>,
    #[serde(default)]
    workflow_after: Option<String>,
    #[serde(default)]
    annotation: Annotation,
    #[serde(default)]
    rules: Option<RulesChange>,
    #[serde(default)]
    belief: Option<Vec<f64>>,
}

impl StoredRecord {
    /// The whole record: each field left out is the last record's (but
    /// `rows_tried`, which the reader words from the header's rows). `Err`
    /// names a field neither this record nor one before it gives.
    fn whole(self, last: Option<&TraceRecord>) -> Result<TraceRecord, &'static str> {
        fn carry<T: Clone>(
            v: Option<T>,
            last: Option<&T>,
            name: &'static str,
        ) -> Result<T, &'static str> {
            v.or_else(|| last.cloned()).ok_or(name)
        }
        Ok(TraceRecord {
            v: self.v,
            step: self.step,
            packet_step: self.packet_step,
            state: carry(self.state, last.map(|l| &l.state), "state")?,
            active: self.active,
            executor: self.executor,
            packet: carry(self.packet, last.map(|l| &l.packet), "packet")?,
            memory: carry(self.memory, last.map(|l| &l.memory), "memory")?,
            context: carry(self.context, last.map(|l| &l.context), "context")?,
            factors: carry(self.factors, last.map(|l| &l.factors), "factors")?,
            // Filled in from the header's rows when left out.
            rows_tried: self.rows_tried.unwrap_or_default(),
            fired: self.fired,
            update: self.update,
            explanation: carry(
                self.explanation,
                last.map(|l| &l.explanation),
                "explanation",
            )?,
            plan_diff: self.plan_diff,
            executor_after: self.executor_after,
            workflow_after: self.workflow_after,
            annotation: self.annotation,
            // Filled in by the reader from the rule set in force.
            digest: None,
            belief: match self.belief {
                Some(b) => Some(b),
                None => last.and_then(|l| l.belief.clone()),
            },
        })
    }
}

/// A whole trace: its header and records.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// The header.
    pub header: TraceHeader,
    /// The records, each with the fields later versions leave out filled in.
    pub records: Vec<TraceRecord>,
    /// Set when the file ends inside a record (a crash mid-write): the
    /// 1-based line and how many bytes of it were present.
    pub truncated: Option<(usize, usize)>,
}

/// Reads a whole trace held in memory, accepting a last line cut off
/// mid-record. Viewers that need every record use this; replay streams.
pub fn read(src: &SourceFile) -> Result<Trace, Diagnostic> {
    let mut stream = TraceStream::new(&src.name, src.text.as_bytes())?;
    let records = stream.by_ref().collect::<Result<Vec<_>, _>>()?;
    Ok(Trace {
        header: stream.header.clone(),
        records,
        truncated: stream.truncated,
    })
}

/// Opens a trace file as a stream of records.
pub fn open(
    path: &std::path::Path,
) -> Result<TraceStream<std::io::BufReader<std::fs::File>>, Diagnostic> {
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| {
        Diagnostic::error(ReadCode::Io, format!("cannot read `{name}`: {e}")).in_file(&name)
    })?;
    TraceStream::new(&name, std::io::BufReader::new(f))
}

/// A trace read record by record from any reader: memory stays that of one
/// record, whatever the trace's length. A last line cut off mid-record (a
/// crash while writing) ends the stream and is reported in `truncated`.
pub struct TraceStream<R> {
    name: String,
    input: R,
    /// The header, read when the stream opened.
    pub header: TraceHeader,
    /// 1-based number of the last line read.
    line: usize,
    buf: Vec<u8>,
    /// (1-based line, bytes present) of a record cut off at the end.
    pub truncated: Option<(usize, usize)>,
    done: bool,
    /// The last record read, whose fields the next one may leave out.
    last: Option<TraceRecord>,
    /// The rows and digest of the rule set in force: the header's, then
    /// those of the last record that named a new one.
    rows: Option<Vec<RowTests>>,
    digest: Option<String>,
}

/// One line of the input: its bytes (newline removed) and whether it ended
/// with a newline.
enum Line {
    End,
    Complete,
    Cut,
}

impl<R: std::io::BufRead> TraceStream<R> {
    /// Reads and checks the header line.
    pub fn new(name: &str, input: R) -> Result<Self, Diagnostic> {
        let mut s = TraceStream {
            name: name.to_string(),
            input,
            header: TraceHeader {
                format: String::new(),
                version: 0,
                workflow: String::new(),
                instruction: None,
                rules: String::new(),
                latency: 0,
                meta: Value::Null,
                rows: None,
                digest: None,
                belief: None,
            },
            line: 0,
            buf: vec![],
            truncated: None,
            done: false,
            last: None,
            rows: None,
            digest: None,
        };
        match s.next_line()? {
            Line::Complete => {}
            Line::End | Line::Cut => {
                return Err(Diagnostic::error(
                    RunCode::Trace,
                    "the trace has no complete header line",
                )
                .in_file(name)
                .expected(format!("a `{TRACE_FORMAT}` header line")))
            }
        }
        s.header = serde_json::from_slice(&s.buf).map_err(|e| s.located(&e, "the trace header"))?;
        if s.header.format != TRACE_FORMAT {
            return Err(Diagnostic::error(
                RunCode::Trace,
                format!("not a ContextFlow trace (format `{}`)", s.header.format),
            )
            .in_file(name)
            .expected(format!("format `{TRACE_FORMAT}`")));
        }
        if !(OLDEST_TRACE_VERSION..=TRACE_VERSION).contains(&s.header.version) {
            let what = if s.header.version < TRACE_VERSION {
                "an older contextflow wrote it; record the run again with this one (`contextflow run ... --trace FILE`, or `bench`)"
            } else {
                "a newer contextflow wrote it; read it with that version"
            };
            return Err(Diagnostic::error(
                RunCode::Trace,
                format!(
                    "trace version {} cannot be read by this contextflow (it reads versions {OLDEST_TRACE_VERSION} to {TRACE_VERSION})",
                    s.header.version
                ),
            )
            .in_file(name)
            .expected(format!("a version {OLDEST_TRACE_VERSION} to {TRACE_VERSION} trace"))
            .help(what));
        }
        s.rows = s.header.rows.clone();
        s.digest = s.header.digest.clone();
        Ok(s)
    }

    /// The next line into `buf`, at most [`MAX_TRACE_LINE_BYTES`] long.
    fn next_line(&mut self) -> Result<Line, Diagnostic> {
        use std::io::{BufRead, Read};
        self.buf.clear();
        let limit = crate::limits::MAX_TRACE_LINE_BYTES;
        let n = (&mut self.input)
            .take(limit as u64 + 1)
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| {
                Diagnostic::error(ReadCode::Io, format!("cannot read `{}`: {e}", self.name))
                    .in_file(&self.name)
            })?;
        if n == 0 {
            return Ok(Line::End);
        }
        self.line += 1;
        if self.buf.last() == Some(&b'\n') {
            self.buf.pop();
            return Ok(Line::Complete);
        }
        if self.buf.len() > limit {
            return Err(Diagnostic::error(
                ReadCode::TooLarge,
                format!(
                    "line {} of the trace is longer than {}",
                    self.line,
                    crate::limits::bytes(limit as u64)
                ),
            )
            .in_file(&self.name)
            .expected("one decision record per line"));
        }
        // Reading `(&mut input).take(..)` can end early on a short read;
        // only end of input makes a line without a newline.
        if self.input.fill_buf().map(|b| b.is_empty()).unwrap_or(true) {
            Ok(Line::Cut)
        } else {
            Ok(Line::Complete)
        }
    }

    /// The current line as a whole record.
    fn parse_record(&mut self) -> Result<TraceRecord, Diagnostic> {
        let mut stored: StoredRecord =
            serde_json::from_slice(&self.buf).map_err(|e| self.located_serde(&e))?;
        // Version 2 wrote every field in every record.
        let last = (self.header.version >= 3)
            .then_some(self.last.as_ref())
            .flatten();
        let derive_rows = stored.rows_tried.is_none();
        let change = stored.rules.take();
        let mut record = stored.whole(last).map_err(|field| {
            self.at_line(
                format!("the record leaves out `{field}`, and no record before it gives one"),
                &format!("`{field}` in this record or an earlier one"),
            )
        })?;
        if let Some(change) = change {
            self.rows = Some(change.rows);
            self.digest = Some(change.digest);
        }
        record.digest.clone_from(&self.digest);
        if derive_rows {
            let worded = match &self.rows {
                Some(rows) => rows_tried(rows, &record.factors, record.fired.as_deref()),
                None => Err("the record leaves out `rows_tried`, and the header lists no rows to word them from".into()),
            };
            record.rows_tried = worded
                .map_err(|msg| self.at_line(msg, "a record the header's rows can explain"))?;
        }
        self.last = Some(record.clone());
        Ok(record)
    }

    /// An error about the current line as a whole.
    fn at_line(&self, msg: String, expected: &str) -> Diagnostic {
        let text = String::from_utf8_lossy(&self.buf);
        let src = SourceFile::new(self.name.clone(), text.into_owned());
        let mut d = Diagnostic::error(RunCode::Trace, msg)
            .at(&src, 0, 1)
            .expected(expected);
        if let Some(loc) = &mut d.location {
            loc.line = self.line;
        }
        d
    }

    fn located_serde(&self, e: &serde_json::Error) -> Diagnostic {
        self.located(e, "a trace record")
    }

    /// A serde error in the current line, located in the file.
    fn located(&self, e: &serde_json::Error, what: &str) -> Diagnostic {
        let text = String::from_utf8_lossy(&self.buf);
        let src = SourceFile::new(self.name.clone(), text.into_owned());
        let offset = src.offset_of(1, e.column().max(1));
        let msg = e.to_string();
        let msg = msg.split(" at line").next().unwrap_or(&msg).to_string();
        let mut d = Diagnostic::error(RunCode::Trace, format!("cannot read {what}: {msg}"))
            .at(&src, offset, 1)
            .expected(format!("{what} as one JSON object per line"));
        if let Some(loc) = &mut d.location {
            loc.line = self.line;
        }
        d
    }
}

impl<R: std::io::BufRead> Iterator for TraceStream<R> {
    type Item = Result<TraceRecord, Diagnostic>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let line = match self.next_line() {
                Ok(l) => l,
                Err(d) => {
                    self.done = true;
                    return Some(Err(d));
                }
            };
            match line {
                Line::End => self.done = true,
                _ if self.buf.iter().all(u8::is_ascii_whitespace) => {}
                Line::Complete => {
                    let r = self.parse_record();
                    self.done = r.is_err();
                    return Some(r);
                }
                Line::Cut => {
                    self.done = true;
                    // A complete record whose newline was lost is still whole.
                    if serde_json::from_slice::<StoredRecord>(&self.buf).is_ok() {
                        return Some(self.parse_record());
                    }
                    self.truncated = Some((self.line, self.buf.len()));
                }
            }
        }
        None
    }
}

/// Creates a trace file (and its directory) for a session to write its
/// header and records into ([`super::session::Session::record_to`]).
pub fn create_file(path: &std::path::Path) -> std::io::Result<Box<dyn std::io::Write + Send>> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let f = std::fs::File::create(path)?;
    Ok(Box::new(std::io::BufWriter::new(f)))
}

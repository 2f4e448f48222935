//! The `serve` protocol: one JSON object per line each way. A connection
//! opens sessions, sends each one packets (or observations and executor
//! reports), and gets back per message one reply: the decision, the plan
//! diff and the calls the engine makes on the executor port, which the
//! client carries out. `docs/serve.md` is the reference; the JSON schema of
//! every message is `docs/serve.schema.json`.
//!
//! Every message is checked before it touches a session; a bad one gets an
//! error reply located at its line (the message's number on the connection)
//! and column, and the connection goes on.

use crate::auth::Token;
use crate::files::{Files, PathRefusal};
use crate::remote_port::{port_calls, RemotePort};
use contextflow::diag::{
    did_you_mean, render_all, Code, Diagnostic, EvidenceCode, ReadCode, RunCode, SourceFile,
};
use contextflow::instantiate::OfflineInstantiator;
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::{Detection, Observation, Packet};
use contextflow::runtime::{ExecStatus, ExecutorReport};
use contextflow::runtime::{Session, SessionConfig, StepOutcome};
use contextflow::Engine;
use contextflow::LiveEngine;
use contextflow::Workflow;
use serde::Deserialize;
use serde_json::value::RawValue;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

/// Every field a request may carry; which ones an operation takes is
/// [`Op::fields`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request<'a> {
    #[serde(default)]
    id: Option<Value>,
    op: String,
    session: Option<String>,
    step: Option<u32>,
    #[serde(borrow)]
    packet: Option<&'a RawValue>,
    observation: Option<ObservationMsg>,
    report: Option<ReportMsg>,
    workflow: Option<String>,
    contracts: Option<String>,
    instruction: Option<String>,
    mode: Option<String>,
    latency: Option<u32>,
    trace: Option<String>,
    explain: Option<bool>,
    token: Option<String>,
}

impl Request<'_> {
    /// The names of the optional fields present.
    fn present(&self) -> Vec<&'static str> {
        [
            ("session", self.session.is_some()),
            ("step", self.step.is_some()),
            ("packet", self.packet.is_some()),
            ("observation", self.observation.is_some()),
            ("report", self.report.is_some()),
            ("workflow", self.workflow.is_some()),
            ("contracts", self.contracts.is_some()),
            ("instruction", self.instruction.is_some()),
            ("mode", self.mode.is_some()),
            ("latency", self.latency.is_some()),
            ("trace", self.trace.is_some()),
            ("explain", self.explain.is_some()),
            ("token", self.token.is_some()),
        ]
        .into_iter()
        .filter_map(|(n, p)| p.then_some(n))
        .collect()
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObservationMsg {
    #[serde(default)]
    detections: Vec<DetectionMsg>,
    region: Option<String>,
    position: Option<[f64; 2]>,
    #[serde(default)]
    summary: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DetectionMsg {
    label: String,
    distance: f64,
    #[serde(default)]
    bearing: f64,
    confidence: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportMsg {
    status: String,
    #[serde(default)]
    progress: f64,
    #[serde(default = "one")]
    confidence: f64,
    #[serde(default)]
    recovering: bool,
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Op {
    Open,
    Decide,
    Step,
    Close,
    Status,
    Hello,
}

const OPS: [(&str, Op); 6] = [
    ("hello", Op::Hello),
    ("open", Op::Open),
    ("decide", Op::Decide),
    ("step", Op::Step),
    ("close", Op::Close),
    ("status", Op::Status),
];

impl Op {
    fn name(self) -> &'static str {
        OPS.iter().find(|(_, o)| *o == self).map_or("?", |(n, _)| n)
    }

    /// (required, optional) fields besides `id` and `op`.
    fn fields(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            Op::Open => (
                &[],
                &[
                    "session",
                    "workflow",
                    "contracts",
                    "instruction",
                    "mode",
                    "latency",
                    "trace",
                    "explain",
                ],
            ),
            Op::Decide => (&["session", "step", "packet"], &[]),
            Op::Step => (&["session", "step", "observation"], &["report"]),
            Op::Close => (&["session"], &[]),
            Op::Status => (&[], &[]),
            Op::Hello => (&[], &["token"]),
        }
    }
}

/// How a session is fed.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// The client sends evidence packets; no monitor runs.
    Packets,
    /// The client sends observations and executor reports; the engine's
    /// monitor turns them into packets.
    Observations,
}

struct Open {
    session: Session<'static, RemotePort>,
    mode: Mode,
    decisions: u64,
}

/// What a connection needs of the server: the engine in force, the
/// reloads so far, the files clients may name and the token TCP clients
/// must present.
pub struct Shared {
    pub live: LiveEngine,
    pub reloads: std::sync::Mutex<Vec<Value>>,
    pub files: Files,
    pub token: Option<Token>,
}

/// One client's connection: its sessions and where it is in the stream.
pub struct Connection<'s> {
    shared: &'s Shared,
    /// How diagnostics name this connection (`stdin`, `tcp 127.0.0.1:5123`).
    name: String,
    /// 1-based number of the message being handled.
    line: usize,
    sessions: BTreeMap<String, Open>,
    opened: u64,
    reloads_seen: usize,
    /// No message but a `hello` with the token is answered yet.
    awaiting_hello: bool,
    /// The connection is to be closed once the reply is written.
    closing: bool,
}

/// Sessions a connection may hold open at once.
pub const MAX_SESSIONS: usize = 10_000;

impl<'s> Connection<'s> {
    /// A connection named `name` in diagnostics; with `needs_hello`, its
    /// first message must be a `hello` with the server's token.
    pub fn new(shared: &'s Shared, name: String, needs_hello: bool) -> Self {
        Connection {
            shared,
            name,
            line: 0,
            sessions: BTreeMap::new(),
            opened: 0,
            reloads_seen: 0,
            awaiting_hello: needs_hello && shared.token.is_some(),
            closing: false,
        }
    }

    /// Whether the connection still has to present the token.
    pub fn awaiting_hello(&self) -> bool {
        self.awaiting_hello
    }

    /// Whether the server closes the connection after the last reply.
    pub fn closing(&self) -> bool {
        self.closing
    }

    /// Reload events this connection has not been told of yet, one line each.
    pub fn events(&mut self, out: &mut Vec<String>) {
        let reloads = self
            .shared
            .reloads
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        for e in &reloads[self.reloads_seen.min(reloads.len())..] {
            out.push(e.to_string());
        }
        self.reloads_seen = reloads.len();
    }

    /// A message that is too long or not text: counted, answered with an
    /// error, and skipped.
    pub fn refuse(&mut self, code: impl Into<Code>, message: String, expected: &str) -> String {
        self.line += 1;
        // Before `hello`, a refusal is the last thing a client is told.
        self.closing |= self.awaiting_hello;
        let d = Diagnostic::error(code, message).expected(expected.to_string());
        let d = self.locate(d, 1);
        error_reply(None, None, &[d])
    }

    /// Handles one message (a line without its newline): the reply line.
    pub fn handle(&mut self, text: &str) -> String {
        self.line += 1;
        if self.awaiting_hello {
            return self.hello_first(text);
        }
        let req: Request = match serde_json::from_str(text) {
            Ok(r) => r,
            Err(e) => {
                let value = serde_json::from_str::<Value>(text).ok();
                let id = value.as_ref().and_then(|v| v.get("id").cloned());
                let expected =
                    "one JSON object per line with `op` and the fields docs/serve.md lists";
                let d = match &value {
                    Some(v) if !v.is_object() => {
                        let kind = match v {
                            Value::Array(_) => "an array",
                            Value::String(_) => "a string",
                            Value::Number(_) => "a number",
                            Value::Bool(_) => "a boolean",
                            _ => "null",
                        };
                        let d = Diagnostic::error(
                            RunCode::Message,
                            format!("a message is a JSON object, not {kind}"),
                        )
                        .expected(expected);
                        let start = text.len() - text.trim_start().len();
                        return error_reply(None, None, &[self.locate_in(d, text, start, 1)]);
                    }
                    _ => {
                        let msg = e.to_string();
                        let msg = msg.split(" at line").next().unwrap_or(&msg).to_string();
                        Diagnostic::error(
                            RunCode::Message,
                            format!("cannot read the message: {msg}"),
                        )
                        .expected(expected)
                    }
                };
                let src = SourceFile::new(self.name.clone(), text);
                let offset = src.offset_of(1, e.column().max(1));
                return error_reply(id.as_ref(), None, &[self.locate_in(d, text, offset, 1)]);
            }
        };
        let id = req.id.clone();
        match self.dispatch(text, req) {
            Ok(reply) => reply,
            Err((op, diags)) => error_reply(id.as_ref(), op, &diags),
        }
    }

    /// The first message of a connection that must authenticate: only a
    /// `hello` with the right token opens it; anything else is answered
    /// with an `unauthenticated` error (which says nothing of the server)
    /// and the connection is closed.
    fn hello_first(&mut self, text: &str) -> String {
        let req = serde_json::from_str::<Request>(text).ok();
        let id = req.as_ref().and_then(|r| r.id.clone());
        let token = self
            .shared
            .token
            .as_ref()
            .expect("awaiting hello means a token");
        let refusal = match req.as_ref().map(|r| (r.op.as_str(), r.token.as_deref())) {
            Some(("hello", Some(t))) if token.matches(t) => {
                self.awaiting_hello = false;
                return json!({"id": id, "ok": true, "op": "hello", "server": "contextflow", "version": env!("CARGO_PKG_VERSION")}).to_string();
            }
            Some(("hello", Some(_))) => "the token is wrong",
            Some(("hello", None)) => "`hello` needs the server's `token`",
            _ => "the first message on this connection must be `hello` with the server's token",
        };
        self.closing = true;
        let d = Diagnostic::error(RunCode::Unauthenticated, refusal)
            .expected("{\"op\":\"hello\",\"token\":\"…\"}, the token in the server's --token-file");
        let d = self.locate(d, 1);
        let op = req.as_ref().filter(|r| r.op == "hello").map(|_| "hello");
        error_reply(id.as_ref(), op, &[d])
    }

    /// A diagnostic at `column` of the current message (whose text is not
    /// at hand: it is not quoted).
    fn locate(&self, d: Diagnostic, column: usize) -> Diagnostic {
        let mut d = d;
        d.location = Some(contextflow::diag::Location {
            file: self.name.clone(),
            line: self.line,
            column: column.max(1),
            len: 1,
        });
        d
    }

    /// A diagnostic at byte `offset` of the message `text`, quoting it.
    fn locate_in(&self, d: Diagnostic, text: &str, offset: usize, len: usize) -> Diagnostic {
        let src = SourceFile::new(self.name.clone(), text);
        let mut d = d.at(&src, offset.min(text.len()), len.max(1));
        if let Some(l) = &mut d.location {
            l.line = self.line;
        }
        d
    }

    /// A diagnostic at the first occurrence of `needle` in the message.
    fn locate_text(&self, d: Diagnostic, text: &str, needle: &str) -> Diagnostic {
        match text.find(needle) {
            Some(b) => self.locate_in(d, text, b, needle.chars().count()),
            None => self.locate_in(d, text, 0, 1),
        }
    }

    fn dispatch(
        &mut self,
        text: &str,
        req: Request<'_>,
    ) -> Result<String, (Option<&'static str>, Vec<Diagnostic>)> {
        let Some(op) = OPS.iter().find(|(n, _)| *n == req.op).map(|(_, o)| *o) else {
            let d = Diagnostic::error(RunCode::Message, format!("unknown op `{}`", req.op))
                .expected("hello, open, decide, step, close or status")
                .maybe_help(did_you_mean(&req.op, OPS.iter().map(|(n, _)| *n)));
            return Err((None, vec![self.locate_text(d, text, "\"op\"")]));
        };
        let fail = |this: &Self, d: Diagnostic, needle: &str| {
            (Some(op.name()), vec![this.locate_text(d, text, needle)])
        };
        let (required, optional) = op.fields();
        let present = req.present();
        for f in &present {
            if !required.contains(f) && !optional.contains(f) {
                let d = Diagnostic::error(
                    RunCode::Message,
                    format!("`{f}` is not a field of `{}`", op.name()),
                )
                .expected(fields_text(required, optional));
                return Err(fail(self, d, &format!("\"{f}\"")));
            }
        }
        for f in required {
            if !present.contains(f) {
                let d = Diagnostic::error(
                    RunCode::Message,
                    format!("`{}` needs the field `{f}`", op.name()),
                )
                .expected(fields_text(required, optional));
                return Err(fail(self, d, "{"));
            }
        }
        let id = req.id.clone();
        let mut reply = match op {
            Op::Open => self.open(text, req),
            Op::Decide => self.decide(text, req),
            Op::Step => self.step(text, req),
            Op::Close => self.close(text, req),
            Op::Status => Ok(self.status()),
            Op::Hello => Ok(hello_reply()),
        }
        .map_err(|diags| (Some(op.name()), diags))?;
        let mut head = Map::new();
        head.insert("id".into(), id.unwrap_or(Value::Null));
        head.insert("ok".into(), Value::Bool(true));
        head.insert("op".into(), Value::String(op.name().into()));
        head.append(&mut reply);
        Ok(Value::Object(head).to_string())
    }

    // Kept whole: one request, its fields checked in the order the protocol
    // documents its errors (docs/serve.md), then the session opened.
    fn open(
        &mut self,
        text: &str,
        req: Request<'_>,
    ) -> Result<Map<String, Value>, Vec<Diagnostic>> {
        let engine = self.shared.live.current();
        let sources = [
            req.workflow.is_some(),
            req.contracts.is_some(),
            req.instruction.is_some(),
        ];
        if sources.iter().filter(|s| **s).count() != 1 {
            let d = Diagnostic::error(
                RunCode::Message,
                "`open` needs exactly one of `workflow`, `contracts` and `instruction`",
            )
            .expected("a contract file (`workflow`), contract text (`contracts`) or a route instruction (`instruction`)");
            return Err(vec![self.locate_text(d, text, "{")]);
        }
        let mode = match req.mode.as_deref() {
            None | Some("packets") => Mode::Packets,
            Some("observations") => Mode::Observations,
            Some(other) => {
                let d = Diagnostic::error(RunCode::Message, format!("unknown mode `{other}`"))
                    .expected("packets or observations")
                    .maybe_help(did_you_mean(other, ["packets", "observations"]));
                return Err(vec![self.locate_text(d, text, "\"mode\"")]);
            }
        };
        if req.latency.is_some() && mode == Mode::Packets {
            let d = Diagnostic::error(
                RunCode::Message,
                "`latency` is the monitor's, and a `packets` session runs none",
            )
            .expected("`latency` with `\"mode\": \"observations\"`");
            return Err(vec![self.locate_text(d, text, "\"latency\"")]);
        }
        let id = match req.session {
            Some(s) => s,
            None => format!("s{}", self.opened + 1),
        };
        if self.sessions.contains_key(&id) {
            let d = Diagnostic::error(RunCode::Session, format!("session `{id}` is already open"))
                .expected("a session id not open on this connection");
            return Err(vec![self.locate_text(d, text, "\"session\"")]);
        }
        if self.sessions.len() >= MAX_SESSIONS {
            let d = Diagnostic::error(
                RunCode::TooMany,
                format!("this connection holds {MAX_SESSIONS} sessions open already"),
            )
            .expected("`close` some before opening more");
            return Err(vec![self.locate(d, 1)]);
        }
        let workflow = if let Some(name) = &req.workflow {
            let refused = |r: PathRefusal| {
                let d = Diagnostic::error(RunCode::Refused, format!("`workflow`: {}", r.message))
                    .expected(r.expected);
                vec![self.locate_text(d, text, "\"workflow\"")]
            };
            let path = self.shared.files.contract(name).map_err(refused)?;
            // Read from where it was found, named as the client named it:
            // diagnostics never show the server's own paths.
            let mut src = SourceFile::read(&path).map_err(|mut d| {
                if let Some(l) = &mut d.location {
                    l.file = name.clone();
                }
                d.message = d.message.replace(&path.display().to_string(), name);
                vec![d]
            })?;
            src.name = name.clone();
            Workflow::from_source(&src, &engine.schema, &engine.ontology)?
        } else if let Some(dsl) = &req.contracts {
            let src = SourceFile::new(
                format!("{} message {} (contracts)", self.name, self.line),
                dsl.as_str(),
            );
            Workflow::from_source(&src, &engine.schema, &engine.ontology)?
        } else {
            let instruction = req.instruction.as_deref().unwrap_or_default();
            OfflineInstantiator::new(&engine.schema, &engine.ontology)
                .instantiate(instruction)?
                .workflow
        };
        let port = RemotePort::default();
        let mut session = match mode {
            Mode::Packets => Session::without_monitor(engine.clone(), workflow, port),
            Mode::Observations => {
                let cfg = SessionConfig {
                    monitor: MonitorConfig {
                        latency: req.latency.unwrap_or(MonitorConfig::default().latency),
                        ..MonitorConfig::default()
                    },
                    threaded: false,
                };
                Session::new(engine.clone(), workflow, port, cfg).map_err(|e| {
                    vec![Diagnostic::error(
                        ReadCode::Io,
                        format!("cannot start the monitor: {e}"),
                    )]
                })?
            }
        };
        session.follow(self.shared.live.clone());
        session.name_outcomes(req.explain.unwrap_or(false));
        if let Some(path) = &req.trace {
            let meta = json!({"serve": self.name, "session": id});
            let file = self.shared.files.create_trace(path).map_err(|r| {
                let d = Diagnostic::error(RunCode::Refused, format!("`trace`: {}", r.message))
                    .expected(r.expected);
                vec![self.locate_text(d, text, "\"trace\"")]
            })?;
            let out: Box<dyn std::io::Write + Send> = Box::new(std::io::BufWriter::new(file));
            session.record_to(out, meta).map_err(|e| {
                vec![self.locate_text(
                    Diagnostic::error(
                        ReadCode::Io,
                        format!("cannot write the trace `{path}`: {e}"),
                    ),
                    text,
                    "\"trace\"",
                )]
            })?;
        }
        self.opened += 1;
        let wf = &session.planner.workflow;
        let stages: Vec<Value> = wf
            .stages
            .iter()
            .map(|s| {
                json!({
                    "id": s.id,
                    "goal": s.goal,
                    "action": s.action,
                    "target": s.target.map(|t| engine.ontology.name(t)),
                    "carriers": s.carriers.iter().map(|c| engine.executor_name(*c)).collect::<Vec<_>>(),
                })
            })
            .collect();
        let mut reply = Map::new();
        reply.insert("session".into(), json!(id));
        reply.insert("workflow".into(), json!(wf.name));
        reply.insert("stages".into(), Value::Array(stages));
        reply.insert("active".into(), json!(active_id(&session)));
        reply.insert("port".into(), port_calls(&mut session));
        reply.insert("rules".into(), json!(session.engine().table.digest));
        self.sessions.insert(
            id,
            Open {
                session,
                mode,
                decisions: 0,
            },
        );
        Ok(reply)
    }

    /// The open session a message names, in the mode it needs.
    fn session(
        &mut self,
        text: &str,
        id: &str,
        op: Op,
        mode: Mode,
    ) -> Result<&mut Open, Vec<Diagnostic>> {
        let located = |d: Diagnostic| self.locate_text(d, text, "\"session\"");
        let Some(open) = self.sessions.get(id) else {
            let d = Diagnostic::error(RunCode::Session, format!("no session `{id}` is open"))
                .expected("the id an `open` reply gave")
                .maybe_help(did_you_mean(id, self.sessions.keys().map(String::as_str)));
            return Err(vec![located(d)]);
        };
        if open.mode != mode {
            // `open.mode` is the other of the two modes.
            let (was, takes) = match mode {
                Mode::Packets => ("observations", "step"),
                Mode::Observations => ("packets", "decide"),
            };
            let d = Diagnostic::error(
                RunCode::Session,
                format!(
                    "session `{id}` was opened with `\"mode\": \"{was}\"`: it takes `{takes}`, not `{}`",
                    op.name()
                ),
            )
            .expected(format!("`{takes}` for session `{id}`"));
            return Err(vec![located(d)]);
        }
        Ok(self.sessions.get_mut(id).expect("looked up above"))
    }

    fn decide(
        &mut self,
        text: &str,
        req: Request<'_>,
    ) -> Result<Map<String, Value>, Vec<Diagnostic>> {
        let (id, step, raw) = (
            req.session.unwrap_or_default(),
            req.step.unwrap_or_default(),
            req.packet.map_or("", RawValue::get),
        );
        let name = self.name.clone();
        let line = self.line;
        let open = self.session(text, &id, Op::Decide, Mode::Packets)?;
        let engine = open.session.engine();
        let evidence =
            match contextflow::evidence::from_str(&name, raw, &engine.schema, &engine.ontology) {
                Ok(ev) => ev,
                Err(_) => {
                    // Read again in place, padded to its column in the message,
                    // so every error is located as the client sent it.
                    let offset = raw.as_ptr() as usize - text.as_ptr() as usize;
                    let padded = format!("{}{raw}", " ".repeat(text[..offset].chars().count()));
                    let src = SourceFile::new(name.clone(), padded);
                    let diags =
                        contextflow::evidence::positioned(&src, &engine.schema, &engine.ontology)
                            .err()
                            .unwrap_or_default();
                    return Err(diags
                        .into_iter()
                        .map(|mut d| {
                            if let Some(l) = &mut d.location {
                                l.line = line;
                            }
                            d
                        })
                        .collect());
                }
            };
        let packet = Packet {
            step,
            evidence,
            cues: vec![],
        };
        let outcome = open.session.decide_on(step, &packet).map_err(trace_error)?;
        open.decisions += u64::from(outcome.decided);
        Ok(outcome_reply(&id, &mut open.session, &outcome))
    }

    fn step(
        &mut self,
        text: &str,
        req: Request<'_>,
    ) -> Result<Map<String, Value>, Vec<Diagnostic>> {
        let id = req.session.unwrap_or_default();
        let step = req.step.unwrap_or_default();
        let engine = self.shared.live.current();
        let obs = req.observation.expect("required field checked");
        let mut detections = vec![];
        for d in &obs.detections {
            detections.push(Detection {
                label: self.label(text, &engine, &d.label)?,
                distance: d.distance,
                bearing: d.bearing,
                confidence: d.confidence,
            });
        }
        let region = match &obs.region {
            Some(r) => Some(self.label(text, &engine, r)?),
            None => None,
        };
        let report = match &req.report {
            None => None,
            Some(r) => Some(ExecutorReport {
                status: self.status_of(text, &r.status)?,
                progress: r.progress,
                confidence: r.confidence,
                recovering: r.recovering,
            }),
        };
        let observation = Observation {
            detections,
            region,
            position: obs.position,
            summary: obs.summary,
        };
        let open = self.session(text, &id, Op::Step, Mode::Observations)?;
        if let Some(r) = report {
            open.session.port.report = r;
        }
        let outcome = open
            .session
            .step(step, Some(observation))
            .map_err(trace_error)?;
        open.decisions += u64::from(outcome.decided);
        Ok(outcome_reply(&id, &mut open.session, &outcome))
    }

    fn label(
        &self,
        text: &str,
        engine: &Engine,
        name: &str,
    ) -> Result<contextflow::LabelId, Vec<Diagnostic>> {
        engine.ontology.lookup(name).ok_or_else(|| {
            let d = Diagnostic::error(
                EvidenceCode::UnknownLabel,
                format!("`{name}` is not a label of the ontology"),
            )
            .expected("an object, room or landmark of contracts/ontology.yaml")
            .maybe_help(engine.ontology.suggest(name));
            vec![self.locate_text(d, text, &format!("\"{name}\""))]
        })
    }

    fn status_of(&self, text: &str, name: &str) -> Result<ExecStatus, Vec<Diagnostic>> {
        ExecStatus::parse(name).ok_or_else(|| {
            let d = Diagnostic::error(
                RunCode::Message,
                format!("unknown executor status `{name}`"),
            )
            .expected("idle, running, succeeded, failed or blocked")
            .maybe_help(did_you_mean(name, ExecStatus::ALL.map(ExecStatus::name)));
            vec![self.locate_text(d, text, "\"status\"")]
        })
    }

    fn close(
        &mut self,
        text: &str,
        req: Request<'_>,
    ) -> Result<Map<String, Value>, Vec<Diagnostic>> {
        let id = req.session.unwrap_or_default();
        let Some(open) = self.sessions.remove(&id) else {
            let d = Diagnostic::error(RunCode::Session, format!("no session `{id}` is open"))
                .expected("the id an `open` reply gave")
                .maybe_help(did_you_mean(&id, self.sessions.keys().map(String::as_str)));
            return Err(vec![self.locate_text(d, text, "\"session\"")]);
        };
        let decisions = open.decisions;
        let (planner, _, trace) = open.session.finish();
        let mut reply = Map::new();
        reply.insert("session".into(), json!(id));
        reply.insert("decisions".into(), json!(decisions));
        reply.insert(
            "stages".into(),
            Value::Array(
                planner
                    .workflow
                    .stages
                    .iter()
                    .map(|s| json!({"id": s.id, "status": s.status.name()}))
                    .collect(),
            ),
        );
        reply.insert("traced".into(), json!(trace.map(|t| t.records())));
        Ok(reply)
    }

    fn status(&self) -> Map<String, Value> {
        let engine = self.shared.live.current();
        let mut reply = Map::new();
        reply.insert("rules".into(), json!(engine.table.digest));
        reply.insert("rule_set".into(), json!(engine.table.name));
        reply.insert("reloads".into(), json!(self.shared.live.generation()));
        reply.insert(
            "sessions".into(),
            json!(self.sessions.keys().collect::<Vec<_>>()),
        );
        reply
    }
}

/// A session's trace could not be written (the decision was taken).
fn trace_error(e: std::io::Error) -> Vec<Diagnostic> {
    vec![Diagnostic::error(
        ReadCode::Io,
        format!("cannot write the trace: {e}"),
    )]
}

/// The answer to a `hello` on a connection that is open already.
fn hello_reply() -> Map<String, Value> {
    let mut reply = Map::new();
    reply.insert("server".into(), json!("contextflow"));
    reply.insert("version".into(), json!(env!("CARGO_PKG_VERSION")));
    reply
}

fn fields_text(required: &[&str], optional: &[&str]) -> String {
    let mut s = String::from("`id`, `op`");
    for f in required {
        s.push_str(&format!(", `{f}`"));
    }
    if !optional.is_empty() {
        s.push_str(" and optionally ");
        s.push_str(
            &optional
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    s
}

fn active_id(session: &Session<'_, RemotePort>) -> Option<String> {
    let wf = &session.planner.workflow;
    wf.active().map(|k| wf.stages[k].id.clone())
}

fn outcome_reply(
    id: &str,
    session: &mut Session<'_, RemotePort>,
    o: &StepOutcome,
) -> Map<String, Value> {
    let mut reply = Map::new();
    reply.insert("session".into(), json!(id));
    reply.insert("step".into(), json!(o.step));
    reply.insert("decided".into(), json!(o.decided));
    if o.decided {
        let engine = session.engine();
        reply.insert(
            "row".into(),
            json!(o.fired.map(|r| engine.table.rows[r].id.as_str())),
        );
        if let Some(u) = &o.record {
            reply.insert("update".into(), serde_json::to_value(u).unwrap_or_default());
            reply.insert("text".into(), json!(u.to_string()));
        }
        if let Some(e) = &o.explanation {
            reply.insert("explanation".into(), json!(e));
        }
        reply.insert(
            "plan_diff".into(),
            serde_json::to_value(&o.diff).unwrap_or_default(),
        );
        reply.insert("rules".into(), json!(engine.table.digest));
    }
    reply.insert("active".into(), json!(active_id(session)));
    reply.insert("stop".into(), json!(o.stop));
    reply.insert("port".into(), port_calls(session));
    reply
}

/// An error reply: the first diagnostic's location and text, every
/// diagnostic, and their rendering as `contextflow check` prints them.
pub fn error_reply(id: Option<&Value>, op: Option<&str>, diags: &[Diagnostic]) -> String {
    let first = diags.first();
    let loc = first.and_then(|d| d.location.as_ref());
    json!({
        "id": id.cloned().unwrap_or(Value::Null),
        "ok": false,
        "op": op,
        "error": {
            "code": first.map(|d| d.code),
            "message": first.map(|d| d.message.as_str()),
            "file": loc.map(|l| l.file.as_str()),
            "line": loc.map(|l| l.line),
            "column": loc.map(|l| l.column),
            "expected": first.and_then(|d| d.expected.as_deref()),
            "help": first.and_then(|d| d.help.as_deref()),
            "rendered": render_all(diags),
        },
        "diagnostics": diags,
    })
    .to_string()
}

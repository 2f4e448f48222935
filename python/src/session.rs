//! `contextflow.Session`: one episode stepped by a Python loop, with the
//! executors implemented in Python.
//!
//! The engine reaches executors only through its port. Here the port keeps
//! the calls an update makes and the session hands them, in order, to the
//! Python executor object once the decision is taken (`start`, `reassign`
//! or `stop` then `start`, `stop`, `restart`); the executor's `report()` is
//! read once at the start of each step, which is when the engine reads it.

use crate::convert::{self, json_to_py, usage};
use crate::{evidence_of, Engine, Workflow};
use contextflow::diag::{ReadCode, RunCode};
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::Packet as RsPacket;
use contextflow::runtime::{ExecutorPort, ExecutorReport, StageGoal};
use contextflow::runtime::{Session as RsSession, SessionConfig, StepOutcome};
use contextflow::Engine as RsEngine;
use contextflow::Workflow as RsWorkflow;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

enum Call {
    Start(u32, StageGoal),
    Reassign(u32, StageGoal),
    Stop,
    Restart,
}

/// The port: the calls made, the executor assigned, its last report.
#[derive(Default)]
struct Port {
    calls: Vec<Call>,
    current: Option<u32>,
    report: ExecutorReport,
}

impl ExecutorPort for Port {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.calls.push(Call::Start(executor, goal.clone()));
    }
    fn stop(&mut self) {
        self.current = None;
        self.calls.push(Call::Stop);
    }
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.calls.push(Call::Reassign(executor, goal.clone()));
    }
    fn restart(&mut self) {
        self.calls.push(Call::Restart);
    }
    fn report(&self) -> ExecutorReport {
        self.report
    }
    fn current(&self) -> Option<u32> {
        self.current
    }
}

/// A session's trace could not be written (the decision was taken).
fn trace_error(py: Python<'_>, e: std::io::Error) -> PyErr {
    usage(
        py,
        ReadCode::Io,
        format!("cannot write the trace: {e}"),
        "a writable trace",
    )
}

/// The stages of `wf` as dicts.
pub fn stages<'py>(
    py: Python<'py>,
    engine: &RsEngine,
    wf: &RsWorkflow,
) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for s in &wf.stages {
        let d = PyDict::new(py);
        d.set_item("id", &s.id)?;
        d.set_item("goal", &s.goal)?;
        d.set_item("action", s.action.as_deref())?;
        d.set_item("target", s.target.map(|t| engine.ontology.name(t)))?;
        d.set_item(
            "carriers",
            s.carriers
                .iter()
                .map(|c| engine.executor_name(*c))
                .collect::<Vec<_>>(),
        )?;
        d.set_item("status", s.status.name())?;
        d.set_item("terminal", s.terminal)?;
        list.append(d)?;
    }
    Ok(list)
}

/// One episode of alignment stepped from Python.
///
/// `executor` is any object with `start(executor, goal)`, `stop()`,
/// `restart()` and `report()` (and optionally `reassign(executor, goal)`);
/// `contextflow.Executor` documents the protocol. With `mode="packets"` the
/// session runs no monitor and is fed evidence packets (`decide`); with
/// `mode="observations"` (the default) it is fed observations (`step`) and
/// its monitor builds the packets, reading the executor's reports.
#[pyclass(unsendable, module = "contextflow")]
pub struct Session {
    inner: Option<RsSession<'static, Port>>,
    executor: Option<Py<PyAny>>,
    packets: bool,
}

#[pymethods]
impl Session {
    #[new]
    #[pyo3(signature = (engine, workflow, executor=None, *, mode="observations", latency=None, trace=None, explain=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        engine: &Engine,
        workflow: &Workflow,
        executor: Option<Py<PyAny>>,
        mode: &str,
        latency: Option<u32>,
        trace: Option<PathBuf>,
        explain: bool,
    ) -> PyResult<Session> {
        // The workflow must come from this engine's project (its schema and
        // ontology), as `engine.workflow(...)` and `engine.instantiate(...)` give.
        let current = engine.live.current();
        let wf = workflow.inner.clone();
        let mut inner = match mode {
            "packets" => {
                if latency.is_some() {
                    return Err(usage(
                        py,
                        RunCode::Session,
                        "`latency` is the monitor's, and a packets session runs none".into(),
                        "latency with mode=\"observations\"",
                    ));
                }
                RsSession::without_monitor(current, wf, Port::default())
            }
            "observations" => {
                let cfg = SessionConfig {
                    monitor: MonitorConfig {
                        latency: latency.unwrap_or(MonitorConfig::default().latency),
                        ..MonitorConfig::default()
                    },
                    threaded: false,
                };
                RsSession::new(current, wf, Port::default(), cfg).map_err(|e| {
                    usage(
                        py,
                        ReadCode::Io,
                        format!("cannot start the monitor: {e}"),
                        "a session",
                    )
                })?
            }
            other => {
                return Err(usage(
                    py,
                    RunCode::Session,
                    format!("unknown mode `{other}`"),
                    "\"observations\" or \"packets\"",
                ))
            }
        };
        inner.follow(engine.live.clone());
        inner.name_outcomes(explain);
        if let Some(path) = &trace {
            let meta = serde_json::json!({"python": true});
            contextflow::runtime::trace::create_file(path)
                .and_then(|w| inner.record_to(w, meta))
                .map_err(|e| {
                    usage(
                        py,
                        ReadCode::Io,
                        format!("cannot write the trace `{}`: {e}", path.display()),
                        "a writable path",
                    )
                })?;
        }
        let mut s = Session {
            inner: Some(inner),
            executor,
            packets: mode == "packets",
        };
        s.dispatch(py)?;
        Ok(s)
    }

    /// One step of an observations session: this step's observation (a
    /// dict: detections, region, position, summary) and the executor's
    /// report (a dict: status, progress, confidence, recovering; default:
    /// the executor's `report()`, or the last one). Returns the Outcome.
    #[pyo3(signature = (step, observation, report=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        step: u32,
        observation: &Bound<'_, PyAny>,
        report: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Outcome> {
        if self.packets {
            return Err(usage(
                py,
                RunCode::Session,
                "a packets session takes `decide(step, packet)`, not `step`".into(),
                "mode=\"observations\" for step()",
            ));
        }
        let report = match (report, &self.executor) {
            (Some(r), _) => Some(convert::report(py, r)?),
            (None, Some(e)) => Some(convert::report(py, &e.bind(py).call_method0("report")?)?),
            (None, None) => None,
        };
        let session = self.open(py)?;
        let obs = convert::observation(py, session.engine(), observation)?;
        if let Some(r) = report {
            session.port.report = r;
        }
        let o = session
            .step(step, Some(obs))
            .map_err(|e| trace_error(py, e))?;
        self.outcome(py, o)
    }

    /// One decision of a packets session on an evidence packet (a dict,
    /// JSON text or a Packet). Returns the Outcome.
    fn decide(
        &mut self,
        py: Python<'_>,
        step: u32,
        packet: &Bound<'_, PyAny>,
    ) -> PyResult<Outcome> {
        if !self.packets {
            return Err(usage(
                py,
                RunCode::Session,
                "an observations session takes `step(step, observation)`, not `decide`".into(),
                "mode=\"packets\" for decide()",
            ));
        }
        let session = self.open(py)?;
        let evidence = evidence_of(py, session.engine(), packet)?;
        let p = RsPacket {
            step,
            evidence,
            cues: vec![],
        };
        let o = session
            .decide_on(step, &p)
            .map_err(|e| trace_error(py, e))?;
        self.outcome(py, o)
    }

    /// The workflow as it stands now.
    #[getter]
    fn workflow(&mut self, py: Python<'_>) -> PyResult<Workflow> {
        let s = self.open(py)?;
        Ok(Workflow {
            inner: s.planner.workflow.clone(),
            engine: std::sync::Arc::new(s.engine().clone()),
        })
    }

    /// Ends the session (stops its monitor, flushes its trace). Returns how
    /// many trace records were written (None when not tracing).
    fn close(&mut self) -> Option<usize> {
        let s = self.inner.take()?;
        let (_, _, trace) = s.finish();
        trace.map(|t| t.records())
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &mut self,
        _a: Option<Py<PyAny>>,
        _b: Option<Py<PyAny>>,
        _c: Option<Py<PyAny>>,
    ) -> bool {
        self.close();
        false
    }
}

impl Session {
    fn open(&mut self, py: Python<'_>) -> PyResult<&mut RsSession<'static, Port>> {
        self.inner.as_mut().ok_or_else(|| {
            usage(
                py,
                RunCode::Session,
                "the session is closed".into(),
                "an open session",
            )
        })
    }

    /// The port calls made since the last dispatch, handed to the executor
    /// in order; returned as dicts.
    fn dispatch<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let Some(session) = self.inner.as_mut() else {
            return Ok(PyList::empty(py));
        };
        let calls = std::mem::take(&mut session.port.calls);
        let engine = session.engine();
        let wf = &session.planner.workflow;
        let list = PyList::empty(py);
        let goal = |g: &StageGoal| -> PyResult<Bound<'py, PyDict>> {
            let d = PyDict::new(py);
            d.set_item("stage", wf.stages.get(g.stage).map(|s| s.id.as_str()))?;
            d.set_item("goal", &g.goal)?;
            d.set_item("action", g.action.as_deref())?;
            d.set_item("target", g.target.map(|t| engine.ontology.name(t)))?;
            Ok(d)
        };
        for c in &calls {
            let d = PyDict::new(py);
            match c {
                Call::Start(e, g) | Call::Reassign(e, g) => {
                    let name = engine.executor_name(*e);
                    let kind = if matches!(c, Call::Start(..)) {
                        "start"
                    } else {
                        "reassign"
                    };
                    d.set_item("call", kind)?;
                    d.set_item("executor", name)?;
                    let gd = goal(g)?;
                    for (k, v) in gd.iter() {
                        d.set_item(k, v)?;
                    }
                    if let Some(x) = &self.executor {
                        let x = x.bind(py);
                        if kind == "reassign" && x.hasattr("reassign")? {
                            x.call_method1("reassign", (name, gd))?;
                        } else {
                            if kind == "reassign" {
                                x.call_method0("stop")?;
                            }
                            x.call_method1("start", (name, gd))?;
                        }
                    }
                }
                Call::Stop => {
                    d.set_item("call", "stop")?;
                    if let Some(x) = &self.executor {
                        x.bind(py).call_method0("stop")?;
                    }
                }
                Call::Restart => {
                    d.set_item("call", "restart")?;
                    if let Some(x) = &self.executor {
                        x.bind(py).call_method0("restart")?;
                    }
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }

    fn outcome(&mut self, py: Python<'_>, o: StepOutcome) -> PyResult<Outcome> {
        let port = self.dispatch(py)?.unbind();
        let session = self.open(py)?;
        let engine = session.engine();
        let wf = &session.planner.workflow;
        let plan_diff = match &o.diff {
            Some(d) => Some(json_to_py(py, &serde_json::to_value(d).unwrap_or_default())?.unbind()),
            None => None,
        };
        Ok(Outcome {
            step: o.step,
            decided: o.decided,
            row: o.fired.map(|r| engine.table.rows[r].id.clone()),
            update: o
                .record
                .map(|u| (serde_json::to_value(&u).unwrap_or_default(), u.to_string())),
            explanation: o.explanation,
            plan_diff,
            stop: o.stop,
            active: wf.active().map(|k| wf.stages[k].id.clone()),
            port,
            rules: engine.table.digest.clone(),
        })
    }
}

/// What one step did.
#[pyclass(frozen, module = "contextflow")]
pub struct Outcome {
    /// The step.
    #[pyo3(get)]
    step: u32,
    /// False while no packet has arrived (the monitor's latency), or when
    /// the packet predates the last plan change.
    #[pyo3(get)]
    decided: bool,
    /// The rule row that fired.
    #[pyo3(get)]
    row: Option<String>,
    update: Option<(serde_json::Value, String)>,
    /// The fired row's explanation, for a session made with explain=True.
    #[pyo3(get)]
    explanation: Option<String>,
    plan_diff: Option<Py<PyAny>>,
    /// The terminal stage was accepted: stop.
    #[pyo3(get)]
    stop: bool,
    /// The stage active now.
    #[pyo3(get)]
    active: Option<String>,
    port: Py<PyList>,
    /// The digest of the rule table that decided.
    #[pyo3(get)]
    rules: String,
}

#[pymethods]
impl Outcome {
    /// The update as a dict (`kind` and its stages), None when not decided.
    #[getter]
    fn update<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.update
            .as_ref()
            .map(|(v, _)| json_to_py(py, v))
            .transpose()
    }

    /// The update as one line (`promote C1 -> C2`).
    #[getter]
    fn text(&self) -> Option<&str> {
        self.update.as_ref().map(|(_, t)| t.as_str())
    }

    /// What the update changed in the plan, as a dict.
    #[getter]
    fn plan_diff<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.plan_diff.as_ref().map(|p| p.bind(py).clone())
    }

    /// The calls the engine made on the executor port this step, as dicts
    /// (call, executor, stage, goal, action, target), already handed to the
    /// session's executor.
    #[getter]
    fn port<'py>(&self, py: Python<'py>) -> Bound<'py, PyList> {
        self.port.bind(py).clone()
    }

    fn __repr__(&self) -> String {
        match (&self.row, &self.update) {
            (Some(r), Some((_, t))) => format!("<Outcome step={} row={r} {t}>", self.step),
            _ => format!("<Outcome step={} decided={}>", self.step, self.decided),
        }
    }
}

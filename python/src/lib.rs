//! `import contextflow`: the engine from Python. The Python face is
//! `contextflow/__init__.py` and its stubs `contextflow/_contextflow.pyi`;
//! this crate is the native module under it. It is a workspace of its own,
//! so the engine's build never builds pyo3.

mod convert;
mod session;

use contextflow::diag::{EvidenceCode, ReadCode};
use contextflow::lang::Type;
use contextflow::lang::{CtxVar, Evidence};
use contextflow::project::{self, Project as RsProject};
use contextflow::Workflow as RsWorkflow;
use contextflow::{Decision as RsDecision, FactorValue};
use contextflow::{Engine as RsEngine, LiveEngine, ReloadOutcome, RuleWatch, UpdateRecord};
use convert::{error, json_to_py, py_to_json, usage, ContextFlowError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The authored data of one project: schema, ontology, contracts, rules.
#[pyclass(frozen, module = "contextflow")]
pub struct Project {
    inner: RsProject,
    /// The project's own engine, made on first need, for the workflows it
    /// reads (they are checked against its schema and ontology).
    default_engine: std::sync::OnceLock<Arc<RsEngine>>,
}

impl Project {
    fn new(inner: RsProject) -> Project {
        Project {
            inner,
            default_engine: std::sync::OnceLock::new(),
        }
    }

    fn own_engine(&self, py: Python<'_>) -> PyResult<Arc<RsEngine>> {
        if let Some(e) = self.default_engine.get() {
            return Ok(e.clone());
        }
        let e = Arc::new(self.inner.engine(None).map_err(|d| error(py, &d))?);
        Ok(self.default_engine.get_or_init(|| e).clone())
    }
}

#[pymethods]
impl Project {
    /// The project at `root` (holding grammar/, contracts/, rules/), or the
    /// defaults embedded in the engine when `root` is None.
    #[staticmethod]
    #[pyo3(signature = (root=None))]
    fn load(root: Option<PathBuf>) -> Project {
        Project::new(RsProject { root })
    }

    /// As the command line finds one: $CONTEXTFLOW_ROOT, else the nearest
    /// ancestor of the working directory holding grammar/evidence.cfs, else
    /// the embedded defaults.
    #[staticmethod]
    fn locate() -> Project {
        Project::new(RsProject::locate(None))
    }

    /// The project's root, or None on the embedded defaults.
    #[getter]
    fn root(&self) -> Option<String> {
        self.inner.root.as_ref().map(|r| r.display().to_string())
    }

    /// Parses, type-checks and lints `paths` (default: the project's
    /// grammar, contracts and rules), as `contextflow check` does. Returns
    /// every `Diagnostic` (errors and warnings); empty when clean.
    #[pyo3(signature = (paths=None))]
    fn check<'py>(
        &self,
        py: Python<'py>,
        paths: Option<Vec<PathBuf>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let report = project::check(&self.inner, &paths.unwrap_or_default());
        convert::diagnostics(py, &report.diagnostics)
    }

    /// A workflow from a contract file (.cf), checked against the project's
    /// schema and ontology.
    fn workflow(&self, py: Python<'_>, path: PathBuf) -> PyResult<Workflow> {
        load_workflow(py, self.own_engine(py)?, &path)
    }

    /// A workflow from a route instruction, by the offline instantiator.
    fn instantiate(&self, py: Python<'_>, instruction: &str) -> PyResult<Workflow> {
        instantiate_with(py, self.own_engine(py)?, instruction)
    }

    /// The engine: schema, ontology and the rules at `rules` (a file or a
    /// directory of *.yaml; default: the project's) compiled into a table.
    #[pyo3(signature = (rules=None))]
    fn engine(&self, py: Python<'_>, rules: Option<PathBuf>) -> PyResult<Engine> {
        let engine = self
            .inner
            .engine(rules.as_deref())
            .map_err(|d| error(py, &d))?;
        Ok(Engine {
            live: LiveEngine::new(engine),
            project: self.inner.clone(),
            rules,
            watching: Mutex::new(None),
        })
    }

    fn __repr__(&self) -> String {
        match &self.inner.root {
            Some(r) => format!("Project.load({:?})", r.display().to_string()),
            None => "Project.load(None)  # embedded defaults".into(),
        }
    }
}

/// A workflow of stage contracts, checked against an engine's schema.
#[pyclass(frozen, module = "contextflow")]
pub struct Workflow {
    pub(crate) inner: RsWorkflow,
    pub(crate) engine: Arc<RsEngine>,
}

#[pymethods]
impl Workflow {
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// The instruction it was instantiated from, if any.
    #[getter]
    fn instruction(&self) -> Option<&str> {
        self.inner.instruction.as_deref()
    }

    /// The stages, in order, as dicts: id, goal, action, target, carriers,
    /// status, terminal.
    #[getter]
    fn stages<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        session::stages(py, &self.engine, &self.inner)
    }

    /// The stage active now, by id.
    #[getter]
    fn active(&self) -> Option<String> {
        self.inner.active().map(|k| self.inner.stages[k].id.clone())
    }

    /// The workflow as contract DSL.
    fn to_dsl(&self) -> String {
        self.inner
            .to_dsl(&self.engine.schema, &self.engine.ontology)
    }

    fn __repr__(&self) -> String {
        let ids: Vec<&str> = self.inner.stages.iter().map(|s| s.id.as_str()).collect();
        format!("<Workflow {} [{}]>", self.inner.name, ids.join(", "))
    }

    fn __len__(&self) -> usize {
        self.inner.stages.len()
    }
}

/// An evidence packet read once and checked against the schema; deciding
/// on it again costs no parsing.
#[pyclass(frozen, module = "contextflow")]
pub struct Packet {
    pub(crate) evidence: Evidence,
}

/// The schema, the ontology and the compiled rule table: what decides.
/// Sessions made from it follow its reloads between two decisions.
#[pyclass(frozen, module = "contextflow")]
pub struct Engine {
    pub(crate) live: LiveEngine,
    project: RsProject,
    rules: Option<PathBuf>,
    watching: Mutex<Option<Watch>>,
}

struct Watch {
    _thread: contextflow::runtime::Watching,
    events: Arc<Mutex<Vec<serde_json::Value>>>,
}

/// A workflow from a contract file, checked against `engine`'s schema.
fn load_workflow(
    py: Python<'_>,
    engine: Arc<RsEngine>,
    path: &std::path::Path,
) -> PyResult<Workflow> {
    let inner =
        RsWorkflow::load(path, &engine.schema, &engine.ontology).map_err(|d| error(py, &d))?;
    Ok(Workflow { inner, engine })
}

/// A workflow from an instruction, by the offline instantiator.
fn instantiate_with(
    py: Python<'_>,
    engine: Arc<RsEngine>,
    instruction: &str,
) -> PyResult<Workflow> {
    let inner =
        contextflow::instantiate::OfflineInstantiator::new(&engine.schema, &engine.ontology)
            .instantiate(instruction)
            .map_err(|d| error(py, &d))?
            .workflow;
    Ok(Workflow { inner, engine })
}

/// A packet argument: a dict, JSON text, or a `Packet` read before.
pub(crate) fn evidence_of(
    py: Python<'_>,
    engine: &RsEngine,
    packet: &Bound<'_, PyAny>,
) -> PyResult<Evidence> {
    if let Ok(p) = packet.cast::<Packet>() {
        return Ok(p.get().evidence.clone());
    }
    let text = match packet.cast::<PyString>() {
        Ok(s) => s.to_str()?.to_string(),
        Err(_) => {
            if packet.cast::<PyDict>().is_err() {
                return Err(usage(
                    py,
                    EvidenceCode::EvidenceType,
                    format!(
                        "a packet is a dict, JSON text or a Packet, not a {}",
                        packet.get_type().name()?
                    ),
                    "the fields of grammar/evidence.cfs",
                ));
            }
            let mut s = String::with_capacity(512);
            py_to_json(packet, &mut s, 0)?;
            s
        }
    };
    contextflow::evidence::from_str("<packet>", &text, &engine.schema, &engine.ontology)
        .map_err(|d| error(py, &d))
}

#[pymethods]
impl Engine {
    /// The digest of the rule table in force (it changes on a reload that
    /// changes behaviour).
    #[getter]
    fn digest(&self) -> String {
        self.live.current().table.digest.clone()
    }

    /// The rule set's name.
    #[getter]
    fn rule_set(&self) -> String {
        self.live.current().table.name.clone()
    }

    /// The table's row ids, in order.
    #[getter]
    fn rows(&self) -> Vec<String> {
        self.live
            .current()
            .table
            .rows
            .iter()
            .map(|r| r.id.clone())
            .collect()
    }

    /// The compiler's warnings, as `Diagnostic`s.
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        convert::diagnostics(py, &self.live.current().warnings)
    }

    /// A workflow from a contract file (.cf).
    fn workflow(&self, py: Python<'_>, path: PathBuf) -> PyResult<Workflow> {
        load_workflow(py, self.live.current(), &path)
    }

    /// A workflow from contract DSL text; `name` is how errors name it.
    #[pyo3(signature = (text, name="<contracts>"))]
    fn workflow_from_text(&self, py: Python<'_>, text: &str, name: &str) -> PyResult<Workflow> {
        let engine = self.live.current();
        let src = contextflow::diag::SourceFile::new(name, text);
        let inner = RsWorkflow::from_source(&src, &engine.schema, &engine.ontology)
            .map_err(|d| error(py, &d))?;
        Ok(Workflow { inner, engine })
    }

    /// A workflow from a route instruction, by the offline instantiator.
    fn instantiate(&self, py: Python<'_>, instruction: &str) -> PyResult<Workflow> {
        instantiate_with(py, self.live.current(), instruction)
    }

    /// Reads and checks a packet once (a dict or JSON text).
    fn packet(&self, py: Python<'_>, packet: &Bound<'_, PyAny>) -> PyResult<Packet> {
        let engine = self.live.current();
        Ok(Packet {
            evidence: evidence_of(py, &engine, packet)?,
        })
    }

    /// One decision: the workflow in its current state and one packet (a
    /// dict, JSON text or a Packet). The workflow is not changed; a
    /// `Session` applies updates. With `explain`, the decision carries the
    /// fired row's explanation.
    #[pyo3(signature = (workflow, packet, explain=true))]
    fn decide(
        &self,
        py: Python<'_>,
        workflow: &Workflow,
        packet: &Bound<'_, PyAny>,
        explain: bool,
    ) -> PyResult<Decision> {
        let engine = self.live.current();
        let ev = evidence_of(py, &engine, packet)?;
        let d = engine.decide(&workflow.inner, &ev);
        let update = engine.record(&d.update, &workflow.inner);
        let explanation = explain.then(|| engine.explanation(&workflow.inner, &ev, &d));
        Ok(Decision {
            engine,
            decision: d,
            update,
            explanation,
        })
    }

    /// Re-reads the rules (those the engine was made with) and, when they
    /// compile, swaps the new table in: sessions take it at their next
    /// decision. Returns whether behaviour changed; raises ContextFlowError
    /// with the located errors when they do not compile (the table in force
    /// stays).
    fn reload(&self, py: Python<'_>) -> PyResult<bool> {
        let rs = self
            .project
            .rules(self.rules.as_deref())
            .map_err(|d| error(py, &d))?;
        self.live.reload(&rs).map_err(|d| error(py, &d))
    }

    /// Watches the rule files (and the contract files under `contracts`) on
    /// a thread of its own, reloading on each change that checks, until
    /// `unwatch()`. `reloads()` returns what happened since it was last
    /// asked.
    #[pyo3(signature = (contracts=None, interval=0.2))]
    fn watch(
        &self,
        py: Python<'_>,
        contracts: Option<Vec<PathBuf>>,
        interval: f64,
    ) -> PyResult<()> {
        let watch = RuleWatch::new(
            &self.project,
            self.rules.as_deref(),
            &contracts.unwrap_or_default(),
        )
        .map_err(|d| error(py, &[d]))?;
        let events = Arc::new(Mutex::new(vec![]));
        let sink = events.clone();
        let thread = watch
            .spawn(
                self.live.clone(),
                std::time::Duration::from_secs_f64(interval.max(0.001)),
                move |r| {
                    let outcome = match &r.outcome {
                        ReloadOutcome::Swapped { .. } => "swapped",
                        ReloadOutcome::Unchanged => "unchanged",
                        ReloadOutcome::Refused => "refused",
                    };
                    let digest = match &r.outcome {
                        ReloadOutcome::Swapped { digest } => Some(digest.clone()),
                        _ => None,
                    };
                    let event = serde_json::json!({
                        "outcome": outcome,
                        "rules": digest,
                        "took_ms": r.took.as_secs_f64() * 1e3,
                        "rendered": contextflow::diag::render_all(&r.diagnostics),
                        "diagnostics": r.diagnostics,
                    });
                    sink.lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push(event);
                },
            )
            .map_err(|e| {
                usage(
                    py,
                    ReadCode::Io,
                    format!("cannot start the watcher: {e}"),
                    "a thread",
                )
            })?;
        *self
            .watching
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(Watch {
            _thread: thread,
            events,
        });
        Ok(())
    }

    /// Stops watching.
    fn unwatch(&self, py: Python<'_>) {
        let w = self
            .watching
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        // Joining the thread may wait for one poll: let other threads run.
        py.detach(move || drop(w));
    }

    /// The reloads since the last call, as dicts: outcome (swapped,
    /// unchanged, refused), rules (the new digest), took_ms, rendered,
    /// diagnostics.
    fn reloads<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let taken = match &*self
            .watching
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
        {
            Some(w) => std::mem::take(
                &mut *w
                    .events
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner),
            ),
            None => vec![],
        };
        json_to_py(py, &serde_json::Value::Array(taken))
    }

    fn __repr__(&self) -> String {
        let e = self.live.current();
        format!(
            "<Engine rules={} digest={} rows={}>",
            e.table.name,
            e.table.digest,
            e.table.rows.len()
        )
    }
}

/// One decision: the fired row, the update, the factor values.
#[pyclass(frozen, module = "contextflow")]
pub struct Decision {
    engine: Arc<RsEngine>,
    decision: RsDecision,
    update: UpdateRecord,
    explanation: Option<String>,
}

pub(crate) fn factors_dict<'py>(
    py: Python<'py>,
    engine: &RsEngine,
    d: &RsDecision,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (i, f) in engine.table.factors.iter().enumerate() {
        let v = serde_json::to_value(engine.factor_value(&d.factors, i)).unwrap_or_default();
        out.set_item(&f.name, json_to_py(py, &v)?)?;
    }
    Ok(out)
}

#[pymethods]
impl Decision {
    /// The rule row that fired (None when none did), the id `contextflow
    /// decide` prints.
    #[getter]
    fn row(&self) -> Option<&str> {
        self.decision
            .row
            .map(|r| self.engine.table.rows[r].id.as_str())
    }

    /// The update as a dict (`kind` and its stages), as traces carry it.
    #[getter]
    fn update<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.update).unwrap_or_default())
    }

    /// The update's kind: continue, refine, transfer, promote, repair, complete.
    #[getter]
    fn kind(&self) -> &'static str {
        self.update.kind().name()
    }

    /// The update as one line (`promote C1 -> C2`).
    #[getter]
    fn text(&self) -> String {
        self.update.to_string()
    }

    /// The fired row's explanation (None unless decided with explain=True).
    #[getter]
    fn explanation(&self) -> Option<&str> {
        self.explanation.as_deref()
    }

    /// The rule table's factors by name.
    #[getter]
    fn factors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        factors_dict(py, &self.engine, &self.decision)
    }

    /// The engine's context variables by path (`active.handoff`, ...).
    #[getter]
    fn context<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let cx = &self.decision.context;
        for v in CtxVar::ALL {
            let value = match v.ty() {
                Type::Bool => FactorValue::Bool(cx.get_bool(v)),
                _ => FactorValue::Num(cx.nums[v.index()]),
            };
            out.set_item(
                v.path(),
                json_to_py(py, &serde_json::to_value(value).unwrap_or_default())?,
            )?;
        }
        Ok(out)
    }

    /// The digest of the rule table that decided.
    #[getter]
    fn rules(&self) -> &str {
        &self.engine.table.digest
    }

    fn __repr__(&self) -> String {
        format!(
            "<Decision row={} {}>",
            self.row().unwrap_or("-"),
            self.update
        )
    }
}

/// Replays a trace file with `engine`'s rules: which recorded decisions
/// they would take differently. Returns the report as a dict (records,
/// changed, changes, segments — one per rule set the trace was decided
/// with — and truncated).
#[pyfunction]
fn replay<'py>(py: Python<'py>, engine: &Engine, trace: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let e = engine.live.current();
    let stream = contextflow::runtime::trace::open(&trace).map_err(|d| error(py, &[d]))?;
    let report =
        contextflow::runtime::replay::replay_stream(&e, stream, &trace.display().to_string())
            .map_err(|d| error(py, &d))?;
    json_to_py(py, &serde_json::to_value(&report).unwrap_or_default())
}

/// For the benchmark (`python/bench/decide_bench.py`): the same decision
/// timed inside Rust, in this process, on the same packet (JSON text), so
/// the binding's cost can be read off side by side. Returns the median over
/// seven batches of the nanoseconds per call of `parse_and_decide` (reading
/// the packet, then deciding) and of `decide` (on the packet read once).
#[pyfunction]
fn bench_rust_decide<'py>(
    py: Python<'py>,
    engine: &Engine,
    workflow: &Workflow,
    packet: &str,
    iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let e = engine.live.current();
    let read =
        |text: &str| contextflow::evidence::from_str("<packet>", text, &e.schema, &e.ontology);
    let ev = read(packet).map_err(|d| error(py, &d))?;
    let per_batch = (iterations / 7).max(1);
    let median = |f: &dyn Fn()| {
        let mut ns: Vec<f64> = (0..7)
            .map(|_| {
                let t = std::time::Instant::now();
                for _ in 0..per_batch {
                    f();
                }
                t.elapsed().as_nanos() as f64 / per_batch as f64
            })
            .collect();
        ns.sort_by(f64::total_cmp);
        ns[3]
    };
    let both = median(&|| {
        if let Ok(ev) = read(std::hint::black_box(packet)) {
            std::hint::black_box(e.decide(&workflow.inner, &ev));
        }
    });
    let decide = median(&|| {
        std::hint::black_box(e.decide(&workflow.inner, std::hint::black_box(&ev)));
    });
    let out = PyDict::new(py);
    out.set_item("parse_and_decide_ns", both)?;
    out.set_item("decide_ns", decide)?;
    Ok(out)
}

#[pymodule]
fn _contextflow(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Project>()?;
    m.add_class::<Engine>()?;
    m.add_class::<Workflow>()?;
    m.add_class::<Packet>()?;
    m.add_class::<Decision>()?;
    m.add_class::<convert::PyDiagnostic>()?;
    m.add_class::<session::Session>()?;
    m.add_class::<session::Outcome>()?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    m.add_function(wrap_pyfunction!(bench_rust_decide, m)?)?;
    m.add("ContextFlowError", m.py().get_type::<ContextFlowError>())?;
    m.add("TRACE_VERSION", contextflow::runtime::trace::TRACE_VERSION)?;
    Ok(())
}

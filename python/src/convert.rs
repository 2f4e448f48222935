//! Between Python values and the engine's: JSON values both ways, packets
//! from dicts, observations and executor reports, and diagnostics as
//! `ContextFlowError`.

use contextflow::diag::{render_all, Code, Diagnostic, EvidenceCode, ReadCode, RunCode};
use contextflow::runtime::{Detection, Observation};
use contextflow::runtime::{ExecStatus, ExecutorReport};
use contextflow::Engine;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;
use std::fmt::Write;

pyo3::create_exception!(
    _contextflow,
    ContextFlowError,
    PyException,
    "Bad input: a file, packet, observation or reply that does not check. `diagnostics` lists every problem found (each with `file`, `line`, `column`, `code`, `message`, `expected`, `help`); `file`, `line` and `column` are the first one's; `str(err)` is the rendering `contextflow check` prints."
);

/// One problem found in an input: where, what, what was expected.
#[pyclass(frozen, module = "contextflow", name = "Diagnostic")]
pub struct PyDiagnostic {
    /// `error` or `warning`.
    #[pyo3(get)]
    severity: &'static str,
    /// The class of problem, kebab-case (`unknown-label`).
    #[pyo3(get)]
    code: &'static str,
    #[pyo3(get)]
    message: String,
    /// The file (or packet, or message) it is in, if located.
    #[pyo3(get)]
    file: Option<String>,
    /// 1-based line.
    #[pyo3(get)]
    line: Option<usize>,
    /// 1-based column, in characters.
    #[pyo3(get)]
    column: Option<usize>,
    #[pyo3(get)]
    expected: Option<String>,
    /// A suggestion ("did you mean `sink`?").
    #[pyo3(get)]
    help: Option<String>,
    rendered: String,
}

#[pymethods]
impl PyDiagnostic {
    /// Rendered as `contextflow check` prints it.
    fn __str__(&self) -> &str {
        &self.rendered
    }

    fn __repr__(&self) -> String {
        let at = match (&self.file, self.line, self.column) {
            (Some(f), Some(l), Some(c)) => format!(" at {f}:{l}:{c}"),
            _ => String::new(),
        };
        format!(
            "<Diagnostic {}[{}]{at}: {}>",
            self.severity, self.code, self.message
        )
    }
}

impl From<&Diagnostic> for PyDiagnostic {
    fn from(d: &Diagnostic) -> Self {
        let loc = d.location.as_ref();
        PyDiagnostic {
            severity: if d.is_error() { "error" } else { "warning" },
            code: d.code.as_str(),
            message: d.message.clone(),
            file: loc.map(|l| l.file.clone()),
            line: loc.map(|l| l.line),
            column: loc.map(|l| l.column),
            expected: d.expected.clone(),
            help: d.help.clone(),
            rendered: d.to_string(),
        }
    }
}

/// Diagnostics as a list of `Diagnostic`.
pub fn diagnostics<'py>(py: Python<'py>, diags: &[Diagnostic]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in diags {
        list.append(Bound::new(py, PyDiagnostic::from(d))?)?;
    }
    Ok(list)
}

/// Diagnostics as a `ContextFlowError` carrying them.
pub fn error(py: Python<'_>, diags: &[Diagnostic]) -> PyErr {
    let rendered = render_all(diags);
    let err = ContextFlowError::new_err(rendered.trim_end().to_string());
    let value = err.value(py);
    let first = diags.first().and_then(|d| d.location.as_ref());
    let set = || -> PyResult<()> {
        value.setattr("diagnostics", diagnostics(py, diags)?)?;
        value.setattr("file", first.map(|l| l.file.clone()))?;
        value.setattr("line", first.map(|l| l.line))?;
        value.setattr("column", first.map(|l| l.column))?;
        value.setattr("rendered", rendered.clone())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A plain error with a message and what was expected, as a diagnostic.
pub fn usage(py: Python<'_>, code: impl Into<Code>, msg: String, expected: &str) -> PyErr {
    error(
        py,
        &[Diagnostic::error(code, msg).expected(expected.to_string())],
    )
}

/// A JSON value as the Python value `json.loads` would give.
pub fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for i in items {
                list.append(json_to_py(py, i)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, v) in map {
                d.set_item(k, json_to_py(py, v)?)?;
            }
            d.into_any()
        }
    })
}

/// JSON text of a Python value made of dicts (string keys), lists, tuples,
/// strings, numbers, booleans and None: what `json.dumps` writes, without
/// a round trip through the json module.
pub fn py_to_json(obj: &Bound<'_, PyAny>, out: &mut String, depth: usize) -> PyResult<()> {
    let py = obj.py();
    if depth > contextflow::limits::MAX_JSON_DEPTH {
        return Err(usage(
            py,
            ReadCode::TooDeep,
            format!(
                "the value nests deeper than {} levels",
                contextflow::limits::MAX_JSON_DEPTH
            ),
            "a packet as JSON would carry it",
        ));
    }
    if obj.is_none() {
        out.push_str("null");
    } else if obj.is_instance_of::<PyString>() {
        push_json_str(out, obj.cast::<PyString>()?.to_str()?);
    } else if obj.is_instance_of::<PyDict>() {
        out.push('{');
        for (i, (k, v)) in obj.cast::<PyDict>()?.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            if !k.is_instance_of::<PyString>() {
                return Err(usage(
                    py,
                    EvidenceCode::EvidenceType,
                    format!("a dict key is {}, not a string", k.get_type().name()?),
                    "string keys",
                ));
            }
            push_json_str(out, k.cast::<PyString>()?.to_str()?);
            out.push(':');
            py_to_json(&v, out, depth + 1)?;
        }
        out.push('}');
    } else if obj.is_instance_of::<PyBool>() {
        out.push_str(if obj.is_truthy()? { "true" } else { "false" });
    } else if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        if !x.is_finite() {
            return Err(usage(
                py,
                EvidenceCode::EvidenceType,
                format!("{x} is not a number JSON can carry"),
                "a finite number",
            ));
        }
        push_json_f64(out, x);
    } else if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj.extract()?;
        let _ = write!(out, "{i}");
    } else if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        out.push('[');
        for (i, v) in obj.try_iter()?.enumerate() {
            if i > 0 {
                out.push(',');
            }
            py_to_json(&v?, out, depth + 1)?;
        }
        out.push(']');
    } else {
        return Err(usage(
            py,
            EvidenceCode::EvidenceType,
            format!("a {} cannot be read as JSON", obj.get_type().name()?),
            "dicts, lists, strings, numbers, booleans and None",
        ));
    }
    Ok(())
}

/// Appends `s` to `out` as a JSON string.
fn push_json_str(out: &mut String, s: &str) {
    out.push('"');
    if !s.bytes().any(|b| b == b'"' || b == b'\\' || b < 0x20) {
        out.push_str(s);
    } else {
        for c in s.chars() {
            match c {
                '"' => out.push_str("\\\""),
                '\\' => out.push_str("\\\\"),
                '\n' => out.push_str("\\n"),
                '\r' => out.push_str("\\r"),
                '\t' => out.push_str("\\t"),
                c if (c as u32) < 0x20 => {
                    let _ = write!(out, "\\u{:04x}", c as u32);
                }
                c => out.push(c),
            }
        }
    }
    out.push('"');
}

/// Appends a finite `x` to `out` as a JSON number that reads back as the
/// same float (Rust's shortest round-trip form; `.0` kept on integral
/// values so the number stays a float).
fn push_json_f64(out: &mut String, x: f64) {
    let start = out.len();
    let _ = write!(out, "{x}");
    if !out[start..].contains(['.', 'e', 'E']) {
        out.push_str(".0");
    }
}

fn field<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(key)?.filter(|v| !v.is_none()))
}

fn number(py: Python<'_>, v: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    v.extract::<f64>().map_err(|_| {
        usage(
            py,
            RunCode::Observation,
            format!("`{what}` must be a number"),
            "a float or an int",
        )
    })
}

fn only_keys(py: Python<'_>, d: &Bound<'_, PyDict>, allowed: &[&str], what: &str) -> PyResult<()> {
    for k in d.keys() {
        let k: String = k.extract()?;
        if !allowed.contains(&k.as_str()) {
            return Err(error(
                py,
                &[Diagnostic::error(
                    EvidenceCode::UnknownField,
                    format!("unknown key `{k}` in {what}"),
                )
                .expected(allowed.join(", "))
                .maybe_help(contextflow::diag::did_you_mean(&k, allowed.iter().copied()))],
            ));
        }
    }
    Ok(())
}

fn label(py: Python<'_>, engine: &Engine, v: &Bound<'_, PyAny>) -> PyResult<contextflow::LabelId> {
    let name: String = v.extract()?;
    engine.ontology.lookup(&name).ok_or_else(|| {
        error(
            py,
            &[Diagnostic::error(
                EvidenceCode::UnknownLabel,
                format!("`{name}` is not a label of the ontology"),
            )
            .expected("an object, room or landmark of contracts/ontology.yaml")
            .maybe_help(engine.ontology.suggest(&name))],
        )
    })
}

/// An observation from a dict: `detections` (dicts of `label`, `distance`,
/// `bearing`, `confidence`), `region`, `position`, `summary`.
pub fn observation(
    py: Python<'_>,
    engine: &Engine,
    obj: &Bound<'_, PyAny>,
) -> PyResult<Observation> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        usage(
            py,
            RunCode::Observation,
            "an observation is a dict".into(),
            "{\"detections\": [...], \"region\": ..., \"position\": [x, y]}",
        )
    })?;
    only_keys(
        py,
        d,
        &["detections", "region", "position", "summary"],
        "an observation",
    )?;
    let mut detections = vec![];
    if let Some(list) = field(d, "detections")? {
        for det in list.try_iter()? {
            let det = det?;
            let det = det.cast::<PyDict>().map_err(|_| {
                usage(
                    py,
                    RunCode::Observation,
                    "a detection is a dict".into(),
                    "{\"label\", \"distance\", \"bearing\", \"confidence\"}",
                )
            })?;
            only_keys(
                py,
                det,
                &["label", "distance", "bearing", "confidence"],
                "a detection",
            )?;
            let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
                field(det, k)?.ok_or_else(|| {
                    usage(
                        py,
                        RunCode::Observation,
                        format!("a detection needs `{k}`"),
                        "label, distance and confidence (bearing defaults to 0)",
                    )
                })
            };
            detections.push(Detection {
                label: label(py, engine, &get("label")?)?,
                distance: number(py, &get("distance")?, "distance")?,
                bearing: match field(det, "bearing")? {
                    Some(b) => number(py, &b, "bearing")?,
                    None => 0.0,
                },
                confidence: number(py, &get("confidence")?, "confidence")?,
            });
        }
    }
    Ok(Observation {
        detections,
        region: match field(d, "region")? {
            Some(r) => Some(label(py, engine, &r)?),
            None => None,
        },
        position: match field(d, "position")? {
            Some(p) => Some(p.extract::<[f64; 2]>().map_err(|_| {
                usage(
                    py,
                    RunCode::Observation,
                    "`position` must be two numbers".into(),
                    "[x, y]",
                )
            })?),
            None => None,
        },
        summary: match field(d, "summary")? {
            Some(s) => s.extract()?,
            None => String::new(),
        },
    })
}

/// An executor's report from a dict: `status` (idle, running, succeeded,
/// failed, blocked), `progress`, `confidence`, `recovering`.
pub fn report(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<ExecutorReport> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        usage(
            py,
            RunCode::Report,
            "an executor's report is a dict".into(),
            "{\"status\": \"running\", \"progress\": 0.3, \"confidence\": 0.8}",
        )
    })?;
    only_keys(
        py,
        d,
        &["status", "progress", "confidence", "recovering"],
        "an executor's report",
    )?;
    let status: String = match field(d, "status")? {
        Some(s) => s.extract()?,
        None => {
            return Err(usage(
                py,
                RunCode::Report,
                "an executor's report needs `status`".into(),
                "idle, running, succeeded, failed or blocked",
            ))
        }
    };
    let Some(status) = ExecStatus::parse(&status) else {
        return Err(error(
            py,
            &[Diagnostic::error(
                RunCode::Report,
                format!("unknown executor status `{status}`"),
            )
            .expected("idle, running, succeeded, failed or blocked")
            .maybe_help(contextflow::diag::did_you_mean(
                &status,
                ExecStatus::ALL.map(ExecStatus::name),
            ))],
        ));
    };
    Ok(ExecutorReport {
        status,
        progress: match field(d, "progress")? {
            Some(p) => number(py, &p, "progress")?,
            None => 0.0,
        },
        confidence: match field(d, "confidence")? {
            Some(c) => number(py, &c, "confidence")?,
            None => 1.0,
        },
        recovering: match field(d, "recovering")? {
            Some(r) => r.extract()?,
            None => false,
        },
    })
}

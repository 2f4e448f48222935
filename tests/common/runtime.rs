//! Helpers shared by the runtime, decisions, traces and belief tests.
#![allow(dead_code)]

use super::*;
use contextflow::diag::SourceFile;
use contextflow::rules::RepairScope;
use contextflow::runtime::fixture::{self, FollowedStep};
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::Planner;
use contextflow::runtime::{Detection, Observation, PlanView};
use contextflow::runtime::{ExecStatus, ExecutorReport, LoggingPort};
use contextflow::runtime::{Session, SessionConfig};
use contextflow::Workflow;
use contextflow::{Engine, Update};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const CASES: [&str; 5] = [
    "normal_progress",
    "unsupported_handoff",
    "stage_lock",
    "executor_context_mismatch",
    "over_scoped_repair",
];

pub fn fixture_path(name: &str) -> PathBuf {
    root().join(format!("tests/fixtures/runtime/{name}.json"))
}

pub fn sink_workflow(engine: &Engine) -> Workflow {
    Workflow::load(
        &root().join("contracts/examples/sink_trace.cf"),
        &engine.schema,
        &engine.ontology,
    )
    .expect("example")
}

/// Follows a fixture, writing the trace into `trace_out` when given.
pub fn follow(engine: &Engine, name: &str, trace_out: Option<&Path>) -> Vec<FollowedStep> {
    let seq = fixture::read(&fixture_path(name), engine).expect("fixture reads");
    let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology).expect("workflow");
    let mut s = Session::without_monitor(engine, wf, LoggingPort::default());
    if let Some(p) = trace_out {
        let f = std::fs::File::create(p).expect("create trace");
        s.record_to(Box::new(f), serde_json::json!({"fixture": name}))
            .expect("header");
    }
    fixture::follow(&mut s, &seq).expect("follow")
}

pub fn arbitrary_update(
    engine: &Engine,
    wf: &Workflow,
    choice: u8,
    target: usize,
) -> Option<Update> {
    let k = wf.active()?;
    let n = wf.stages.len();
    let st = &wf.stages[k];
    Some(match choice % 6 {
        0 => Update::Continue,
        1 => Update::Refine {
            stage: k,
            fields: vec![],
        },
        2 => {
            let to = *st.carriers.get(target % st.carriers.len())?;
            let _ = engine;
            Update::Transfer {
                stage: k,
                from: None,
                to,
            }
        }
        3 if k + 1 < n => Update::Promote {
            from: k,
            to: k + 1 + target % (n - k - 1),
        },
        4 => Update::Repair {
            from: k,
            scope: RepairScope::Suffix,
        },
        5 => Update::Repair {
            from: 0,
            scope: RepairScope::Global,
        },
        _ => Update::Continue,
    })
}

/// An evidence packet from JSON text, checked against the engine's schema.
pub fn read_packet(engine: &Engine, text: String) -> contextflow::lang::Evidence {
    contextflow::evidence::from_source(
        &SourceFile::new("p.json", text),
        &engine.schema,
        &engine.ontology,
    )
    .expect("packet checks")
}

pub fn plan_view(engine: &Engine) -> PlanView {
    Planner::new(sink_workflow(engine)).view()
}

pub fn obs(engine: &Engine, dets: &[(&str, f64, f64)], region: &str) -> Observation {
    let l = |s: &str| engine.ontology.lookup(s).expect("label");
    Observation {
        detections: dets
            .iter()
            .map(|(n, d, c)| Detection {
                label: l(n),
                distance: *d,
                bearing: 0.0,
                confidence: *c,
            })
            .collect(),
        region: Some(l(region)),
        position: None,
        summary: String::new(),
    }
}

pub fn anchor_conf(engine: &Engine, ev: &contextflow::lang::Evidence, label: &str) -> Option<f64> {
    let json = contextflow::evidence::to_json(ev, &engine.schema, &engine.ontology);
    json["anchors"][label]["confidence"].as_f64()
}

/// A scripted stream of observations and executor reports, as a harness
/// would feed them, for determinism checks.
pub fn run_scripted(engine: &Engine, threaded: bool, latency: u32) -> Vec<u8> {
    let cfg = SessionConfig {
        monitor: MonitorConfig {
            latency,
            ..MonitorConfig::default()
        },
        threaded,
    };
    let mut s =
        Session::new(engine, sink_workflow(engine), LoggingPort::default(), cfg).expect("session");
    let buf = SharedBuf::default();
    s.record_to(Box::new(buf.clone()), serde_json::Value::Null)
        .expect("header");
    for step in 0..80u32 {
        let (dets, region): (Vec<(&str, f64, f64)>, &str) = match step {
            0..=9 => (vec![("door", 1.5, 0.7)], "closet"),
            10..=29 => (
                vec![("double_doors", 8.0 - step as f64 * 0.25, 0.8)],
                "hallway",
            ),
            30..=49 => (vec![], "bathroom"),
            _ => (
                vec![("sink", (3.0 - (step - 50) as f64 * 0.1).max(0.5), 0.85)],
                "bathroom",
            ),
        };
        s.port.report = ExecutorReport {
            status: ExecStatus::Running,
            progress: (step % 30) as f64 / 30.0,
            confidence: 0.8,
            recovering: false,
        };
        let o = s
            .step(step, Some(obs(engine, &dets, region)))
            .expect("step");
        if o.stop {
            break;
        }
    }
    let (_, _, _) = s.finish();
    buf.bytes()
}

/// A scratch folder, removed when the guard drops.
pub fn temp_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("contextflow-test-{tag}-"))
        .tempdir()
        .expect("temp dir")
}

/// The engine with the shipped rules edited by `edit` (a rule-file edit, as
/// a user would make it).
pub fn engine_with(edit: impl FnOnce(&mut contextflow::rules::RuleSet)) -> Engine {
    let mut rules =
        contextflow::rules::RuleSet::load(&root().join("rules/default.yaml")).expect("rules load");
    edit(&mut rules);
    Engine::new(schema(), ontology(), &rules).expect("edited rules compile")
}

pub fn decide_on(engine: &Engine, dsl: &str, packet: &str) -> (String, Update) {
    decide_believing(engine, dsl, packet, None)
}

/// [`decide_on`] with the stage belief's view beside the packet.
pub fn decide_believing(
    engine: &Engine,
    dsl: &str,
    packet: &str,
    belief: Option<&contextflow::runtime::BeliefView>,
) -> (String, Update) {
    let wf = Workflow::from_source(
        &SourceFile::new("t.cf", dsl),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let ev = contextflow::evidence::from_str("p.json", packet, &engine.schema, &engine.ontology)
        .expect("packet reads");
    let d = engine.decide_with(&wf, &ev, belief);
    let row = d
        .row
        .map(|r| engine.table.rows[r].id.clone())
        .unwrap_or_default();
    (row, d.update)
}

/// The shipped rules with the `handoff` row renamed: the same decisions
/// under another row id, so another digest.
pub fn renamed_handoff_rules(new_id: &str) -> contextflow::RuleSet {
    let text = std::fs::read_to_string(root().join("rules/default.yaml")).expect("rules");
    contextflow::RuleSet::from_sources(vec![SourceFile::new(
        "renamed.yaml",
        text.replace("  - id: handoff\n", &format!("  - id: {new_id}\n")),
    )])
    .expect("renamed rules parse")
}

/// The sink workflow's first packet with the host moved `metres`.
pub fn moved_packet(engine: &Engine, metres: f64, extra: &str) -> contextflow::lang::Evidence {
    read_packet(
        engine,
        format!(r#"{{"travelled": {metres}, "region": "closet"{extra}}}"#),
    )
}

/// A trace sink in memory that the test keeps a handle on while the session
/// owns the writer.
#[derive(Clone, Default)]
pub struct SharedBuf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl SharedBuf {
    pub fn bytes(&self) -> Vec<u8> {
        self.0.lock().expect("lock").clone()
    }
}

impl Write for SharedBuf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().expect("lock").extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

//! The alignment runtime on hand-made evidence: decision sequences and plan
//! diffs pinned per misalignment case, planner invariants, the monitor,
//! traces (including a crash mid-write) and replay against edited rules.

mod common;

use common::*;
use contextflow::contract::{StageStatus, Workflow};
use contextflow::decide::{Engine, Update, UpdateKind};
use contextflow::diag::SourceFile;
use contextflow::rules::RepairScope;
use contextflow::runtime::events::{Detection, Observation, PlanView, StepEvents};
use contextflow::runtime::fixture::{self, FollowedStep};
use contextflow::runtime::monitor::{Monitor, MonitorConfig};
use contextflow::runtime::planner::Planner;
use contextflow::runtime::port::{ExecStatus, ExecutorReport, LoggingPort};
use contextflow::runtime::replay;
use contextflow::runtime::session::{Session, SessionConfig};
use contextflow::runtime::trace;
use proptest::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

const CASES: [&str; 5] = [
    "normal_progress",
    "unsupported_handoff",
    "stage_lock",
    "executor_context_mismatch",
    "over_scoped_repair",
];

fn fixture_path(name: &str) -> PathBuf {
    root().join(format!("tests/fixtures/runtime/{name}.json"))
}

fn sink_workflow(engine: &Engine) -> Workflow {
    Workflow::load(
        &root().join("contracts/examples/sink_trace.cf"),
        &engine.schema,
        &engine.ontology,
    )
    .expect("example")
}

/// Follows a fixture, writing the trace into `trace_out` when given.
fn follow(engine: &Engine, name: &str, trace_out: Option<&Path>) -> Vec<FollowedStep> {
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

#[test]
fn each_case_produces_its_pinned_decisions_and_plan_diffs() {
    let engine = engine();
    for name in CASES {
        let rows = follow(&engine, name, None);
        insta::assert_snapshot!(format!("runtime_{name}"), fixture::render(&rows));
    }
}

#[test]
fn each_case_shows_its_update() {
    let engine = engine();
    let fired = |name| {
        follow(&engine, name, None)
            .into_iter()
            .map(|r| r.fired)
            .collect::<Vec<_>>()
    };
    let normal = fired("normal_progress");
    assert!(
        normal.iter().all(
            |f| ["otherwise_continue", "handoff", "complete_at_endpoint"].contains(&f.as_str())
        ),
        "{normal:?}"
    );
    assert!(fired("unsupported_handoff").contains(&"unsupported_handoff_block".to_string()));
    assert!(fired("unsupported_handoff").contains(&"unsupported_handoff_refine".to_string()));
    assert_eq!(
        fired("stage_lock")
            .iter()
            .filter(|f| *f == "stage_lock")
            .count(),
        2
    );
    assert!(fired("executor_context_mismatch").contains(&"executor_unfit".to_string()));
    let repair = follow(&engine, "over_scoped_repair", None);
    let r = repair
        .iter()
        .find(|r| r.fired == "suffix_repair")
        .expect("a suffix repair");
    let diff = r.plan_diff.as_ref().expect("diff");
    assert_eq!(diff.retained_prefix, vec!["C1", "C2"]);
    assert!(
        diff.changes
            .iter()
            .all(|c| c.stage != "C1" && c.stage != "C2"),
        "prefix untouched: {diff:?}"
    );
    // Every case ends with the terminal stage accepted.
    for name in CASES {
        assert_eq!(
            follow(&engine, name, None)
                .last()
                .map(|r| r.fired.clone())
                .as_deref(),
            Some("complete_at_endpoint"),
            "{name}"
        );
    }
}

// ---------------------------------------------------------------- planner invariants

fn arbitrary_update(engine: &Engine, wf: &Workflow, choice: u8, target: usize) -> Option<Update> {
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn planner_invariants_hold_for_any_update_sequence(ops in proptest::collection::vec((0u8..6, 0usize..8), 1..30)) {
        let engine = engine();
        let mut planner = Planner::new(sink_workflow(&engine));
        for (step, (choice, target)) in ops.into_iter().enumerate() {
            let before = planner.workflow.clone();
            let Some(active) = before.active() else { break };
            let Some(u) = arbitrary_update(&engine, &before, choice, target) else { continue };
            let applied = planner.apply(&engine, &u, false, step as u32, &[]);
            let after = &planner.workflow;
            prop_assert_eq!(after.stages.len(), before.stages.len());
            match &u {
                Update::Repair { from, scope: RepairScope::Suffix } => {
                    // The completed prefix is untouched, to the letter.
                    prop_assert_eq!(&after.stages[..*from], &before.stages[..*from]);
                    prop_assert_eq!(after.active(), Some(*from));
                }
                Update::Transfer { stage, to, .. } => {
                    for (a, b) in after.stages.iter().zip(&before.stages) {
                        prop_assert_eq!(&a.goal, &b.goal);
                        prop_assert_eq!(&a.handoff, &b.handoff);
                        prop_assert_eq!(a.status, b.status);
                    }
                    prop_assert_eq!(planner.assignment, Some(*to));
                    prop_assert_eq!(after.active(), Some(*stage));
                }
                Update::Promote { to, .. } => {
                    let new_active = after.active().expect("a stage stays active");
                    prop_assert!(new_active > active, "promote moved {} -> {}", active, new_active);
                    prop_assert_eq!(new_active, *to);
                    for s in &after.stages[..new_active] {
                        prop_assert!(matches!(s.status, StageStatus::Done | StageStatus::Partial), "skipped stages are closed");
                    }
                }
                Update::Refine { stage, .. } => {
                    for (i, (a, b)) in after.stages.iter().zip(&before.stages).enumerate() {
                        if i != *stage { prop_assert_eq!(a, b); }
                    }
                }
                Update::Continue => {
                    prop_assert_eq!(after, &before);
                    prop_assert!(applied.diff.is_empty());
                }
                _ => {}
            }
        }
    }
}

// ---------------------------------------------------------------- monitor

/// An evidence packet from JSON text, checked against the engine's schema.
fn read_packet(engine: &Engine, text: String) -> contextflow::lang::eval::Evidence {
    contextflow::evidence::from_source(
        &SourceFile::new("p.json", text),
        &engine.schema,
        &engine.ontology,
    )
    .expect("packet checks")
}

fn plan_view(engine: &Engine) -> PlanView {
    Planner::new(sink_workflow(engine)).view()
}

fn obs(engine: &Engine, dets: &[(&str, f64, f64)], region: &str) -> Observation {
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

fn anchor_conf(
    engine: &Engine,
    ev: &contextflow::lang::eval::Evidence,
    label: &str,
) -> Option<f64> {
    let json = contextflow::evidence::to_json(ev, &engine.schema, &engine.ontology);
    json["anchors"][label]["confidence"].as_f64()
}

#[test]
fn monitor_builds_and_decays_anchor_confidence() {
    let engine = engine();
    let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
    let mut confs = vec![];
    for step in 0..5 {
        let p = m.ingest(StepEvents {
            step,
            observation: Some(obs(&engine, &[("sink", 3.0, 0.8)], "bathroom")),
            plan: (step == 0).then(|| plan_view(&engine)),
            ..StepEvents::default()
        });
        confs.push(anchor_conf(&engine, &p.evidence, "sink").expect("tracked"));
    }
    assert!(
        confs.windows(2).all(|w| w[1] > w[0]),
        "confidence builds: {confs:?}"
    );
    assert!(confs[4] < 0.8 && confs[4] > 0.7);
    let mut unseen = vec![];
    for step in 5..60 {
        let p = m.ingest(StepEvents {
            step,
            observation: Some(obs(&engine, &[], "bathroom")),
            ..StepEvents::default()
        });
        unseen.push(anchor_conf(&engine, &p.evidence, "sink"));
    }
    assert!(unseen[0].expect("still tracked") < confs[4]);
    assert_eq!(
        unseen.last().copied().flatten(),
        None,
        "forgotten once below the floor"
    );
    // Long-term memory still remembers it.
    let p = m.ingest(StepEvents {
        step: 61,
        ..StepEvents::default()
    });
    let json = contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology);
    assert_eq!(json["memory"]["remembered"], serde_json::json!(["sink"]));
}

#[test]
fn monitor_fitness_falls_when_the_executor_stalls_and_contradictions_follow_failures() {
    let engine = engine();
    let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
    let report = |status, progress| ExecutorReport {
        status,
        progress,
        confidence: 0.9,
        recovering: false,
    };
    let fitness = |p: &contextflow::runtime::events::Packet| {
        contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology)["fitness"]
            .as_f64()
            .unwrap()
    };
    let mut f = vec![];
    for step in 0..10 {
        let p = m.ingest(StepEvents {
            step,
            executor: Some((
                Some(1),
                report(ExecStatus::Running, step as f64 * 0.05),
                step,
            )),
            plan: (step == 0).then(|| plan_view(&engine)),
            ..StepEvents::default()
        });
        f.push(fitness(&p));
    }
    for step in 10..70 {
        let p = m.ingest(StepEvents {
            step,
            executor: Some((Some(1), report(ExecStatus::Running, 0.45), step)),
            ..StepEvents::default()
        });
        f.push(fitness(&p));
    }
    assert!(f[9] > 0.8, "progressing executor is fit: {}", f[9]);
    assert!(f[69] < 0.2, "stalled executor is unfit: {}", f[69]);
    // Sixty steps running without progress count as one failure (a stuck
    // executor never reports failing); it alone is no contradiction.
    let stalled = m.ingest(StepEvents {
        step: 70,
        executor: Some((Some(1), report(ExecStatus::Running, 0.45), 70)),
        ..StepEvents::default()
    });
    let json = contextflow::evidence::to_json(&stalled.evidence, &engine.schema, &engine.ontology);
    assert_eq!(json["memory"]["stage_failures"], 1);
    assert_eq!(json["contradiction"], false);
    // Two failures at the active stage make a contradiction.
    let mut last = None;
    for (i, st) in [ExecStatus::Failed, ExecStatus::Running, ExecStatus::Failed]
        .into_iter()
        .enumerate()
    {
        last = Some(m.ingest(StepEvents {
            step: 71 + i as u32,
            executor: Some((Some(1), report(st, 0.5), 1)),
            ..StepEvents::default()
        }));
    }
    let json = contextflow::evidence::to_json(
        &last.expect("packet").evidence,
        &engine.schema,
        &engine.ontology,
    );
    assert_eq!(json["contradiction"], true);
    assert_eq!(json["memory"]["stage_failures"], 3);
}

#[test]
fn monitor_notes_discoveries_for_later_stages_only() {
    let engine = engine();
    let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
    let mut p = None;
    for step in 0..3 {
        p = Some(m.ingest(StepEvents {
            step,
            observation: Some(obs(
                &engine,
                &[("sink", 4.0, 0.9), ("bed", 2.0, 0.9)],
                "closet",
            )),
            plan: (step == 0).then(|| plan_view(&engine)),
            ..StepEvents::default()
        }));
    }
    let json = contextflow::evidence::to_json(
        &p.expect("packet").evidence,
        &engine.schema,
        &engine.ontology,
    );
    assert_eq!(
        json["discoveries"],
        serde_json::json!(["sink"]),
        "the sink matters to C3/C4; the bed to nothing"
    );
}

/// A scripted stream of observations and executor reports, as a harness
/// would feed them, for determinism checks.
/// A trace sink in memory that the test keeps a handle on while the session
/// owns the writer.
#[derive(Clone, Default)]
struct SharedBuf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl SharedBuf {
    fn bytes(&self) -> Vec<u8> {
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

fn run_scripted(engine: &Engine, threaded: bool, latency: u32) -> Vec<u8> {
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

#[test]
fn threaded_monitor_gives_the_same_trace_as_inline_byte_for_byte() {
    let engine = engine();
    for latency in [0, 1, 3] {
        let inline = run_scripted(&engine, false, latency);
        let threaded = run_scripted(&engine, true, latency);
        assert!(inline.len() > 1000);
        assert_eq!(
            String::from_utf8_lossy(&inline),
            String::from_utf8_lossy(&threaded),
            "latency {latency}"
        );
        assert_eq!(threaded, run_scripted(&engine, true, latency), "repeatable");
    }
    // Latency really delays: the first decision happens `latency` steps in.
    let t = trace::read(&SourceFile::new(
        "t",
        String::from_utf8(run_scripted(&engine, true, 3)).unwrap(),
    ))
    .unwrap();
    assert_eq!((t.records[0].step, t.records[0].packet_step), (3, 0));
    let last = t.records.last().unwrap();
    assert_eq!(
        last.fired.as_deref(),
        Some("complete_at_endpoint"),
        "the scripted run completes"
    );
}

// ---------------------------------------------------------------- traces and replay

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("contextflow-test-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn replay_of_unchanged_rules_reports_nothing() {
    let engine = engine();
    let dir = temp_dir("replay-same");
    for name in CASES {
        let p = dir.join(format!("{name}.jsonl"));
        let rows = follow(&engine, name, Some(&p));
        let t = trace::read(&SourceFile::read(&p).unwrap()).unwrap();
        assert_eq!(t.records.len(), rows.len());
        let r = replay::replay(&engine, &t, "t").expect("replays");
        assert!(r.changes.is_empty(), "{name}: {:?}", r.changes);
    }
}

#[test]
fn editing_one_rule_reports_exactly_the_steps_it_affects() {
    let engine = engine();
    let dir = temp_dir("replay-edit");
    let trace_path = dir.join("stage_lock.jsonl");
    let rows = follow(&engine, "stage_lock", Some(&trace_path));
    let lock_steps: Vec<u32> = rows
        .iter()
        .filter(|r| r.fired == "stage_lock")
        .map(|r| r.step)
        .collect();
    assert_eq!(lock_steps.len(), 2);
    // The edit: stage lock no longer promotes, it continues.
    let rules = std::fs::read_to_string(root().join("rules/default.yaml")).unwrap();
    let edited = rules.replacen(
        "    update: { promote: supported }",
        "    update: continue",
        1,
    );
    assert_ne!(rules, edited);
    let rules_path = dir.join("edited.yaml");
    std::fs::write(&rules_path, edited).unwrap();
    let edited_engine = project()
        .engine(Some(&rules_path))
        .expect("edited rules compile");
    let t = trace::read(&SourceFile::read(&trace_path).unwrap()).unwrap();
    let report = replay::replay(&edited_engine, &t, "t").expect("replays");
    let changed: Vec<u32> = report.changes.iter().map(|c| c.step).collect();
    assert_eq!(changed, lock_steps);
    for c in &report.changes {
        assert_eq!(c.old_row.as_deref(), Some("stage_lock"));
        assert_eq!(c.new_row.as_deref(), Some("stage_lock"));
        assert_eq!(c.new_update.kind(), UpdateKind::Continue);
        assert_eq!(c.old_update.kind(), UpdateKind::Promote);
    }
    // (The CLI gate on the same edit — exit code and side-by-side text — is
    // tested in cli/tests/cli.rs.)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn a_trace_cut_at_any_byte_replays_up_to_its_last_whole_record(cut_frac in 0.0f64..1.0) {
        let engine = engine();
        let dir = temp_dir("truncate");
        let p = dir.join("over_scoped_repair.jsonl");
        if !p.exists() {
            follow(&engine, "over_scoped_repair", Some(&p));
        }
        let full = std::fs::read_to_string(&p).unwrap();
        let header_end = full.find('\n').unwrap() + 1;
        let cut = header_end + ((full.len() - header_end) as f64 * cut_frac) as usize;
        let mut cut = cut.min(full.len());
        while !full.is_char_boundary(cut) { cut -= 1; }
        let text = &full[..cut];
        let whole = text[header_end..].matches('\n').count();
        let t = trace::read(&SourceFile::new("cut.jsonl", text)).expect("a cut trace still reads");
        let ends_clean = text.ends_with('\n') || text.len() == header_end;
        prop_assert!(t.records.len() == whole || (!ends_clean && t.records.len() == whole + 1 && t.truncated.is_none()));
        prop_assert_eq!(t.truncated.is_some(), t.records.len() == whole && !ends_clean);
        let r = replay::replay(&engine, &t, "cut.jsonl").expect("replays");
        prop_assert_eq!(r.records, t.records.len());
        prop_assert!(r.changes.is_empty());
    }
}

/// A long trace is replayed as a stream: the same report as reading it
/// whole, one record in memory at a time, every change counted even past
/// the listed ones.
#[test]
fn streamed_replay_equals_replay_of_the_whole_trace() {
    let engine = engine();
    let dir = temp_dir("stream");
    let p = dir.join("stage_lock.jsonl");
    follow(&engine, "stage_lock", Some(&p));
    let text = std::fs::read_to_string(&p).unwrap();
    let (header, body) = text.split_at(text.find('\n').unwrap() + 1);
    // The same records many times over.
    let long = format!("{header}{}", body.repeat(200));
    let long_path = dir.join("long.jsonl");
    std::fs::write(&long_path, &long).unwrap();
    let whole = trace::read(&SourceFile::new("long.jsonl", long.as_str())).unwrap();
    let a = replay::replay(&engine, &whole, "long.jsonl").unwrap();
    let b = replay::replay_stream(&engine, trace::open(&long_path).unwrap(), "long.jsonl").unwrap();
    assert_eq!(a, b);
    assert_eq!(b.records, whole.records.len());
    assert_eq!(b.records, body.lines().count() * 200);
    // A cut last line is reported by the stream too.
    let cut = &long[..long.len() - 10];
    let mut s = trace::TraceStream::new("cut.jsonl", cut.as_bytes()).unwrap();
    assert_eq!(s.by_ref().filter(|r| r.is_ok()).count(), b.records - 1);
    assert!(s.truncated.is_some());
}

#[test]
fn corrupt_trace_lines_are_reported_with_their_position() {
    let header = |version: u32| {
        format!("{{\"format\":\"contextflow-trace\",\"version\":{version},\"workflow\":\"x\",\"instruction\":null,\"rules\":\"r\",\"latency\":0}}\n")
    };
    let text = format!("{}{{not json}}\n{{}}\n", header(trace::TRACE_VERSION));
    let d = trace::read(&SourceFile::new("bad.jsonl", text)).unwrap_err();
    assert_eq!(d.location.as_ref().unwrap().line, 2);
    insta::assert_snapshot!("trace_corrupt_line", d.to_string());
    let d = trace::read(&SourceFile::new("empty.jsonl", "")).unwrap_err();
    assert_eq!(d.code, "trace");
    // A trace of another version is refused with what to do about it.
    let old = trace::read(&SourceFile::new("old.jsonl", header(1))).unwrap_err();
    let text = old.to_string();
    assert!(text.contains("trace version 1 cannot be read"), "{text}");
    assert!(
        text.contains("an older contextflow wrote it; record the run again"),
        "{text}"
    );
    let new = trace::read(&SourceFile::new(
        "new.jsonl",
        header(trace::TRACE_VERSION + 1),
    ))
    .unwrap_err();
    assert!(
        new.to_string().contains("a newer contextflow wrote it"),
        "{new}"
    );
}

#[test]
fn monitor_counts_transfers_within_a_stage_only() {
    let engine = engine();
    let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
    let rep = ExecutorReport {
        status: ExecStatus::Running,
        progress: 0.1,
        confidence: 0.8,
        recovering: false,
    };
    let transfers = |p: &contextflow::runtime::events::Packet| {
        contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology)["memory"]
            ["stage_transfers"]
            .as_i64()
            .unwrap()
    };
    use contextflow::runtime::events::StageEvent;
    let p = m.ingest(StepEvents {
        step: 0,
        executor: Some((Some(0), rep, 0)),
        plan: Some(plan_view(&engine)),
        stage_events: vec![StageEvent::Activated { stage: 0 }],
        ..StepEvents::default()
    });
    assert_eq!(transfers(&p), 0);
    let p = m.ingest(StepEvents {
        step: 1,
        executor: Some((Some(1), rep, 0)),
        ..StepEvents::default()
    });
    assert_eq!(transfers(&p), 1, "same stage, new carrier");
    // A promotion starts a new stage with its own carrier: not a transfer.
    let p = m.ingest(StepEvents {
        step: 2,
        executor: Some((Some(2), rep, 0)),
        stage_events: vec![StageEvent::Activated { stage: 1 }],
        ..StepEvents::default()
    });
    assert_eq!(transfers(&p), 0);
}

/// A stop stage that expects the kitchen, failing in the hallway: the stage
/// that entered the kitchen is part of the unsupported suffix; failing inside
/// the kitchen, only the stop stage is.
#[test]
fn suffix_repair_reaches_back_to_the_room_the_failing_stage_expects() {
    let engine = engine();
    let wf = Workflow::from_source(
        &SourceFile::new(
            "room.cf",
            r#"workflow room {
  stage S1 {
    goal "exit the bedroom"
    action exit
    target bedroom
    handoff region != bedroom;
    carriers route_nav
    status done
  }
  stage S2 {
    goal "go into the kitchen"
    action enter
    target kitchen
    expected seen(kitchen) or region == kitchen;
    handoff region == kitchen;
    carriers route_nav
    status done
  }
  terminal stage S3 {
    goal "stop at the sink"
    action stop
    target sink
    expected (seen(sink)) and region == kitchen;
    handoff near(sink, 1.0m) and confidence(sink) >= 0.6;
    carriers endpoint_approach, local_search
    status active
  }
}
"#,
        ),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let packet = |region: &str| {
        let text = format!(
            // A sink glimpsed far away earlier: the target is perceived, so
            // two failures are a contradiction to repair, not an exhausted
            // search for something never seen (`unobservable_endpoint`).
            r#"{{"observation": "", "anchors": {{"sink": {{"visible": false, "distance": 7.0, "bearing": 60, "confidence": 0.2}}}}, "progress": 0.1, "stalled_steps": 70, "recovery": "none",
 "discoveries": [], "uncertainty": 0.0, "contradiction": true, "contradicted": ["sink"], "fitness": 0.1,
 "executor": {{"kind": "local_search", "status": "failed", "confidence": 0.2, "steps": 80}},
 "region": "{region}", "memory": {{"remembered": [], "prefix_valid": true, "stage_failures": 2, "stage_steps": 80}}}}"#
        );
        read_packet(&engine, text)
    };
    let in_hall = engine.decide(&wf, &packet("hallway"));
    assert_eq!(
        in_hall.update,
        Update::Repair {
            from: 1,
            scope: RepairScope::Suffix
        }
    );
    let in_kitchen = engine.decide(&wf, &packet("kitchen"));
    assert_eq!(
        in_kitchen.update,
        Update::Repair {
            from: 2,
            scope: RepairScope::Suffix
        }
    );
}

/// "Exit the bedroom … into the bedroom and stop at the bed": the bed of the
/// room still to be left must not promote the frontier past the exit; once
/// out, the other bedroom's bed may.
#[test]
fn evidence_in_the_room_to_leave_does_not_promote_past_the_exit() {
    let engine = engine();
    let wf = Workflow::from_source(
        &SourceFile::new(
            "twin.cf",
            r#"workflow twin {
  stage S1 {
    goal "exit the bedroom"
    action exit
    target bedroom
    handoff region != bedroom;
    carriers route_nav
    status active
  }
  stage S2 {
    goal "go into the bedroom"
    action enter
    target bedroom
    expected seen(bedroom) or region == bedroom;
    handoff region == bedroom;
    carriers route_nav
  }
  terminal stage S3 {
    goal "stop at the bed"
    action stop
    target bed
    expected (seen(bed)) and region == bedroom;
    handoff near(bed, 1.0m) and confidence(bed) >= 0.6;
    carriers endpoint_approach, local_search
  }
}
"#,
        ),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let packet = r#"{"observation": "", "anchors": {"bed": {"visible": true, "distance": 2.0, "bearing": 10, "confidence": 0.9}},
 "progress": 0.2, "stalled_steps": 0, "recovery": "none", "discoveries": [], "uncertainty": 0.0,
 "contradiction": false, "contradicted": [], "fitness": 0.8,
 "executor": {"kind": "route_nav", "status": "running", "confidence": 0.6, "steps": 12},
 "region": "bedroom", "memory": {"remembered": ["bed"], "prefix_valid": true, "stage_failures": 0, "stage_steps": 12}}"#;
    let ev = contextflow::evidence::from_source(
        &SourceFile::new("p.json", packet),
        &engine.schema,
        &engine.ontology,
    )
    .expect("packet checks");
    let d = engine.decide(&wf, &ev);
    assert_eq!(
        d.update,
        Update::Continue,
        "{:?}",
        engine.table.rows[d.row.unwrap()].id
    );
    // Leaving a closet for a bedroom, the bedroom seen through the door does
    // promote: the guard is about twins only.
    let closet = Workflow::from_source(
        &SourceFile::new(
            "closet.cf",
            std::fs::read_to_string(root().join("tests/fixtures/runtime/twin_closet.cf")).unwrap(),
        ),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let seen_room = packet
        .replace(r#""bed": {"#, r#""bedroom": {"#)
        .replace(r#""region": "bedroom""#, r#""region": "closet""#);
    let ev = contextflow::evidence::from_source(
        &SourceFile::new("p.json", seen_room.clone()),
        &engine.schema,
        &engine.ontology,
    )
    .expect("packet checks");
    assert_eq!(
        engine.decide(&closet, &ev).update,
        Update::Promote { from: 0, to: 1 }
    );
    // The same sight from inside the bedroom to be left promotes nothing.
    let inside = seen_room.replace(r#""region": "closet""#, r#""region": "bedroom""#);
    let ev = contextflow::evidence::from_source(
        &SourceFile::new("p.json", inside),
        &engine.schema,
        &engine.ontology,
    )
    .expect("packet checks");
    assert_eq!(engine.decide(&wf, &ev).update, Update::Continue);
}

/// A stop stage whose target perception has never reported, after its
/// carriers failed twice: the search is exhausted, the layer stops where the
/// route ended. The same packet with the target tracked far away, or after
/// one failure only, does not stop.
#[test]
fn an_exhausted_search_for_a_never_seen_target_commits_and_nothing_less_does() {
    let engine = engine();
    let wf = Workflow::from_source(
        &SourceFile::new(
            "endpoint.cf",
            r#"workflow endpoint {
  stage S1 {
    goal "walk down the hall"
    action go_to
    target hallway
    handoff region == hallway;
    carriers route_nav
    status done
  }
  terminal stage S2 {
    goal "stop at the rug"
    action stop
    target rug
    expected seen(rug);
    handoff near(rug, 1.0m) and confidence(rug) >= 0.6;
    carriers endpoint_approach, local_search
    status active
  }
}
"#,
        ),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let packet = |anchors: &str, failures: u32| {
        let text = format!(
            r#"{{"observation": "", "anchors": {{{anchors}}}, "progress": 0.2, "stalled_steps": 0, "recovery": "none",
 "discoveries": [], "uncertainty": 0.0, "contradiction": false, "contradicted": [], "fitness": 0.6,
 "executor": {{"kind": "local_search", "status": "failed", "confidence": 0.3, "steps": 12}},
 "region": "hallway", "memory": {{"remembered": [], "prefix_valid": true, "stage_failures": {failures}, "stage_steps": 30}}}}"#
        );
        read_packet(&engine, text)
    };
    let never_seen = engine.decide(&wf, &packet("", 2));
    assert_eq!(never_seen.update, Update::Complete { stage: 1 });
    let row = never_seen.row.map(|r| engine.table.rows[r].id.as_str());
    assert_eq!(row, Some("unobservable_endpoint"));
    let far = r#""rug": {"visible": true, "distance": 6.0, "bearing": 10, "confidence": 0.5}"#;
    for (label, p) in [
        ("tracked far away", packet(far, 2)),
        ("after one failure", packet("", 1)),
    ] {
        let d = engine.decide(&wf, &p);
        let row = d.row.map(|r| engine.table.rows[r].id.clone());
        assert_ne!(d.update, Update::Complete { stage: 1 }, "{label}: {row:?}");
    }
}

/// The same exhausted search outside the room the stage before entered
/// (the bathroom entered, the agent now in the kitchen) does not stop there:
/// the room is part of what failed, and the suffix is repaired from it.
#[test]
fn an_exhausted_search_outside_the_entered_room_goes_back_instead_of_stopping() {
    let engine = engine();
    let wf = Workflow::from_source(
        &SourceFile::new(
            "endpoint.cf",
            r#"workflow endpoint {
  stage S1 {
    goal "go into the bathroom"
    action enter
    target bathroom
    handoff region == bathroom;
    carriers route_nav
    status done
  }
  terminal stage S2 {
    goal "stop at the sink"
    action stop
    target sink
    expected seen(sink) and region == bathroom;
    handoff near(sink, 1.0m) and confidence(sink) >= 0.6 and place == bathroom;
    carriers endpoint_approach, local_search
    status active
  }
}
"#,
        ),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let packet = |region: &str| {
        let text = format!(
            r#"{{"observation": "", "anchors": {{}}, "progress": 0.2, "stalled_steps": 0, "recovery": "none",
 "discoveries": [], "uncertainty": 0.0, "contradiction": true, "contradicted": [], "fitness": 0.6,
 "executor": {{"kind": "local_search", "status": "failed", "confidence": 0.3, "steps": 12}},
 "region": "{region}", "place": "{region}", "memory": {{"remembered": [], "prefix_valid": true, "stage_failures": 2, "stage_steps": 30}}}}"#
        );
        read_packet(&engine, text)
    };
    let row = |d: &contextflow::decide::Decision| d.row.map(|r| engine.table.rows[r].id.clone());
    let inside = engine.decide(&wf, &packet("bathroom"));
    assert_eq!(
        inside.update,
        Update::Complete { stage: 1 },
        "{:?}",
        row(&inside)
    );
    let outside = engine.decide(&wf, &packet("kitchen"));
    assert_eq!(row(&outside).as_deref(), Some("suffix_repair_room_lost"));
    assert!(
        matches!(outside.update, Update::Repair { from: 0, .. }),
        "{:?}",
        outside.update
    );
}

/// The engine with the shipped rules edited by `edit` (a rule-file edit, as
/// a user would make it).
fn engine_with(edit: impl FnOnce(&mut contextflow::rules::RuleSet)) -> Engine {
    let mut rules =
        contextflow::rules::RuleSet::load(&root().join("rules/default.yaml")).expect("rules load");
    edit(&mut rules);
    Engine::new(schema(), ontology(), &rules).expect("edited rules compile")
}

fn decide_on(engine: &Engine, dsl: &str, packet: &str) -> (String, Update) {
    let wf = Workflow::from_source(
        &SourceFile::new("t.cf", dsl),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow checks");
    let ev = contextflow::evidence::from_str("p.json", packet, &engine.schema, &engine.ontology)
        .expect("packet reads");
    let d = engine.decide(&wf, &ev);
    let row = d
        .row
        .map(|r| engine.table.rows[r].id.clone())
        .unwrap_or_default();
    (row, d.update)
}

/// Where a suffix repair starts is a rule row's choice, from the context it
/// tests (`active.room_lost`), not code behind the table: without the row the
/// same evidence repairs from the active stage.
#[test]
fn where_a_repair_starts_is_chosen_by_a_rule_row() {
    let dsl = r#"workflow kitchen_search {
  stage S1 { goal "enter the kitchen" action enter target kitchen
    expected region == kitchen; handoff region == kitchen; carriers route_nav status done }
  terminal stage S2 { goal "find the sink" action search target sink
    expected seen(sink) and region == kitchen; handoff near(sink, 1.0m); carriers local_search, route_nav status active }
}"#;
    // In the hallway, the search contradicted twice: the kitchen is lost too.
    let packet = r#"{"region": "hallway", "contradiction": true, "contradicted": ["sink"],
        "memory": {"prefix_valid": true}}"#;
    let shipped = engine();
    let (row, update) = decide_on(&shipped, dsl, packet);
    assert_eq!(row, "suffix_repair_room_lost");
    assert_eq!(
        update,
        Update::Repair {
            from: 0,
            scope: RepairScope::Suffix
        }
    );
    let explained = {
        let wf = Workflow::from_source(
            &SourceFile::new("t.cf", dsl),
            &shipped.schema,
            &shipped.ontology,
        )
        .expect("workflow");
        let ev =
            contextflow::evidence::from_str("p.json", packet, &shipped.schema, &shipped.ontology)
                .expect("packet");
        shipped.explain(&wf, &ev, &shipped.decide(&wf, &ev))
    };
    let room_lost = explained
        .context
        .iter()
        .find(|c| c.name == "active.room_lost")
        .expect("in the context");
    assert_eq!(room_lost.value.to_string(), "true");
    let edited = engine_with(|r| r.rows.retain(|row| row.id != "suffix_repair_room_lost"));
    let (row, update) = decide_on(&edited, dsl, packet);
    assert_eq!(row, "suffix_repair");
    assert_eq!(
        update,
        Update::Repair {
            from: 1,
            scope: RepairScope::Suffix
        }
    );
}

/// Not promoting past an exit that has not happened is a rule row's
/// condition (`downstream.past_exit`): in the first bedroom, "... into the
/// bedroom" is supported by what is seen, and only the row holds it back.
#[test]
fn stage_lock_past_an_exit_is_held_back_by_a_rule_row() {
    let dsl = r#"workflow two_bedrooms {
  stage S1 { goal "exit the bedroom" action exit target bedroom
    expected region == bedroom; handoff region != bedroom; carriers route_nav status active }
  stage S2 { goal "walk down the hallway" action go_to target hallway
    expected region == hallway; handoff region == hallway; carriers route_nav }
  terminal stage S3 { goal "stop in the bedroom" action stop target bedroom
    expected region == bedroom; handoff region == bedroom and executor.status == succeeded; carriers route_nav }
}"#;
    let packet = r#"{"region": "bedroom", "executor": {"kind": "route_nav", "status": "running", "steps": 3}}"#;
    let (row, update) = decide_on(&engine(), dsl, packet);
    assert_ne!(row, "stage_lock", "{update:?}");
    assert_eq!(update, Update::Continue);
    let edited = engine_with(|r| {
        for row in r.rows.iter_mut().filter(|row| row.id == "stage_lock") {
            row.conds.retain(|c| c.factor != "supported_past_exit");
        }
    });
    let (row, update) = decide_on(&edited, dsl, packet);
    assert_eq!(row, "stage_lock");
    assert_eq!(update, Update::Promote { from: 0, to: 2 });
}

/// A stage whose executor claims success again after two failures to
/// ground it is advanced by its own row, and one failure is not enough: the
/// layer checks a claim once before it takes the executor's word.
#[test]
fn a_claim_that_failed_to_ground_twice_is_advanced_by_its_own_row() {
    let dsl = r#"workflow banister {
  stage S1 { goal "walk past the banister" action pass target banister
    expected seen(banister); handoff remembered(banister) and not seen(banister); carriers route_nav status active }
  terminal stage S2 { goal "stop at the mirror" action stop target mirror
    expected seen(mirror); handoff near(mirror, 1.0m); carriers endpoint_approach, local_search }
}"#;
    // Seen once, far off: the target is perceived, so this is no
    // unobservable handoff; two failures are a contradiction too.
    let packet = |failures: u32| {
        format!(
            r#"{{"region": "hallway", "executor": {{"kind": "route_nav", "status": "succeeded", "steps": 40}},
            "anchors": {{"banister": {{"visible": true, "distance": 5.0, "bearing": 0, "confidence": 0.4, "held": 1}}}},
            "contradiction": {}, "memory": {{"prefix_valid": true, "stage_failures": {failures}}}}}"#,
            failures >= 2
        )
    };
    let (row, update) = decide_on(&engine(), dsl, &packet(2));
    assert_eq!(row, "repeated_claim_handoff");
    assert_eq!(update, Update::Promote { from: 0, to: 1 });
    let (row, update) = decide_on(&engine(), dsl, &packet(1));
    assert_ne!(row, "repeated_claim_handoff");
    assert_ne!(update, Update::Promote { from: 0, to: 1 }, "{row}");
}

/// The monitor's place moves only when readings of another room outweigh the
/// current one by the margin, counts visits, and says when the place differs
/// from the one the active stage began in; a contract can test all of it.
#[test]
fn the_place_holds_through_flicker_and_counts_visits() {
    let engine = engine();
    let cfg = MonitorConfig {
        place_margin: 3,
        ..MonitorConfig::default()
    };
    let mut m = Monitor::new(&engine.schema, &engine.ontology, cfg);
    let readings = [
        "bedroom", "bedroom", "hallway", "bedroom", "hallway", "hallway", "bedroom", "hallway",
        "hallway", "hallway", "hallway",
    ];
    let mut seen = vec![];
    for (step, r) in readings.iter().enumerate() {
        // A sink in view on the last step: remembered with the place it was seen from.
        let dets: &[(&str, f64, f64)] = if step + 1 == readings.len() {
            &[("sink", 2.0, 0.9)]
        } else {
            &[]
        };
        let p = m.ingest(StepEvents {
            step: step as u32,
            observation: Some(obs(&engine, dets, r)),
            plan: (step == 0).then(|| plan_view(&engine)),
            ..StepEvents::default()
        });
        let json = contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology);
        seen.push((
            json["place"].as_str().unwrap_or("-").to_string(),
            json["place_visits"].as_f64().unwrap_or(-1.0),
            json["place_changed"].as_bool().unwrap_or(false),
        ));
    }
    let places: Vec<&str> = seen.iter().map(|s| s.0.as_str()).collect();
    // Net hallway readings over the bedroom from step 2: 1, 0, 1, 2, 1, 2, 3:
    // the place moves at step 8.
    assert_eq!(&places[..8], &["bedroom"; 8]);
    assert_eq!(&places[8..], &["hallway"; 3]);
    assert_eq!(seen[7].1, 0.0);
    assert_eq!(seen[8].1, 1.0);
    assert!(!seen[7].2 && seen[8].2, "changed since the stage began");
    let sink = engine.ontology.lookup("sink").expect("sink");
    let hallway = engine.ontology.lookup("hallway").expect("hallway");
    let d = m.memory.long.discovered.iter().find(|d| d.label == sink);
    assert_eq!(d.and_then(|d| d.place), Some((hallway, 1)));
    let names = |l| engine.ontology.name(l).to_string();
    let cue = &m.memory.by_label(sink, &names)[0];
    assert!(
        cue.text.ends_with("from the hallway (place 1)"),
        "{}",
        cue.text
    );
    // A contract reads them like any other field.
    let dsl = r#"workflow w {
  stage S1 { goal "exit the bedroom" action exit target bedroom
    handoff place != bedroom and place_visits >= 1 and place_changed; carriers route_nav status active }
  terminal stage S2 { goal "stop" action stop handoff executor.status == succeeded; carriers endpoint_approach }
}"#;
    let packet =
        r#"{"place": "hallway", "place_visits": 1, "place_changed": true, "place_held": 1}"#;
    let (row, update) = decide_on(&engine, dsl, packet);
    assert_eq!(
        (row.as_str(), update),
        ("handoff", Update::Promote { from: 0, to: 1 })
    );
}

/// With the host's positions, walking back into the room left is a revisit
/// (and the instantiator's "exit the bedroom … into the bedroom" stage does
/// not hand on there); another room of the kind is not.
#[test]
fn a_room_walked_back_into_is_a_revisit_by_position() {
    let engine = engine();
    let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
    // Bedroom along x 0..2, the hall 3..5, then back to x 1 (margin 3).
    let walk: [(&str, f64); 12] = [
        ("bedroom", 0.0),
        ("bedroom", 1.0),
        ("bedroom", 2.0),
        ("hallway", 3.0),
        ("hallway", 3.5),
        ("hallway", 4.0),
        ("hallway", 5.0),
        ("bedroom", 3.0),
        ("bedroom", 2.5),
        ("bedroom", 2.0),
        ("bedroom", 1.5),
        ("bedroom", 1.0),
    ];
    let mut revisited = vec![];
    for (step, (r, x)) in walk.iter().enumerate() {
        let p = m.ingest(StepEvents {
            step: step as u32,
            observation: Some(Observation {
                position: Some([*x, 0.0]),
                ..obs(&engine, &[], r)
            }),
            plan: (step == 0).then(|| plan_view(&engine)),
            ..StepEvents::default()
        });
        let json = contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology);
        revisited.push(json["place_revisited"].as_bool().expect("published"));
    }
    // The hall is entered at step 5 (three net readings) and is new; the
    // bedroom again at step 9, standing where the agent stood at step 2.
    assert_eq!(revisited, [vec![false; 9], vec![true; 3]].concat());
    let wf = contextflow::instantiate::offline::OfflineInstantiator::new(
        &engine.schema,
        &engine.ontology,
    )
    .instantiate(
        "Exit the bedroom and walk down the hallway. Enter the bedroom and stop at the bed.",
    )
    .expect("instantiates")
    .workflow;
    let enter = wf
        .stages
        .iter()
        .find(|s| s.action.as_deref() == Some("enter"))
        .expect("an enter stage");
    assert!(
        enter.handoff.source.ends_with("and not place_revisited"),
        "{}",
        enter.handoff.source
    );
}

/// Two bedrooms joined by double doors read "bedroom" on both sides: with
/// the host's positions, walking through the doors is a new place
/// (`place_through_door`), and the instantiated "exit the bedroom" hands
/// on there; walking into the doorway and back is not a passage.
#[test]
fn through_double_doors_into_another_bedroom_the_exit_hands_on() {
    let engine = engine();
    let wf = contextflow::instantiate::offline::OfflineInstantiator::new(
        &engine.schema,
        &engine.ontology,
    )
    .instantiate("Exit the bedroom through the double doors. Stop at the mirror.")
    .expect("instantiates")
    .workflow;
    let exit = &wf.stages[0];
    assert_eq!(exit.action.as_deref(), Some("exit"));
    // The doors at x = 2; 0.25 m a step, through them, or in and back.
    let through: Vec<f64> = (0..16).map(|i| i as f64 * 0.25).collect();
    let back = [
        0.0, 0.5, 1.0, 1.5, 1.75, 2.0, 1.75, 1.5, 1.0, 0.75, 0.5, 0.25,
    ];
    for (xs, passes) in [(&through[..], true), (&back[..], false)] {
        let mut m = Monitor::new(&engine.schema, &engine.ontology, MonitorConfig::default());
        let mut handed_on_at = None;
        for (step, x) in xs.iter().enumerate() {
            let dets: Vec<(&str, f64, f64)> = if *x <= 2.0 {
                vec![("double_doors", 2.0 - x, 0.9)]
            } else {
                vec![]
            };
            let p = m.ingest(StepEvents {
                step: step as u32,
                observation: Some(Observation {
                    position: Some([*x, 0.0]),
                    ..obs(&engine, &dets, "bedroom")
                }),
                plan: (step == 0).then(|| plan_view(&engine)),
                ..StepEvents::default()
            });
            let json =
                contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology);
            let in_new_place = json["place_through_door"].as_bool().expect("published");
            let held = exit.handoff.ir.eval_bool(&p.evidence, &Default::default());
            assert_eq!(held, in_new_place, "step {step}: {}", exit.handoff.source);
            if held && handed_on_at.is_none() {
                handed_on_at = Some(step);
            }
        }
        // 1 m past the doorway (x = 3) is where the passage is judged.
        assert_eq!(handed_on_at, passes.then_some(12), "{xs:?}");
    }
}

/// Trace v3 leaves out what the record before said; read back, every
/// record must be the whole record: what `explain` says of the decision,
/// in the workflow it was taken in. Each packet is fed twice, so that
/// whole records repeat and the writer has something to leave out.
#[test]
fn a_trace_read_back_is_whole_record_by_record() {
    use contextflow::runtime::trace::StageState;
    let engine = engine();
    for name in CASES {
        let seq = fixture::read(&fixture_path(name), &engine).expect("fixture reads");
        let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology).expect("wf");
        let mut s = Session::without_monitor(&engine, wf, LoggingPort::default());
        let buf = SharedBuf::default();
        s.record_to(Box::new(buf.clone()), serde_json::Value::Null)
            .expect("header");
        let mut expected = vec![];
        let mut step = 0;
        'feed: for p in &seq.packets {
            for _ in 0..2 {
                let mut p = p.clone();
                p.step = step;
                step += 1;
                let wf = s.planner.workflow.clone();
                let o = s.decide_on(p.step, &p).expect("decide");
                // The decision as the session took it: with its belief.
                let d = engine.decide_with(&wf, &p.evidence, s.belief());
                let ex = engine.explain(&wf, &p.evidence, &d);
                if o.decided {
                    let state: Vec<StageState> = wf
                        .stages
                        .iter()
                        .map(|st| StageState {
                            id: st.id.clone(),
                            status: st.status,
                            refined: st.refined,
                        })
                        .collect();
                    let map = |items: &[contextflow::decide::FactorReport]| {
                        items
                            .iter()
                            .map(|f| (f.name.clone(), f.value))
                            .collect::<std::collections::BTreeMap<_, _>>()
                    };
                    expected.push((
                        p.step,
                        state,
                        contextflow::evidence::to_json(
                            &p.evidence,
                            &engine.schema,
                            &engine.ontology,
                        ),
                        map(&ex.context),
                        map(&ex.factors),
                        ex.rows_tried
                            .iter()
                            .map(|r| (r.row.clone(), r.matched, r.failed.clone()))
                            .collect::<Vec<_>>(),
                        ex.fired.clone(),
                        ex.update.clone(),
                        ex.explanation.clone(),
                        ex.active.clone(),
                    ));
                }
                if o.stop {
                    break 'feed;
                }
            }
        }
        let text = String::from_utf8(buf.bytes()).expect("utf-8");
        // Something was left out: the repeated packets' records are short.
        let lines: Vec<&str> = text.lines().skip(1).collect();
        assert!(
            lines.iter().any(|l| !l.contains("\"packet\"")),
            "{name}: no record left its packet out"
        );
        let t = trace::read(&SourceFile::new("t.jsonl", text.clone())).expect("reads");
        assert_eq!(t.records.len(), expected.len(), "{name}");
        for (r, e) in t.records.iter().zip(&expected) {
            let got = (
                r.step,
                r.state.clone(),
                r.packet.clone(),
                r.context.clone(),
                r.factors.clone(),
                r.rows_tried
                    .iter()
                    .map(|t| (t.row.clone(), t.matched, t.failed.clone()))
                    .collect::<Vec<_>>(),
                r.fired.clone(),
                r.update.clone(),
                r.explanation.clone(),
                r.active.clone(),
            );
            assert_eq!(&got, e, "{name}, step {}", r.step);
        }
    }
}

/// A record may leave a field out only when one before it gives it.
#[test]
fn a_trace_whose_first_record_leaves_a_field_out_is_refused_at_its_line() {
    let engine = engine();
    let seq = fixture::read(&fixture_path("normal_progress"), &engine).expect("fixture");
    let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology).expect("wf");
    let mut s = Session::without_monitor(&engine, wf, LoggingPort::default());
    let path = std::env::temp_dir().join(format!("cf-omit-{}.jsonl", std::process::id()));
    s.record_to(
        Box::new(std::fs::File::create(&path).expect("create")),
        serde_json::Value::Null,
    )
    .expect("header");
    fixture::follow(&mut s, &seq).expect("follow");
    drop(s);
    let text = std::fs::read_to_string(&path).expect("trace");
    std::fs::remove_file(&path).ok();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut first: serde_json::Value = serde_json::from_str(&lines[1]).expect("record");
    first.as_object_mut().expect("object").remove("factors");
    lines[1] = first.to_string();
    let err =
        trace::read(&SourceFile::new("cut.jsonl", lines.join("\n") + "\n")).expect_err("refused");
    assert_eq!(err.location.as_ref().map(|l| l.line), Some(2));
    assert!(
        err.message.contains("leaves out `factors`"),
        "{}",
        err.message
    );
}

/// The shipped rules with the `handoff` row renamed: the same decisions
/// under another row id, so another digest.
fn renamed_handoff_rules(new_id: &str) -> contextflow::RuleSet {
    let text = std::fs::read_to_string(root().join("rules/default.yaml")).expect("rules");
    contextflow::RuleSet::from_sources(vec![SourceFile::new(
        "renamed.yaml",
        text.replace("  - id: handoff\n", &format!("  - id: {new_id}\n")),
    )])
    .expect("renamed rules parse")
}

#[test]
fn a_session_following_a_live_engine_takes_a_reload_between_two_decisions() {
    let engine = engine();
    let before = engine.table.digest.clone();
    let live = contextflow::LiveEngine::new(engine.clone());
    let seq = fixture::read(&fixture_path("normal_progress"), &engine).expect("fixture");
    let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology).expect("workflow");
    let mut s = Session::without_monitor(&engine, wf, LoggingPort::default());
    s.follow(live.clone());
    let buf = SharedBuf::default();
    s.record_to(Box::new(buf.clone()), serde_json::Value::Null)
        .expect("header");
    let mut rows = vec![];
    for (i, p) in seq.packets.iter().enumerate() {
        if i == 2 {
            // Rules that parse but do not compile (a factor over a field the
            // schema lacks) are refused, and the table in force stays.
            let broken = contextflow::RuleSet::from_sources(vec![SourceFile::new(
                "broken.yaml",
                "version: 1\nname: broken\nhit_policy: first\nfactors:\n  f:\n    expr: no_such_field\nrows:\n  - id: r\n    when: { f: true }\n    update: continue\n    explain: \"x\"\n",
            )])
            .expect("the broken rules parse");
            let errors = live.reload(&broken).expect_err("they do not compile");
            assert!(
                errors
                    .iter()
                    .any(|d| d.location.as_ref().is_some_and(|l| l.file == "broken.yaml")),
                "{errors:?}"
            );
            assert_eq!(live.current().table.digest, before);
            assert!(live
                .reload(&renamed_handoff_rules("handoff_live"))
                .expect("reloads"));
            // The same rules again change nothing and publish nothing.
            let generation = live.generation();
            assert!(!live
                .reload(&renamed_handoff_rules("handoff_live"))
                .expect("reloads"));
            assert_eq!(live.generation(), generation);
        }
        let o = s.decide_on(p.step, p).expect("decides");
        if o.decided {
            rows.push((p.step, o.fired.map(|r| s.engine().table.rows[r].id.clone())));
        }
    }
    let handoffs: Vec<_> = rows
        .iter()
        .filter(|(_, r)| r.as_deref().is_some_and(|r| r.starts_with("handoff")))
        .collect();
    assert_eq!(handoffs.len(), 3, "{rows:?}");
    assert_eq!(
        handoffs[0].1.as_deref(),
        Some("handoff"),
        "before the reload"
    );
    assert!(handoffs[1..]
        .iter()
        .all(|(_, r)| r.as_deref() == Some("handoff_live")));
    // Read back, each record names the rule set that decided it, and the
    // rows tried are worded from that rule set's rows.
    drop(s);
    let src = SourceFile::new("live.jsonl", String::from_utf8(buf.bytes()).expect("utf-8"));
    let t = trace::read(&src).expect("trace reads");
    assert_eq!(t.header.digest.as_deref(), Some(before.as_str()));
    let after = live.current().table.digest.clone();
    assert_eq!(t.records[0].digest.as_deref(), Some(before.as_str()));
    assert_eq!(
        t.records.last().and_then(|r| r.digest.as_deref()),
        Some(after.as_str())
    );
    for r in &t.records {
        let last_tried = r.rows_tried.last().map(|x| x.row.clone());
        assert_eq!(last_tried, r.fired, "step {}", r.step);
    }
    let report = replay::replay(&live.current(), &t, "live.jsonl").expect("replays");
    assert_eq!(report.segments.len(), 2);
    assert_eq!(
        report.changed, 1,
        "only the first handoff was decided by the old row id"
    );
    assert!(report.segments[1].replayed_with);
}

// ---------------------------------------------------------------- stage belief

use contextflow::runtime::belief::{BeliefConfig, BeliefSources, StageBelief};

/// The sink workflow's first packet with the host moved `metres`.
fn moved_packet(engine: &Engine, metres: f64, extra: &str) -> contextflow::lang::eval::Evidence {
    read_packet(
        engine,
        format!(r#"{{"travelled": {metres}, "region": "closet"{extra}}}"#),
    )
}

#[test]
fn the_belief_walks_stages_on_with_distance_and_sums_to_one() {
    let engine = engine();
    let wf = sink_workflow(&engine);
    let cfg = BeliefConfig {
        sources: BeliefSources::Prior,
        ..BeliefConfig::default()
    };
    let mut b = StageBelief::new(cfg, &engine.schema, &wf);
    let still = b.update(&wf, &moved_packet(&engine, 0.0, "")).clone();
    // Standing still walks nothing: a second look changes nothing.
    assert_eq!(&still, b.update(&wf, &moved_packet(&engine, 0.0, "")));
    let mut last = still.done_p;
    for _ in 0..6 {
        let v = b.update(&wf, &moved_packet(&engine, 2.0, "")).clone();
        assert!((v.p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{:?}", v.p);
        assert!(
            v.done_p >= last,
            "walking on never makes the stage less done"
        );
        assert!(v.downstream_p <= v.done_p);
        assert!((0.0..=1.0).contains(&v.entropy));
        last = v.done_p;
    }
    assert!(
        last > 0.9 && still.done_p < 0.2,
        "12 m walks a short stage out ({} -> {last})",
        still.done_p
    );
}

#[test]
fn a_stage_completed_by_the_planner_carries_no_mass() {
    let engine = engine();
    let mut wf = sink_workflow(&engine);
    let mut b = StageBelief::new(BeliefConfig::default(), &engine.schema, &wf);
    b.update(&wf, &moved_packet(&engine, 0.0, ""));
    wf.stages[0].status = StageStatus::Done;
    wf.stages[1].status = StageStatus::Active;
    let v = b.update(&wf, &moved_packet(&engine, 0.0, ""));
    assert_eq!(v.p[0], 0.0, "{:?}", v.p);
    assert!((v.p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
}

#[test]
fn evidence_for_the_active_handoff_adds_to_the_prior() {
    let engine = engine();
    let wf = sink_workflow(&engine);
    let handoff = wf.stages[0].handoff.source.clone();
    // A packet that meets the first stage's handoff (the sink workflow's
    // first stage leaves the closet).
    let mut met = moved_packet(&engine, 0.5, "");
    let region = engine.schema.bindings.region;
    met.slots[region] =
        contextflow::lang::eval::Val::Sym(engine.ontology.lookup("hallway").unwrap());
    let cx = contextflow::lang::eval::Context::default();
    assert!(
        wf.stages[0].handoff.ir.eval_bool(&met, &cx),
        "the packet meets `{handoff}`"
    );
    let done = |sources| {
        let cfg = BeliefConfig {
            sources,
            ..BeliefConfig::default()
        };
        let mut b = StageBelief::new(cfg, &engine.schema, &wf);
        b.update(&wf, &met).done_p
    };
    assert!(
        done(BeliefSources::Both) > done(BeliefSources::Prior) + 0.05,
        "both {} prior {}",
        done(BeliefSources::Both),
        done(BeliefSources::Prior)
    );
}

#[test]
fn a_traced_belief_replays_identically_and_an_edited_one_is_caught() {
    let engine = engine();
    let dir = temp_dir("belief-replay");
    for name in CASES {
        let p = dir.join(format!("{name}.jsonl"));
        follow(&engine, name, Some(&p));
        let text = std::fs::read_to_string(&p).unwrap();
        let t = trace::read(&SourceFile::new("t", text.clone())).unwrap();
        assert!(
            t.header.belief.is_some(),
            "{name}: the header has the parameters"
        );
        let r = replay::replay(&engine, &t, "t").expect("replays");
        let check = r.belief.expect("a belief was recorded");
        assert_eq!(check.records, t.records.len(), "{name}");
        assert_eq!(check.differ, 0, "{name}: {check:?}");
        // One probability changed by hand is found at its step.
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let k = lines
            .iter()
            .position(|l| l.contains("\"belief\":[") && !l.contains("\"format\""))
            .expect("a record carries the belief");
        let mut v: serde_json::Value = serde_json::from_str(&lines[k]).unwrap();
        let x = v["belief"][0].as_f64().unwrap();
        v["belief"][0] = serde_json::json!(x * 0.5 + 0.01);
        lines[k] = v.to_string();
        let edited = trace::read(&SourceFile::new("t", lines.join("\n") + "\n")).unwrap();
        let r = replay::replay(&engine, &edited, "t").expect("replays");
        assert!(r.belief.unwrap().differ >= 1, "{name}: the edit is caught");
    }
}

#[test]
fn without_a_belief_the_session_decides_as_the_engine_alone_does() {
    let engine = engine();
    let seq = fixture::read(&fixture_path("stage_lock"), &engine).expect("fixture");
    let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology).expect("wf");
    let mut s =
        Session::without_monitor(&engine, wf, LoggingPort::default()).with_belief(BeliefConfig {
            sources: BeliefSources::Off,
            ..BeliefConfig::default()
        });
    for (i, p) in seq.packets.iter().enumerate() {
        let wf = s.planner.workflow.clone();
        let want = engine.decide(&wf, &p.evidence);
        let o = s.decide_on(i as u32, p).expect("decides");
        assert!(s.belief().is_none());
        assert_eq!(o.fired, want.row, "step {i}");
        if o.stop {
            break;
        }
    }
}

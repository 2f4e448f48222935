//! The alignment runtime on hand-made evidence: decision sequences and plan
//! diffs pinned per misalignment case, planner invariants, the monitor,
//! traces (including a crash mid-write) and replay against edited rules.

mod common;

use common::runtime::*;
use common::*;
use contextflow::diag::SourceFile;
use contextflow::rules::RepairScope;
use contextflow::runtime::fixture::{self};
use contextflow::runtime::replay;
use contextflow::runtime::trace;
use contextflow::runtime::Planner;
use contextflow::runtime::StepEvents;
use contextflow::runtime::{ExecStatus, ExecutorReport};
use contextflow::runtime::{Monitor, MonitorConfig};
use contextflow::StageStatus;
use contextflow::{Update, UpdateKind};
use proptest::prelude::*;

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
    let fitness = |p: &contextflow::runtime::Packet| {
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

#[test]
fn replay_of_unchanged_rules_reports_nothing() {
    let engine = engine();
    let scratch = temp_dir("replay-same");
    let dir = scratch.path();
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
    let scratch = temp_dir("replay-edit");
    let dir = scratch.path();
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
        let scratch = temp_dir("truncate");
    let dir = scratch.path();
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
    let scratch = temp_dir("stream");
    let dir = scratch.path();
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

/// A session whose supervisor hands the first stage on whenever the
/// executor claims it, whatever the table says.
fn supervised(
    engine: &contextflow::Engine,
) -> contextflow::Session<'_, contextflow::runtime::LoggingPort> {
    let cfg = contextflow::SessionConfig {
        monitor: MonitorConfig {
            latency: 0,
            ..MonitorConfig::default()
        },
        threaded: false,
    };
    let s = contextflow::Session::new(
        engine,
        sink_workflow(engine),
        contextflow::runtime::LoggingPort::default(),
        cfg,
    )
    .expect("session");
    s.with_supervisor(Box::new(
        |port: &contextflow::runtime::LoggingPort, wf, _| {
            (port.report.status == ExecStatus::Succeeded && wf.active() == Some(0))
                .then_some(Update::Promote { from: 0, to: 1 })
        },
    ))
    .expect("no trace yet")
}

#[test]
fn a_supervisor_overrules_the_table_and_the_outcome_names_no_row() {
    let engine = engine();
    let mut s = supervised(&engine);
    // Running, nothing in view: the table continues, the supervisor agrees.
    let o = s.step(0, Some(obs(&engine, &[], "closet"))).expect("step");
    assert!(o.decided);
    assert_eq!(o.update, Update::Continue);
    assert!(o.fired.is_some(), "the table's own row");
    // A claim the table would not take (its handoff does not hold): taken.
    s.port.report.status = ExecStatus::Succeeded;
    let o = s.step(1, Some(obs(&engine, &[], "closet"))).expect("step");
    assert_eq!(o.update, Update::Promote { from: 0, to: 1 });
    assert_eq!(o.fired, None, "no row chose it");
    assert_eq!(s.planner.workflow.active(), Some(1));
    assert!(
        s.port
            .calls
            .iter()
            .any(|c| c.starts_with("reassign stage #1")),
        "{:?}",
        s.port.calls
    );
    // A supervised session writes no trace, and a traced one takes no supervisor.
    let refused = s
        .record_to(Box::new(std::io::sink()), serde_json::Value::Null)
        .expect_err("no trace");
    assert!(refused.to_string().contains("supervised"), "{refused}");
    let mut traced = contextflow::Session::new(
        &engine,
        sink_workflow(&engine),
        contextflow::runtime::LoggingPort::default(),
        contextflow::SessionConfig::default(),
    )
    .expect("session");
    traced
        .record_to(Box::new(std::io::sink()), serde_json::Value::Null)
        .expect("header");
    assert!(traced.with_supervisor(Box::new(|_, _, _| None)).is_err());
}

/// An executor that ends at its first act after the stage is handed on is
/// seen ending (its report decided on) before the session runs it again:
/// the end of the run it replaced does not count for it.
#[test]
fn a_new_executor_that_ends_at_once_is_seen_before_it_runs_again() {
    let engine = engine();
    let mut s = supervised(&engine);
    s.step(0, Some(obs(&engine, &[], "closet"))).expect("step");
    // The first stage's executor claims and ends.
    s.port.report.status = ExecStatus::Succeeded;
    assert!(!s.executor_turn(false), "an end is seen before a rerun");
    // The claim is taken: the next stage's executor starts...
    s.step(1, Some(obs(&engine, &[], "closet"))).expect("step");
    assert_eq!(s.planner.workflow.active(), Some(1));
    let restarts = |s: &contextflow::Session<'_, contextflow::runtime::LoggingPort>| {
        s.port.calls.iter().filter(|c| *c == "restart").count()
    };
    // ...and ends at its first act: not rerun before a decision sees it.
    assert!(!s.executor_turn(false));
    assert_eq!(restarts(&s), 0);
    let calls = s.port.calls.len();
    s.step(2, Some(obs(&engine, &[], "closet"))).expect("step");
    // Once a decision has seen it end, it runs again, unless that decision
    // handed the stage to a new run itself.
    let reassigned = s.port.calls[calls..]
        .iter()
        .any(|c| c.starts_with("reassign"));
    assert_eq!(s.executor_turn(false), !reassigned);
    assert_eq!(restarts(&s), usize::from(!reassigned));
}

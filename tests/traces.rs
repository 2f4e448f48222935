//! Traces read back whole, refused where they are broken, and a session that
//! follows a live engine across a reload.

mod common;
use common::runtime::*;
use common::*;
use contextflow::diag::SourceFile;
use contextflow::runtime::fixture::{self};
use contextflow::runtime::replay;
use contextflow::runtime::trace;
use contextflow::runtime::LoggingPort;
use contextflow::runtime::Session;
use contextflow::Workflow;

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
                    let map = |items: &[contextflow::FactorReport]| {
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
    let scratch = tempfile::tempdir().expect("temp dir");
    let path = scratch.path().join("omit.jsonl");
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

//! The stage belief: it walks on with distance, carries no mass on completed
//! stages, adds evidence to its prior, replays exactly, and off is the engine
//! alone.

mod common;
use common::runtime::*;
use common::*;
use contextflow::diag::SourceFile;
use contextflow::runtime::fixture::{self};
use contextflow::runtime::replay;
use contextflow::runtime::trace;
use contextflow::runtime::LoggingPort;
use contextflow::runtime::Session;
use contextflow::{StageStatus, Workflow};

// ---------------------------------------------------------------- stage belief

use contextflow::runtime::{BeliefConfig, BeliefSources, StageBelief};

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

/// A walk that lasts `moves` moves of 2 m, then `last`, by an executor of
/// reliability `r` (the R2R world's belief otherwise); `done_p` after each.
fn walk_then(engine: &contextflow::Engine, r: f64, moves: usize, last: &str) -> Vec<f64> {
    let wf = sink_workflow(engine);
    let mut cfg = BeliefConfig::default();
    cfg.reliability.insert("route_nav".into(), r);
    let mut b = StageBelief::new(cfg, &engine.schema, &wf);
    let report = |status: &str, steps: usize| {
        format!(r#", "executor": {{"kind": "route_nav", "status": "{status}", "steps": {steps}}}"#)
    };
    let mut seen = vec![];
    for step in 1..=moves {
        let p = moved_packet(engine, 2.0, &report("running", step));
        seen.push(b.update(&wf, &p).done_p);
    }
    let p = moved_packet(engine, 0.0, &report(last, moves + 1));
    seen.push(b.update(&wf, &p).done_p);
    seen
}

#[test]
fn a_reliable_executor_walking_on_holds_the_belief_back_and_its_claim_moves_it() {
    let engine = engine();
    let reliable = walk_then(&engine, 0.9, 3, "succeeded");
    let chance = walk_then(&engine, 0.5, 3, "succeeded");
    // While it walks, a reliable executor says the stage is not done yet;
    // one whose reports carry nothing says nothing.
    for (r, c) in reliable.iter().zip(&chance).take(3) {
        assert!(
            r + 0.1 < *c,
            "walking: reliable {reliable:?} chance {chance:?}"
        );
    }
    // Its claim then outweighs the walk before it.
    let claimed = *reliable.last().expect("claim");
    assert!(claimed > 0.75, "claim after a reliable walk: {reliable:?}");
    assert!(claimed > reliable[2] + 0.25, "{reliable:?}");
    // A failure is no claim: the walk's doubt stands, where a claim at the
    // same point would have lifted it.
    let failed = walk_then(&engine, 0.9, 3, "failed");
    assert!(
        *failed.last().expect("failure") <= failed[2] + 1e-9,
        "{failed:?}"
    );
}

#[test]
fn a_stalled_walk_lowers_the_trust_in_its_executor() {
    let engine = engine();
    let wf = sink_workflow(&engine);
    let mut cfg = BeliefConfig::default();
    cfg.reliability.insert("route_nav".into(), 0.9);
    let mut b = StageBelief::new(cfg.clone(), &engine.schema, &wf);
    let stalled = |n: u32| {
        moved_packet(
            &engine,
            0.0,
            &format!(
                r#", "stalled_steps": {n}, "executor": {{"kind": "route_nav", "status": "running", "steps": {}}}"#,
                n + 1
            ),
        )
    };
    let before = b.update(&wf, &stalled(0)).trust;
    assert!((before - 0.9).abs() < 1e-9, "{before}");
    let mut after = before;
    for n in 1..=5 {
        after = b.update(&wf, &stalled(n)).trust;
    }
    // One stall, judged once however long it lasts.
    let once = (0.9 * cfg.trust_strength) / (cfg.trust_strength + 1.0);
    assert!(
        (after - once).abs() < 1e-9,
        "{before} -> {after}, expected {once}"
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
    met.slots[region] = contextflow::lang::Val::Sym(engine.ontology.lookup("hallway").unwrap());
    let cx = contextflow::lang::Context::default();
    assert!(
        wf.stages[0].handoff.ir.eval_bool(&met, &cx),
        "the packet meets `{handoff}`"
    );
    // The first stage's expected evidence (`... or region != closet`) holds
    // there too; a handoff read as more telling than it tips the belief.
    let done = |sources| {
        let cfg = BeliefConfig {
            sources,
            handoff_false: 0.1,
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
    let scratch = temp_dir("belief-replay");
    let dir = scratch.path();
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

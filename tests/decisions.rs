//! Decisions the shipped rules take in situations built to show them: transfers,
//! repairs that reach back, stage locks held back, exhausted searches, places
//! and revisits.

mod common;
use common::runtime::*;
use common::*;
use contextflow::diag::SourceFile;
use contextflow::rules::RepairScope;
use contextflow::runtime::{ExecStatus, ExecutorReport};
use contextflow::runtime::{Monitor, MonitorConfig};
use contextflow::runtime::{Observation, StepEvents};
use contextflow::Update;
use contextflow::Workflow;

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
    let transfers = |p: &contextflow::runtime::Packet| {
        contextflow::evidence::to_json(&p.evidence, &engine.schema, &engine.ontology)["memory"]
            ["stage_transfers"]
            .as_i64()
            .unwrap()
    };
    use contextflow::runtime::StageEvent;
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
    let row = |d: &contextflow::Decision| d.row.map(|r| engine.table.rows[r].id.clone());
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

/// The stop stage gets one check fewer: its executor's arrival claim is
/// refined the first time it does not ground, and taken the second.
#[test]
fn a_stop_claimed_again_after_one_failure_completes() {
    let dsl = r#"workflow mirror {
  terminal stage S1 { goal "stop at the mirror" action stop target mirror
    expected seen(mirror); handoff near(mirror, 1.0m); refine near(mirror, 1.0m) and confidence(mirror) >= 0.9;
    carriers endpoint_approach, local_search status active }
}"#;
    let packet = |failures: u32| {
        format!(
            r#"{{"region": "hallway", "executor": {{"kind": "endpoint_approach", "status": "succeeded", "steps": 4}},
            "anchors": {{"mirror": {{"visible": true, "distance": 4.0, "bearing": 0, "confidence": 0.5, "held": 1}}}},
            "memory": {{"prefix_valid": true, "stage_failures": {failures}}}}}"#
        )
    };
    let (row, update) = decide_on(&engine(), dsl, &packet(1));
    assert_eq!(row, "repeated_endpoint_claim");
    assert_eq!(update, Update::Complete { stage: 0 });
    let (row, update) = decide_on(&engine(), dsl, &packet(0));
    assert_eq!(row, "unsupported_handoff_refine", "{update:?}");
}

/// Two stages: walk to `target` (its handoff within 3 m of it), then stop
/// on the executor's word.
fn walk_to_then_stop(target: &str) -> String {
    format!(
        r#"workflow walk {{
  stage S1 {{ goal "walk to the {target}" action go_to target {target}
    expected seen({target}); handoff near({target}, 3m); carriers route_nav status active }}
  terminal stage S2 {{ goal "stop" action stop handoff executor.status == succeeded; carriers endpoint_approach }}
}}"#
    )
}

/// A belief that holds `done_p` on the active stage being done, with
/// `trust` in the packet's executor.
fn believing(done_p: f64, trust: f64) -> contextflow::runtime::BeliefView {
    contextflow::runtime::BeliefView {
        p: vec![1.0 - done_p, done_p],
        done_p,
        downstream_p: 0.0,
        entropy: 0.5,
        trust,
    }
}

/// An executor that gives a stage up where perception has nothing on the
/// stage's target advances the plan only once the stage belief makes the
/// stage more likely done than not; a blocked executor, which did not carry
/// the stage out, never does. A claim there is taken on the posterior, at
/// once when its executor is trusted; an untrusted one's only as a stage
/// given up would be.
#[test]
fn a_stage_given_up_unseen_advances_only_when_the_belief_says_done() {
    let dsl = &walk_to_then_stop("stairs");
    let packet = |status: &str| {
        format!(
            r#"{{"region": "hallway", "executor": {{"kind": "route_nav", "status": "{status}", "steps": 4}},
            "memory": {{"prefix_valid": true}}}}"#
        )
    };
    let promoted = Update::Promote { from: 0, to: 1 };
    let decide = |status: &str, done_p: f64, trust: f64| {
        decide_believing(
            &engine(),
            dsl,
            &packet(status),
            Some(&believing(done_p, trust)),
        )
    };
    assert_eq!(
        decide("succeeded", 0.6, 0.85),
        ("claim_taken".to_string(), promoted.clone())
    );
    for (done_p, trust) in [(0.3, 0.85), (0.3, 0.5)] {
        let (row, update) = decide("succeeded", done_p, trust);
        assert_ne!(update, promoted, "claim at {done_p}, trust {trust}: {row}");
    }
    assert_eq!(
        decide("failed", 0.8, 0.5),
        ("unobservable_failure_late".to_string(), promoted.clone())
    );
    for (status, done_p) in [("failed", 0.2), ("blocked", 0.8), ("blocked", 0.2)] {
        let (row, update) = decide(status, done_p, 0.5);
        assert_ne!(update, promoted, "{status} at {done_p}: {row}");
    }
    // Without a belief `done_p` reads 1: a failure advances as it did before.
    assert_eq!(
        decide_on(&engine(), dsl, &packet("failed")),
        ("unobservable_failure_late".to_string(), promoted)
    );
}

/// A handoff on the layer's own evidence waits for the stage's executor to
/// act. Once it has, it fires when the belief (the executor's walking
/// weighed by its trust) makes the stage done, or when the executor is not
/// trusted enough to wait for; a trusted executor still walking holds it.
#[test]
fn a_handoff_waits_for_a_trusted_executor_and_overrules_an_untrusted_one() {
    let dsl = &walk_to_then_stop("table");
    let packet = |executor: &str| {
        format!(
            r#"{{"region": "hallway", {executor}
            "anchors": {{"table": {{"visible": true, "distance": 2.0, "bearing": 0, "confidence": 0.9, "held": 1}}}},
            "memory": {{"prefix_valid": true}}}}"#
        )
    };
    let at = |steps: u32| {
        packet(&format!(
            r#""executor": {{"kind": "route_nav", "status": "running", "steps": {steps}}},"#
        ))
    };
    let promoted = Update::Promote { from: 0, to: 1 };
    let (row, update) = decide_on(&engine(), dsl, &at(0));
    assert_eq!(update, Update::Continue, "before acting: {row}");
    let decide = |done_p: f64, trust: f64| {
        decide_believing(&engine(), dsl, &at(3), Some(&believing(done_p, trust)))
    };
    assert_eq!(decide(0.9, 0.85), ("handoff".to_string(), promoted.clone()));
    assert_eq!(
        decide(0.3, 0.5),
        ("handoff_over_untrusted".to_string(), promoted.clone())
    );
    let (row, update) = decide(0.3, 0.85);
    assert_eq!(
        update,
        Update::Continue,
        "a trusted executor walks on: {row}"
    );
    // Without a belief nothing is held back.
    assert_eq!(
        decide_on(&engine(), dsl, &at(1)),
        ("handoff".to_string(), promoted.clone())
    );
    assert_eq!(
        decide_on(&engine(), dsl, &packet("")),
        ("handoff".to_string(), promoted)
    );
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
    let wf = contextflow::instantiate::OfflineInstantiator::new(&engine.schema, &engine.ontology)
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
    let wf = contextflow::instantiate::OfflineInstantiator::new(&engine.schema, &engine.ontology)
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

/// Every context variable means what `tests/common/reference.rs` says it
/// means: for each stage of the sink trace active in turn, on every example
/// packet, the engine's context equals the direct interpretation. A variable
/// declared without a stated meaning fails here (not only in `cargo bench`).
#[test]
fn every_context_variable_is_what_its_reference_says() {
    let engine = engine();
    let project = project();
    let rules = project.rules(None).expect("rules");
    let interp = contextflow::rules::Interpreter::new(&rules, &engine.schema, &engine.ontology);
    // The example packet and every packet of the runtime fixtures.
    let mut texts = vec![std::fs::read_to_string(
        root().join("contracts/examples/evidence/sink_search_in_view.json"),
    )
    .expect("example packet")];
    let fixtures = root().join("tests/fixtures/runtime");
    for e in std::fs::read_dir(&fixtures).expect("fixtures") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "json") {
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&p).expect("fixture")).expect("json");
            for packet in v["packets"].as_array().into_iter().flatten() {
                texts.push(packet["packet"].to_string());
            }
        }
    }
    assert!(texts.len() >= 20, "{} packets", texts.len());
    let wf0 = sink_workflow(&engine);
    let mut checked = 0;
    for active in 0..wf0.stages.len() {
        let mut wf = wf0.clone();
        for (i, s) in wf.stages.iter_mut().enumerate() {
            s.status = match i.cmp(&active) {
                std::cmp::Ordering::Less => contextflow::StageStatus::Done,
                std::cmp::Ordering::Equal => contextflow::StageStatus::Active,
                std::cmp::Ordering::Greater => contextflow::StageStatus::Pending,
            };
        }
        for text in &texts {
            let ev =
                contextflow::evidence::from_str("packet", text, &engine.schema, &engine.ontology)
                    .expect("a packet of the shipped files");
            let off = common::reference::disagreements(&engine, &interp, &wf, &ev);
            assert!(off.is_empty(), "stage {active}, {text}: {}", off.join("; "));
            checked += 1;
        }
    }
    assert!(checked >= 80);
}

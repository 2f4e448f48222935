//! Repairs that re-read the instruction with what the episode learned
//! ([`Reinstantiate`]): the content they change, what they keep, and when
//! they refuse and re-search instead.

mod common;

use common::*;
use contextflow::instantiate::Reinstantiate;
use contextflow::instantiate::{OfflineInstantiator, Reach};
use contextflow::rules::RepairScope;
use contextflow::runtime::StageEvent;
use contextflow::runtime::{Applied, Planner, RepairContext, Rewrite, StageField, SuffixRepairer};
use contextflow::{Engine, Update};
use contextflow::{Stage, StageStatus, Workflow};
use proptest::prelude::*;
use std::collections::HashSet;

fn offline(engine: &Engine, instruction: &str) -> Workflow {
    OfflineInstantiator::new(&engine.schema, &engine.ontology)
        .instantiate(instruction)
        .expect("the offline reading checks")
        .workflow
}

fn rereading(wf: Workflow) -> Planner {
    Planner::new(wf).with_repairer(Box::new(Reinstantiate::default()))
}

fn label(engine: &Engine, name: &str) -> u32 {
    engine.ontology.lookup(name).expect("a shipped label")
}

/// Advances the active stage to `k` by promotions.
fn promote_to(engine: &Engine, p: &mut Planner, k: usize) {
    while let Some(a) = p.workflow.active().filter(|&a| a < k) {
        p.apply(
            engine,
            &Update::Promote { from: a, to: a + 1 },
            true,
            0,
            &[],
        );
    }
}

fn repair(engine: &Engine, p: &mut Planner, step: u32, contradicted: &[u32]) -> Applied {
    let from = p.workflow.active().expect("an active stage");
    p.apply(
        engine,
        &Update::Repair {
            from,
            scope: RepairScope::Suffix,
        },
        false,
        step,
        contradicted,
    )
}

fn summary(a: &Applied) -> String {
    a.stage_events
        .iter()
        .find_map(|e| match e {
            StageEvent::Repaired { summary, .. } => Some(summary.clone()),
            _ => None,
        })
        .expect("a repair event")
}

fn changed(a: &Applied, field: StageField) -> Vec<(String, String, String)> {
    a.diff
        .changes
        .iter()
        .filter(|c| c.field == field)
        .map(|c| (c.stage.clone(), c.before.clone(), c.after.clone()))
        .collect()
}

#[test]
fn a_contradicted_landmark_gives_way_to_another_the_clause_names() {
    let engine = engine();
    let mut p = rereading(offline(
        &engine,
        "Walk to the sofa next to the table. Stop at the lamp.",
    ));
    assert_eq!(p.workflow.stages[0].target, Some(label(&engine, "sofa")));
    let a = repair(&engine, &mut p, 40, &[label(&engine, "sofa")]);
    assert_eq!(
        changed(&a, StageField::Target),
        vec![("S1".into(), "sofa".into(), "table".into())]
    );
    let handoff = changed(&a, StageField::Handoff);
    assert_eq!(handoff.len(), 1, "{handoff:?}");
    assert!(handoff[0].2.contains("near(table"), "{handoff:?}");
    assert!(
        summary(&a).contains("S1: sofa contradicted (1x)"),
        "{}",
        summary(&a)
    );
    // The goal is still the instruction's words; the next stage is untouched.
    assert_eq!(
        p.workflow.stages[0].goal,
        "Walk to the sofa next to the table"
    );
    assert_eq!(p.workflow.stages[0].status, StageStatus::Active);
    assert!(a.diff.changes.iter().all(|c| c.stage == "S1"));
}

#[test]
fn a_clause_with_one_landmark_keeps_it_and_its_failed_carrier_goes_last() {
    let engine = engine();
    let mut p = rereading(offline(&engine, "Exit the bedroom. Stop at the sink."));
    promote_to(&engine, &mut p, 1);
    let stop = &p.workflow.stages[1];
    let first = stop.carriers[0];
    assert_eq!(engine.executor_name(first), "endpoint_approach");
    assert_eq!(p.assignment, Some(first));
    let a = repair(&engine, &mut p, 60, &[label(&engine, "sink")]);
    assert!(changed(&a, StageField::Target).is_empty());
    assert_eq!(
        changed(&a, StageField::Carriers),
        vec![(
            "S2".into(),
            "endpoint_approach, local_search".into(),
            "local_search, endpoint_approach".into()
        )]
    );
    assert_eq!(a.diff.retained_prefix, vec!["S1"]);
    assert_eq!(p.workflow.stages[0].status, StageStatus::Done);
}

#[test]
fn an_endpoint_that_failed_two_repairs_is_taken_at_the_route_tolerance() {
    let engine = engine();
    let mut p = rereading(offline(&engine, "Exit the bedroom. Stop at the sink."));
    promote_to(&engine, &mut p, 1);
    let sink = label(&engine, "sink");
    let strict = p.workflow.stages[1].handoff.source.clone();
    assert!(strict.contains("near(sink, 1m)"), "{strict}");
    let once = repair(&engine, &mut p, 60, &[sink]);
    assert!(changed(&once, StageField::Handoff).is_empty());
    let twice = repair(&engine, &mut p, 90, &[sink]);
    let near = Reach::default().near_m;
    assert_eq!(
        changed(&twice, StageField::Handoff),
        vec![(
            "S2".into(),
            strict.clone(),
            strict.replace("near(sink, 1m)", &format!("near(sink, {near}m)"))
        )]
    );
    assert!(summary(&twice).contains("S2: sink contradicted (2x)"));
}

#[test]
fn authored_contracts_are_re_searched_not_replaced() {
    let engine = engine();
    let wf = Workflow::load(
        &root().join("contracts/examples/sink_trace.cf"),
        &engine.schema,
        &engine.ontology,
    )
    .expect("example");
    let before = wf.clone();
    let mut p = rereading(wf);
    let a = repair(&engine, &mut p, 10, &[]);
    assert!(
        summary(&a).contains("re-searched with the same contracts"),
        "{}",
        summary(&a)
    );
    assert!(
        summary(&a).contains("not the offline reading of its instruction"),
        "{}",
        summary(&a)
    );
    for (x, y) in p.workflow.stages.iter().zip(&before.stages) {
        assert_eq!(
            (&x.goal, &x.handoff, x.target),
            (&y.goal, &y.handoff, y.target)
        );
    }
}

/// Returns a rewrite with no terminal stage: the planner must refuse it.
struct Broken;

impl SuffixRepairer for Broken {
    fn repair(&self, _: &Engine, wf: &Workflow, ctx: &RepairContext) -> Rewrite {
        let mut stages: Vec<Stage> = wf.stages[ctx.from..].to_vec();
        stages.iter_mut().for_each(|s| s.terminal = false);
        Rewrite {
            stages,
            how: "broken".into(),
        }
    }
}

#[test]
fn a_rewrite_without_a_terminal_stage_is_refused() {
    let engine = engine();
    let wf = offline(&engine, "Exit the bedroom. Stop at the sink.");
    let mut p = Planner::new(wf.clone()).with_repairer(Box::new(Broken));
    let a = repair(&engine, &mut p, 5, &[]);
    assert!(
        summary(&a).contains("the rewrite was refused: it does not end on a terminal stage"),
        "{}",
        summary(&a)
    );
    assert!(p.workflow.stages.last().is_some_and(|s| s.terminal));
}

const WORDS: [&str; 24] = [
    "walk", "to", "the", "sofa", "table", "lamp", "next", "past", "exit", "bedroom", "enter",
    "kitchen", "and", "stop", "at", "sink", "door", "then", "turn", "left", "into", "hallway",
    "find", ".",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    /// Whatever the episode learned and wherever the repair starts, the
    /// completed prefix is untouched to the letter, ids stay unique, the
    /// stage repaired from is the one active and the plan still ends on its
    /// terminal stage.
    #[test]
    fn a_re_read_keeps_the_prefix_and_a_well_formed_plan(
        ws in proptest::collection::vec(proptest::sample::select(WORDS.to_vec()), 3..30),
        ops in proptest::collection::vec((0u8..3, 0usize..6, any::<bool>()), 1..25),
    ) {
        let engine = engine();
        let text = ws.join(" ");
        let Ok(inst) = OfflineInstantiator::new(&engine.schema, &engine.ontology).instantiate(&text) else {
            return Ok(());
        };
        let mut p = rereading(inst.workflow);
        for (step, (op, pick, all)) in ops.into_iter().enumerate() {
            let Some(active) = p.workflow.active() else { break };
            let n = p.workflow.stages.len();
            let before = p.workflow.clone();
            let contradicted: Vec<u32> = match before.stages[active].target {
                Some(t) if all => vec![t],
                _ => vec![],
            };
            let update = match op {
                0 if active + 1 < n => Update::Promote { from: active, to: active + 1 },
                1 => Update::Repair { from: active.min(pick % n), scope: RepairScope::Suffix },
                _ => Update::Repair { from: active, scope: RepairScope::Suffix },
            };
            p.apply(&engine, &update, true, step as u32, &contradicted);
            let after = &p.workflow;
            if let Update::Repair { from, .. } = update {
                prop_assert_eq!(&after.stages[..from], &before.stages[..from]);
                prop_assert_eq!(after.active(), Some(from));
                for s in &after.stages[from + 1..] {
                    prop_assert_eq!(s.status, StageStatus::Pending);
                }
            }
            let ids: HashSet<&str> = after.stages.iter().map(|s| s.id.as_str()).collect();
            prop_assert_eq!(ids.len(), after.stages.len());
            prop_assert!(after.stages.last().is_some_and(|s| s.terminal));
            prop_assert_eq!(after.stages.iter().filter(|s| s.terminal).count(), 1);
        }
    }
}

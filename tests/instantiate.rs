//! The offline instantiator: measured on the real FGR2R instructions (the
//! figures may not drop below what was reached), pinned on the paper's sink
//! instruction, and never producing a workflow that fails to check.

mod common;

use common::*;
use contextflow::diag::SourceFile;
use contextflow::instantiate::eval;
use contextflow::instantiate::{OfflineInstantiator, Reach};
use proptest::prelude::*;

fn data() -> std::path::PathBuf {
    root().join("../shared/data/r2r/FGR2R_val_seen.json")
}

#[test]
fn fgr2r_figures_do_not_regress() {
    let (schema, onto) = (schema(), ontology());
    let examples = eval::load(&data()).expect("FGR2R val-seen ships in ../shared/data/r2r");
    assert!(examples.len() >= 1020, "{} instructions", examples.len());
    let r = eval::evaluate(
        &examples,
        &OfflineInstantiator::new(&schema, &onto),
        |_, _| {},
    );
    // Reached when this test was written; raise them when the instantiator improves.
    assert!(
        r.boundary_f1 >= 0.91,
        "boundary F1 fell to {:.3}",
        r.boundary_f1
    );
    assert_eq!(r.clean, r.instructions, "every output must check clean");
    assert!(
        r.landmark_recall >= 0.96,
        "landmark recall fell to {:.3}",
        r.landmark_recall
    );
    assert!(
        r.stop_cue_recall >= 0.99,
        "stop-cue recall fell to {:.3}",
        r.stop_cue_recall
    );
    assert!(
        r.stage_count_error <= 0.40,
        "stage-count error rose to {:.2}",
        r.stage_count_error
    );
}

#[test]
fn the_sink_instruction_gives_the_papers_four_contracts() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    let out = inst
        .instantiate("exit the closet, go straight to the double doors, turn right, and find the nearest sink")
        .expect("checks");
    let actions: Vec<&str> = out
        .workflow
        .stages
        .iter()
        .map(|s| s.action.as_deref().unwrap_or("-"))
        .collect();
    assert_eq!(actions, ["exit", "go_to", "search", "stop"]);
    assert!(out.workflow.stages[3].terminal);
    insta::assert_snapshot!("instantiate_sink", out.dsl);
}

/// People put words of their own between a preposition and its landmark:
/// adjectives the ontology has no name for, misspellings, "flight of".
#[test]
fn a_relation_is_read_across_the_landmarks_own_words() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    for text in [
        "Walk left past the dinning table.",
        "Go past the salon chair.",
        "Go passed the clawfoot tub.",
    ] {
        let out = inst.instantiate(text).expect("checks");
        let first = &out.workflow.stages[0];
        assert_eq!(first.action.as_deref(), Some("pass"), "{text}");
        assert!(
            first.handoff.source.contains("remembered("),
            "{text}: {}",
            first.handoff.source
        );
    }
    let out = inst
        .instantiate("Go up the small flight of stairs.")
        .expect("checks");
    assert_eq!(out.workflow.stages[0].action.as_deref(), Some("follow"));
}

#[test]
fn pass_through_landmarks_are_not_endpoints() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    let out = inst
        .instantiate("Walk past the dining table and stop at the fridge.")
        .expect("checks");
    let s = &out.workflow.stages;
    assert_eq!(s[0].action.as_deref(), Some("pass"));
    assert!(
        s[0].handoff.source.contains("remembered(table)"),
        "{}",
        s[0].handoff.source
    );
    assert!(
        !s[0].handoff.source.contains("near(table"),
        "a pass is not an approach"
    );
    assert_eq!(s[1].action.as_deref(), Some("stop"));
    assert!(
        s[1].handoff.source.starts_with("near(fridge, 1m)"),
        "{}",
        s[1].handoff.source
    );
    // Synonyms resolve through the ontology; spans point into the text.
    let out = inst
        .instantiate("Go into the washroom and wait by the basin.")
        .expect("checks");
    assert_eq!(
        out.workflow.stages[1].target.map(|t| onto.name(t)),
        Some("sink")
    );
    let (a, b) = out.workflow.stages[1].span.expect("span");
    assert_eq!(
        &out.workflow.instruction.as_deref().unwrap()[a..b],
        "and wait by the basin"
    );
}

/// The stop stage after a room entered needs the place to be that room (a
/// sink in the kitchen is not the bathroom's); a world whose endpoint reach
/// crosses doors (R2R's graph) turns it off, and a route with no room named
/// has nothing to require.
#[test]
fn the_stop_stage_needs_the_room_the_route_entered() {
    let (schema, onto) = (schema(), ontology());
    let text = "Go into the bathroom and stop at the sink.";
    let stop = |reach: Option<Reach>| {
        let inst = OfflineInstantiator::new(&schema, &onto);
        let inst = match reach {
            Some(r) => inst.with_reach(r),
            None => inst,
        };
        let out = inst.instantiate(text).expect("checks");
        out.workflow
            .stages
            .last()
            .expect("a stop stage")
            .handoff
            .source
            .clone()
    };
    let houses = stop(None);
    assert!(houses.ends_with("and place == bathroom"), "{houses}");
    let graph = stop(Some(Reach {
        stop_in_room: false,
        ..Reach::default()
    }));
    assert!(!graph.contains("place =="), "{graph}");
    let plain = OfflineInstantiator::new(&schema, &onto)
        .instantiate("Walk past the dining table and stop at the fridge.")
        .expect("checks");
    let last = &plain.workflow.stages.last().expect("stop").handoff.source;
    assert!(!last.contains("place =="), "{last}");
}

/// Route-management directives are recognised by their structure: a
/// paraphrase that no generator template wrote leaves the same stages as the
/// plain route.
#[test]
fn paraphrased_directives_leave_the_plain_route() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    let stages = |text: &str| -> Vec<(String, Option<String>)> {
        inst.instantiate(text)
            .unwrap_or_else(|d| panic!("{text}: {d:?}"))
            .workflow
            .stages
            .iter()
            .map(|s| {
                (
                    s.action.clone().unwrap_or_default(),
                    s.target.map(|t| onto.name(t).to_string()),
                )
            })
            .collect()
    };
    let plain =
        stages("Exit the kitchen. Go through the door into the bathroom and stop at the mirror.");
    for text in [
        "Exit the kitchen and carry on. Think of the painting as a checkpoint rather than your destination. Go through the door into the bathroom and stop at the mirror.",
        "Exit the kitchen. Consider the painting only a waypoint, not the goal. Go through the door into the bathroom and stop at the mirror.",
        "Should you miss a doorway, redo just that part: exit the kitchen. Go through the door into the bathroom and stop at the mirror.",
        "Keep what you have done if a turn goes wrong: exit the kitchen. Go through the door into the bathroom and stop at the mirror.",
        "Adapt your speed to each part of the route: exit the kitchen. Go through the door into the bathroom and stop at the mirror.",
        "Exit the kitchen. Don't stop at the painting. Go through the door into the bathroom and stop at the mirror.",
    ] {
        assert_eq!(stages(text), plain, "{text}");
    }
    // Slowing down towards a target is an approach, whatever the verb.
    for text in [
        "Ease up to the towel.",
        "Creep towards the towel.",
        "Slow down as you near the towel.",
    ] {
        assert!(
            stages(text)
                .iter()
                .any(|(a, t)| a == "approach" && t.as_deref() == Some("towel")),
            "{text}: {:?}",
            stages(text)
        );
    }
}

const WORDS: [&str; 40] = [
    "walk", "go", "turn", "left", "right", "and", "then", "stop", "wait", "the", "past", "into",
    "through", "door", "kitchen", "sink", "bed", ",", ".", "exit", "bedroom", "hallway", "stairs",
    "up", "down", "once", "you", "reach", "find", "nearest", "double", "doors", "\"", "\\", "end",
    "of", "at", "é", "toward", "table",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn any_text_instantiates_to_a_workflow_that_checks(
        ws in proptest::collection::vec(proptest::sample::select(WORDS.to_vec()), 0..40),
        noise in "\\PC{0,20}",
    ) {
        let (schema, onto) = (schema(), ontology());
        let inst = OfflineInstantiator::new(&schema, &onto);
        let text = format!("{} {noise}", ws.join(" "));
        let out = inst.instantiate(&text);
        prop_assert!(out.is_ok(), "{text:?}: {}", render(&out.err().unwrap_or_default()));
        let out = out.unwrap();
        // The printed DSL reads back to the same workflow.
        let back = contextflow::Workflow::from_source(&SourceFile::new("t", out.workflow.to_dsl(&schema, &onto)), &schema, &onto);
        prop_assert!(back.is_ok());
        prop_assert_eq!(back.unwrap().stages.len(), out.workflow.stages.len());
    }
}

/// The shipped schema's text with its executors' declarations replaced.
fn schema_with_executors(block: &str) -> contextflow::Schema {
    let text = std::fs::read_to_string(root().join("grammar/evidence.cfs")).expect("schema");
    let start = text.find("executors {").expect("executors block");
    let end = start + text[start..].find('}').expect("block end") + 1;
    let edited = format!("{}{block}{}", &text[..start], &text[end..]);
    contextflow::Schema::from_source(&SourceFile::new("renamed.cfs", edited)).expect("checks")
}

#[test]
fn carriers_are_the_schemas_names_for_their_roles() {
    let onto = ontology();
    let schema = schema_with_executors(
        "executors { finder: search \"f\", walker: route \"w\", closer: approach \"c\" }",
    );
    let out = OfflineInstantiator::new(&schema, &onto)
        .instantiate("exit the closet, walk past the bed and find the sink")
        .expect("checks");
    let carriers: Vec<String> = out
        .workflow
        .stages
        .iter()
        .map(|s| {
            s.carriers
                .iter()
                .map(|&c| schema.executors[c as usize].name.clone())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    assert_eq!(
        carriers,
        ["walker", "walker", "finder,walker", "closer,finder"],
        "{}",
        out.dsl
    );
    assert!(!out.dsl.contains("route_nav"), "{}", out.dsl);
}

#[test]
fn a_schema_with_a_role_left_unfilled_is_refused_by_name() {
    let onto = ontology();
    let schema = schema_with_executors("executors { walker: route \"w\", arm \"no role\" }");
    let d = OfflineInstantiator::new(&schema, &onto)
        .instantiate("walk past the bed and stop")
        .expect_err("no search or approach executor");
    let messages: Vec<String> = d.iter().map(|d| d.message.clone()).collect();
    assert_eq!(
        messages,
        [
            "the schema declares no executor with role `search`",
            "the schema declares no executor with role `approach`"
        ]
    );
    assert!(d.iter().all(|d| d.code == "schema" && d.expected.is_some()));
}

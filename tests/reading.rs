//! Readings: what an instantiator decides, in the JSON a model replies with.
//! The offline instantiator's own reading, written in the reply format and
//! read back, builds the same contracts (one builder for both paths); a
//! reply that is wrong is refused with located errors; the schema and the
//! grammar are made from the project's files.

mod common;

use common::*;
use contextflow::diag::SourceFile;
use contextflow::instantiate::eval;
use contextflow::instantiate::reading::{
    gbnf, json_schema, locate, parse_reply, to_reply, Vocabulary, MAX_STAGES,
};
use contextflow::instantiate::{Action, Learned, OfflineInstantiator};
use proptest::prelude::*;
use std::collections::BTreeSet;

/// The offline reading of `instruction` through the reply format and back:
/// the rebuilt DSL, and the offline instantiator's own.
fn round_trip(inst: &OfflineInstantiator, instruction: &str) -> (String, String) {
    let reply = to_reply(&inst.reading(instruction));
    let src = SourceFile::new("<reply>", reply.clone());
    let clauses = parse_reply(&src, instruction, inst.schema, inst.onto)
        .unwrap_or_else(|d| panic!("{instruction}\n{reply}\n{}", render(&d)));
    let rebuilt = inst
        .build(instruction, clauses, &Learned::default())
        .expect("rebuilt contracts check");
    let own = inst.instantiate(instruction).expect("offline checks");
    (rebuilt.dsl, own.dsl)
}

#[test]
fn the_offline_reading_written_as_a_reply_builds_the_same_contracts() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    for instruction in [
        "exit the closet, go straight to the double doors, turn right, and stop at the nearest sink",
        "Walk past the dining table and stop at the fridge.",
        "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.",
        "Go up the stairs and turn left into the hallway. Stop next to the painting.",
    ] {
        let (rebuilt, own) = round_trip(&inst, instruction);
        assert_eq!(rebuilt, own, "{instruction}");
    }
}

/// On every FGR2R val-seen instruction whose route ends in a stop clause
/// (where the offline reader adds no implicit stop stage of its own), the
/// reading and the analysis give the same contracts; the few that differ
/// lose a second landmark of a clause, which a reading does not carry.
#[test]
fn on_human_instructions_the_reading_loses_almost_nothing() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    let path = root().join("../shared/data/r2r/FGR2R_val_seen.json");
    let examples = eval::load(&path).expect("FGR2R val-seen ships in ../shared/data/r2r");
    let (mut tried, mut same) = (0, 0);
    for ex in &examples {
        let clauses = inst.clauses(&ex.instruction);
        let Some(last) = clauses.last() else { continue };
        if !(matches!(last.action, Action::Stop | Action::Wait) || last.stop_cue) {
            continue;
        }
        tried += 1;
        let (rebuilt, own) = round_trip(&inst, &ex.instruction);
        same += usize::from(rebuilt == own);
    }
    assert!(tried >= 500, "{tried} instructions end in a stop clause");
    let share = same as f64 / tried as f64;
    assert!(
        share >= 0.95,
        "only {same} of {tried} readings rebuild the same contracts"
    );
}

#[test]
fn a_wrong_reply_is_refused_with_located_errors() {
    let (schema, onto) = (schema(), ontology());
    let instruction = "Walk past the bed and stop at the door.";
    let reply = r#"{"stages": [
  {"text": "Walk past the bed", "action": "pass", "target": "bedd"},
  {"text": "Walk past the bed", "action": "fly"},
  {"text": "and stop at the unicorn", "action": "stop", "terminal": true},
  {"text": "and stop at the door", "action": "stop", "target": "door", "relation": "at"}
]}"#;
    let src = SourceFile::new("<llm reply>", reply);
    let d = parse_reply(&src, instruction, &schema, &onto).expect_err("refused");
    let codes: Vec<&str> = d.iter().map(|d| d.code.as_str()).collect();
    assert_eq!(
        codes,
        [
            "reply-vocabulary",
            "reply-span",
            "reply-vocabulary",
            "reply-span",
            "reply-terminal",
            "reply-terminal"
        ],
        "{}",
        render(&d)
    );
    for diag in &d {
        let loc = diag.location.as_ref().expect("located");
        assert_eq!(loc.file, "<llm reply>");
        assert!(diag.expected.is_some());
    }
    assert_eq!(d[0].help.as_deref(), Some("did you mean `bed`?"));
    insta::assert_snapshot!("reading_wrong_reply", render(&d));

    // Not JSON at all, and JSON of the wrong shape.
    let d = parse_reply(
        &SourceFile::new("<llm reply>", "Sure! Here it is:"),
        instruction,
        &schema,
        &onto,
    )
    .expect_err("refused");
    assert_eq!(d[0].code, "json");
    let d = parse_reply(
        &SourceFile::new("<llm reply>", r#"{"stages": []}"#),
        instruction,
        &schema,
        &onto,
    )
    .expect_err("refused");
    assert!(d[0].message.contains("0 stages"), "{}", render(&d));
}

#[test]
fn a_quote_is_found_in_order_whatever_its_case_and_spacing() {
    let i = "Walk past the bed.  Then walk past the bed again and stop.";
    assert_eq!(locate(i, "Walk past the bed", 0), Some((0, 17)));
    // The second occurrence, after the first stage.
    assert_eq!(locate(i, "walk past the bed", 17), Some((25, 42)));
    assert_eq!(locate(i, "then WALK  past", 0), Some((20, 34)));
    assert_eq!(locate(i, "and stop.", 0), Some((49, 57)));
    assert_eq!(locate(i, "fly away", 0), None);
    assert_eq!(locate(i, "", 0), None);
    assert_eq!(locate(i, "Walk", 1000), None);
}

#[test]
fn the_schema_and_grammar_come_from_the_projects_files() {
    let (schema, onto) = (schema(), ontology());
    let v = Vocabulary::new(&schema, &onto);
    let s = json_schema(&v);
    let stage = &s["properties"]["stages"]["items"]["properties"];
    // The closed list of a nullable field.
    let names = |key: &str| -> Vec<String> {
        stage[key]["anyOf"][0]["enum"]
            .as_array()
            .unwrap_or_else(|| panic!("{key} enum"))
            .iter()
            .filter_map(|l| l.as_str().map(str::to_string))
            .collect()
    };
    let labels = names("target");
    assert_eq!(labels.len(), onto.classes.len());
    assert!(labels.iter().any(|l| l == "double_doors"));
    let executors = names("executor");
    let declared: Vec<String> = schema.executors.iter().map(|e| e.name.clone()).collect();
    assert_eq!(executors, declared);
    assert_eq!(s["properties"]["stages"]["maxItems"], MAX_STAGES);

    // The grammar: every rule referenced is defined once, under a name
    // llama.cpp accepts, and the instruction's words are its texts.
    let instruction = "Exit the bedroom, turn left. Wait by the \"big\" sink.";
    let g = gbnf(&v, Some(instruction));
    let mut defined = BTreeSet::new();
    let mut used = BTreeSet::new();
    for line in g.lines() {
        let (name, body) = line.split_once(" ::= ").expect("rule line");
        assert!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-'),
            "bad rule name {name:?}"
        );
        assert!(defined.insert(name.to_string()), "{name} defined twice");
        for token in outside_literals(body).split_whitespace() {
            let t = token.trim_matches(|c: char| "()|?*+".contains(c));
            let t = t.split('{').next().unwrap_or("");
            if !t.is_empty() && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
                used.insert(t.to_string());
            }
        }
    }
    for name in &used {
        assert!(defined.contains(name), "{name} used, never defined");
    }
    assert!(defined.contains("root"));
    // The instruction's quote mark is escaped for JSON, then for GBNF.
    assert!(g.contains(r#""\\\"big""#), "{g}");
    // A sentence's end closes a stage: "left." never continues into "Wait".
    let after_left: Vec<&str> = g.lines().filter(|l| l.starts_with("w0-4 ::=")).collect();
    assert_eq!(after_left.len(), 1, "{g}");
    assert!(!after_left[0].contains("\"Wait\""), "{}", after_left[0]);
}

/// `body` with its string literals and character classes blanked.
fn outside_literals(body: &str) -> String {
    let mut out = String::new();
    let mut chars = body.chars();
    while let Some(c) = chars.next() {
        match c {
            '"' => {
                while let Some(d) = chars.next() {
                    match d {
                        '\\' => {
                            chars.next();
                        }
                        '"' => break,
                        _ => {}
                    }
                }
                out.push(' ');
            }
            '[' => {
                while let Some(d) = chars.next() {
                    match d {
                        '\\' => {
                            chars.next();
                        }
                        ']' => break,
                        _ => {}
                    }
                }
                out.push(' ');
            }
            c => out.push(c),
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Any text as a reply: errors or clauses, never a panic, and clauses
    /// always build contracts that check.
    #[test]
    fn any_text_is_refused_with_a_located_error_or_builds(text in ".{0,300}") {
        let (schema, onto) = (schema(), ontology());
        let instruction = "Walk past the bed and stop at the door.";
        let src = SourceFile::new("<reply>", text);
        match parse_reply(&src, instruction, &schema, &onto) {
            Ok(clauses) => {
                let inst = OfflineInstantiator::new(&schema, &onto);
                prop_assert!(inst.build(instruction, clauses, &Learned::default()).is_ok());
            }
            Err(diags) => {
                prop_assert!(!diags.is_empty());
                prop_assert!(
                    diags.iter().all(|d| d.location.as_ref().is_some_and(|l| l.line >= 1)),
                    "{}", render(&diags)
                );
            }
        }
    }

    /// Replies that parse: the offline reading of an instruction with its
    /// stages' action, target, executor and stop flag redrawn from the
    /// vocabulary. Each builds, or is refused with located errors; most
    /// parse (so the first arm is what is tested).
    #[test]
    fn a_reply_drawn_from_the_vocabulary_builds_or_is_refused_located(
        pick in 0usize..3,
        draws in proptest::collection::vec((0usize..64, 0usize..256, 0usize..8, any::<bool>()), 1..6),
    ) {
        let (schema, onto) = (schema(), ontology());
        let inst = OfflineInstantiator::new(&schema, &onto);
        let instruction = [
            "Walk past the bed and stop at the door.",
            "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.",
            "Go up the stairs and turn left into the hallway. Stop next to the painting.",
        ][pick];
        let vocab = Vocabulary::new(&schema, &onto);
        let mut stages = inst.reading(instruction);
        for (st, &(action, label, executor, terminal)) in stages.iter_mut().zip(&draws) {
            st["action"] = serde_json::json!(vocab.actions[action % vocab.actions.len()]);
            st["target"] = serde_json::json!(vocab.labels[label % vocab.labels.len()]);
            st["executor"] = serde_json::json!(vocab.executors[executor % vocab.executors.len()]);
            st["terminal"] = serde_json::json!(terminal);
        }
        let reply = to_reply(&stages);
        match parse_reply(&SourceFile::new("<reply>", reply.clone()), instruction, &schema, &onto) {
            Ok(clauses) => {
                let built = inst.build(instruction, clauses, &Learned::default());
                prop_assert!(built.is_ok(), "{reply}: {:?}", built.err().map(|d| render(&d)));
            }
            Err(diags) => prop_assert!(
                diags.iter().all(|d| d.location.is_some()),
                "{reply}: {}", render(&diags)
            ),
        }
    }

    /// A valid reply with one byte changed: the same.
    #[test]
    fn a_mutated_reply_is_refused_or_builds(at in 0usize..400, byte in 0u8..128) {
        let (schema, onto) = (schema(), ontology());
        let inst = OfflineInstantiator::new(&schema, &onto);
        let instruction = "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.";
        let mut reply = to_reply(&inst.reading(instruction)).into_bytes();
        let k = at % reply.len();
        reply[k] = byte;
        let Ok(text) = String::from_utf8(reply) else { return Ok(()) };
        match parse_reply(&SourceFile::new("<reply>", text), instruction, &schema, &onto) {
            Ok(clauses) => prop_assert!(inst.build(instruction, clauses, &Learned::default()).is_ok()),
            Err(diags) => prop_assert!(
                diags.iter().all(|d| d.location.is_some()),
                "{}", render(&diags)
            ),
        }
    }
}

/// Of the replies drawn from the vocabulary, most parse: the property above
/// tests builds, not only refusals.
#[test]
fn most_replies_drawn_from_the_vocabulary_parse() {
    let (schema, onto) = (schema(), ontology());
    let inst = OfflineInstantiator::new(&schema, &onto);
    let vocab = Vocabulary::new(&schema, &onto);
    let instruction = "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.";
    let (mut parsed, mut tried) = (0, 0);
    for action in &vocab.actions {
        for label in vocab.labels.iter().step_by(7) {
            let mut stages = inst.reading(instruction);
            stages[0]["action"] = serde_json::json!(action);
            stages[0]["target"] = serde_json::json!(label);
            tried += 1;
            let src = SourceFile::new("<reply>", to_reply(&stages));
            parsed += usize::from(parse_reply(&src, instruction, &schema, &onto).is_ok());
        }
    }
    assert!(parsed * 2 > tried, "{parsed} of {tried} parse");
}

//! Property tests: the compiled decision table agrees with direct
//! interpretation of the rule file, and no parser panics on any input.

mod common;

use common::*;
use contextflow::diag::{Diagnostic, SourceFile};
use contextflow::evidence;
use contextflow::lang::Type;
use contextflow::lang::{AnchorEntry, CtxVar, Evidence, Val};
use contextflow::rules::RuleSet;
use contextflow::rules::{compile_with, FactorKind, FactorValues};
use contextflow::rules::{IVal, Interpreter};
use contextflow::{StageStatus, Workflow};
use proptest::prelude::*;
use std::collections::HashMap;

fn default_rules() -> RuleSet {
    project().rules(None).expect("default rules load")
}

/// Numeric factor values concentrate on thresholds, where bugs live.
fn num_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.35),
        Just(0.5),
        Just(0.0),
        Just(1.0),
        (-0.5f64..1.5),
        Just(f64::NAN),
        Just(f64::INFINITY),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

    #[test]
    fn compiled_default_table_matches_interpretation(
        bools in proptest::collection::vec(any::<bool>(), 32),
        nums in proptest::collection::vec(num_value(), 32),
    ) {
        let (schema, onto, rules) = (schema(), ontology(), default_rules());
        let table = compile_with(&rules, &schema, &onto, true).table.expect("default rules compile");
        let n = table.factors.len();
        let fv = FactorValues { bools: bools[..n].to_vec(), nums: nums[..n].to_vec() };
        let named: HashMap<String, IVal> = table.factors.iter().enumerate().map(|(i, f)| {
            let v = match f.kind { FactorKind::Bool => IVal::Bool(fv.bools[i]), FactorKind::Num => IVal::Num(fv.nums[i]) };
            (f.name.clone(), v)
        }).collect();
        let interp = Interpreter::new(&rules, &schema, &onto);
        prop_assert_eq!(table.select(&fv), interp.select(&named));
    }
}

/// A random rule file: factors over real schema fields, rows with random
/// conditions (some shadowed, some overlapping), always a catch-all last.
fn random_rules() -> impl Strategy<Value = String> {
    let factor_pool = vec![
        ("a", "active.handoff", false),
        ("b", "downstream.expected", false),
        ("c", "contradiction", false),
        ("d", "seen(sink)", false),
        ("e", "executor.status == failed", false),
        ("f", "fitness", true),
        ("g", "uncertainty", true),
        ("h", "confidence(sink)", true),
    ];
    let cond = prop_oneof![
        Just("true".to_string()),
        Just("false".to_string()),
        Just("-".to_string()),
        (0u8..5, 0u8..11).prop_map(|(op, v)| {
            let op = ["<", "<=", ">", ">=", "=="][op as usize];
            format!("\"{op} {:.1}\"", v as f64 / 10.0)
        }),
    ];
    let row = proptest::collection::vec(cond, 8);
    (proptest::collection::vec(row, 1..10), any::<bool>()).prop_map(move |(rows, unique)| {
        let mut y = String::from("version: 1\n");
        y.push_str(if unique {
            "hit_policy: unique\n"
        } else {
            "hit_policy: first\n"
        });
        y.push_str("factors:\n");
        for (n, e, _) in &factor_pool {
            y.push_str(&format!("  {n}: {e}\n"));
        }
        y.push_str("rows:\n");
        let updates = [
            "continue",
            "refine",
            "transfer",
            "{ promote: next }",
            "{ repair: suffix }",
            "complete",
        ];
        for (i, r) in rows.iter().enumerate() {
            y.push_str(&format!("  - id: r{i}\n    when: {{"));
            let mut parts = vec![];
            for ((n, _, numeric), c) in factor_pool.iter().zip(r) {
                let is_thr = c.starts_with('"');
                if c == "-" || is_thr != *numeric {
                    continue;
                }
                parts.push(format!("{n}: {c}"));
            }
            y.push_str(&parts.join(", "));
            y.push_str(&format!("}}\n    update: {}\n", updates[i % updates.len()]));
        }
        y.push_str("  - id: rest\n    update: continue\n");
        y
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]

    #[test]
    fn compiled_random_tables_match_interpretation(
        text in random_rules(),
        bools in proptest::collection::vec(any::<bool>(), 8),
        nums in proptest::collection::vec(num_value(), 8),
    ) {
        let (schema, onto) = (schema(), ontology());
        let rules = RuleSet::from_sources(vec![SourceFile::new("random.yaml", text.clone())])
            .map_err(|d| TestCaseError::fail(format!("{text}\n{}", render(&d))))?;
        let compiled = compile_with(&rules, &schema, &onto, false);
        let table = compiled.table.ok_or_else(|| TestCaseError::fail(format!("{text}\n{}", render(&compiled.diagnostics))))?;
        let n = table.factors.len();
        let fv = FactorValues { bools: bools[..n].to_vec(), nums: nums[..n].to_vec() };
        let named: HashMap<String, IVal> = table.factors.iter().enumerate().map(|(i, f)| {
            let v = match f.kind { FactorKind::Bool => IVal::Bool(fv.bools[i]), FactorKind::Num => IVal::Num(fv.nums[i]) };
            (f.name.clone(), v)
        }).collect();
        prop_assert_eq!(table.select(&fv), Interpreter::new(&rules, &schema, &onto).select(&named));
    }
}

/// Random evidence over the shipped schema.
/// (anchors, discoveries, (fitness, uncertainty, progress), contradiction,
/// prefix_valid, executor, status, region)
type RawEvidence = (
    Vec<(u32, bool, f64, f64, f64)>,
    Vec<u32>,
    (f64, f64, f64),
    bool,
    bool,
    u32,
    u32,
    u32,
);

fn random_evidence() -> impl Strategy<Value = RawEvidence> {
    let anchor = (
        0u32..12,
        any::<bool>(),
        0.0f64..8.0,
        -180.0f64..180.0,
        0.0f64..1.0,
    );
    (
        proptest::collection::vec(anchor, 0..6),
        proptest::collection::vec(0u32..12, 0..4),
        (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
        any::<bool>(),
        any::<bool>(),
        0u32..3,
        0u32..5,
        0u32..12,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, .. ProptestConfig::default() })]

    #[test]
    fn whole_decisions_match_interpretation(
        (anchors, disc, (fitness, uncertainty, progress), contradiction, prefix_valid, exec, status, region) in random_evidence(),
        active in 0usize..4,
    ) {
        let engine = engine();
        let (schema, onto) = (&engine.schema, &engine.ontology);
        let rules = default_rules();
        // Labels the sink workflow cares about, plus rooms.
        let labels: Vec<u32> = ["sink", "double_doors", "door", "closet", "bathroom", "hallway", "bathtub", "counter", "bed", "mirror", "toilet", "kitchen"]
            .iter().map(|l| onto.lookup(l).expect("label")).collect();
        let mut ev = Evidence::empty(schema.slots.len());
        let slot = |p: &str| schema.slot(p).expect("slot");
        let mut entries: Vec<AnchorEntry> = vec![];
        for (l, vis, d, b, c) in anchors {
            let label = labels[l as usize];
            if entries.iter().any(|e| e.label == label) { continue; }
            // held: consecutive steps in view, 0 when not in view.
            let held = if vis { (c * 5.0).floor() } else { 0.0 };
            entries.push(AnchorEntry { label, fields: vec![Val::Bool(vis), Val::Num(d), Val::Num(b), Val::Num(c), Val::Num(held)] });
        }
        entries.sort_by_key(|e| e.label);
        ev.slots[slot("anchors")] = Val::Map(entries);
        let mut d: Vec<u32> = disc.iter().map(|i| labels[*i as usize]).collect();
        d.sort_unstable(); d.dedup();
        ev.slots[slot("discoveries")] = Val::Set(d);
        ev.slots[slot("fitness")] = Val::Num(fitness);
        ev.slots[slot("uncertainty")] = Val::Num(uncertainty);
        ev.slots[slot("progress")] = Val::Num(progress);
        ev.slots[slot("contradiction")] = Val::Bool(contradiction);
        ev.slots[slot("memory.prefix_valid")] = Val::Bool(prefix_valid);
        ev.slots[slot("executor.kind")] = Val::Sym(exec);
        ev.slots[slot("executor.status")] = Val::Sym(status);
        ev.slots[slot("region")] = Val::Sym(labels[region as usize]);
        let mut wf = Workflow::load(&root().join("contracts/examples/sink_trace.cf"), schema, onto).expect("example");
        for (i, s) in wf.stages.iter_mut().enumerate() {
            s.status = match i.cmp(&active) {
                std::cmp::Ordering::Less => StageStatus::Done,
                std::cmp::Ordering::Equal => StageStatus::Active,
                std::cmp::Ordering::Greater => StageStatus::Pending,
            };
        }
        let decision = engine.decide(&wf, &ev);
        let cx = decision.context;
        let ctx: HashMap<String, IVal> = CtxVar::ALL.iter().map(|v| {
            let val = match v.ty() { Type::Bool => IVal::Bool(cx.get_bool(*v)), _ => IVal::Num(cx.nums[v.index()]) };
            (v.path().to_string(), val)
        }).collect();
        let json = evidence::to_json(&ev, schema, onto);
        let interp = Interpreter::new(&rules, schema, onto);
        prop_assert_eq!(decision.row, interp.decide(&json, &ctx), "evidence {}", json);
        // And the JSON form reads back to the same packet.
        let back = evidence::from_source(&SourceFile::new("e.json", json.to_string()), schema, onto).expect("round trip");
        let positioned = evidence::positioned(&SourceFile::new("e.json", json.to_string()), schema, onto).expect("round trip");
        prop_assert_eq!(&back, &positioned);
        prop_assert_eq!(back, ev);
    }
}

// ---------------------------------------------------------------- no panics

fn shipped(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).expect("shipped file")
}

/// Valid text with random edits: deeper coverage than pure noise.
fn mutated(base: String) -> impl Strategy<Value = String> {
    let len = base.len();
    proptest::collection::vec((0..=len, 0usize..4, any::<char>()), 1..8).prop_map(move |edits| {
        let mut s: Vec<char> = base.chars().collect();
        for (pos, kind, c) in edits {
            let p = pos.min(s.len());
            match kind {
                0 => s.insert(p, c),
                1 if p < s.len() => {
                    s.remove(p);
                }
                2 if p < s.len() => s[p] = c,
                _ => s.insert(p, ['{', '}', '"', ':', '(', ';', '\n', '-'][p % 8]),
            }
        }
        s.into_iter().collect()
    })
}

/// Every reader on `text`: each accepts it or refuses it at a place in it
/// ([`refused_located`]); none panics.
fn run_all_parsers(text: &str) {
    let (schema, onto) = (schema(), ontology());
    let src = SourceFile::new("fuzz", text);
    let one = |r: Result<(), Diagnostic>| r.map_err(|d| vec![d]);
    let results: Vec<(&str, Result<(), Vec<Diagnostic>>)> = vec![
        (
            "expression",
            one(contextflow::lang::parse_expr(&src, text, 0).map(drop)),
        ),
        (
            "schema",
            contextflow::lang::Schema::from_source(&src).map(drop),
        ),
        (
            "contracts",
            Workflow::from_source(&src, &schema, &onto).map(drop),
        ),
        (
            "ontology",
            contextflow::Ontology::from_source(&src).map(drop),
        ),
        (
            "evidence",
            evidence::from_source(&src, &schema, &onto).map(drop),
        ),
        (
            "rules",
            RuleSet::from_sources(vec![src.clone()]).and_then(|rs| {
                let c = contextflow::rules::compile(&rs, &schema, &onto);
                match c.table {
                    Some(_) => Ok(()),
                    None => Err(c.diagnostics),
                }
            }),
        ),
    ];
    for (reader, result) in results {
        if let Err(diags) = result {
            refused_located(reader, text, &diags);
        }
    }
}

/// A refusal says why, at a place in the input: every diagnostic has a
/// message and is located in the input (a line of it, just past its end,
/// or the file as a whole) or names it, and renders.
fn refused_located(reader: &str, text: &str, diags: &[Diagnostic]) {
    assert!(!diags.is_empty(), "{reader}: refused without a word");
    let lines = text.lines().count().max(1) + 1;
    for d in diags {
        assert!(!d.message.is_empty(), "{reader}: an empty message");
        match &d.location {
            // Line 0 is the file as a whole (its size, its encoding).
            Some(l) => assert!(
                l.file == "fuzz" && l.line <= lines,
                "{reader}: `{}` located at {}:{} in a {lines}-line input",
                d.message,
                l.file,
                l.line
            ),
            None => assert!(
                d.to_string().contains("fuzz"),
                "{reader}: `{}` names neither a place nor the input",
                d.message
            ),
        }
        assert!(!d.to_string().is_empty());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn noise_is_read_or_refused_at_a_place(text in "\\PC{0,200}") {
        run_all_parsers(&text);
    }

    #[test]
    fn mutated_contracts_are_read_or_refused_at_a_place(text in mutated(shipped("contracts/examples/sink_trace.cf"))) {
        run_all_parsers(&text);
    }

    #[test]
    fn mutated_rules_are_read_or_refused_at_a_place(text in mutated(shipped("rules/default.yaml"))) {
        run_all_parsers(&text);
    }

    #[test]
    fn a_mutated_schema_is_read_or_refused_at_a_place(text in mutated(shipped("grammar/evidence.cfs"))) {
        run_all_parsers(&text);
    }

    #[test]
    fn mutated_evidence_is_read_or_refused_at_a_place(text in mutated(shipped("contracts/examples/evidence/sink_search_in_view.json"))) {
        run_all_parsers(&text);
    }

    /// The evidence fast path reads exactly what the positioned reader reads:
    /// the same packet where it is valid, the positioned errors where not.
    #[test]
    fn evidence_fast_path_agrees_with_the_positioned_reader(text in mutated(shipped("contracts/examples/evidence/sink_search_in_view.json"))) {
        let (schema, onto) = (schema(), ontology());
        let fast = evidence::from_str("e.json", &text, &schema, &onto);
        let slow = evidence::positioned(&SourceFile::new("e.json", text.as_str()), &schema, &onto);
        prop_assert_eq!(fast, slow, "{}", text);
    }
}

#[test]
fn deep_nesting_is_refused_not_overflowed() {
    let (schema, onto) = (schema(), ontology());
    for deep in [
        "(".repeat(100_000) + "true" + &")".repeat(100_000),
        "[".repeat(100_000),
        "{\"a\":".repeat(100_000),
    ] {
        run_all_parsers(&deep);
        // Every reader refuses it, at a place, rather than overflow its stack.
        let src = SourceFile::new("fuzz", deep.as_str());
        let refusals: Vec<(&str, Vec<Diagnostic>)> = vec![
            (
                "expression",
                contextflow::lang::parse_expr(&src, &deep, 0)
                    .err()
                    .into_iter()
                    .collect(),
            ),
            (
                "schema",
                contextflow::lang::Schema::from_source(&src)
                    .err()
                    .unwrap_or_default(),
            ),
            (
                "contracts",
                Workflow::from_source(&src, &schema, &onto)
                    .err()
                    .unwrap_or_default(),
            ),
            (
                "ontology",
                contextflow::Ontology::from_source(&src)
                    .err()
                    .unwrap_or_default(),
            ),
            (
                "evidence",
                evidence::from_source(&src, &schema, &onto)
                    .err()
                    .unwrap_or_default(),
            ),
            (
                "rules",
                RuleSet::from_sources(vec![src.clone()])
                    .err()
                    .unwrap_or_default(),
            ),
        ];
        for (reader, diags) in refusals {
            refused_located(reader, &deep, &diags);
        }
    }
}

#[test]
fn deep_nesting_yields_diagnostics() {
    let deep = "(".repeat(100_000) + "true" + &")".repeat(100_000);
    let src = SourceFile::new("deep.cf", deep.clone());
    let r = contextflow::lang::parse_expr(&src, &deep, 0);
    let d = r.expect_err("100 000 nested parentheses are refused");
    assert_eq!(d.code, "syntax");
    assert!(d.message.contains("nests too deeply"), "{}", d.message);
    assert!(
        d.to_string().lines().all(|l| l.chars().count() < 200),
        "long lines are windowed"
    );
    let deep_json = "[".repeat(100_000);
    let d = evidence::from_source(
        &SourceFile::new("deep.json", deep_json),
        &schema(),
        &ontology(),
    )
    .unwrap_err();
    assert_eq!(d[0].code, "json");
}

/// Corner cases of JSON the two evidence readers must agree on.
#[test]
fn evidence_readers_agree_on_corner_cases() {
    let (schema, onto) = (schema(), ontology());
    for text in [
        r#"{}"#,
        r#"{"fitness": null, "region": "Bathroom", "anchors": {"basin": {"distance": null}}}"#,
        r#"{"fitness": 0.2, "fitness": 0.9}"#,
        r#"{"anchors": {"sink": {"distance": 1}, "basin": {"distance": 2}}}"#,
        r#"{"discoveries": ["sink", "basin", "bed", "sink"]}"#,
        r#"{"stalled_steps": 3.0}"#,
        r#"{"stalled_steps": 3.5}"#,
        r#"{"fitness": 1.5}"#,
        r#"{"anchors": {"sink": {"distance": -1}}}"#,
        r#"{"observation": "caf\u00e9 \"quoted\""}"#,
        r#"{"executor": {"kind": "local_search", "status": "running"}}"#,
        r#"{"executor": null}"#,
        r#"{"memory": {"remembered": ["double doors"], "prefix_valid": true}}"#,
        r#"{"memory": 3}"#,
        r#"{"unknown": 1}"#,
        r#"{"fitness": 0.5} trailing"#,
        r#"[]"#,
        r#"{"anchors": {"snk": {"distance": 1}}}"#,
        "{\"fitness\": 1e999}",
        "{\"fitness\": -0}",
    ] {
        let fast = evidence::from_str("e.json", text, &schema, &onto);
        let slow = evidence::positioned(&SourceFile::new("e.json", text), &schema, &onto);
        assert_eq!(fast, slow, "{text}");
    }
}

/// YAML breaks lines at a lone `\r`, the source file does not: an error
/// after one is still located on a line of the file (found by the mutation
/// properties above, which hold every refusal to a place in its input).
#[test]
fn a_yaml_error_after_a_lone_carriage_return_is_located_in_the_file() {
    let text = "classes:\r  sink: {kind: object\r  bed: {kind: object}\n";
    let src = SourceFile::new("fuzz", text);
    let diags = contextflow::Ontology::from_source(&src).expect_err("unclosed mapping");
    refused_located("ontology", text, &diags);
    let rules = RuleSet::from_sources(vec![src.clone()]).expect_err("not a rule file");
    refused_located("rules", text, &rules);
}

//! Every class of authoring error, produced by a fixture under
//! `tests/fixtures/errors/` and pinned by a snapshot of its rendered message
//! (file, line, column, the line with a caret, what was expected, a hint).

mod common;

use common::*;
use contextflow::contract::Workflow;
use contextflow::diag::Diagnostic;
use contextflow::lang::schema::Schema;
use contextflow::rules::compile::compile;
use contextflow::rules::RuleSet;

fn diagnose(rel: &str) -> Vec<Diagnostic> {
    let src = source(rel);
    let (schema, onto) = (schema(), ontology());
    if rel.ends_with(".cf") {
        Workflow::from_source(&src, &schema, &onto)
            .err()
            .unwrap_or_default()
    } else if rel.ends_with(".cfs") {
        Schema::from_source(&src).err().unwrap_or_default()
    } else if rel.ends_with(".json") {
        contextflow::evidence::from_source(&src, &schema, &onto)
            .err()
            .unwrap_or_default()
    } else {
        match RuleSet::from_sources(vec![src]) {
            Ok(rs) => compile(&rs, &schema, &onto).diagnostics,
            Err(d) => d,
        }
    }
}

#[test]
fn every_error_fixture_is_reported_with_position_and_pinned() {
    let dir = root().join("tests/fixtures/errors");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("fixtures dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(
        names.len() >= 25,
        "expected the full fixture set, found {}",
        names.len()
    );
    for name in names {
        let rel = format!("tests/fixtures/errors/{name}");
        let diags = diagnose(&rel);
        assert!(!diags.is_empty(), "{rel}: expected a diagnostic, got none");
        for d in &diags {
            let loc = d
                .location
                .as_ref()
                .unwrap_or_else(|| panic!("{rel}: diagnostic without location: {d}"));
            assert_eq!(loc.file, rel, "{rel}: diagnostic names the wrong file");
            assert!(loc.line >= 1 && loc.column >= 1);
            assert!(
                d.expected.is_some(),
                "{rel}: diagnostic does not say what was expected: {d}"
            );
            assert!(
                d.source_line.is_some(),
                "{rel}: diagnostic does not quote the line"
            );
        }
        let stem = name.replace('.', "_");
        insta::assert_snapshot!(stem, render(&diags));
    }
}

#[test]
fn suggestions_name_the_closest_known_name() {
    let d = diagnose("tests/fixtures/errors/contract_unknown_label.cf");
    assert_eq!(d[0].code, "unknown-label");
    assert_eq!(d[0].help.as_deref(), Some("did you mean `sink`?"));
    let d = diagnose("tests/fixtures/errors/rules_unknown_factor.yaml");
    assert_eq!(d[0].help.as_deref(), Some("did you mean `handoff_met`?"));
    let d = diagnose("tests/fixtures/errors/contract_unknown_executor.cf");
    assert_eq!(d[0].help.as_deref(), Some("did you mean `local_search`?"));
}

#[test]
fn expression_errors_inside_yaml_point_into_the_string() {
    let d = diagnose("tests/fixtures/errors/rules_unknown_field.yaml");
    let loc = d[0].location.as_ref().unwrap();
    // `  fit: fitnes < 0.3` — the unknown field starts at column 8 of line 3.
    assert_eq!((loc.line, loc.column, loc.len), (3, 8, 6));
}

#[test]
fn table_checks_are_exact() {
    let codes = |f: &str| diagnose(f).iter().map(|d| d.code).collect::<Vec<_>>();
    assert_eq!(
        codes("tests/fixtures/errors/rules_unreachable.yaml"),
        vec!["unreachable-row"]
    );
    assert_eq!(
        codes("tests/fixtures/errors/rules_uncovered.yaml"),
        vec!["uncovered"]
    );
    assert_eq!(
        codes("tests/fixtures/errors/rules_overlap.yaml"),
        vec!["overlap"]
    );
    assert_eq!(
        codes("tests/fixtures/errors/rules_unused_factor.yaml"),
        vec!["unused-factor"]
    );
    let gap = &diagnose("tests/fixtures/errors/rules_uncovered.yaml")[0];
    // handoff false and fitness >= 0.35: exactly the situations above the threshold.
    assert!(
        gap.message
            .starts_with("2 factor situation(s) match no row"),
        "{}",
        gap.message
    );
}

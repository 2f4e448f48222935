//! Every class of authoring error, produced by a fixture under
//! `tests/fixtures/errors/` and pinned by a snapshot of its rendered message
//! (file, line, column, the line with a caret, what was expected, a hint).

mod common;

use common::*;
use contextflow::diag::Diagnostic;
use contextflow::lang::Schema;
use contextflow::rules::compile;
use contextflow::rules::RuleSet;
use contextflow::Workflow;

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
    let codes = |f: &str| {
        diagnose(f)
            .iter()
            .map(|d| d.code.as_str())
            .collect::<Vec<_>>()
    };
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

#[test]
fn an_empty_file_in_a_rule_set_is_warned_about() {
    let (schema, onto) = (schema(), ontology());
    let rules = RuleSet::from_sources(vec![
        source("rules/default.yaml"),
        contextflow::diag::SourceFile::new("rules/empty.yaml", "# nothing yet\n"),
    ])
    .expect("loads");
    let c = compile(&rules, &schema, &onto);
    assert!(c.table.is_some(), "a warning, not an error");
    let w: Vec<&Diagnostic> = c
        .diagnostics
        .iter()
        .filter(|d| d.code == "empty-rule-file")
        .collect();
    assert_eq!(w.len(), 1, "{:?}", c.diagnostics);
    assert!(!w[0].is_error());
    assert_eq!(
        w[0].location.as_ref().map(|l| l.file.as_str()),
        Some("rules/empty.yaml")
    );
}

/// A packet full of unknown labels (a recorder writing raw detector
/// classes): the reader keeps a bounded number of diagnostics, each quoting
/// a bounded window of the one long line, and says how many it dropped; the
/// terminal rendering shows a few per kind and counts the rest.
#[test]
fn diagnostics_on_a_huge_bad_packet_stay_bounded() {
    let (schema, onto) = (schema(), ontology());
    let n = 20_000;
    let anchors: Vec<String> = (0..n)
        .map(|k| format!("\"raw_class_{k:06}\":{{\"distance\":1.5}}"))
        .collect();
    let text = format!("{{\"anchors\":{{{}}}}}", anchors.join(","));
    let src = contextflow::diag::SourceFile::new("big.json", text);
    let d = contextflow::evidence::from_source(&src, &schema, &onto).unwrap_err();
    let max = contextflow::limits::MAX_DIAGNOSTICS_PER_KIND;
    assert_eq!(
        d.len(),
        max + 1,
        "kept at most {max}, plus one that counts the rest"
    );
    let last = d.last().expect("closing diagnostic");
    assert_eq!(last.code, "too-many-errors");
    assert!(
        last.message
            .contains(&format!("{} more `unknown-label`", n - max)),
        "{}",
        last.message
    );
    // The last kept one is located exactly, and quotes a window of its line.
    let k = max - 1;
    let at = src
        .text
        .find(&format!("raw_class_{k:06}"))
        .expect("in text")
        - 1;
    let loc = d[k].location.as_ref().expect("located");
    assert_eq!((loc.line, loc.column), (1, at + 1));
    assert!(d[k].to_string().lines().all(|l| l.chars().count() < 200));
    let shown = render(&d);
    assert!(
        shown.contains(&format!(
            "… and {} more `unknown-label` errors in big.json",
            max - contextflow::diag::SHOWN_PER_KIND
        )),
        "{shown}"
    );
    assert!(
        shown.lines().count() < 200,
        "{} lines",
        shown.lines().count()
    );
}

//! The reference for the cube analysis: every situation enumerated, one
//! at a time, in mixed-radix order (the first factor fastest), each row
//! tried in order. This is what `coverage.rs` did before it reasoned on
//! cubes; the property test below holds the two to the same findings on
//! random tables, both hit policies, with and without a catch-all row.

use super::super::compile::compile_with;
use super::super::RuleSet;
use super::*;
use crate::diag::SourceFile;
use crate::project::Project;
use proptest::prelude::*;

fn enumerate(space: &Space, table: &DecisionTable) -> Findings {
    let cases = &space.cases;
    let n_rows = table.rows.len();
    let mut fires = vec![false; n_rows];
    let mut shadowed_by: Vec<Vec<usize>> = vec![vec![]; n_rows];
    let mut first_gap: Option<Vec<usize>> = None;
    let mut gaps = 0u128;
    let mut overlaps: Vec<(usize, usize, Vec<usize>)> = vec![];
    let total: usize = cases.iter().map(Vec::len).product();
    let mut idx = vec![0usize; cases.len()];
    // The situation as the cube analysis names it: one index per dimension.
    let project = |idx: &[usize]| -> Vec<usize> { space.dims.iter().map(|&d| idx[d]).collect() };
    for _ in 0..total {
        let bits = idx.iter().zip(cases).fold(0u64, |b, (i, c)| b | c[*i].0);
        let mut first: Option<usize> = None;
        for (ri, r) in table.rows.iter().enumerate() {
            if bits & r.care != r.want {
                continue;
            }
            match first {
                None => {
                    first = Some(ri);
                    fires[ri] = true;
                }
                Some(f) => {
                    if !shadowed_by[ri].contains(&f) {
                        shadowed_by[ri].push(f);
                    }
                    if table.hit_policy == HitPolicy::Unique
                        && table.rows[f].update != r.update
                        && !overlaps.iter().any(|(a, b, _)| (*a, *b) == (f, ri))
                    {
                        overlaps.push((f, ri, project(&idx)));
                    }
                }
            }
        }
        if first.is_none() {
            gaps += 1;
            first_gap.get_or_insert_with(|| project(&idx));
        }
        for (d, i) in idx.iter_mut().enumerate() {
            *i += 1;
            if *i < cases[d].len() {
                break;
            }
            *i = 0;
        }
    }
    // Only unreachable rows are reported with the rows that took them.
    for (r, by) in shadowed_by.iter_mut().enumerate() {
        if fires[r] {
            by.clear();
        }
    }
    Findings {
        fires,
        shadowed_by,
        gaps,
        first_gap,
        overlaps,
    }
}

/// A random rule set over the shipped schema: five bool and three numeric
/// factors, up to ten rows, thresholds from a small set so that intervals
/// are shared between rows.
fn random_rules() -> impl Strategy<Value = String> {
    let pool: [(&str, &str, bool); 8] = [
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
        2 => Just("true".to_string()),
        2 => Just("false".to_string()),
        5 => Just("-".to_string()),
        3 => (0u8..5, 0u8..5).prop_map(|(op, v)| {
            let op = ["<", "<=", ">", ">=", "=="][op as usize];
            format!("\"{op} {:.1}\"", v as f64 / 4.0)
        }),
    ];
    let row = proptest::collection::vec(cond, 8);
    (
        proptest::collection::vec(row, 1..10),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(move |(rows, unique, catch_all)| {
            let mut y = String::from("version: 1\n");
            y.push_str(if unique {
                "hit_policy: unique\n"
            } else {
                "hit_policy: first\n"
            });
            y.push_str("factors:\n");
            for (n, e, _) in &pool {
                y.push_str(&format!("  {n}: {e}\n"));
            }
            y.push_str("rows:\n");
            let updates = ["continue", "refine", "transfer", "complete"];
            for (i, r) in rows.iter().enumerate() {
                let parts: Vec<String> = pool
                    .iter()
                    .zip(r)
                    .filter(|((_, _, numeric), c)| *c != "-" && c.starts_with('"') == *numeric)
                    .map(|((n, _, _), c)| format!("{n}: {c}"))
                    .collect();
                y.push_str(&format!(
                    "  - id: r{i}\n    when: {{{}}}\n    update: {}\n",
                    parts.join(", "),
                    updates[i % updates.len()]
                ));
            }
            if catch_all {
                y.push_str("  - id: rest\n    update: continue\n");
            }
            y
        })
}

fn table_of(text: &str) -> DecisionTable {
    let project = Project { root: None };
    let (schema, onto) = (project.schema().unwrap(), project.ontology().unwrap());
    let rules = RuleSet::from_sources(vec![SourceFile::new("random.yaml", text)]).unwrap();
    compile_with(&rules, &schema, &onto, false)
        .table
        .unwrap_or_else(|| panic!("random table compiles:\n{text}"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn cubes_find_what_enumeration_finds(text in random_rules()) {
        let table = table_of(&text);
        let space = Space::new(&table);
        let by_cubes = find(&space, &table).ok().expect("small tables never reach the piece limit");
        prop_assert_eq!(by_cubes, enumerate(&space, &table), "{}", text);
    }
}

#[test]
fn the_default_table_has_no_findings() {
    let project = Project { root: None };
    let (schema, onto) = (project.schema().unwrap(), project.ontology().unwrap());
    let rules = project.rules(None).unwrap();
    let table = compile_with(&rules, &schema, &onto, false).table.unwrap();
    let space = Space::new(&table);
    let found = find(&space, &table).ok().unwrap();
    assert!(found.fires.iter().all(|f| *f));
    assert_eq!((found.gaps, &found.first_gap), (0, &None));
    assert_eq!(found, enumerate(&space, &table));
}

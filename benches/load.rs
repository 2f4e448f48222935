//! `cargo bench --bench load`: what loading costs before the first
//! decision — the default project (schema, ontology, rules, compiled table
//! and its static checks) from the embedded copies and from the files, and
//! the static checks of larger tables: the default rules grown to 24 and to
//! 40 distinct tests by extra rows over extra factors. Medians of repeated
//! loads; the process start is measured by `cargo bench -p contextflow-cli
//! --bench start`.

use contextflow::diag::SourceFile;
use contextflow::project::Project;
use contextflow::rules::compile;
use contextflow::rules::RuleSet;
use std::hint::black_box;
use std::time::Instant;

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut v: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The default rules with `extra` more bool factors, each tested by a row
/// of its own above the default rows (`x{k}: true` while the handoff does
/// not hold and the executor has stopped): every row stays reachable and
/// the table covers every situation, so the check has nothing to report
/// and must prove it.
fn grown_rules(default: &str, extra: usize) -> String {
    let factors: String = (1..=extra)
        .map(|k| format!("  x{k}:\n    expr: executor.steps >= {}\n", 10 + k))
        .collect();
    let rows: String = (1..=extra)
        .map(|k| {
            format!(
                "  - id: extra_{k}\n    when: {{ x{k}: true, handoff_met: false, executor_stopped: true }}\n    update: continue\n    explain: \"extra row {k}\"\n\n"
            )
        })
        .collect();
    default
        .replacen("factors:\n", &format!("factors:\n{factors}"), 1)
        .replacen("rows:\n", &format!("rows:\n{rows}"), 1)
}

fn main() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let embedded = Project { root: None };
    let files = Project::locate(Some(&root));
    let schema = embedded.schema().expect("schema");
    let onto = embedded.ontology().expect("ontology");
    let default_text =
        std::fs::read_to_string(root.join("rules/default.yaml")).expect("default rules");

    let load_embedded = median_ms(41, || {
        black_box(embedded.engine(None).expect("default project loads"));
    });
    let load_files = median_ms(41, || {
        black_box(files.engine(None).expect("default project loads"));
    });
    println!("load: the default project, median of 41 loads\n");
    println!("| what | median ms |");
    println!("|---|---:|");
    println!("| engine from the embedded defaults | {load_embedded:.2} |");
    println!("| engine from the project's files | {load_files:.2} |");

    // Hot reload: the rules read, compiled, checked and published on a live
    // engine; alternating two rule sets so every reload swaps.
    let live = contextflow::LiveEngine::new(embedded.engine(None).expect("loads"));
    let edited = RuleSet::from_sources(vec![SourceFile::new(
        "edited.yaml",
        default_text.replace("  - id: handoff\n", "  - id: handoff_edited\n"),
    )])
    .expect("edited rules parse");
    let shipped = embedded.rules(None).expect("rules");
    let mut flip = false;
    let reload = median_ms(41, || {
        flip = !flip;
        let rs = if flip { &edited } else { &shipped };
        assert!(
            live.reload(black_box(rs)).expect("reloads"),
            "the table swaps"
        );
    });
    println!("| hot reload: compile, check and publish (LiveEngine::reload) | {reload:.2} |");

    println!("\nstatic checks (compile + coverage, reachability, overlap) of larger tables\n");
    println!("| table | tests (atoms) | rows | median ms | checked |");
    println!("|---|---:|---:|---:|---|");
    for (name, extra) in [("default", 0), ("24-test", 5), ("40-test", 21)] {
        let text = grown_rules(&default_text, extra);
        let rules = RuleSet::from_sources(vec![SourceFile::new(format!("{name}.yaml"), text)])
            .expect("grown rules parse");
        let compiled = compile(&rules, &schema, &onto);
        let table = compiled.table.as_ref().unwrap_or_else(|| {
            panic!(
                "the {name} table compiles: {:?}",
                compiled.diagnostics.first()
            )
        });
        let skipped = compiled
            .diagnostics
            .iter()
            .any(|d| d.code == "analysis-skipped");
        let runs = if extra > 10 { 11 } else { 41 };
        let ms = median_ms(runs, || {
            black_box(compile(black_box(&rules), &schema, &onto));
        });
        println!(
            "| {name} | {} | {} | {ms:.2} | {} |",
            table.atoms.len(),
            table.rows.len(),
            if skipped {
                "no: skipped as too large"
            } else {
                "yes, exactly"
            }
        );
    }
}

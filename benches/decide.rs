//! `cargo bench --bench decide`: time per decision on the default rules and a
//! typical packet, compiled table vs direct interpretation, side by side in
//! one run. Prints medians over many samples (this machine is shared and
//! noisy; medians of batched samples are stable where single timings are not).

#[path = "../tests/common/reference.rs"]
mod reference;

use contextflow::diag::SourceFile;
use contextflow::evidence;
use contextflow::project::Project;
use contextflow::rules::FactorValues;
use contextflow::rules::Interpreter;
use contextflow::Engine;
use contextflow::{StageStatus, Workflow};
use std::hint::black_box;
use std::time::Instant;

const SAMPLES: usize = 41;

fn median_ns(mut f: impl FnMut(), batch: usize) -> f64 {
    for _ in 0..batch {
        f();
    }
    let mut samples: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[SAMPLES / 2]
}

/// `a` and `b` timed in alternating batches, so that the machine's drift
/// (it moves by 2x between minutes) falls on both alike: the medians of
/// each, and the median of the per-pair ratios `b / a`.
fn paired_ns(
    mut a: impl FnMut(),
    batch_a: usize,
    mut b: impl FnMut(),
    batch_b: usize,
) -> (f64, f64, f64) {
    let time = |f: &mut dyn FnMut(), batch: usize| {
        let t = Instant::now();
        for _ in 0..batch {
            f();
        }
        t.elapsed().as_nanos() as f64 / batch as f64
    };
    time(&mut a, batch_a);
    time(&mut b, batch_b);
    let mut pairs: Vec<(f64, f64)> = (0..SAMPLES)
        .map(|_| (time(&mut a, batch_a), time(&mut b, batch_b)))
        .collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ratio = median(pairs.iter().map(|(x, y)| y / x).collect());
    let (xs, ys): (Vec<f64>, Vec<f64>) = pairs.drain(..).unzip();
    (median(xs), median(ys), ratio)
}

// Kept whole: the measurements run and print in one sitting, in the order
// docs/performance.md quotes them; pieces would only pass the engine around.
fn main() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let project = Project::locate(Some(&root));
    let engine: Engine = project.engine(None).expect("default rules compile");
    let rules = project.rules(None).expect("rules");
    let mut wf = Workflow::load(
        &root.join("contracts/examples/sink_trace.cf"),
        &engine.schema,
        &engine.ontology,
    )
    .expect("example workflow");
    // C3 (search) active: the busiest point of the sink trace.
    for (i, s) in wf.stages.iter_mut().enumerate() {
        s.status = [
            StageStatus::Done,
            StageStatus::Done,
            StageStatus::Active,
            StageStatus::Pending,
        ][i];
    }
    let ev_path = root.join("contracts/examples/evidence/sink_search_in_view.json");
    let ev = evidence::read(&ev_path, &engine.schema, &engine.ontology).expect("packet");
    let json = evidence::to_json(&ev, &engine.schema, &engine.ontology);
    let interp = Interpreter::new(&rules, &engine.schema, &engine.ontology);

    // Direct interpretation of the stage conditions as well, so both paths do the same work.
    // Direct interpretation of the stage conditions as well, so both paths do the same work.
    let interpreted_context =
        |json: &serde_json::Value| reference::interpreted_context(&engine, &interp, &wf, json);

    // Both paths must agree before their speed means anything.
    let compiled_row = engine.decide(&wf, &ev).row;
    let ctx = interpreted_context(&json);
    assert_eq!(
        compiled_row,
        interp.decide(&json, &ctx),
        "compiled and interpreted disagree"
    );
    let disagree = reference::disagreements(&engine, &interp, &wf, &ev);
    assert!(disagree.is_empty(), "{}", disagree.join("\n"));

    let mut fv = FactorValues::default();
    let compiled = median_ns(
        || {
            black_box(engine.decide_into(black_box(&wf), black_box(&ev), None, &mut fv));
        },
        20_000,
    );
    let fv_fixed = engine.decide(&wf, &ev).factors;
    let lookup = median_ns(
        || {
            black_box(engine.table.select(black_box(&fv_fixed)));
        },
        200_000,
    );
    let context = median_ns(
        || {
            black_box(engine.context(black_box(&wf), black_box(&ev)));
        },
        50_000,
    );
    let interpreted = median_ns(
        || {
            let ctx = interpreted_context(black_box(&json));
            black_box(interp.decide(black_box(&json), &ctx));
        },
        2_000,
    );
    let interp_rows = median_ns(
        || {
            black_box(interp.decide(black_box(&json), black_box(&ctx)));
        },
        2_000,
    );
    // Reading the packet from JSON text: what a robot or service feeding
    // packets pays before the decision. Valid packets take the fast path;
    // the positioned reader runs only to locate an error.
    let text = std::fs::read_to_string(&ev_path).expect("packet");
    let (decision, parse, parse_ratio) = paired_ns(
        || {
            black_box(engine.decide_into(black_box(&wf), black_box(&ev), None, &mut fv));
        },
        10_000,
        || {
            black_box(
                evidence::from_str("e.json", black_box(&text), &engine.schema, &engine.ontology)
                    .ok(),
            );
        },
        2_000,
    );
    let positioned = median_ns(
        || {
            let src = SourceFile::new("e.json", text.as_str());
            black_box(evidence::positioned(&src, &engine.schema, &engine.ontology).ok());
        },
        500,
    );

    println!(
        "decide: default rules ({} factors, {} rows, {} atoms), sink workflow with C3 active",
        engine.table.factors.len(),
        engine.table.rows.len(),
        engine.table.atoms.len()
    );
    println!("median of {SAMPLES} batched samples, one run, same packet\n");
    println!("| path | median ns/decision |");
    println!("|---|---:|");
    println!("| compiled: context + factors + table | {compiled:.0} |");
    println!("|   of which context (stage conditions) | {context:.0} |");
    println!("|   of which table lookup alone | {lookup:.1} |");
    println!("| interpreted: context + factors + rows | {interpreted:.0} |");
    println!("|   of which factors + rows | {interp_rows:.0} |");
    println!("| read packet JSON (fast path, valid packet) | {parse:.0} |");
    println!("| read packet JSON (positioned reader, used on errors) | {positioned:.0} |");
    println!(
        "\ncompiled is {:.1}x faster than direct interpretation",
        interpreted / compiled
    );
    println!(
        "reading a valid packet costs {parse_ratio:.1}x a compiled decision \
         ({parse:.0} against {decision:.0} ns, timed in alternating batches; \
         positioned reader: {:.1}x)",
        positioned / compiled
    );
}

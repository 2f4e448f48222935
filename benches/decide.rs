//! `cargo bench --bench decide`: time per decision on the default rules and a
//! typical packet, compiled table vs direct interpretation, side by side in
//! one run. Prints medians over many samples (this machine is shared and
//! noisy; medians of batched samples are stable where single timings are not).

use contextflow::diag::SourceFile;
use contextflow::evidence;
use contextflow::lang::CtxVar;
use contextflow::lang::Type;
use contextflow::project::Project;
use contextflow::rules::FactorValues;
use contextflow::rules::{IVal, Interpreter};
use contextflow::Engine;
use contextflow::{StageStatus, Workflow};
use std::collections::HashMap;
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
    let interpreted_context = |json: &serde_json::Value| -> HashMap<String, IVal> {
        let empty = HashMap::new();
        let k = wf.active().expect("active");
        let st = &wf.stages[k];
        let t = |e: &contextflow::lang::Expr| interp.eval(e, json, &empty) == IVal::Bool(true);
        let handoff = t(&st.handoff.expr);
        let refinement = st.refine.as_ref().is_some_and(|r| t(&r.expr));
        let expected = st.expected.as_ref().map_or(handoff, |e| t(&e.expr));
        let exec = json["executor"]["kind"].as_str().unwrap_or("");
        let carrier_names: Vec<&str> = st
            .carriers
            .iter()
            .map(|c| engine.executor_name(*c))
            .collect();
        let later = &wf.stages[k + 1..];
        let mut m = HashMap::new();
        m.insert(
            "active.handoff".to_string(),
            IVal::Bool(handoff && (!st.refined || refinement)),
        );
        m.insert("active.expected".to_string(), IVal::Bool(expected));
        m.insert("active.refinement".to_string(), IVal::Bool(refinement));
        m.insert("active.refined".to_string(), IVal::Bool(st.refined));
        m.insert(
            "active.can_refine".to_string(),
            IVal::Bool(st.refine.is_some() && !st.refined),
        );
        m.insert("active.terminal".to_string(), IVal::Bool(st.terminal));
        m.insert(
            "active.carrier_ok".to_string(),
            IVal::Bool(carrier_names.contains(&exec)),
        );
        m.insert(
            "active.has_alternative".to_string(),
            IVal::Bool(carrier_names.iter().any(|c| *c != exec)),
        );
        m.insert(
            "downstream.expected".to_string(),
            IVal::Bool(
                later
                    .iter()
                    .any(|s| s.expected.as_ref().is_some_and(|e| t(&e.expr))),
            ),
        );
        m.insert(
            "downstream.handoff".to_string(),
            IVal::Bool(later.iter().any(|s| t(&s.handoff.expr))),
        );
        // An exit not yet made before the first supported later stage, out of
        // a room the route enters again (`downstream.past_exit`).
        let first_supported = (k + 1..wf.stages.len()).find(|&j| {
            wf.stages[j].status == StageStatus::Pending
                && wf.stages[j].expected.as_ref().is_some_and(|e| t(&e.expr))
        });
        let past_exit = first_supported.is_some_and(|j| {
            (0..j).any(|i| {
                let exit = &wf.stages[i];
                exit.action.as_deref() == Some("exit")
                    && exit.status != StageStatus::Done
                    && exit.target.is_some()
                    && wf.stages[i + 1..=j].iter().any(|s| s.target == exit.target)
                    && !t(&exit.handoff.expr)
            })
        });
        m.insert("downstream.past_exit".to_string(), IVal::Bool(past_exit));
        // Perception has nothing on the target: no anchor, not the region.
        let target_unseen = st.target.is_some_and(|l| {
            let name = engine.ontology.name(l);
            json["anchors"].get(name).is_none() && json["region"].as_str() != Some(name)
        });
        m.insert(
            "active.target_unseen".to_string(),
            IVal::Bool(target_unseen),
        );
        let in_room = |c: &contextflow::Condition| c.mentions.iter().any(|m| m == "region");
        let room_lost = st
            .expected
            .as_ref()
            .is_some_and(|e| in_room(e) && !t(&e.expr))
            && k.checked_sub(1).is_some_and(|j| {
                let p = &wf.stages[j];
                p.status.is_complete() && in_room(&p.handoff) && !t(&p.handoff.expr)
            });
        m.insert("active.room_lost".to_string(), IVal::Bool(room_lost));
        m.insert("active.index".to_string(), IVal::Num(k as f64));
        m.insert(
            "workflow.remaining".to_string(),
            IVal::Num((wf.stages.len() - k - 1) as f64),
        );
        // Without a stage belief nothing is held back.
        for (v, x) in [
            ("active.done_p", 1.0),
            ("downstream.p", 1.0),
            ("belief.entropy", 0.0),
        ] {
            m.insert(v.to_string(), IVal::Num(x));
        }
        m
    };

    // Both paths must agree before their speed means anything.
    let compiled_row = engine.decide(&wf, &ev).row;
    let ctx = interpreted_context(&json);
    assert_eq!(
        compiled_row,
        interp.decide(&json, &ctx),
        "compiled and interpreted disagree"
    );
    let cx = engine.context(&wf, &ev);
    for v in CtxVar::ALL {
        let want = match v.ty() {
            Type::Bool => IVal::Bool(cx.get_bool(v)),
            _ => IVal::Num(cx.nums[v.index()]),
        };
        let got = ctx
            .get(v.path())
            .unwrap_or_else(|| panic!("context {} is not interpreted", v.path()));
        assert_eq!(*got, want, "context {} disagrees", v.path());
    }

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

//! The context of a decision stated a second time, independently of the
//! engine: what each context variable means, computed by direct
//! interpretation of the stage conditions. The decision bench times both
//! paths and the tests hold the engine to it (`tests/decisions.rs`), so a
//! context variable declared without its meaning here fails the test suite,
//! not only a bench nobody runs.
#![allow(dead_code)]

use contextflow::lang::{CtxVar, Type};
use contextflow::rules::{IVal, Interpreter};
use contextflow::{Engine, StageStatus, Workflow};
use std::collections::HashMap;

/// Every context variable's value for `wf` (its active stage) on the
/// packet `json`, without a stage belief.
pub fn interpreted_context(
    engine: &Engine,
    interp: &Interpreter,
    wf: &Workflow,
    json: &serde_json::Value,
) -> HashMap<String, IVal> {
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
    // Without a belief the trust in the executor is its declared prior.
    let declared = engine
        .schema
        .executors
        .iter()
        .find(|e| e.name == exec)
        .map_or(contextflow::lang::DEFAULT_RELIABILITY, |e| e.reliability);
    m.insert("executor.trust".to_string(), IVal::Num(declared));
    m
}

/// Where the engine's context disagrees with [`interpreted_context`], or a
/// variable has no meaning stated there: one line each (empty: agreement).
pub fn disagreements(
    engine: &Engine,
    interp: &Interpreter,
    wf: &Workflow,
    ev: &contextflow::lang::Evidence,
) -> Vec<String> {
    let json = contextflow::evidence::to_json(ev, &engine.schema, &engine.ontology);
    let ctx = interpreted_context(engine, interp, wf, &json);
    let cx = engine.context(wf, ev);
    CtxVar::ALL
        .iter()
        .filter_map(|&v| {
            let want = match v.ty() {
                Type::Bool => IVal::Bool(cx.get_bool(v)),
                _ => IVal::Num(cx.nums[v.index()]),
            };
            match ctx.get(v.path()) {
                None => Some(format!("context {} is not interpreted", v.path())),
                Some(got) if *got != want => Some(format!(
                    "context {} disagrees: engine {want:?}, interpretation {got:?}",
                    v.path()
                )),
                Some(_) => None,
            }
        })
        .collect()
}

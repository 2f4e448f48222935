//! Termination outcomes and the baselines' recovery paths, each produced by a
//! real agent in a small scene (`sim/tests/scenes/corridor.yaml`: a 12 m
//! hallway, a sink at its far end, a chair in a side office).

use contextflow::project::Project;
use contextflow_harness::{run_episode, Agent, EpisodeOutcome, EpisodeSpec};
use contextflow_sim::agent::{Pose, DEFAULT_BUDGET};
use contextflow_sim::metrics::{Outcome, Termination};
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::P2;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

const SINK: P2 = P2::new(10.6, 0.8);

fn corridor(instruction: &str, start_x: f32, goal: P2, budget: u32) -> EpisodeSpec {
    let classes = ClassTable::embedded();
    let scene =
        contextflow_sim::scene::load(&root().join("sim/tests/scenes/corridor.yaml"), &classes)
            .expect("scene");
    EpisodeSpec {
        world: scene.world,
        start: Pose::new(start_x, 0.8, 0.0),
        goal,
        instruction: instruction.into(),
        seed: 7,
        budget,
        sensing: Default::default(),
        repairs: Default::default(),
        belief: contextflow::runtime::BeliefConfig::house(),
    }
}

fn run(agent: Agent, spec: &EpisodeSpec) -> EpisodeOutcome {
    let engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let wf = spec.workflow(&engine).expect("instantiates");
    run_episode(&engine, &ClassTable::embedded(), spec, &wf, agent, None).expect("runs")
}

fn events(o: &EpisodeOutcome) -> Vec<&str> {
    o.updates.iter().map(|(_, k)| k.as_str()).collect()
}

/// Runs `agent` and checks how it ended and how that is scored.
fn ends(agent: Agent, spec: &EpisodeSpec, how: Termination, scored: Outcome) -> EpisodeOutcome {
    let o = run(agent, spec);
    assert_eq!(o.termination, how, "{agent:?}: {:?}", events(&o));
    assert_eq!(o.metrics.outcome, scored, "{agent:?}: {:?}", o.metrics);
    o
}

#[test]
fn stopping_at_the_goal_is_a_success() {
    // Started 4 m from the sink, facing it: every agent can see it.
    let spec = corridor(
        "Walk down the hallway and stop at the sink.",
        6.6,
        SINK,
        DEFAULT_BUDGET,
    );
    for agent in [Agent::ContextFlow, Agent::ExecDriven, Agent::FullReplan] {
        let o = ends(agent, &spec, Termination::Arrived, Outcome::Success);
        assert!(o.metrics.success && o.metrics.spl > 0.5, "{:?}", o.metrics);
    }
}

#[test]
fn arriving_at_the_wrong_place_is_a_wrong_stop() {
    // The instruction names the chair; the episode's goal is the sink 5 m
    // away. The agent believes it has arrived: a wrong stop, not an early one.
    let spec = corridor(
        "Go into the office and stop at the chair.",
        0.6,
        SINK,
        DEFAULT_BUDGET,
    );
    for agent in [Agent::ContextFlow, Agent::ExecDriven] {
        let o = ends(agent, &spec, Termination::Arrived, Outcome::WrongStop);
        assert!(!o.metrics.success && o.metrics.ne > 3.0);
    }
}

#[test]
fn a_target_that_is_not_there_ends_in_an_early_stop_after_every_recovery() {
    // No bathtub in the scene: the endpoint approach fails, so the
    // baselines search, approach again and finally give up.
    let spec = corridor(
        "Walk down the hallway and stop at the bathtub.",
        0.6,
        SINK,
        DEFAULT_BUDGET,
    );

    let exec = ends(
        Agent::ExecDriven,
        &spec,
        Termination::GaveUp,
        Outcome::EarlyStop,
    );
    let ev = events(&exec);
    assert!(
        ev.contains(&"next_carrier"),
        "searched before giving up: {ev:?}"
    );
    assert_eq!(ev.last(), Some(&"give_up"), "{ev:?}");

    let replan = ends(
        Agent::FullReplan,
        &spec,
        Termination::GaveUp,
        Outcome::EarlyStop,
    );
    let ev = events(&replan);
    assert_eq!(ev.iter().filter(|e| **e == "replan").count(), 3, "{ev:?}");
    assert_eq!(ev.last(), Some(&"give_up"), "{ev:?}");
    // Replanning resumes where it is: the hallway stage it completed is
    // never handed off twice.
    assert_eq!(ev.iter().filter(|e| **e == "handoff").count(), 1, "{ev:?}");
}

#[test]
fn a_run_that_ends_on_the_budget_is_never_a_success() {
    // Fifty steps are enough to come within 3 m of a goal 2 m ahead, not to
    // finish the stages: the run ends near the goal without STOP.
    let near = P2::new(2.6, 0.8);
    let spec = corridor("Walk down the hallway and stop at the sink.", 0.6, near, 50);
    for agent in [Agent::ContextFlow, Agent::ExecDriven] {
        let o = ends(agent, &spec, Termination::Budget, Outcome::Budget);
        assert!(o.metrics.oracle_success, "{agent:?} passed near the goal");
        assert!(
            !o.metrics.success && o.metrics.spl == 0.0,
            "{:?}",
            o.metrics
        );
    }
}

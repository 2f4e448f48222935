//! Judging handoffs against the truth: an exit is judged by the place left, a
//! room by its kind, an object by having been within reach during the stage;
//! each stage once; a STOP by the target where the body stands; and a whole
//! episode's counts reach the benchmark's results.

use contextflow::instantiate::OfflineInstantiator;
use contextflow::project::Project;
use contextflow_harness::audit::{ClaimTally, Reported, StageAudit, Truth};
use contextflow_harness::{run_episode, Agent, EpisodeSpec};
use contextflow_sim::agent::{Pose, DEFAULT_BUDGET};
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::P2;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn truth(place: &str, room: &str, reached: &[&str]) -> Truth {
    Truth {
        place: Some(place.into()),
        room: Some(room.into()),
        reached: reached.iter().map(|s| s.to_string()).collect(),
    }
}

/// An executor's reports are tallied against the stage's goal, for the
/// calibration of its reliability: a claim is true where the goal is met,
/// a walk on where it is not yet; a stage that names nothing is not judged.
#[test]
fn claims_and_walks_are_tallied_against_the_goal() {
    let engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let wf = OfflineInstantiator::new(&engine.schema, &engine.ontology)
        .instantiate("Walk out of the bedroom and stop at the sink.")
        .expect("instantiates")
        .workflow;
    let on = &engine.ontology;
    let mut a = StageAudit::default();
    let (bedroom, hall) = (truth("bed1", "bedroom", &[]), truth("hall", "hallway", &[]));
    a.observe(Some(0), &bedroom);
    a.reported(&wf, 0, Reported::Walk("route_nav"), on, &bedroom);
    a.reported(&wf, 0, Reported::Claim("route_nav"), on, &bedroom);
    a.reported(&wf, 0, Reported::Walk("route_nav"), on, &hall);
    a.reported(&wf, 0, Reported::Claim("route_nav"), on, &hall);
    let last = wf.stages.len() - 1;
    let at_sink = truth("bath", "bathroom", &["sink"]);
    a.reported(
        &wf,
        last,
        Reported::Claim("endpoint_approach"),
        on,
        &at_sink,
    );
    let tally = |e: &str| a.support.claims.get(e).copied().unwrap_or_default();
    assert_eq!(
        tally("route_nav"),
        ClaimTally {
            judged: 2,
            true_claims: 1,
            walks_judged: 2,
            true_walks: 1
        }
    );
    assert_eq!(tally("endpoint_approach").true_claims, 1);
    assert!((tally("route_nav").precision() - 0.5).abs() < 1e-9);
    // Summed over episodes as the benchmark sums them.
    let mut total = contextflow_harness::audit::Support::default();
    total.add(&a.support);
    total.add(&a.support);
    assert_eq!(total.claims["route_nav"].judged, 4);
}

#[test]
fn each_stage_is_judged_by_what_its_contract_names() {
    let engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let wf = OfflineInstantiator::new(&engine.schema, &engine.ontology)
        .instantiate(
            "Walk out of the bedroom, go past the sofa, enter the kitchen and stop at the sink.",
        )
        .expect("instantiates")
        .workflow;
    let names: Vec<(Option<&str>, Option<&str>)> = wf
        .stages
        .iter()
        .map(|s| {
            (
                s.action.as_deref(),
                s.target
                    .map(|t| engine.ontology.classes[t as usize].name.as_str()),
            )
        })
        .collect();
    assert_eq!(names[0], (Some("exit"), Some("bedroom")), "{names:?}");
    let on = &engine.ontology;
    let mut a = StageAudit::default();

    // The exit handed on while still in the same bedroom: unsupported.
    a.observe(Some(0), &truth("bed1", "bedroom", &[]));
    a.handed_off(&wf, 0, on, &truth("bed1", "bedroom", &[]));
    assert_eq!((a.support.handoffs, a.support.unsupported), (1, 1));
    // Handed on again after a repair: judged once only.
    a.observe(Some(0), &truth("hall", "hallway", &[]));
    a.handed_off(&wf, 0, on, &truth("hall", "hallway", &[]));
    assert_eq!((a.support.handoffs, a.support.unsupported), (1, 1));

    // Past the sofa: it came within reach during the stage, then was left behind.
    let sofa = names
        .iter()
        .position(|n| n.1 == Some("sofa"))
        .expect("a sofa stage");
    a.observe(Some(sofa), &truth("living", "living_room", &["sofa"]));
    a.observe(Some(sofa), &truth("living", "living_room", &[]));
    a.handed_off(&wf, sofa, on, &truth("living", "living_room", &[]));
    assert_eq!((a.support.handoffs, a.support.unsupported), (2, 1));

    // Into the kitchen, judged by the room's kind where it is handed on.
    let kitchen = names
        .iter()
        .position(|n| n.1 == Some("kitchen"))
        .expect("a kitchen stage");
    a.observe(Some(kitchen), &truth("living", "living_room", &[]));
    a.handed_off(&wf, kitchen, on, &truth("living", "living_room", &[]));
    assert_eq!((a.support.handoffs, a.support.unsupported), (3, 2));
    assert!((a.support.rate() - 2.0 / 3.0).abs() < 1e-9);

    // A STOP is judged where the body stands: a sink passed earlier in the
    // stage does not support stopping away from it.
    let sink = wf.stages.len() - 1;
    a.observe(Some(sink), &truth("kitchen", "kitchen", &["sink"]));
    a.stopped(&wf, on, &truth("kitchen", "kitchen", &[]));
    assert_eq!((a.support.stops, a.support.unsupported_stops), (1, 1));
    a.stopped(&wf, on, &truth("kitchen", "kitchen", &["sink", "counter"]));
    assert_eq!((a.support.stops, a.support.unsupported_stops), (2, 1));
    assert!((a.support.stop_rate() - 0.5).abs() < 1e-9);
    // Stops are not handoffs.
    assert_eq!(a.support.handoffs, 3);
}

#[test]
fn an_episode_reports_its_judged_handoffs() {
    let classes = ClassTable::embedded();
    let scene =
        contextflow_sim::scene::load(&root().join("sim/tests/scenes/corridor.yaml"), &classes)
            .expect("scene");
    let spec = EpisodeSpec {
        world: scene.world,
        start: Pose::new(0.8, 0.8, 0.0),
        goal: P2::new(10.6, 0.8),
        instruction: "Go past the chair and walk to the end of the hallway. Stop at the sink."
            .into(),
        seed: 7,
        budget: DEFAULT_BUDGET,
        sensing: Default::default(),
        repairs: Default::default(),
        belief: contextflow::runtime::BeliefConfig::house(),
    };
    let engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let wf = spec.workflow(&engine).expect("instantiates");
    for agent in [Agent::ContextFlow, Agent::ExecDriven] {
        let o = run_episode(&engine, &classes, &spec, &wf, agent, None).expect("runs");
        assert!(
            o.support.handoffs >= 1 && o.support.unsupported <= o.support.handoffs,
            "{}: {:?} {:?}",
            agent.name(),
            o.support,
            o.updates
        );
        // A run that stopped has its one STOP judged; one that ran out has none.
        assert_eq!(
            o.support.stops,
            u32::from(o.termination.stopped()),
            "{}: {:?}",
            agent.name(),
            o.termination
        );
    }
}

//! Geometry, perception statistics, each executor and its flaw on small
//! hand-made scenes, the metrics on worked examples, scene errors, and the
//! generator's determinism.

use contextflow_sim::agent::{Action, Agent, Pose};
use contextflow_sim::executors::{make, Goal, Status};
use contextflow_sim::metrics::{summarise, Evaluator, Outcome, Termination};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::role::Role;
use contextflow_sim::scene::{self, ClassTable, Scene};
use contextflow_sim::world::P2;

fn scene(name: &str) -> Scene {
    let classes = ClassTable::embedded();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = if name == "sink_demo" {
        dir.join("scenes/sink_demo.yaml")
    } else {
        dir.join(format!("tests/scenes/{name}.yaml"))
    };
    scene::load(&p, &classes).unwrap_or_else(|e| panic!("{e}"))
}

fn goal(action: &str, target: &str, classes: &ClassTable) -> Goal {
    Goal::new(
        action,
        Some(target.into()),
        &format!("{action} {target}"),
        classes,
    )
}

/// Runs an executor until it terminates; returns the agent and final report.
fn run(
    s: &Scene,
    exec: Role,
    g: Goal,
    pose: Pose,
    cfg: PerceptionConfig,
    seed: u64,
    budget: u32,
) -> (Agent, contextflow_sim::executors::Report) {
    let classes = ClassTable::embedded();
    let perception = Perception::new(&s.world, &classes, cfg);
    let mut rng = Rng::new(seed);
    let mut agent = Agent::new(pose);
    let mut e = make(exec);
    e.start(g, &agent.pose);
    let mut collided = false;
    for _ in 0..budget {
        let obs = perception.observe(&agent.pose, collided, &mut rng);
        match e.act(&obs, &agent.pose, &s.world.grid) {
            Some(a) => agent.act(&s.world, a),
            None => break,
        }
        collided = agent.collided;
    }
    (agent, e.report())
}

// ---------------------------------------------------------------- geometry

#[test]
fn walls_block_motion_and_doors_let_it_through() {
    let s = scene("corridor");
    let w = &s.world;
    // Walking into the corridor's side wall stops the agent.
    let mut a = Agent::new(Pose::new(2.0, 0.8, 90.0));
    for _ in 0..10 {
        a.act(w, Action::Forward);
    }
    assert!(
        a.pose.y < 1.6 - w.agent_radius + 0.01,
        "stayed inside: {:?}",
        a.pose
    );
    assert!(a.collided);
    // Through the door into the side room.
    let mut a = Agent::new(Pose::new(6.5, 0.8, 90.0));
    for _ in 0..12 {
        a.act(w, Action::Forward);
    }
    assert!(a.pose.y > 2.5, "walked through the doorway: {:?}", a.pose);
    assert_eq!(
        w.rooms[w.room_at(a.pose.position()).unwrap()].kind,
        "office"
    );
}

#[test]
fn line_of_sight_passes_a_doorway_but_not_a_wall() {
    let w = scene("corridor").world;
    assert!(
        w.line_of_sight(P2::new(6.5, 0.5), P2::new(6.5, 4.0)),
        "through the door"
    );
    assert!(
        !w.line_of_sight(P2::new(3.0, 0.8), P2::new(6.5, 4.0)),
        "through the wall"
    );
    assert!(
        w.line_of_sight(P2::new(0.5, 0.8), P2::new(11.5, 0.8)),
        "down the corridor"
    );
}

#[test]
fn sliding_along_a_wall_keeps_moving() {
    let w = scene("corridor").world;
    // Heading 60° into the wall: blocked straight ahead, slides along x.
    let mut a = Agent::new(Pose::new(2.0, 1.2, 60.0));
    let x0 = a.pose.x;
    for _ in 0..8 {
        a.act(&w, Action::Forward);
    }
    assert!(a.pose.x > x0 + 0.5, "slid: {:?}", a.pose);
}

// ---------------------------------------------------------------- perception

#[test]
fn miss_rate_grows_with_distance() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    let p = Perception::new(&s.world, &classes, PerceptionConfig::default());
    let mut rng = Rng::new(42);
    let rate = |x: f32, rng: &mut Rng| {
        let pose = Pose::new(x, 0.8, 0.0);
        let hits = (0..2000)
            .filter(|_| {
                p.observe(&pose, false, rng)
                    .detections
                    .iter()
                    .any(|d| d.class == "sink" || d.class == "bathtub" || d.class == "counter")
            })
            .count();
        1.0 - hits as f64 / 2000.0
    };
    let (near, mid, far) = (
        rate(10.3, &mut rng),
        rate(8.3, &mut rng),
        rate(5.8, &mut rng),
    );
    assert!(
        near < mid && mid < far,
        "miss rates {near:.3} {mid:.3} {far:.3}"
    );
    assert!(
        near < 0.25 && far > 0.5,
        "miss rates {near:.3} {mid:.3} {far:.3}"
    );
}

#[test]
fn same_seed_same_detections_and_confusion_happens() {
    let s = scene("sink_demo");
    let classes = ClassTable::embedded();
    let p = Perception::new(&s.world, &classes, PerceptionConfig::default());
    let pose = Pose::new(15.0, 0.0, 0.0);
    let draw = |seed| {
        let mut rng = Rng::new(seed);
        (0..200)
            .map(|_| p.observe(&pose, false, &mut rng))
            .collect::<Vec<_>>()
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));
    let obs = draw(9);
    let confused = obs
        .iter()
        .flat_map(|o| &o.detections)
        .filter(|d| d.class == "bathtub" || d.class == "counter")
        .count();
    assert!(confused > 0, "sinks are sometimes reported as look-alikes");
    // Confidence is noisy, and lower when confused.
    let sink_conf: Vec<f32> = obs
        .iter()
        .flat_map(|o| &o.detections)
        .filter(|d| d.class == "sink")
        .map(|d| d.confidence)
        .collect();
    let spread = sink_conf.iter().cloned().fold(f32::NEG_INFINITY, f32::max)
        - sink_conf.iter().cloned().fold(f32::INFINITY, f32::min);
    assert!(spread > 0.1);
}

#[test]
fn room_estimate_is_noisy_only_near_boundaries() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    let p = Perception::new(&s.world, &classes, PerceptionConfig::default());
    let mut rng = Rng::new(3);
    let flips = |pose: Pose, rng: &mut Rng| {
        (0..1000)
            .filter(|_| p.observe(&pose, false, rng).region.as_deref() != Some("hallway"))
            .count()
    };
    assert_eq!(
        flips(Pose::new(2.0, 0.8, 0.0), &mut rng),
        0,
        "far from any other room"
    );
    let near_door = flips(Pose::new(6.5, 1.3, 90.0), &mut rng);
    assert!(
        near_door > 200 && near_door < 500,
        "{near_door} flips of 1000 at the doorway"
    );
}

// ---------------------------------------------------------------- executors

#[test]
fn route_nav_reaches_a_visible_target_with_coarse_tolerance() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Route,
        goal("go_to", "sink", &classes),
        Pose::new(0.6, 0.8, 0.0),
        PerceptionConfig::default(),
        1,
        200,
    );
    assert_eq!(r.status, Status::Succeeded);
    let d = (a.pose.position() - P2::new(11.3, 0.8)).norm();
    assert!(
        d < 1.6 && d > 0.5,
        "stops within its coarse 1.5 m tolerance, not at the target: {d:.2}"
    );
}

/// A bare turn turns the angle the words name (the graph executors'
/// reading), in the agent's 15° steps, and ends there.
#[test]
fn route_nav_turns_the_angle_the_words_name() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    for (text, degrees) in [
        ("turn left", 90.0),
        ("turn slightly right", -45.0),
        ("turn around", 180.0),
        ("turn with the sink on your left", 0.0),
    ] {
        let g = Goal::new("turn", None, text, &classes);
        let (a, r) = run(
            &s,
            Role::Route,
            g,
            Pose::new(0.6, 0.8, 0.0),
            PerceptionConfig::default(),
            1,
            40,
        );
        assert_eq!(r.status, Status::Succeeded, "{text}");
        let turned = a.pose.heading.to_degrees();
        let off = ((turned - degrees) % 360.0 + 540.0) % 360.0 - 180.0;
        assert!(
            off.abs() < 1.0,
            "{text}: turned {turned:.1}°, expected {degrees}°"
        );
    }
}

#[test]
fn route_nav_declares_success_at_a_look_alike() {
    let s = scene("lookalike");
    let classes = ClassTable::embedded();
    // A detector that always reports look-alikes: the plain door near the
    // start is seen as double doors, and the executor trusts it.
    let cfg = PerceptionConfig {
        confusion_base: 1.0,
        ..PerceptionConfig::default()
    };
    let (a, r) = run(
        &s,
        Role::Route,
        goal("go_to", "double_doors", &classes),
        Pose::new(4.0, 1.0, 0.0),
        cfg,
        2,
        200,
    );
    assert_eq!(r.status, Status::Succeeded);
    let to_plain = (a.pose.position() - P2::new(6.0, 1.0)).norm();
    let to_double = (a.pose.position() - P2::new(3.0, 4.0)).norm();
    assert!(
        to_plain < to_double,
        "ended at the look-alike: {:?}",
        a.pose
    );
}

#[test]
fn route_nav_explores_for_an_unknown_target_and_enters_rooms() {
    let s = scene("sink_demo");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Route,
        goal("enter", "bathroom", &classes),
        Pose::new(1.2, 1.2, 0.0),
        PerceptionConfig::default(),
        5,
        500,
    );
    assert_eq!(r.status, Status::Succeeded, "{:?}", a.pose);
    assert!(a.steps > 20);
}

#[test]
fn local_search_keeps_searching_with_the_target_in_view_and_fails_in_corridors() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Search,
        goal("search", "sink", &classes),
        Pose::new(0.6, 0.8, 0.0),
        PerceptionConfig::default(),
        3,
        500,
    );
    // The sink is in view down the corridor from the start, but the search
    // covers its 4 m reach, scans, and ends by coverage far from it.
    assert_eq!(r.status, Status::Succeeded);
    let d = (a.pose.position() - P2::new(11.3, 0.8)).norm();
    assert!(d > 5.0, "ended {d:.1} m from the sink");
    assert!(a.steps >= 24, "the 360° scan alone takes 24 steps");
}

#[test]
fn local_search_ends_on_a_close_confident_detection() {
    let s = scene("sink_demo");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Search,
        goal("search", "sink", &classes),
        Pose::new(15.5, 0.0, 0.0),
        PerceptionConfig::default(),
        4,
        500,
    );
    assert_eq!(r.status, Status::Succeeded);
    assert!(r.confidence >= 0.75, "{r:?}");
    let nearest = [P2::new(16.9, -1.4), P2::new(16.9, 0.9)]
        .iter()
        .map(|p| (p - a.pose.position()).norm())
        .fold(f32::INFINITY, f32::min);
    assert!(nearest <= 1.8, "close to a sink: {nearest:.2}");
}

#[test]
fn endpoint_approach_stops_precisely_at_a_visible_target() {
    let s = scene("sink_demo");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Approach,
        goal("stop", "sink", &classes),
        Pose::new(14.5, 0.9, 0.0),
        PerceptionConfig::default(),
        6,
        200,
    );
    assert_eq!(r.status, Status::Succeeded);
    let d = (a.pose.position() - P2::new(16.9, 0.9)).norm();
    assert!(d <= 1.0, "stopped {d:.2} m from the sink");
    assert!(
        a.pose.bearing_to(P2::new(16.9, 0.9)).abs() <= 25.0,
        "facing it"
    );
}

#[test]
fn endpoint_approach_fails_when_the_target_is_out_of_view() {
    let s = scene("sink_demo");
    let classes = ClassTable::embedded();
    let (a, r) = run(
        &s,
        Role::Approach,
        goal("stop", "sink", &classes),
        Pose::new(14.5, 0.9, 180.0),
        PerceptionConfig::default(),
        6,
        200,
    );
    assert_eq!(r.status, Status::Failed);
    assert!(a.steps <= 4, "gives up after a glance either side");
}

#[test]
fn endpoint_approach_is_slow_over_long_distances() {
    let s = scene("corridor");
    let classes = ClassTable::embedded();
    let (route, _) = run(
        &s,
        Role::Route,
        goal("go_to", "sink", &classes),
        Pose::new(6.8, 0.8, 0.0),
        PerceptionConfig::default(),
        9,
        300,
    );
    let (approach, r) = run(
        &s,
        Role::Approach,
        goal("stop", "sink", &classes),
        Pose::new(6.8, 0.8, 0.0),
        PerceptionConfig::default(),
        9,
        300,
    );
    assert_eq!(r.status, Status::Succeeded);
    assert!(
        approach.steps as f32 > 1.8 * route.steps as f32,
        "approach {} vs route {} steps",
        approach.steps,
        route.steps
    );
}

// ---------------------------------------------------------------- metrics

#[test]
fn metrics_on_worked_examples() {
    let w = scene("corridor").world;
    let ev = Evaluator::new(&w, P2::new(1.0, 0.8), P2::new(11.0, 0.8));
    assert!(
        (ev.reference_length - 10.0).abs() < 0.15,
        "{}",
        ev.reference_length
    );
    // Straight to 1 m short of the goal and stop: success, NE 1, SPL ≈ 1.
    let path: Vec<(f32, f32)> = (0..=36).map(|k| (1.0 + k as f32 * 0.25, 0.8)).collect();
    let m = ev.evaluate(&path, Termination::Arrived, 36);
    assert!(m.success && m.end_success && m.oracle_success);
    assert!((m.ne - 1.0).abs() < 0.15, "{}", m.ne);
    assert!(m.spl > 0.95 && m.spl <= 1.0, "{}", m.spl);
    assert!((m.progress - 0.9).abs() < 0.02, "{}", m.progress);
    assert_eq!(m.outcome, Outcome::Success);
    // A detour doubling the path halves SPL.
    let mut detour: Vec<(f32, f32)> = (0..=36).map(|k| (1.0 + k as f32 * 0.25, 0.8)).collect();
    detour.extend((0..=36).rev().map(|k| (1.0 + k as f32 * 0.25, 0.8)));
    detour.extend((0..=36).map(|k| (1.0 + k as f32 * 0.25, 0.8)));
    let m = ev.evaluate(&detour, Termination::Arrived, 108);
    assert!((m.spl - 1.0 / 3.0).abs() < 0.05, "{}", m.spl);
    // Giving up 3 m from the start: an early stop, 20% progress.
    let m = ev.evaluate(&[(1.0, 0.8), (3.0, 0.8)], Termination::GaveUp, 8);
    assert_eq!(m.outcome, Outcome::EarlyStop);
    assert!(!m.success && !m.oracle_success);
    assert!((m.progress - 0.2).abs() < 0.02);
    // Believing it has arrived past a goal halfway along: oracle success, a
    // wrong stop. The same place without that belief is an early stop: the
    // outcome follows what the agent declared, not how far it went.
    let ev_mid = Evaluator::new(&w, P2::new(1.0, 0.8), P2::new(7.0, 0.8));
    let over: Vec<(f32, f32)> = (0..=42).map(|k| (1.0 + k as f32 * 0.25, 0.8)).collect();
    let m = ev_mid.evaluate(&over, Termination::Arrived, 42);
    assert!(!m.success && m.oracle_success);
    assert_eq!(m.outcome, Outcome::WrongStop, "{m:?}");
    let m = ev_mid.evaluate(&over, Termination::GaveUp, 42);
    assert_eq!(m.outcome, Outcome::EarlyStop, "{m:?}");
    // Never stopping: budget, and never a success, even within 3 m of the goal.
    assert_eq!(
        ev.evaluate(&[(1.0, 0.8)], Termination::Budget, 500).outcome,
        Outcome::Budget
    );
    let m = ev.evaluate(&path, Termination::Budget, 500);
    assert!(!m.success && m.end_success && m.spl == 0.0, "{m:?}");
    assert_eq!(m.outcome, Outcome::Budget);
    let sum = summarise(&[
        ev.evaluate(&path, Termination::Arrived, 36),
        ev.evaluate(&[(1.0, 0.8), (3.0, 0.8)], Termination::GaveUp, 8),
        ev.evaluate(&path, Termination::Budget, 500),
    ]);
    let third = 1.0 / 3.0;
    assert!((sum.sr - third).abs() < 1e-9 && (sum.end_sr - 2.0 * third).abs() < 1e-9);
    assert!((sum.early_stop - third).abs() < 1e-9 && (sum.budget - third).abs() < 1e-9);
}

// ---------------------------------------------------------------- scenes and generator

#[test]
fn scene_errors_name_file_line_and_column() {
    let classes = ClassTable::embedded();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/bad_class.yaml");
    let e = scene::load(&p, &classes).unwrap_err();
    assert_eq!((e.line, e.column), (5, 14), "{e}");
    assert!(e.message.contains("sofa_bed"), "{e}");
    let e = scene::parse(
        "x.yaml",
        "name: x\nrooms:\n  - { id: a, kind: bedroom, rect: [0, 0, 4] }\n",
        &classes,
    )
    .unwrap_err();
    assert_eq!(e.line, 3, "{e}");
    let e = scene::parse("y.yaml", "name: y\nrooms: [\n", &classes).unwrap_err();
    assert!(e.line >= 2, "{e}");
}

#[test]
fn generated_houses_are_deterministic_connected_and_furnished() {
    let classes = ClassTable::embedded();
    for seed in 0..20u64 {
        let n = 4 + (seed as usize % 9);
        let a = contextflow_sim::generate::house(seed, n, &classes);
        let b = contextflow_sim::generate::house(seed, n, &classes);
        assert_eq!(a.rooms, b.rooms);
        assert_eq!(a.objects, b.objects);
        assert_eq!(a.rooms.len(), n + 1, "n rooms plus a hallway");
        // Every room is reachable from the hallway.
        let hall = a.room_center(0);
        let field = contextflow_sim::planning::distance_field(&a.grid, hall);
        for (i, r) in a.rooms.iter().enumerate() {
            let reachable = (0..field.len())
                .filter(|&c| field[c].is_finite() && a.room_at(a.grid.center(c)) == Some(i))
                .count();
            assert!(reachable > 20, "seed {seed}: {} unreachable", r.id);
        }
        for must in ["bed", "sink", "fridge", "toilet"] {
            assert!(
                a.objects.iter().any(|o| o.class == must),
                "seed {seed}: no {must}"
            );
        }
        for c in a.classes() {
            assert!(classes.knows(&c), "{c}");
        }
    }
}

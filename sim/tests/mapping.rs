//! The executors' observed map and odometry: the map holds only what the
//! depth sensor saw, odometry drifts only when noise is asked for, no
//! executor ever plans through a cell its map has not observed, and one told
//! to avoid a landmark instance (a stage failed on it) passes it over.

use contextflow_sim::agent::{Action, Agent, Pose};
use contextflow_sim::executors::{make, Executor, Goal, Status};
use contextflow_sim::mapping::{MapSource, ObservedMap, Odometry, OdometryNoise, Senses, Sensing};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::role::Role;
use contextflow_sim::scene::{self, ClassTable, Scene};
use contextflow_sim::world::{World, P2};
use proptest::prelude::*;

fn sink_demo() -> Scene {
    let classes = ClassTable::embedded();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sink_demo.yaml");
    scene::load(&p, &classes).unwrap_or_else(|e| panic!("{e}"))
}

fn exact() -> Sensing {
    Sensing {
        odometry: OdometryNoise::scaled(0.0),
        ..Sensing::default()
    }
}

/// Runs an executor on what `senses` gives it until it ends or `steps` pass.
fn drive_on_observed_map(
    world: &World,
    perception: &Perception,
    rng: &mut Rng,
    agent: &mut Agent,
    senses: &mut Senses,
    e: &mut dyn Executor,
    steps: u32,
) {
    for _ in 0..steps {
        let obs = perception.observe(&agent.pose, agent.collided, rng);
        senses.update(world, &agent.pose);
        match e.act(&obs, &senses.pose(&agent.pose), senses.map(world)) {
            Some(a) => agent.act(world, a),
            None => break,
        }
    }
}

#[test]
fn the_observed_map_holds_only_what_the_sensor_saw() {
    let s = sink_demo();
    let w = &s.world;
    let mut map = ObservedMap::new(w, 90.0, 5.0);
    assert_eq!(map.known_cells(), 0, "an observed map starts empty");
    // In the closet (0..2.5 square), facing +x towards its door at (2.5, 1.2).
    let pose = Pose::new(1.2, 1.2, 0.0);
    map.observe(w, &pose, &pose);
    let g = map.grid();
    let known = |x: f32, y: f32| g.index(P2::new(x, y)).is_some_and(|i| g.known[i]);
    assert!(known(2.0, 1.2), "in view, in front");
    assert!(known(4.0, 1.2), "in view through the open door");
    assert!(!known(4.0, 3.5), "the bedroom behind the closet's wall");
    assert!(
        !known(0.2, 1.2),
        "behind the agent, beyond its own surroundings"
    );
    assert!(!known(8.0, 1.2), "beyond the depth range");
    // What it knows, it knows truly (exact pose): free where the house is free.
    for i in 0..g.free.len() {
        if g.known[i] {
            assert_eq!(g.free[i], w.grid.free[i], "cell {i}");
        } else {
            assert!(!g.free[i], "an unknown cell is never free");
        }
    }
    // Turning shows more; looking again from the same pose changes nothing.
    let before = map.known_cells();
    let r0 = map.grid().revision;
    map.observe(w, &pose, &pose);
    assert_eq!(map.grid().revision, r0);
    let turned = Pose::new(1.2, 1.2, 180.0);
    map.observe(w, &turned, &turned);
    assert!(map.known_cells() > before);
    assert!(map.grid().revision > r0);
}

fn drive(world: &World, noise: OdometryNoise, seed: u64) -> (Agent, Odometry) {
    let start = Pose::new(1.2, 1.2, 0.0);
    let mut agent = Agent::new(start);
    let mut odo = Odometry::new(start, noise, Rng::new(seed));
    let mut rng = Rng::new(99);
    for _ in 0..300 {
        let a = match rng.below(4) {
            0 => Action::TurnLeft,
            1 => Action::TurnRight,
            _ => Action::Forward,
        };
        agent.act(world, a);
        odo.update(&agent.pose);
    }
    (agent, odo)
}

#[test]
fn exact_odometry_follows_the_body_and_noisy_odometry_drifts_the_same_way_per_seed() {
    let s = sink_demo();
    let (agent, odo) = drive(&s.world, OdometryNoise::scaled(0.0), 1);
    let err = (odo.pose().position() - agent.pose.position()).norm();
    assert!(err < 1e-3, "exact odometry off by {err} m");
    assert!(agent.path.len() > 100);

    let (agent, a) = drive(&s.world, OdometryNoise::scaled(4.0), 1);
    let (_, b) = drive(&s.world, OdometryNoise::scaled(4.0), 1);
    let (_, c) = drive(&s.world, OdometryNoise::scaled(4.0), 2);
    assert_eq!(a.pose(), b.pose(), "same seed, same drift");
    assert_ne!(a.pose(), c.pose(), "another seed, another drift");
    let err = (a.pose().position() - agent.pose.position()).norm();
    assert!(err > 1e-3, "noisy odometry did not drift");
}

#[test]
fn a_blocked_step_measures_no_motion() {
    let s = sink_demo();
    // Facing the closet's west wall from close by: forward is blocked.
    let start = Pose::new(0.3, 0.6, 180.0);
    let mut agent = Agent::new(start);
    let mut odo = Odometry::new(start, OdometryNoise::scaled(10.0), Rng::new(3));
    for _ in 0..5 {
        agent.act(&s.world, Action::Forward);
    }
    assert!(agent.collided);
    let moved_to = agent.pose;
    odo.update(&moved_to);
    let after_first = odo.pose();
    for _ in 0..5 {
        agent.act(&s.world, Action::Forward);
        odo.update(&agent.pose);
    }
    assert_eq!(agent.pose, moved_to, "the wall holds");
    assert_eq!(odo.pose(), after_first, "no motion, no noise");
}

#[test]
fn route_nav_on_the_observed_map_explores_into_rooms_it_has_never_seen() {
    let s = sink_demo();
    let classes = ClassTable::embedded();
    let cfg = PerceptionConfig::default();
    let perception = Perception::new(&s.world, &classes, cfg);
    let mut rng = Rng::new(5);
    let mut agent = Agent::new(Pose::new(1.2, 1.2, 0.0));
    let mut senses = Senses::new(&s.world, agent.pose, Sensing::default(), 90.0, Rng::new(6));
    let mut e = make(Role::Route);
    e.start(
        Goal::new(
            "enter",
            Some("bathroom".into()),
            "enter the bathroom",
            &classes,
        ),
        &agent.pose,
    );
    drive_on_observed_map(
        &s.world,
        &perception,
        &mut rng,
        &mut agent,
        &mut senses,
        &mut *e,
        500,
    );
    assert_eq!(e.report().status, Status::Succeeded, "{:?}", agent.pose);
    let map = senses.observed().expect("an observed map");
    assert!(
        map.known_cells() < s.world.grid.free.len(),
        "it did not need the whole house"
    );
}

/// Runs one executor on a generated house with the observed map, checking at
/// every step that its plan goes only through cells the map has observed
/// (and, with exact odometry, observed free). False when the start is boxed in.
fn plans_only_through_observed_cells(seed: u64, exec: Role, target: &str, noise: f32) -> bool {
    let classes = ClassTable::embedded();
    let world = contextflow_sim::generate::house(seed, 4 + (seed % 6) as usize, &classes);
    let cfg = PerceptionConfig::default();
    let perception = Perception::new(&world, &classes, cfg);
    let mut rng = Rng::fork(seed, "perception");
    let c = world.room_center((seed as usize) % world.rooms.len());
    let c = world
        .grid
        .nearest_free(c)
        .map(|i| world.grid.center(i))
        .unwrap_or(c);
    // A start boxed in by furniture (a free cell with no free neighbour)
    // leaves nothing to plan: such houses are not a case of the property.
    let reachable = contextflow_sim::planning::distance_field(&world.grid, c)
        .iter()
        .filter(|d| d.is_finite())
        .count();
    if reachable < 100 {
        return false;
    }
    let mut agent = Agent::new(Pose::new(c.x, c.y, (seed * 47 % 360) as f32));
    let sensing = Sensing {
        map: MapSource::Observed,
        odometry: OdometryNoise::scaled(noise),
        ..exact()
    };
    let mut senses = Senses::new(&world, agent.pose, sensing, cfg.fov_deg, Rng::new(seed));
    let mut e = make(exec);
    let action = match exec {
        Role::Search => "search",
        Role::Approach => "approach",
        Role::Route => "go_to",
    };
    e.start(
        Goal::new(action, Some(target.into()), target, &classes),
        &agent.pose,
    );
    let mut planned = 0;
    for step in 0..250 {
        let obs = perception.observe(&agent.pose, agent.collided, &mut rng);
        senses.update(&world, &agent.pose);
        let map = senses.map(&world);
        let a = e.act(&obs, &senses.pose(&agent.pose), map);
        planned += e.planned().len();
        for &cell in e.planned() {
            assert!(
                map.known[cell],
                "step {step}: plans through unobserved cell {cell}"
            );
            if noise == 0.0 {
                assert!(
                    map.free[cell],
                    "step {step}: plans through blocked cell {cell}"
                );
            }
        }
        match a {
            Some(a) => agent.act(&world, a),
            None => break,
        }
    }
    // Route navigation always moves (to its target or to explore): it planned.
    assert!(
        exec != Role::Route || planned > 0 || e.report().status == Status::Succeeded,
        "route_nav never planned: {:?}",
        e.report()
    );
    true
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn the_observed_map_planner_never_plans_through_a_cell_it_has_not_observed(
        seed in 0u64..10_000,
        exec in prop::sample::select(Role::ALL.to_vec()),
        target in prop::sample::select(vec!["bathroom", "sink", "bed", "door", "kitchen", "sofa"]),
        noisy in any::<bool>(),
    ) {
        prop_assume!(plans_only_through_observed_cells(seed, exec, target, if noisy { 1.0 } else { 0.0 }));
    }
}

/// Runs route navigation to the first sink it sees in a room with two.
fn go_to_a_sink(avoid: Vec<P2>) -> (Agent, Option<P2>, Status) {
    let classes = ClassTable::embedded();
    let s = scene::parse(
        "two_sinks.yaml",
        "name: two_sinks\nrooms:\n  - { id: kitchen, kind: kitchen, rect: [0, 0, 8, 4] }\n\
         objects:\n  - { class: sink, position: [6.5, 1.0] }\n  - { class: sink, position: [1.0, 3.2] }\n\
         start: { position: [3.0, 1.0], heading_deg: 0 }\n",
        &classes,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let perception = Perception::new(&s.world, &classes, PerceptionConfig::default());
    let mut rng = Rng::new(4);
    let mut agent = Agent::new(Pose::new(3.0, 1.0, 0.0));
    let mut senses = Senses::new(&s.world, agent.pose, exact(), 90.0, Rng::new(4));
    let mut e = make(Role::Route);
    let goal = Goal {
        avoid,
        ..Goal::new("go_to", Some("sink".into()), "go to the sink", &classes)
    };
    e.start(goal, &agent.pose);
    drive_on_observed_map(
        &s.world,
        &perception,
        &mut rng,
        &mut agent,
        &mut senses,
        &mut *e,
        300,
    );
    (agent, e.committed(), e.report().status)
}

#[test]
fn an_avoided_landmark_instance_is_passed_over_for_another() {
    // Facing the sink at (6.5, 1): route navigation commits to it and ends there.
    let (agent, committed, status) = go_to_a_sink(vec![]);
    assert_eq!(status, Status::Succeeded);
    let first = committed.expect("it committed to a sink");
    assert!((first - P2::new(6.5, 1.0)).norm() < 1.0, "{first:?}");
    assert!((agent.pose.position() - P2::new(6.5, 1.0)).norm() < 1.6);
    // Told that instance failed, it looks on and ends at the other one.
    let (agent, committed, status) = go_to_a_sink(vec![first]);
    assert_eq!(status, Status::Succeeded, "{:?}", agent.pose);
    let second = committed.expect("it committed to a sink");
    assert!((second - P2::new(1.0, 3.2)).norm() < 1.0, "{second:?}");
    assert!((agent.pose.position() - P2::new(1.0, 3.2)).norm() < 1.6);
}

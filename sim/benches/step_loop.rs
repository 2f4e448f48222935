//! `cargo bench -p contextflow-sim --bench step_loop`: the simulator's step
//! loop (move, collide, perceive) on generated houses — agent steps per
//! second on one core — and whole 500-step episodes per second on two cores
//! (route navigation driving the agent, on the observed map and, for
//! comparison, on the house's true grid).

use contextflow_sim::agent::{Action, Agent, Pose};
use contextflow_sim::executors::{make, Goal};
use contextflow_sim::mapping::{MapSource, Senses, Sensing};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::role::Role;
use contextflow_sim::scene::ClassTable;
use std::hint::black_box;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn start_pose(world: &contextflow_sim::world::World, k: usize) -> Pose {
    let r = 1 + k % (world.rooms.len() - 1);
    let c = world.room_center(r);
    let c = world
        .grid
        .nearest_free(c)
        .map(|i| world.grid.center(i))
        .unwrap_or(c);
    Pose::new(c.x, c.y, (k * 37 % 360) as f32)
}

/// One 500-step episode of route navigation to a class, start to finish,
/// the executor planning on the map `sensing` gives it.
fn episode(classes: &ClassTable, seed: u64, sensing: Sensing) -> u32 {
    let world = contextflow_sim::generate::house(seed, 4 + (seed % 9) as usize, classes);
    let cfg = PerceptionConfig::default();
    let perception = Perception::new(&world, classes, cfg);
    let mut rng = Rng::fork(seed, "perception");
    let mut agent = Agent::new(start_pose(&world, seed as usize));
    let mut senses = Senses::new(
        &world,
        agent.pose,
        sensing,
        cfg.fov_deg,
        Rng::fork(seed, "odometry"),
    );
    let mut e = make(Role::Route);
    e.start(
        Goal::new("go_to", Some("fridge".into()), "go to the fridge", classes),
        &agent.pose,
    );
    let mut collided = false;
    for _ in 0..500 {
        let obs = perception.observe(&agent.pose, collided, &mut rng);
        senses.update(&world, &agent.pose);
        let pose = senses.pose(&agent.pose);
        let a = e
            .act(&obs, &pose, senses.map(&world))
            .unwrap_or(Action::TurnLeft);
        agent.act(&world, a);
        collided = agent.collided;
    }
    agent.steps
}

/// Whole episodes on two threads (house generation and the executor included):
/// (episodes per second, steps per second).
fn episodes_per_second(classes: &ClassTable, sensing: Sensing) -> (f64, f64) {
    let episodes = 120u64;
    let t = Instant::now();
    let steps: u64 = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2u64)
            .map(|w| {
                s.spawn(move || {
                    (0..episodes)
                        .filter(|e| e % 2 == w)
                        .map(|e| episode(classes, 1000 + e, sensing) as u64)
                        .sum::<u64>()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("worker")).sum()
    });
    let secs = t.elapsed().as_secs_f64();
    (episodes as f64 / secs, steps as f64 / secs)
}

fn main() {
    let classes = ClassTable::embedded();
    // Step loop alone: random actions biased forward, perception every step.
    let mut rates = vec![];
    let mut total_steps = 0u64;
    for seed in 0..9u64 {
        let world = contextflow_sim::generate::house(seed, 4 + seed as usize, &classes);
        let perception = Perception::new(&world, &classes, PerceptionConfig::default());
        let mut rng = Rng::new(seed);
        let mut agent = Agent::new(start_pose(&world, seed as usize));
        let n = 20_000u32;
        let t = Instant::now();
        let mut collided = false;
        for _ in 0..n {
            let obs = perception.observe(&agent.pose, collided, &mut rng);
            black_box(&obs);
            let a = match rng.below(6) {
                0 => Action::TurnLeft,
                1 => Action::TurnRight,
                _ => Action::Forward,
            };
            agent.act(&world, a);
            agent.stopped = false;
            collided = agent.collided;
            if agent.path.len() > 10_000 {
                agent.path.clear();
            }
        }
        rates.push(n as f64 / t.elapsed().as_secs_f64());
        total_steps += n as u64;
    }
    let per_core = median(rates.clone());

    let observed = episodes_per_second(&classes, Sensing::default());
    let privileged = episodes_per_second(
        &classes,
        Sensing {
            map: MapSource::True,
            ..Sensing::default()
        },
    );

    println!("step_loop: generated houses of 5-13 rooms, perception every step");
    println!("| measure | value |");
    println!("|---|---:|");
    println!("| agent steps per second, one core (move + collide + perceive), median of 9 houses | {per_core:.0} |");
    println!(
        "| range over houses | {:.0} - {:.0} |",
        rates.iter().cloned().fold(f64::INFINITY, f64::min),
        rates.iter().cloned().fold(0.0, f64::max)
    );
    println!(
        "| 500-step route-navigation episodes per second, two threads, observed map + odometry | {:.1} |",
        observed.0
    );
    println!(
        "| (their steps per second, mapping, executor and planning included) | {:.0} |",
        observed.1
    );
    println!(
        "| the same on the house's true grid (privileged, for comparison) | {:.1} ({:.0} steps/s) |",
        privileged.0, privileged.1
    );
    black_box(total_steps);
}

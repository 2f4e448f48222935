//! Generates a house, runs route navigation to a target class, and writes an
//! SVG of the house and trajectory: `cargo run -p contextflow-sim --example
//! render_house -- SEED ROOMS TARGET OUT.svg`.

use contextflow_sim::agent::{Agent, Pose};
use contextflow_sim::executors::{make, Goal, Status};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::render::{svg, Track};
use contextflow_sim::rng::Rng;
use contextflow_sim::role::Role;
use contextflow_sim::scene::ClassTable;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(7);
    let rooms: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(8);
    let target = args.get(3).cloned().unwrap_or_else(|| "fridge".into());
    let out = args.get(4).cloned().unwrap_or_else(|| "house.svg".into());
    let classes = ClassTable::embedded();
    let world = contextflow_sim::generate::house(seed, rooms, &classes);
    let start_room = world
        .rooms
        .iter()
        .position(|r| r.kind == "bedroom")
        .unwrap_or(1);
    let c = world.room_center(start_room);
    let c = world
        .grid
        .nearest_free(c)
        .map(|i| world.grid.center(i))
        .unwrap_or(c);
    let mut agent = Agent::new(Pose::new(c.x, c.y, -90.0));
    let perception = Perception::new(&world, &classes, PerceptionConfig::default());
    let mut rng = Rng::fork(seed, "perception");
    let mut exec = make(Role::Route);
    exec.start(
        Goal::new(
            "go_to",
            Some(target.clone()),
            &format!("go to the {target}"),
            &classes,
        ),
        &agent.pose,
    );
    let mut collided = false;
    for _ in 0..500 {
        let obs = perception.observe(&agent.pose, collided, &mut rng);
        match exec.act(&obs, &agent.pose, &world.grid) {
            Some(a) => agent.act(&world, a),
            None => break,
        }
        collided = agent.collided;
    }
    let r = exec.report();
    eprintln!(
        "{} rooms, {} doors, {} objects; route_nav to {target}: {:?} after {} steps",
        world.rooms.len(),
        world.doors.len(),
        world.objects.len(),
        r.status,
        agent.steps
    );
    let goal = world
        .objects
        .iter()
        .find(|o| o.class == target)
        .map(|o| (o.position[0], o.position[1]));
    let s = svg(
        &world,
        &[Track {
            points: &agent.path,
            colour: "#2c3e50",
            label: "route_nav",
            stopped: r.status == Status::Succeeded,
        }],
        goal,
    );
    std::fs::write(&out, s).expect("write svg");
}

use contextflow_sim::agent::{Agent, Pose};
use contextflow_sim::executors::{make, Goal};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::scene::ClassTable;
fn main() {
    let classes = ClassTable::embedded();
    let world = contextflow_sim::generate::house(7, 8, &classes);
    let c = world.room_center(3);
    let c = world
        .grid
        .nearest_free(c)
        .map(|i| world.grid.center(i))
        .unwrap();
    let mut agent = Agent::new(Pose::new(c.x, c.y, -90.0));
    let perception = Perception::new(&world, &classes, PerceptionConfig::default());
    let mut rng = Rng::fork(7, "perception");
    let mut exec = make("route_nav").unwrap();
    exec.start(
        Goal {
            action: "go_to".into(),
            target: Some("fridge".into()),
            text: "go to the fridge".into(),
            target_is_room: false,
            target_is_door: false,
        },
        &agent.pose,
    );
    let mut collided = false;
    for t in 0..200 {
        let obs = perception.observe(&agent.pose, collided, &mut rng);
        let a = exec.act(&obs, &agent.pose, &world.grid);
        println!(
            "{t} ({:.2},{:.2},{:.0}) {:?} free={} clr={:.2} {:?}",
            agent.pose.x,
            agent.pose.y,
            agent.pose.heading.to_degrees(),
            a,
            world.grid.is_free(agent.pose.position()),
            world.clearance(agent.pose.position()),
            exec.report()
        );
        match a {
            Some(a) => agent.act(&world, a),
            None => break,
        }
        collided = agent.collided;
    }
}

//! contextflow-sim: a 2D semantic household simulator for evaluating
//! task-state alignment. It knows nothing of contracts or rules.
//!
//! * [`world`] — rooms, walls (parry2d), doors, objects, free-space grid
//! * [`scene`] — scene files and the class table
//! * [`generate`] — seeded procedural houses
//! * [`episodes`] — routes, instructions (native and stress) and split files
//! * [`agent`] — R2R-CE actions on a colliding disk
//! * [`perception`] — noisy field-of-view detector and room estimate
//! * [`mapping`] — the executors' map, built from what was seen, and odometry
//! * [`planning`] — A* and early-stopping Dijkstra on a grid
//! * [`executors`] — route navigation, local search, endpoint approach
//! * [`role`] — the part each executor plays; both worlds build executors by it
//! * [`metrics`] — geodesic distances and the R2R-CE metrics
//! * [`render`] — SVG pictures
//! * [`graph`] — the second world: a real building as R2R's navigation graph
//! * [`rng`] — the seeded PRNG behind every random draw
//! * [`words`] — what executors read off a stage's words (its turn), in both worlds

pub mod agent;
pub mod episodes;
pub mod executors;
pub mod generate;
pub mod graph;
pub mod mapping;
pub mod metrics;
pub mod perception;
pub mod planning;
pub mod render;
pub mod rng;
pub mod role;
pub mod scene;
pub mod words;
pub mod world;

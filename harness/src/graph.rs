//! The navigation-graph world as an [`Embodiment`]: the simulator's graph
//! executors behind the engine's port, annotations resolved to the ontology.

use crate::audit::Truth;
use crate::embodiment::ExecutorTruth;
use crate::episode::{Embodiment, WorldProfile};
use crate::faults::EpisodeFaults;
use crate::port::{detections_to_engine, engine_report, sim_roles};
use crate::repairs::Repairs;
use contextflow::instantiate::Reach;
use contextflow::runtime::trace::Annotation;
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::Observation as EngineObservation;
use contextflow::runtime::{Embodied, ExecutorPort, ExecutorReport, StageGoal};
use contextflow::Engine;
use contextflow::{LabelKind, Ontology};
use contextflow_sim::executors::Goal;
use contextflow_sim::graph::data::Building;
use contextflow_sim::graph::executors::{make, GraphExecutor, GraphRouteNavConfig, GraphStep};
use contextflow_sim::graph::executors::{ANNOTATION_RADIUS_M, APPROACH_NEAR_M};
use contextflow_sim::graph::{
    GraphBody, GraphObservation, GraphPerceptionConfig, GraphWorld, RegionNames,
};
use contextflow_sim::rng::Rng;

/// Moves and looks in place both count. R2R agents are usually given 15–30
/// moves; the longest R2R reference path has 6 edges, and an agent of five
/// stages spends about one step in place at each stage change.
pub const GRAPH_BUDGET: u32 = 40;

/// The agents' settings on the graph. The monitor works on the graph's time
/// scale: a step is a move of about 2 m, not 0.25 m, so evidence is
/// delivered at once (latency 0) and an executor is judged after 2 steps,
/// stalled after 8. Reach: an object annotated at a viewpoint is within 3 m
/// of it (REVERIE's convention, and route navigation's tolerance); the stop
/// target is close at 2 m by its apparent size (the endpoint approach's own
/// criterion, [`APPROACH_NEAR_M`]); a doorway is still near within 1 m.
pub fn graph_profile() -> WorldProfile {
    WorldProfile {
        budget: GRAPH_BUDGET,
        monitor: MonitorConfig {
            latency: 0,
            fitness_window: 6,
            stall_scale: 6.0,
            fitness_warmup: 2,
            stall_failure_steps: 8,
            success_radius: APPROACH_NEAR_M as f64,
            confidence_gain: 0.8,
            // A viewpoint's region is its annotation, not a noisy estimate.
            place_margin: 1,
            ..MonitorConfig::default()
        },
        reach: Reach {
            near_m: ANNOTATION_RADIUS_M as f64,
            close_m: APPROACH_NEAR_M as f64,
            touch_m: 1.0,
            // Each observation is a new viewpoint: one reading is what there is.
            hold: 1,
            // An object counts from 3 m, seen through its room's door.
            stop_in_room: false,
        },
        repairs: Repairs::default(),
        live: None,
        belief: contextflow::runtime::BeliefConfig::default(),
    }
}

/// A building whose annotations are named in the engine's ontology: raw
/// object names (and `category_mapping.tsv`'s coarser names for them) and
/// region names resolve to the first class the ontology knows.
pub fn graph_world(building: Building, ontology: &Ontology) -> GraphWorld {
    let resolve = |names: &[String]| {
        names
            .iter()
            .find_map(|n| ontology.lookup(n))
            .map(|id| ontology.classes[id as usize].name.clone())
    };
    GraphWorld::new(building, &RegionNames::embedded(), &resolve)
}

/// The graph world's executors for the roles the engine's schema declares,
/// route navigation with `route`'s knobs.
fn executors(
    engine: &Engine,
    route: GraphRouteNavConfig,
) -> Result<Vec<Box<dyn GraphExecutor>>, String> {
    Ok(sim_roles(engine)?
        .into_iter()
        .map(|r| make(r, route))
        .collect())
}

pub struct GraphEmbodied<'w> {
    world: &'w GraphWorld,
    engine: &'w Engine,
    ontology: &'w Ontology,
    cfg: GraphPerceptionConfig,
    rng: Rng,
    pub body: GraphBody,
    execs: Vec<Box<dyn GraphExecutor>>,
    current: Option<u32>,
    goal: Option<Goal>,
    pending: bool,
    obs: GraphObservation,
    /// The fault study's followers, when this is a run of it.
    pub faults: Option<EpisodeFaults>,
}

impl<'w> GraphEmbodied<'w> {
    pub fn new(
        engine: &'w Engine,
        world: &'w GraphWorld,
        start: usize,
        heading: f32,
        seed: u64,
    ) -> Result<GraphEmbodied<'w>, String> {
        let execs = executors(engine, GraphRouteNavConfig::default())?;
        Ok(GraphEmbodied {
            world,
            engine,
            ontology: &engine.ontology,
            cfg: GraphPerceptionConfig::default(),
            rng: Rng::fork(seed, "graph-perception"),
            body: GraphBody::new(start, heading),
            execs,
            current: None,
            goal: None,
            pending: false,
            obs: GraphObservation::default(),
            faults: None,
        })
    }

    /// Route navigation with these knobs instead of the defaults.
    pub fn with_route_nav(
        mut self,
        route: GraphRouteNavConfig,
    ) -> Result<GraphEmbodied<'w>, String> {
        self.execs = executors(self.engine, route)?;
        Ok(self)
    }

    /// A run of the fault study: stages' first executors are its followers.
    pub fn with_faults(mut self, faults: EpisodeFaults) -> GraphEmbodied<'w> {
        self.faults = Some(faults);
        self
    }

    fn sim_goal(&self, g: &StageGoal) -> Goal {
        let kind = g.target.and_then(|l| self.ontology.kind(l));
        Goal {
            action: g.action.clone().unwrap_or_else(|| "go_to".into()),
            target: g
                .target
                .and_then(|l| self.ontology.classes.get(l as usize))
                .map(|c| c.name.clone()),
            text: g.goal.clone(),
            target_is_room: kind == Some(LabelKind::Room),
            target_is_door: kind == Some(LabelKind::Door),
            avoid: vec![],
        }
    }

    /// The current executor's choice on the last perception, without moving
    /// (teacher forcing moves the body itself).
    pub fn executor_step(&mut self) -> GraphStep {
        let Some(k) = self.current.map(|k| k as usize) else {
            return GraphStep::Ended;
        };
        if let Some(faults) = self.faults.as_mut() {
            if let Some(f) = faults.follower() {
                self.pending = false;
                let step = f.act(&self.obs);
                faults.acted();
                return step;
            }
        }
        if self.pending {
            self.pending = false;
            let Some(g) = self.goal.clone() else {
                return GraphStep::Ended;
            };
            self.execs[k].start(g, &self.obs);
        }
        self.execs[k].act(&self.obs)
    }
}

impl ExecutorPort for GraphEmbodied<'_> {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.goal = Some(self.sim_goal(goal));
        self.pending = true;
        if let Some(f) = &mut self.faults {
            let convention = self.execs[executor as usize].convention();
            f.start(
                executor,
                convention,
                goal,
                &self.world.building,
                self.body.at,
            );
        }
    }

    /// Starting replaces whatever ran: no stop in between, so the fault
    /// study sees one event (a stage handed on), not a stop and a start.
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        self.start(executor, goal);
    }

    fn stop(&mut self) {
        self.current = None;
        self.goal = None;
        if let Some(f) = &mut self.faults {
            f.stop(self.body.at);
        }
    }

    fn report(&self) -> ExecutorReport {
        let follower = self
            .faults
            .as_ref()
            .and_then(EpisodeFaults::follower_report);
        engine_report(
            follower.or_else(|| self.current.map(|k| self.execs[k as usize].report())),
            self.pending,
        )
    }

    fn current(&self) -> Option<u32> {
        self.current
    }

    fn restart(&mut self) {
        if self.current.is_some() && self.goal.is_some() {
            self.pending = true;
            if let Some(f) = &mut self.faults {
                f.restart(&self.world.building, self.body.at);
            }
        }
    }
}

impl Embodied for GraphEmbodied<'_> {
    fn observe(&mut self) -> EngineObservation {
        self.perceive();
        // A body on the graph knows the viewpoint it stands on.
        let v = &self.world.building.viewpoints[self.body.at];
        EngineObservation {
            position: Some([v.position[0] as f64, v.position[1] as f64]),
            ..graph_to_engine(&self.obs, self.engine)
        }
    }

    fn annotation(&self) -> Annotation {
        let b = &self.world.building;
        let v = &b.viewpoints[self.body.at];
        Annotation {
            pose: Some([
                round3(v.position[0]),
                round3(v.position[1]),
                round3(self.body.heading.to_degrees()),
            ]),
            viewpoint: Some(v.id.clone()),
            ..Annotation::default()
        }
    }

    fn act(&mut self) -> bool {
        match self.executor_step() {
            GraphStep::Move(v) => {
                self.body.move_to(&self.world.building, v);
                true
            }
            GraphStep::Stay => {
                self.body.stay();
                true
            }
            GraphStep::Ended => false,
        }
    }

    fn idle(&mut self) {
        self.body.stay();
    }

    fn halt(&mut self) {
        self.body.stop();
    }
}

impl Embodiment for GraphEmbodied<'_> {
    fn executor_truth(&self) -> Option<ExecutorTruth> {
        let faults = self.faults.as_ref()?;
        let (report, faulty) = faults.follower_truth()?;
        Some(ExecutorTruth {
            status: engine_report(Some(report), self.pending).status,
            faulty,
        })
    }

    fn tells_executor_truth(&self) -> bool {
        self.faults.is_some()
    }

    fn perceive(&mut self) {
        if let Some(f) = &mut self.faults {
            f.tick();
        }
        self.obs = self
            .world
            .observe(self.body.at, self.body.heading, &self.cfg, &mut self.rng);
    }

    /// The graph's executors hold no landmark instances (they score
    /// neighbours by what is sighted towards them): nothing to exclude.
    fn exclude_committed(&mut self) {}
    fn truth(&self) -> Truth {
        let v = self.body.at;
        let region = self.world.region(v).map(str::to_string);
        let mut reached: Vec<String> = self.world.classes_at(v).map(str::to_string).collect();
        reached.sort();
        reached.dedup();
        Truth {
            // R2R's regions carry a kind, not an instance: the kind stands for the place.
            place: region.clone(),
            room: region,
            reached,
        }
    }
}

fn round3(x: f32) -> f64 {
    (x as f64 * 1000.0).round() / 1000.0
}

/// Graph perception in the engine's terms (its classes are already the
/// ontology's names).
pub fn graph_to_engine(obs: &GraphObservation, engine: &Engine) -> EngineObservation {
    detections_to_engine(&obs.detections, obs.region.as_deref(), engine)
}

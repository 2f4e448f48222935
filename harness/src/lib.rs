//! The one place the engine and the simulator meet. The engine drives
//! executors through [`contextflow::runtime::port::ExecutorPort`]; [`SimPort`]
//! implements it over the simulator's executors. [`run_episode`] runs one
//! episode for an agent: the full alignment layer, or the executor-driven
//! baseline that hands off whenever an executor terminates.
//!
//! Neither side knows anything of episode types or what an episode is
//! "meant" to show: agents see the instruction, the executors' reports and
//! perception, nothing else.

use contextflow::contract::{StageStatus, Workflow};
use contextflow::decide::Engine;
use contextflow::instantiate::offline::OfflineInstantiator;
use contextflow::runtime::monitor::{
    Detection as EngineDetection, MonitorConfig, Observation as EngineObservation,
};
use contextflow::runtime::port::{ExecStatus, ExecutorPort, ExecutorReport, StageGoal};
use contextflow::runtime::session::{BoxedTrace, Session, SessionConfig};
use contextflow_sim::agent::{Action, Agent, Pose};
use contextflow_sim::executors::{make, Executor, Goal, Status};
use contextflow_sim::metrics::{EpisodeMetrics, Evaluator};
use contextflow_sim::perception::{Observation, Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::{World, P2};
use serde::Serialize;

/// The simulator's executors behind the engine's port.
pub struct SimPort {
    names: Vec<String>,
    execs: Vec<Box<dyn Executor>>,
    classes: ClassTable,
    labels: Vec<String>,
    current: Option<u32>,
    goal: Option<Goal>,
    /// A start waits for the next action, which knows the agent's pose.
    pending: bool,
}

impl SimPort {
    /// Executors are matched to the schema's declaration by name.
    pub fn new(engine: &Engine, classes: &ClassTable) -> Result<SimPort, String> {
        let names: Vec<String> = engine
            .schema
            .executors
            .iter()
            .map(|e| e.name.clone())
            .collect();
        let execs = names
            .iter()
            .map(|n| make(n).ok_or_else(|| format!("the simulator has no executor `{n}` (it has route_nav, local_search, endpoint_approach)")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SimPort {
            names,
            execs,
            classes: classes.clone(),
            labels: engine
                .ontology
                .classes
                .iter()
                .map(|c| c.name.clone())
                .collect(),
            current: None,
            goal: None,
            pending: false,
        })
    }

    fn sim_goal(&self, g: &StageGoal) -> Goal {
        let target = g.target.and_then(|l| self.labels.get(l as usize).cloned());
        Goal::new(
            g.action.as_deref().unwrap_or("go_to"),
            target,
            &g.goal,
            &self.classes,
        )
    }

    /// The current executor's next action; `None` once it has terminated.
    pub fn act(&mut self, obs: &Observation, pose: &Pose, world: &World) -> Option<Action> {
        let k = self.current? as usize;
        if self.pending {
            self.pending = false;
            let g = self.goal.clone()?;
            self.execs[k].start(g, pose);
        }
        self.execs[k].act(obs, pose, &world.grid)
    }

    /// Runs the same goal again (the stage continues).
    pub fn restart(&mut self) {
        if self.current.is_some() && self.goal.is_some() {
            self.pending = true;
        }
    }

    pub fn executor_name(&self) -> Option<&str> {
        self.current
            .and_then(|c| self.names.get(c as usize))
            .map(String::as_str)
    }
}

impl ExecutorPort for SimPort {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.goal = Some(self.sim_goal(goal));
        self.pending = true;
    }

    fn stop(&mut self) {
        self.current = None;
        self.goal = None;
    }

    fn report(&self) -> ExecutorReport {
        let Some(k) = self.current else {
            return ExecutorReport::default();
        };
        if self.pending {
            return ExecutorReport {
                status: ExecStatus::Running,
                progress: 0.0,
                confidence: 0.5,
                recovering: false,
            };
        }
        let r = self.execs[k as usize].report();
        ExecutorReport {
            status: match r.status {
                Status::Idle => ExecStatus::Idle,
                Status::Running => ExecStatus::Running,
                Status::Succeeded => ExecStatus::Succeeded,
                Status::Failed => ExecStatus::Failed,
                Status::Blocked => ExecStatus::Blocked,
            },
            progress: r.progress as f64,
            confidence: r.confidence as f64,
            recovering: r.recovering,
        }
    }

    fn current(&self) -> Option<u32> {
        self.current
    }
}

/// Perception output in the engine's terms (classes the ontology lacks are dropped).
pub fn to_engine(obs: &Observation, engine: &Engine) -> EngineObservation {
    EngineObservation {
        detections: obs
            .detections
            .iter()
            .filter_map(|d| {
                engine
                    .ontology
                    .lookup(&d.class)
                    .map(|label| EngineDetection {
                        label,
                        distance: d.distance as f64,
                        bearing: d.bearing as f64,
                        confidence: d.confidence as f64,
                    })
            })
            .collect(),
        region: obs
            .region
            .as_deref()
            .and_then(|r| engine.ontology.lookup(r)),
        summary: String::new(),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    /// The full alignment layer.
    ContextFlow,
    /// Hands off on executor termination, fixed executor per stage, retries a failed stage.
    ExecDriven,
}

#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    pub world: World,
    pub start: Pose,
    pub goal: P2,
    pub instruction: String,
    pub seed: u64,
    pub budget: u32,
}

#[derive(Debug, Clone, Serialize)]
pub struct EpisodeOutcome {
    pub metrics: EpisodeMetrics,
    pub path: Vec<(f32, f32)>,
    pub stopped: bool,
    /// (step, update kind) of every update that was not `continue`.
    pub updates: Vec<(u32, String)>,
}

const RETRIES: u32 = 2;

/// The paper's demonstration episode: the sink instruction in
/// `sim/scenes/sink_demo.yaml`, goal at the bathroom's nearest sink.
pub fn sink_demo_spec(
    root: &std::path::Path,
    classes: &ClassTable,
    seed: u64,
) -> Result<EpisodeSpec, String> {
    let s = contextflow_sim::scene::load(&root.join("sim/scenes/sink_demo.yaml"), classes)
        .map_err(|e| e.to_string())?;
    Ok(EpisodeSpec {
        world: s.world,
        start: Pose::new(1.2, 1.2, 0.0),
        goal: P2::new(16.9, 0.9),
        instruction: "exit the closet, go straight to the double doors, turn right, and find the nearest sink".into(),
        seed,
        budget: 500,
    })
}

/// The trace header for an episode of `instruction` (its workflow as
/// instantiated offline, the engine's rule set, latency 1).
pub fn trace_header(
    engine: &Engine,
    instruction: &str,
    meta: serde_json::Value,
) -> Result<contextflow::runtime::trace::TraceHeader, String> {
    use contextflow::runtime::trace::{TraceHeader, TRACE_FORMAT, TRACE_VERSION};
    let offline = OfflineInstantiator::new(&engine.schema, &engine.ontology);
    let wf = offline
        .instantiate(instruction)
        .map_err(|d| contextflow::diag::render_all(&d))?
        .workflow;
    Ok(TraceHeader {
        format: TRACE_FORMAT.into(),
        version: TRACE_VERSION,
        workflow: wf.to_dsl(&engine.schema, &engine.ontology),
        instruction: wf.instruction.clone(),
        rules: engine.table.name.clone(),
        latency: MonitorConfig::default().latency,
        meta,
    })
}

/// Runs one episode. The instruction is instantiated offline; the same
/// stages and executors serve every agent.
pub fn run_episode(
    engine: &Engine,
    classes: &ClassTable,
    spec: &EpisodeSpec,
    agent: AgentKind,
    trace: Option<BoxedTrace>,
) -> Result<EpisodeOutcome, String> {
    let offline = OfflineInstantiator::new(&engine.schema, &engine.ontology);
    let wf = offline
        .instantiate(&spec.instruction)
        .map_err(|d| contextflow::diag::render_all(&d))?
        .workflow;
    let perception = Perception::new(&spec.world, classes, PerceptionConfig::default());
    let mut rng = Rng::fork(spec.seed, "perception");
    let mut body = Agent::new(spec.start);
    let port = SimPort::new(engine, classes)?;
    let mut updates = vec![];
    match agent {
        AgentKind::ContextFlow => {
            let cfg = SessionConfig {
                monitor: MonitorConfig::default(),
                threaded: false,
            };
            let mut s = Session::new(engine, wf, port, cfg).map_err(|e| e.to_string())?;
            if let Some(t) = trace {
                s.set_trace(t);
            }
            for t in 0..spec.budget {
                let obs = perception.observe(&body.pose, body.collided, &mut rng);
                let o = s
                    .step(t, Some(to_engine(&obs, engine)))
                    .map_err(|e| e.to_string())?;
                if o.update.kind() != "continue" {
                    updates.push((t, o.update.kind().to_string()));
                }
                if o.stop {
                    body.act(&spec.world, Action::Stop);
                    break;
                }
                match s.port.act(&obs, &body.pose, &spec.world) {
                    Some(a) => body.act(&spec.world, a),
                    None => {
                        // The executor ended but the stage goes on: run it again.
                        s.port.restart();
                        body.act(&spec.world, Action::TurnLeft);
                    }
                }
            }
        }
        AgentKind::ExecDriven => {
            let mut port = port;
            let mut wf = wf;
            let mut k = 0usize;
            let mut tries = 0u32;
            let start_stage = |port: &mut SimPort, wf: &Workflow, k: usize| {
                let s = &wf.stages[k];
                if let Some(&e) = s.carriers.first() {
                    port.start(
                        e,
                        &StageGoal {
                            stage: k,
                            goal: s.goal.clone(),
                            action: s.action.clone(),
                            target: s.target,
                        },
                    );
                }
            };
            start_stage(&mut port, &wf, 0);
            for _t in 0..spec.budget {
                let obs = perception.observe(&body.pose, body.collided, &mut rng);
                match port.act(&obs, &body.pose, &spec.world) {
                    Some(a) => body.act(&spec.world, a),
                    None => {
                        let st = port.report().status;
                        let last = k + 1 == wf.stages.len();
                        if st == ExecStatus::Succeeded || tries >= RETRIES {
                            wf.stages[k].status = StageStatus::Done;
                            if last {
                                body.act(&spec.world, Action::Stop);
                                break;
                            }
                            k += 1;
                            tries = 0;
                            start_stage(&mut port, &wf, k);
                        } else {
                            tries += 1;
                            port.restart();
                        }
                        body.act(&spec.world, Action::TurnLeft);
                    }
                }
            }
        }
    }
    let ev = Evaluator::new(&spec.world, spec.start.position(), spec.goal);
    let metrics = ev.evaluate(&body.path, body.stopped, body.steps);
    Ok(EpisodeOutcome {
        metrics,
        path: body.path,
        stopped: body.stopped,
        updates,
    })
}

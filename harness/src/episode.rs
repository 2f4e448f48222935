//! One episode for one agent: perception, executors and body in the loop,
//! R2R-CE metrics at the end, an optional decision trace on the way.

use crate::agents::Agent;
use crate::port::{to_engine, SimPort};
use contextflow::contract::{StageStatus, Workflow};
use contextflow::decide::Engine;
use contextflow::instantiate::offline::OfflineInstantiator;
use contextflow::runtime::monitor::MonitorConfig;
use contextflow::runtime::port::{ExecStatus, ExecutorPort, StageGoal};
use contextflow::runtime::session::{BoxedTrace, Session, SessionConfig};
use contextflow_sim::agent::{Action, Agent as Body, Pose, DEFAULT_BUDGET};
use contextflow_sim::episodes::Episode;
use contextflow_sim::metrics::{EpisodeMetrics, Evaluator, Termination};
use contextflow_sim::perception::{Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::{World, P2};
use serde::Serialize;

#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    pub world: World,
    pub start: Pose,
    pub goal: P2,
    pub instruction: String,
    pub seed: u64,
    pub budget: u32,
}

impl EpisodeSpec {
    /// A split's episode in its regenerated house. The perception seed comes
    /// from the house seed, so every agent sees the same noise stream start.
    pub fn from_episode(e: &Episode, classes: &ClassTable) -> Result<EpisodeSpec, String> {
        Ok(EpisodeSpec {
            world: e.world(classes)?,
            start: Pose::new(e.start[0], e.start[1], e.start[2]),
            goal: P2::new(e.goal[0], e.goal[1]),
            instruction: e.instruction.clone(),
            seed: e.house.seed,
            budget: DEFAULT_BUDGET,
        })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct EpisodeOutcome {
    pub metrics: EpisodeMetrics,
    pub path: Vec<(f32, f32)>,
    /// How the agent ended: STOP with the terminal stage met, STOP without
    /// it, or the budget.
    pub termination: Termination,
    /// (step, update kind) of every update that was not `continue`; for the
    /// baselines, their own stage events (`handoff`, `retry`, `replan`).
    pub updates: Vec<(u32, String)>,
}

/// Retries of a failed stage before the executor-driven agent moves on.
const RETRIES: u32 = 2;
/// Whole-task replans before the full-replan agent gives up and stops.
const REPLANS: u32 = 3;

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
        budget: DEFAULT_BUDGET,
    })
}

fn instantiate(engine: &Engine, instruction: &str) -> Result<Workflow, String> {
    OfflineInstantiator::new(&engine.schema, &engine.ontology)
        .instantiate(instruction)
        .map(|i| i.workflow)
        .map_err(|d| contextflow::diag::render_all(&d))
}

/// The trace header for an episode of `instruction` (its workflow as
/// instantiated offline, the engine's rule set, the monitor's latency).
pub fn trace_header(
    engine: &Engine,
    instruction: &str,
    meta: serde_json::Value,
) -> Result<contextflow::runtime::trace::TraceHeader, String> {
    use contextflow::runtime::trace::{TraceHeader, TRACE_FORMAT, TRACE_VERSION};
    let wf = instantiate(engine, instruction)?;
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

/// Runs one episode. `engine` is the agent's (ablated where it is an
/// ablation); the baselines use only its schema and ontology.
pub fn run_episode(
    engine: &Engine,
    classes: &ClassTable,
    spec: &EpisodeSpec,
    agent: Agent,
    trace: Option<BoxedTrace>,
) -> Result<EpisodeOutcome, String> {
    let wf = instantiate(engine, &spec.instruction)?;
    let perception = Perception::new(&spec.world, classes, PerceptionConfig::default());
    let mut rng = Rng::fork(spec.seed, "perception");
    let mut body = Body::new(spec.start);
    let port = SimPort::new(engine, classes)?;
    let mut termination = Termination::Budget;
    let updates = if agent.aligned() {
        let cfg = SessionConfig {
            monitor: MonitorConfig::default(),
            threaded: false,
        };
        let mut s = Session::new(engine, wf, port, cfg).map_err(|e| e.to_string())?;
        if let Some(t) = trace {
            s.set_trace(t);
        }
        let mut updates = vec![];
        for t in 0..spec.budget {
            let obs = perception.observe(&body.pose, body.collided, &mut rng);
            // Viewers draw the trajectory from this; the engine only carries it.
            s.annotate(serde_json::json!({
                "pose": [round3(body.pose.x), round3(body.pose.y), round3(body.pose.heading.to_degrees())]
            }));
            let o = s
                .step(t, Some(to_engine(&obs, engine)))
                .map_err(|e| e.to_string())?;
            if o.update.kind() != "continue" {
                updates.push((t, o.update.kind().to_string()));
            }
            if o.stop {
                // The session stops only when the terminal stage is accepted.
                termination = Termination::Arrived;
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
        updates
    } else {
        run_baseline(
            engine,
            spec,
            agent,
            wf,
            port,
            &perception,
            &mut rng,
            &mut body,
            &mut termination,
        )?
    };
    debug_assert_eq!(termination.stopped(), body.stopped);
    let ev = Evaluator::new(&spec.world, spec.start.position(), spec.goal);
    let metrics = ev.evaluate(&body.path, termination, body.steps);
    Ok(EpisodeOutcome {
        metrics,
        path: body.path,
        termination,
        updates,
    })
}

fn round3(x: f32) -> f64 {
    (x as f64 * 1000.0).round() / 1000.0
}

fn start_stage(port: &mut SimPort, wf: &Workflow, k: usize, carrier: u32) {
    let s = &wf.stages[k];
    port.start(
        carrier,
        &StageGoal {
            stage: k,
            goal: s.goal.clone(),
            action: s.action.clone(),
            target: s.target,
        },
    );
}

/// The executors a baseline tries on stage `k`, in order: the stage's
/// carriers (those in `failed` last), then the first one again `RETRIES`
/// times. On a terminal stage with a target the endpoint carriers come first,
/// then a local search, then the endpoint carriers again: a baseline never
/// gives up on the endpoint without having searched for it, and a search that
/// ends is followed by an approach (finding is not arriving).
fn attempts(engine: &Engine, wf: &Workflow, k: usize, failed: &[u32]) -> Vec<u32> {
    let s = &wf.stages[k];
    let mut order: Vec<u32> = s
        .carriers
        .iter()
        .copied()
        .filter(|c| !failed.contains(c))
        .collect();
    order.extend(s.carriers.iter().copied().filter(|c| failed.contains(c)));
    if let (true, Some(search)) = (s.terminal && s.target.is_some(), search_executor(engine)) {
        let endpoint: Vec<u32> = order.iter().copied().filter(|c| *c != search).collect();
        if !endpoint.is_empty() {
            let mut out = endpoint.clone();
            out.push(search);
            out.extend(endpoint);
            return out;
        }
    }
    let first = order.first().copied();
    order.extend(first.into_iter().cycle().take(RETRIES as usize));
    order
}

/// What a baseline does when its executor has ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Baseline {
    /// The terminal stage's executor succeeded: stop, arrived.
    Arrive,
    /// On to the next stage (its executor succeeded, or every attempt failed).
    Handoff,
    /// Full-replan: instantiate again and resume here.
    Replan,
    /// The next executor in the stage's attempt order.
    NextAttempt,
    /// Stop without having arrived.
    GiveUp,
}

/// Starts stage `k` on the first of its [`attempts`]; returns the rest and
/// the executor started.
fn begin_stage(
    engine: &Engine,
    port: &mut SimPort,
    wf: &Workflow,
    k: usize,
    failed: &[u32],
) -> (Vec<u32>, u32) {
    let mut queue = attempts(engine, wf, k, failed);
    // A contract has at least one carrier (the checker refuses none).
    let carrier = queue.remove(0);
    start_stage(port, wf, k, carrier);
    (queue, carrier)
}

fn search_executor(engine: &Engine) -> Option<u32> {
    engine.schema.executor("local_search").map(|i| i as u32)
}

/// The two baselines: stages follow executor termination (no evidence is
/// checked against the contract). On a failed executor the executor-driven
/// agent tries the stage's next executor ([`attempts`]) and, once all have
/// failed, moves on (on the terminal stage: stops without having arrived). The
/// full-replan agent replans on any failure: the task is instantiated again
/// from the instruction and resumed from where it is (the stages it completed
/// stay done) with the executors that failed there tried last; after
/// `REPLANS` replans it gives up and stops.
#[allow(clippy::too_many_arguments)]
fn run_baseline(
    engine: &Engine,
    spec: &EpisodeSpec,
    agent: Agent,
    mut wf: Workflow,
    mut port: SimPort,
    perception: &Perception,
    rng: &mut Rng,
    body: &mut Body,
    termination: &mut Termination,
) -> Result<Vec<(u32, String)>, String> {
    let mut updates = vec![];
    let mut k = 0usize;
    let mut replans = 0u32;
    // Executors that failed on the current stage, and the order left to try.
    let mut failed: Vec<u32> = vec![];
    let (mut queue, mut carrier) = begin_stage(engine, &mut port, &wf, 0, &failed);
    for t in 0..spec.budget {
        let obs = perception.observe(&body.pose, body.collided, rng);
        if let Some(a) = port.act(&obs, &body.pose, &spec.world) {
            body.act(&spec.world, a);
            continue;
        }
        let succeeded = port.report().status == ExecStatus::Succeeded;
        let last = k + 1 == wf.stages.len();
        // A search pass on the terminal stage ends by its own criterion; the
        // stage still needs its endpoint carrier after it.
        let searched = succeeded
            && wf.stages[k].terminal
            && Some(carrier) == search_executor(engine)
            && !queue.is_empty();
        let event = if succeeded && !searched {
            if last {
                Baseline::Arrive
            } else {
                Baseline::Handoff
            }
        } else if agent == Agent::FullReplan && !searched {
            if replans >= REPLANS {
                Baseline::GiveUp
            } else {
                Baseline::Replan
            }
        } else if !queue.is_empty() {
            Baseline::NextAttempt
        } else if last {
            Baseline::GiveUp
        } else {
            // Every executor failed here: move on regardless.
            Baseline::Handoff
        };
        if !succeeded && !failed.contains(&carrier) {
            failed.push(carrier);
        }
        match event {
            Baseline::Arrive | Baseline::GiveUp => {
                if event == Baseline::GiveUp {
                    updates.push((t, "give_up".into()));
                }
                *termination = if event == Baseline::Arrive {
                    Termination::Arrived
                } else {
                    Termination::GaveUp
                };
                body.act(&spec.world, Action::Stop);
                break;
            }
            Baseline::Handoff => {
                wf.stages[k].status = StageStatus::Done;
                updates.push((t, "handoff".into()));
                k += 1;
                failed.clear();
                (queue, carrier) = begin_stage(engine, &mut port, &wf, k, &failed);
            }
            Baseline::Replan => {
                replans += 1;
                updates.push((t, "replan".into()));
                let done: Vec<StageStatus> = wf.stages.iter().map(|s| s.status).collect();
                wf = instantiate(engine, &spec.instruction)?;
                for (s, st) in wf.stages.iter_mut().zip(done) {
                    s.status = st;
                }
                (queue, carrier) = begin_stage(engine, &mut port, &wf, k, &failed);
            }
            Baseline::NextAttempt => {
                let next = queue.remove(0);
                let kind = if next == carrier {
                    "retry"
                } else {
                    "next_carrier"
                };
                updates.push((t, kind.into()));
                carrier = next;
                start_stage(&mut port, &wf, k, carrier);
            }
        }
        body.act(&spec.world, Action::TurnLeft);
    }
    Ok(updates)
}

//! One episode for one agent: perception, executors and body in the loop,
//! R2R-CE metrics at the end, an optional decision trace on the way.

use crate::agents::Agent;
use crate::audit::{Reported, StageAudit, Support, Truth};
pub use crate::embodiment::Embodiment;
use crate::port::{to_engine, SimPort};
use crate::repairs::Repairs;
use contextflow::instantiate::{OfflineInstantiator, Reach};
use contextflow::lang::ExecutorRole;
use contextflow::runtime::trace::Annotation;
use contextflow::runtime::BeliefConfig;
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::Observation as EngineObservation;
use contextflow::runtime::{Embodied, ExecStatus, ExecutorPort, ExecutorReport, StageGoal};
use contextflow::runtime::{Lap, RunEnd, Session, SessionConfig};
use contextflow::{Engine, Update, UpdateKind};
use contextflow::{StageStatus, Workflow};
use contextflow_sim::agent::{Action, Agent as Body, Pose, DEFAULT_BUDGET};
use contextflow_sim::episodes::Episode;
use contextflow_sim::mapping::{Senses, Sensing};
use contextflow_sim::metrics::{EpisodeMetrics, Evaluator, Termination};
use contextflow_sim::perception::{Observation, Perception, PerceptionConfig};
use contextflow_sim::rng::Rng;
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::{Landmark, World, P2};
use serde::Serialize;

#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    pub world: World,
    pub start: Pose,
    pub goal: P2,
    pub instruction: String,
    pub seed: u64,
    pub budget: u32,
    /// The executors' map and pose (the same for every agent).
    pub sensing: Sensing,
    /// How the aligned agents' repairs rewrite the suffix.
    pub repairs: Repairs,
    /// The stage belief the aligned agents' sessions run
    /// ([`BeliefConfig::house`] unless a run says otherwise).
    pub belief: BeliefConfig,
}

impl EpisodeSpec {
    /// The workflow every agent of this episode follows (instantiated once
    /// and shared: [`workflow_for`] with the houses' reach).
    pub fn workflow(&self, engine: &Engine) -> Result<Workflow, String> {
        workflow_for(
            engine,
            &self.instruction,
            WorldProfile::house(self.budget).reach,
        )
    }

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
            sensing: Sensing::default(),
            repairs: Repairs::default(),
            belief: BeliefConfig::house(),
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
    /// Its handoffs, judged against the truth.
    pub support: Support,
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
        sensing: Sensing::default(),
        repairs: Repairs::default(),
        belief: BeliefConfig::house(),
    })
}

/// What differs between worlds for the same agents: the step budget, the
/// monitor's time scale and how close "at" a landmark is.
#[derive(Debug, Clone)]
pub struct WorldProfile {
    pub budget: u32,
    pub monitor: MonitorConfig,
    pub reach: Reach,
    /// How an aligned agent's repairs rewrite the suffix (a run setting).
    pub repairs: Repairs,
    /// An aligned agent decides with whatever table this live engine has in
    /// force (`run --watch`), taking each reload between two decisions;
    /// `None`: with its own engine throughout.
    pub live: Option<contextflow::LiveEngine>,
    /// The stage belief an aligned agent's session runs.
    pub belief: BeliefConfig,
}

impl WorldProfile {
    /// The houses: 0.25 m steps, a 500-step budget.
    pub fn house(budget: u32) -> WorldProfile {
        WorldProfile {
            budget,
            monitor: MonitorConfig::default(),
            reach: Reach::default(),
            repairs: Repairs::default(),
            live: None,
            belief: BeliefConfig::house(),
        }
    }
}

/// The workflow every agent of an episode follows: the instruction
/// instantiated offline with the world's reach. Built once per episode and
/// shared by its agents (and by full-replan's replans: instantiating the same
/// instruction again gives the same stages).
pub fn workflow_for(engine: &Engine, instruction: &str, reach: Reach) -> Result<Workflow, String> {
    OfflineInstantiator::new(&engine.schema, &engine.ontology)
        .with_reach(reach)
        .instantiate(instruction)
        .map(|i| i.workflow)
        .map_err(|d| contextflow::diag::render_all(&d))
}

/// Where an aligned agent's session writes its decision trace, and the
/// run's metadata for the header (the session writes the header itself).
pub struct Recording {
    pub out: Box<dyn std::io::Write + Send>,
    pub meta: serde_json::Value,
}

impl Recording {
    /// A trace file at `path` (its directory created).
    pub fn file(path: &std::path::Path, meta: serde_json::Value) -> Result<Recording, String> {
        let out = contextflow::runtime::trace::create_file(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        Ok(Recording { out, meta })
    }
}

/// The house world as an [`Embodiment`].
pub struct HouseBody<'w> {
    world: &'w World,
    perception: Perception<'w>,
    rng: Rng,
    pub body: Body,
    /// The map and pose the executors get.
    pub senses: Senses,
    port: SimPort,
    obs: Observation,
    landmarks: Vec<Landmark>,
    engine: &'w Engine,
}

impl<'w> HouseBody<'w> {
    pub fn new(
        engine: &'w Engine,
        classes: &'w ClassTable,
        spec: &'w EpisodeSpec,
    ) -> Result<HouseBody<'w>, String> {
        let perception = PerceptionConfig::default();
        Ok(HouseBody {
            world: &spec.world,
            perception: Perception::new(&spec.world, classes, perception),
            rng: Rng::fork(spec.seed, "perception"),
            body: Body::new(spec.start),
            senses: Senses::new(
                &spec.world,
                spec.start,
                spec.sensing,
                perception.fov_deg,
                Rng::fork(spec.seed, "odometry"),
            ),
            port: SimPort::new(engine, classes)?,
            obs: Observation::default(),
            landmarks: spec.world.landmarks(),
            engine,
        })
    }
}

impl ExecutorPort for HouseBody<'_> {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.port.start(executor, goal)
    }
    fn stop(&mut self) {
        self.port.stop()
    }
    fn restart(&mut self) {
        self.port.restart()
    }
    fn report(&self) -> ExecutorReport {
        self.port.report()
    }
    fn current(&self) -> Option<u32> {
        self.port.current()
    }
}

impl Embodied for HouseBody<'_> {
    fn observe(&mut self) -> EngineObservation {
        self.perceive();
        // Where the executors believe the body is (odometry), never the truth.
        let believed = self.senses.pose(&self.body.pose);
        EngineObservation {
            position: Some([believed.x as f64, believed.y as f64]),
            ..to_engine(&self.obs, self.engine)
        }
    }
    fn annotation(&self) -> Annotation {
        let p = &self.body.pose;
        Annotation {
            pose: Some([round3(p.x), round3(p.y), round3(p.heading.to_degrees())]),
            viewpoint: None,
            ..Annotation::default()
        }
    }
    fn act(&mut self) -> bool {
        let pose = self.senses.pose(&self.body.pose);
        match self.port.act(&self.obs, &pose, self.senses.map(self.world)) {
            Some(a) => {
                self.body.act(self.world, a);
                true
            }
            None => false,
        }
    }
    fn idle(&mut self) {
        self.body.act(self.world, Action::TurnLeft)
    }
    fn halt(&mut self) {
        self.body.act(self.world, Action::Stop)
    }
}

impl Embodiment for HouseBody<'_> {
    fn perceive(&mut self) {
        self.obs = self
            .perception
            .observe(&self.body.pose, self.body.collided, &mut self.rng);
        self.senses.update(self.world, &self.body.pose);
    }
    fn exclude_committed(&mut self) {
        self.port.exclude_committed()
    }
    fn truth(&self) -> Truth {
        let here = self.body.pose.position();
        let room = self.world.room_at(here).map(|i| &self.world.rooms[i]);
        let mut reached: Vec<String> = self
            .landmarks
            .iter()
            .filter(|l| {
                (l.position - here).norm() <= TRUTH_REACH_M
                    && self.world.line_of_sight(here, l.position)
            })
            .map(|l| l.class.clone())
            .collect();
        reached.sort();
        reached.dedup();
        Truth {
            place: room.map(|r| r.id.clone()),
            room: room.map(|r| r.kind.clone()),
            reached,
        }
    }
}

/// How near a landmark must truly be for a stage about it to count as done.
const TRUTH_REACH_M: f32 = 2.0;

/// How one agent's run went, whatever the world.
#[derive(Debug, Clone)]
pub struct Drive {
    pub termination: Termination,
    /// (step, update kind) of every update that was not `continue`.
    pub updates: Vec<(u32, String)>,
    /// Its handoffs, judged against the truth.
    pub support: Support,
}

/// Runs one agent on an embodiment for at most the profile's budget; every
/// agent of an episode follows the same `workflow` ([`workflow_for`]).
pub fn drive<E: Embodiment>(
    engine: &Engine,
    workflow: &Workflow,
    agent: Agent,
    body: &mut E,
    profile: &WorldProfile,
    trace: Option<Recording>,
) -> Result<Drive, String> {
    if agent.reference() {
        return Err(format!(
            "`{}` is a reference agent of the navigation-graph benchmark (--env r2r)",
            agent.name()
        ));
    }
    if agent.aligned() {
        let oracle = agent == Agent::OracleMonitor;
        run_aligned(engine, workflow.clone(), body, profile, trace, oracle)
    } else {
        run_baseline(engine, agent, workflow, body, profile)
    }
}

/// Runs one episode. `engine` is the agent's (ablated where it is an
/// ablation); the baselines use only its schema and ontology.
pub fn run_episode(
    engine: &Engine,
    classes: &ClassTable,
    spec: &EpisodeSpec,
    workflow: &Workflow,
    agent: Agent,
    trace: Option<Recording>,
) -> Result<EpisodeOutcome, String> {
    run_episode_following(engine, None, classes, spec, workflow, agent, trace)
}

/// [`run_episode`], an aligned agent deciding with the table `live` has in
/// force at each step (hot reload while it runs).
pub fn run_episode_following(
    engine: &Engine,
    live: Option<contextflow::LiveEngine>,
    classes: &ClassTable,
    spec: &EpisodeSpec,
    workflow: &Workflow,
    agent: Agent,
    trace: Option<Recording>,
) -> Result<EpisodeOutcome, String> {
    let mut house = HouseBody::new(engine, classes, spec)?;
    let d = drive(
        engine,
        workflow,
        agent,
        &mut house,
        &WorldProfile {
            repairs: spec.repairs.clone(),
            belief: spec.belief.clone(),
            live,
            ..WorldProfile::house(spec.budget)
        },
        trace,
    )?;
    let body = house.body;
    debug_assert_eq!(d.termination.stopped(), body.stopped);
    let ev = Evaluator::new(&spec.world, spec.start.position(), spec.goal);
    let metrics = ev.evaluate(&body.path, d.termination, body.steps);
    Ok(EpisodeOutcome {
        metrics,
        path: body.path,
        termination: d.termination,
        updates: d.updates,
        support: d.support,
    })
}

/// The alignment layer: the session owns the loop and decides every step
/// from the evidence; the harness only watches, judging each handoff
/// against its truth.
fn run_aligned<E: Embodiment>(
    engine: &Engine,
    wf: Workflow,
    body: &mut E,
    profile: &WorldProfile,
    trace: Option<Recording>,
    oracle: bool,
) -> Result<Drive, String> {
    let cfg = SessionConfig {
        monitor: profile.monitor,
        threaded: false,
    };
    let mut s = Session::new(engine, wf, body, cfg)
        .map_err(|e| e.to_string())?
        .with_repairer(profile.repairs.repairer(profile.reach))
        .with_belief(profile.belief.clone());
    if oracle {
        if !s.port.tells_executor_truth() {
            return Err("`oracle-monitor` is the fault study's reference (bench --env r2r --fault-rate): it is told the truth of the followers' reports, which only the study knows".into());
        }
        s = s
            .with_supervisor(Box::new(told_the_truth))
            .map_err(|e| e.to_string())?;
    }
    if let Some(live) = &profile.live {
        s.follow(live.clone());
    }
    // The truth goes into the records only when there are records.
    let recording = trace.is_some();
    if let Some(r) = trace {
        s.record_to(r.out, r.meta).map_err(|e| e.to_string())?;
    }
    let mut updates = vec![];
    let mut audit = StageAudit::default();
    let mut truth = None;
    let end = s
        .run(profile.budget, |lap| match lap {
            Lap::Perceived {
                port,
                workflow,
                annotation,
                ..
            } => {
                let t = port.truth();
                audit.observe(workflow.active(), &t);
                if recording {
                    annotation.true_place = t.place.clone();
                    annotation.goal_met = workflow
                        .active()
                        .and_then(|k| audit.achieved(workflow, k, &engine.ontology, &t));
                }
                truth = Some(t);
            }
            Lap::Decided {
                step,
                workflow,
                active_before,
                outcome,
                ..
            } => {
                if let (Some(k), Some(t)) = (active_before, &truth) {
                    // A handoff: the active stage moved on (not back, as a repair does).
                    if outcome.stop {
                        audit.stopped(workflow, &engine.ontology, t);
                    } else if workflow.active().is_none_or(|a| a > k) {
                        audit.handed_off(workflow, k, &engine.ontology, t);
                    }
                }
                if outcome.update.kind() != UpdateKind::Continue {
                    updates.push((step, outcome.update.kind().name().to_string()));
                }
            }
        })
        .map_err(|e| e.to_string())?;
    Ok(Drive {
        // The session stops only when the terminal stage is accepted.
        termination: match end {
            RunEnd::Completed { .. } => Termination::Arrived,
            RunEnd::Budget => Termination::Budget,
        },
        updates,
        support: audit.support,
    })
}

/// The oracle monitor's supervisor: the layer, told the truth of the
/// current follower. A true claim is taken at its word (the next stage, or
/// the stop); a faulty claim is never taken; while a follower without a
/// fault walks, no stage is handed on. Failures, blocks and every other
/// decision are the layer's.
fn told_the_truth<E: Embodiment>(
    body: &&mut E,
    wf: &Workflow,
    proposed: &Update,
) -> Option<Update> {
    let truth = body.executor_truth()?;
    let k = wf.active()?;
    let hands_on = matches!(proposed, Update::Promote { .. } | Update::Complete { .. });
    match (truth.status, truth.faulty) {
        (ExecStatus::Succeeded, false) => Some(if k + 1 < wf.stages.len() {
            Update::Promote { from: k, to: k + 1 }
        } else {
            Update::Complete { stage: k }
        }),
        (ExecStatus::Succeeded, true) if hands_on => Some(Update::Continue),
        (ExecStatus::Running, false) if hands_on => Some(Update::Continue),
        _ => None,
    }
}

fn round3(x: f32) -> f64 {
    (x as f64 * 1000.0).round() / 1000.0
}

fn start_stage(port: &mut impl ExecutorPort, wf: &Workflow, k: usize, carrier: u32) {
    let s = &wf.stages[k];
    port.start(
        carrier,
        &StageGoal {
            stage: k,
            goal: s.goal.clone(),
            action: s.action.clone(),
            target: s.target,
            span: s.span,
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
    port: &mut impl ExecutorPort,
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
    engine
        .schema
        .executor_for(ExecutorRole::Search)
        .map(|i| i as u32)
}

/// The two baselines: stages follow executor termination (no evidence is
/// checked against the contract). On a failed executor the executor-driven
/// agent tries the stage's next executor ([`attempts`]) and, once all have
/// failed, moves on (on the terminal stage: stops without having arrived). The
/// full-replan agent replans on any failure: the task is instantiated again
/// from the instruction and resumed from where it is (the stages it completed
/// stay done) with the executors that failed there tried last; after
/// `REPLANS` replans it gives up and stops.
fn run_baseline<E: Embodiment>(
    engine: &Engine,
    agent: Agent,
    workflow: &Workflow,
    port: &mut E,
    profile: &WorldProfile,
) -> Result<Drive, String> {
    let mut wf = workflow.clone();
    let mut updates = vec![];
    let mut termination = Termination::Budget;
    let mut k = 0usize;
    let mut replans = 0u32;
    // Executors that failed on the current stage, and the order left to try.
    let mut failed: Vec<u32> = vec![];
    let (mut queue, mut carrier) = begin_stage(engine, port, &wf, 0, &failed);
    let mut audit = StageAudit::default();
    for t in 0..profile.budget {
        port.perceive();
        let truth = port.truth();
        audit.observe(Some(k), &truth);
        if port.act() {
            let walk = Reported::Walk(engine.executor_name(carrier));
            audit.reported(&wf, k, walk, &engine.ontology, &truth);
            continue;
        }
        let succeeded = port.report().status == ExecStatus::Succeeded;
        if succeeded {
            let claim = Reported::Claim(engine.executor_name(carrier));
            audit.reported(&wf, k, claim, &engine.ontology, &truth);
        }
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
                termination = if event == Baseline::Arrive {
                    Termination::Arrived
                } else {
                    Termination::GaveUp
                };
                audit.stopped(&wf, &engine.ontology, &truth);
                port.halt();
                break;
            }
            Baseline::Handoff => {
                audit.handed_off(&wf, k, &engine.ontology, &truth);
                wf.stages[k].status = StageStatus::Done;
                updates.push((t, "handoff".into()));
                k += 1;
                failed.clear();
                (queue, carrier) = begin_stage(engine, port, &wf, k, &failed);
            }
            Baseline::Replan => {
                replans += 1;
                updates.push((t, "replan".into()));
                // What it learned: the instance the failed stage went for is not it.
                port.exclude_committed();
                let done: Vec<StageStatus> = wf.stages.iter().map(|s| s.status).collect();
                wf = workflow.clone();
                for (s, st) in wf.stages.iter_mut().zip(done) {
                    s.status = st;
                }
                (queue, carrier) = begin_stage(engine, port, &wf, k, &failed);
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
                start_stage(port, &wf, k, carrier);
            }
        }
        port.idle();
    }
    Ok(Drive {
        termination,
        updates,
        support: audit.support,
    })
}

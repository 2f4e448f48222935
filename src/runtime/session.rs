//! One episode of alignment: at each step the monitor turns the step's
//! events into a packet (delivered `latency` steps later), the engine
//! decides, the planner applies the scoped update, the port carries it out,
//! and the decision is appended to the trace.

use super::belief::{BeliefConfig, BeliefSources, BeliefView, StageBelief};
use super::events::{ExecStatus, Observation, Packet, StageEvent, StepEvents};
use super::live::{EngineRef, LiveEngine};
use super::monitor::{AsyncMonitor, DelayedMonitor, Monitor, MonitorConfig};
use super::planner::{Applied, PlanDiff, Planner, PortAction};
use super::port::{Embodied, ExecutorPort};
use super::trace::{Annotation, TraceHeader, TRACE_FORMAT, TRACE_VERSION};
use super::trace_writer::{Decided, TraceWriter};
use crate::contract::Workflow;
use crate::decide::{Engine, Update, UpdateRecord};
use crate::lang::{CtxVar, Val};
use serde_json::Value;
use std::io::Write;

/// How a session runs its monitor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SessionConfig {
    /// The monitor's settings (latency, thresholds).
    pub monitor: MonitorConfig,
    /// Run the monitor on its own thread (the default for real runs); inline
    /// gives identical packets and suits benchmarks and many small episodes.
    pub threaded: bool,
}

enum MonitorHandle {
    Inline(Box<DelayedMonitor>),
    Threaded(AsyncMonitor),
}

/// A trace writer over any output (a file, a live board, both).
pub type BoxedTrace = TraceWriter<Box<dyn Write + Send>>;

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    /// The step decided on.
    pub step: u32,
    /// False while no packet has arrived yet (the first `latency` steps).
    pub decided: bool,
    /// The rule-table row that fired.
    pub fired: Option<usize>,
    /// The update it chose (applied already).
    pub update: Update,
    /// What the update changed in the plan.
    pub diff: Option<PlanDiff>,
    /// The terminal stage was accepted: the agent should stop.
    pub stop: bool,
    /// The update named in the workflow it was decided in (stage ids,
    /// executor names), when the session names its outcomes
    /// ([`Session::name_outcomes`]) or records a trace.
    pub record: Option<UpdateRecord>,
    /// The fired row's explanation, when the session explains its outcomes.
    pub explanation: Option<String>,
}

impl StepOutcome {
    /// A step on which nothing was decided.
    pub fn idle(step: u32, stop: bool) -> StepOutcome {
        StepOutcome {
            step,
            decided: false,
            fired: None,
            update: Update::Continue,
            diff: None,
            stop,
            record: None,
            explanation: None,
        }
    }
}

/// One episode of alignment: the engine, the planner holding the workflow,
/// the executor port, the monitor and, when recording, the trace.
pub struct Session<'e, P: ExecutorPort> {
    engine: EngineRef<'e>,
    /// The live engine this session follows, and the generation of it in use.
    live: Option<(LiveEngine, u64)>,
    /// The workflow and its current assignment.
    pub planner: Planner,
    /// The executors, behind the port.
    pub port: P,
    monitor: Option<MonitorHandle>,
    trace: Option<BoxedTrace>,
    pending: Vec<StageEvent>,
    plan_changed: bool,
    exec_started: u32,
    finished: bool,
    /// Steps by which packets trail their events (the monitor's latency).
    latency: u32,
    /// Step of the last update that changed the plan: packets summarising
    /// steps up to it describe the old plan and are not decided on.
    changed_at: Option<u32>,
    /// The caller's note for the next record (a pose, say), for viewers.
    annotation: Annotation,
    /// Outcomes carry the update's outside form, and with `.1` the
    /// explanation ([`Session::name_outcomes`]).
    naming: (bool, bool),
    /// The executor ended on the last turn and the session has seen it.
    ended: bool,
    /// The stage belief, updated once per packet decided on.
    belief: Option<StageBelief>,
    /// Whoever may overrule the table's update ([`Session::with_supervisor`]).
    supervisor: Option<Supervisor<'e, P>>,
}

/// Overrules a decision before it is applied: given the port, the workflow
/// and the table's update, the update to apply instead (`None`: the
/// table's stands). A study's reference agent (an oracle told what only
/// the simulator knows), or a person at a robot's console, sits here.
pub type Supervisor<'e, P> = Box<dyn FnMut(&P, &Workflow, &Update) -> Option<Update> + 'e>;

/// Where a [`Session::run`] is within a step, for whoever watches it (the
/// harness judges handoffs against its simulator's truth here; the engine
/// never sees what the watcher learns).
pub enum Lap<'a, P> {
    /// The body has perceived; the session has not decided yet.
    Perceived {
        /// The step.
        step: u32,
        /// The body and its executors.
        port: &'a mut P,
        /// The workflow as it stands.
        workflow: &'a Workflow,
        /// The annotation this step's trace record will carry (the body's
        /// own, [`Embodied::annotation`]); a watcher may add measurement to it.
        annotation: &'a mut Annotation,
    },
    /// The session has decided and applied the update.
    Decided {
        /// The step.
        step: u32,
        /// The body and its executors.
        port: &'a mut P,
        /// The workflow after the update.
        workflow: &'a Workflow,
        /// The stage that was active before the decision.
        active_before: Option<usize>,
        /// What the step decided.
        outcome: &'a StepOutcome,
    },
}

/// How a [`Session::run`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The terminal stage was accepted and the body stopped.
    Completed {
        /// The step it was accepted at.
        step: u32,
    },
    /// The step budget ran out.
    Budget,
}

impl<'e, P: ExecutorPort> Session<'e, P> {
    /// A session whose monitor runs inline or on its own thread; the first
    /// stage's first carrier is started at once.
    pub fn new(
        engine: impl Into<EngineRef<'e>>,
        workflow: Workflow,
        port: P,
        cfg: SessionConfig,
    ) -> std::io::Result<Self> {
        let engine = engine.into();
        let core = Monitor::new(&engine.schema, &engine.ontology, cfg.monitor);
        let monitor = if cfg.threaded {
            MonitorHandle::Threaded(AsyncMonitor::spawn(core)?)
        } else {
            MonitorHandle::Inline(Box::new(DelayedMonitor::new(core)))
        };
        let mut s = Session::assemble(engine, workflow, port, Some(monitor), cfg.monitor.latency);
        if let Some(k) = s.planner.workflow.active() {
            s.pending.push(StageEvent::Activated { stage: k });
            if let Some(e) = s.planner.assignment {
                let goal = s.planner.goal(k);
                s.port.start(e, &goal);
            }
        }
        Ok(s)
    }

    /// A session before its first stage is started: the one place its
    /// fields are laid out. With a monitor, the plan counts as changed so the
    /// monitor hears of it with the first step.
    fn assemble(
        engine: EngineRef<'e>,
        workflow: Workflow,
        port: P,
        monitor: Option<MonitorHandle>,
        latency: u32,
    ) -> Self {
        let planner = Planner::new(workflow);
        let belief = Some(StageBelief::new(
            BeliefConfig::default(),
            &engine.schema,
            &planner.workflow,
        ));
        Session {
            engine,
            live: None,
            planner,
            port,
            plan_changed: monitor.is_some(),
            monitor,
            trace: None,
            pending: vec![],
            exec_started: 0,
            finished: false,
            latency,
            changed_at: None,
            annotation: Annotation::default(),
            naming: (false, false),
            ended: false,
            belief,
            supervisor: None,
        }
    }

    /// The stage belief runs with `cfg` (sources `off`: no belief, the
    /// layer as it was before it had one). Call before recording a trace.
    pub fn with_belief(mut self, cfg: BeliefConfig) -> Self {
        self.belief = (cfg.sources != BeliefSources::Off)
            .then(|| StageBelief::new(cfg, &self.engine.schema, &self.planner.workflow));
        self
    }

    /// What the stage belief said after the last packet, if there is one.
    pub fn belief(&self) -> Option<&BeliefView> {
        self.belief.as_ref().map(|b| b.view())
    }

    /// Repairs rewrite the suffix with `r` instead of [`super::planner::ReSearch`].
    pub fn with_repairer(mut self, r: Box<dyn super::planner::SuffixRepairer>) -> Self {
        self.planner = self.planner.with_repairer(r);
        self
    }

    /// A session fed packets directly (hand-made evidence, replay): no monitor.
    pub fn without_monitor(engine: impl Into<EngineRef<'e>>, workflow: Workflow, port: P) -> Self {
        let mut s = Session::assemble(engine.into(), workflow, port, None, 0);
        if let (Some(k), Some(e)) = (s.planner.workflow.active(), s.planner.assignment) {
            let goal = s.planner.goal(k);
            s.port.start(e, &goal);
        }
        s
    }

    /// The trace header for this session: its workflow as it is now, the
    /// engine's rule set, the monitor's latency.
    pub fn header(&self, meta: Value) -> TraceHeader {
        let wf = &self.planner.workflow;
        TraceHeader {
            format: TRACE_FORMAT.into(),
            version: TRACE_VERSION,
            workflow: wf.to_dsl(&self.engine.schema, &self.engine.ontology),
            instruction: wf.instruction.clone(),
            rules: self.engine.table.name.clone(),
            latency: self.latency,
            meta,
            rows: Some(super::trace::RowTests::of(&self.engine.table)),
            digest: Some(self.engine.table.digest.clone()),
            belief: self.belief.as_ref().map(|b| b.config().clone()),
        }
    }

    /// Writes the trace header to `out` and records every decision there from
    /// now on. A supervised session records none: its decisions are not its
    /// table's, so a replay could not reproduce them.
    pub fn record_to(&mut self, out: Box<dyn Write + Send>, meta: Value) -> std::io::Result<()> {
        if self.supervisor.is_some() {
            return Err(std::io::Error::other(
                "a supervised session writes no decision trace: its decisions are not its rule table's",
            ));
        }
        let header = self.header(meta);
        self.trace = Some(TraceWriter::new(out, &header)?);
        Ok(())
    }

    /// Lets `supervisor` overrule each update before it is applied
    /// ([`Supervisor`]). The outcome of an overruled decision names no row.
    /// Refused once the session records a trace (see [`Session::record_to`]).
    pub fn with_supervisor(mut self, supervisor: Supervisor<'e, P>) -> std::io::Result<Self> {
        if self.trace.is_some() {
            return Err(std::io::Error::other(
                "a session that records a trace takes no supervisor: its decisions must be its rule table's",
            ));
        }
        self.supervisor = Some(supervisor);
        Ok(self)
    }

    /// After the executor's turn (`acted` false: it has ended). An executor
    /// that has ended keeps its report for one step, so the session sees
    /// `succeeded` or `failed` before it decides; if the stage goes on after
    /// that, the session runs the executor again. Returns whether it did.
    pub fn executor_turn(&mut self, acted: bool) -> bool {
        if acted {
            self.ended = false;
            return false;
        }
        let restart = self.ended;
        if restart {
            self.port.restart();
        }
        self.ended = !self.ended;
        restart
    }

    /// Attaches free-form context (the agent's pose, say) to the next trace
    /// record. The engine never reads it; boards and reports draw from it.
    pub fn annotate(&mut self, note: Annotation) {
        self.annotation = note;
    }

    /// The engine that decides.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Decides from now on with whatever engine `live` has in force, picking
    /// up each new one between two decisions. `live` must share this
    /// session's schema and ontology (a [`LiveEngine::reload`] keeps them).
    pub fn follow(&mut self, live: LiveEngine) {
        self.engine = EngineRef::Shared(live.current());
        self.live = Some((live.clone(), live.generation()));
    }

    /// The engine in force for the next decision: a newer one from the
    /// live engine followed, if one was published.
    fn engine_for_decision(&mut self) -> EngineRef<'e> {
        if let Some((live, seen)) = &mut self.live {
            let generation = live.generation();
            if generation != *seen {
                self.engine = EngineRef::Shared(live.current());
                *seen = generation;
            }
        }
        self.engine.clone()
    }

    /// One step: feed this step's observation, decide on the delivered packet.
    pub fn step(
        &mut self,
        step: u32,
        observation: Option<Observation>,
    ) -> std::io::Result<StepOutcome> {
        let report = self.port.report();
        let events = StepEvents {
            step,
            observation,
            executor: Some((
                self.port.current(),
                report,
                step.saturating_sub(self.exec_started),
            )),
            plan: self.plan_changed.then(|| self.planner.view()),
            stage_events: std::mem::take(&mut self.pending),
        };
        self.plan_changed = false;
        let packet = match &mut self.monitor {
            Some(MonitorHandle::Inline(m)) => m.step(events),
            Some(MonitorHandle::Threaded(m)) => m.step(events),
            None => None,
        };
        match packet {
            Some(p) => self.decide_on(step, &p),
            None => Ok(StepOutcome::idle(step, false)),
        }
    }

    /// Every outcome from now on carries its update named in the workflow
    /// it was decided in ([`StepOutcome::record`]), and with `explain` the
    /// fired row's explanation: what a caller outside Rust reads, where the
    /// workflow has moved on by the time it looks.
    pub fn name_outcomes(&mut self, explain: bool) {
        self.naming = (true, explain);
    }

    /// Decides on one packet and applies the update.
    pub fn decide_on(&mut self, step: u32, packet: &Packet) -> std::io::Result<StepOutcome> {
        if self.finished {
            return Ok(StepOutcome::idle(step, true));
        }
        if self.changed_at.is_some_and(|c| packet.step <= c) {
            // Delivered late (monitor latency): it predates the last update.
            return Ok(StepOutcome::idle(step, false));
        }
        let engine_ref = self.engine_for_decision();
        let engine: &Engine = &engine_ref;
        let executor_before = self.planner.assignment;
        // Held out of `self` for the decision (put back below), so that its
        // view is borrowed rather than copied each step.
        let mut belief = self.belief.take();
        if let Some(b) = belief.as_mut() {
            b.update(&self.planner.workflow, &packet.evidence);
        }
        let view = belief.as_ref().map(|b| b.view());
        let mut decision = engine.decide_with(&self.planner.workflow, &packet.evidence, view);
        if let Some(overruled) = self
            .supervisor
            .as_mut()
            .and_then(|sup| sup(&self.port, &self.planner.workflow, &decision.update))
            .filter(|u| *u != decision.update)
        {
            // No row chose it: the outcome says so (`fired` is none).
            decision.update = overruled;
            decision.row = None;
        }
        // What the record names from the workflow the decision was taken in.
        let wf = &self.planner.workflow;
        let tracing = self.trace.is_some();
        let named = (tracing || self.naming.0).then(|| engine.record(&decision.update, wf));
        let explanation =
            (tracing || self.naming.1).then(|| engine.explanation(wf, &packet.evidence, &decision));
        if let Some(t) = self.trace.as_mut() {
            t.before(wf);
        }
        let contradicted = match packet
            .evidence
            .slots
            .get(engine.schema.bindings.contradicted)
        {
            Some(Val::Set(s)) => s.clone(),
            _ => vec![],
        };
        let handoff = decision.context.get_bool(CtxVar::ActiveHandoff);
        let active_before = self.planner.workflow.active();
        let applied = self
            .planner
            .apply(engine, &decision.update, handoff, step, &contradicted);
        self.carry_out(step, &applied);
        // A success claim the decision left standing (the stage goes on as
        // it was) is a failed attempt for the monitor to count.
        let claimed = (engine.schema.bindings.executor_status)
            .holds(&packet.evidence, ExecStatus::Succeeded as usize);
        if let (Some(stage), Update::Continue, true) = (active_before, &decision.update, claimed) {
            self.pending.push(StageEvent::ClaimRejected { stage, step });
        }
        let mut written: std::io::Result<()> = Ok(());
        if let (Some(t), Some(update), Some(explanation)) =
            (self.trace.as_mut(), &named, &explanation)
        {
            let repaired = matches!(decision.update, Update::Repair { .. });
            let workflow_after = repaired.then(|| {
                self.planner
                    .workflow
                    .to_dsl(&engine.schema, &engine.ontology)
            });
            written = t.record(&Decided {
                engine,
                step,
                packet,
                decision: &decision,
                update,
                explanation,
                executor_before,
                plan_diff: &applied.diff,
                executor_after: self.planner.assignment,
                workflow_after: workflow_after.as_deref(),
                annotation: &self.annotation,
                belief: view.map(|v| v.p.as_slice()),
            });
        }
        self.belief = belief;
        written?;
        Ok(StepOutcome {
            step,
            decided: true,
            fired: decision.row,
            update: decision.update,
            diff: Some(applied.diff),
            stop: applied.stop,
            record: named.filter(|_| self.naming.0),
            explanation: explanation.filter(|_| self.naming.1),
        })
    }

    fn carry_out(&mut self, step: u32, applied: &Applied) {
        match &applied.port {
            PortAction::None => {}
            PortAction::Assign { executor, goal } => {
                self.port.reassign(*executor, goal);
                self.exec_started = step;
                // A new run: its end is its own, to be seen before it is
                // run again (not the end of the run it replaced).
                self.ended = false;
            }
            PortAction::Stop => {
                self.port.stop();
                self.ended = false;
            }
        }
        if !applied.diff.is_empty() {
            self.plan_changed = true;
            self.changed_at = Some(step);
        }
        self.pending.extend(applied.stage_events.iter().cloned());
        if applied.stop {
            self.finished = true;
        }
    }

    /// Owns the loop for at most `budget` steps: the body perceives, the
    /// session decides on the delivered packet and applies the update, the
    /// executor acts (or, having ended, is seen to end and then run again,
    /// the body idling meanwhile); on the terminal stage's acceptance the
    /// body stops. `watch` sees each step before and after the decision.
    pub fn run(&mut self, budget: u32, mut watch: impl FnMut(Lap<'_, P>)) -> std::io::Result<RunEnd>
    where
        P: Embodied,
    {
        for step in 0..budget {
            let observation = self.port.observe();
            // Viewers draw the trajectory from this; the engine only carries it.
            self.annotation = self.port.annotation();
            let active_before = self.planner.workflow.active();
            watch(Lap::Perceived {
                step,
                port: &mut self.port,
                workflow: &self.planner.workflow,
                annotation: &mut self.annotation,
            });
            let outcome = self.step(step, Some(observation))?;
            watch(Lap::Decided {
                step,
                port: &mut self.port,
                workflow: &self.planner.workflow,
                active_before,
                outcome: &outcome,
            });
            if outcome.stop {
                self.port.halt();
                return Ok(RunEnd::Completed { step });
            }
            let acted = self.port.act();
            self.executor_turn(acted);
            if !acted {
                self.port.idle();
            }
        }
        Ok(RunEnd::Budget)
    }

    /// Stops the monitor thread, if any.
    pub fn finish(mut self) -> (Planner, P, Option<BoxedTrace>) {
        if let Some(MonitorHandle::Threaded(m)) = self.monitor.take() {
            let _ = m.finish();
        }
        (self.planner, self.port, self.trace)
    }
}

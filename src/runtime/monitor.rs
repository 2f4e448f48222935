//! The asynchronous monitor: consumes observation, executor-status and plan
//! events, tracks anchors over time, estimates executor fitness, notes
//! discoveries for later stages and contradictions of the plan, and publishes
//! one evidence packet per step.
//!
//! [`Monitor`] is the deterministic core. [`AsyncMonitor`] runs it on its own
//! thread; [`DelayedMonitor`] runs it inline. Both deliver the packet of step
//! `t - latency` at step `t`, so the same inputs give the same packets, byte
//! for byte, whatever the thread timing.

use super::events::{Detection, Observation, Packet, PlanView, StageEvent, StepEvents};
use super::memory::{
    AnchorTrack, CompletedStage, FailurePoint, FeedbackNote, KeyNode, Memory, MemoryConfig,
    MemoryCue, RepairSummary,
};
use super::port::{ExecStatus, ExecutorReport};
use crate::lang::bindings::Bindings;
use crate::lang::eval::{AnchorEntry, Evidence, Val};
use crate::lang::schema::Schema;
use crate::ontology::{LabelId, LabelKind, Ontology};
use serde::Serialize;
use std::collections::VecDeque;
use std::sync::mpsc;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MonitorConfig {
    /// Packets reach the planner this many steps after their events.
    pub latency: u32,
    /// Confidence moves this fraction towards a fresh detection.
    pub confidence_gain: f64,
    /// Per-step multiplicative decay of an unseen anchor's confidence.
    pub confidence_decay: f64,
    /// Anchors below this confidence are forgotten.
    pub drop_below: f64,
    /// A claimed success needs the target within this many metres.
    pub success_radius: f64,
    /// Steps of progress history used for fitness.
    pub fitness_window: usize,
    /// Stalled steps at which fitness falls to 1/e of the executor's confidence.
    pub stall_scale: f64,
    /// Steps after an executor starts before its fitness is judged.
    pub fitness_warmup: u32,
    /// Failures at the active stage that make a contradiction.
    pub contradiction_failures: u32,
    /// An executor that reports running without progress this long has failed
    /// in all but name (a stuck planner never says so itself).
    pub stall_failure_steps: u32,
    /// Suffix repairs at one stage after which the prefix is suspect.
    pub max_suffix_repairs: usize,
    /// A door or room seen this close becomes a key spatial node.
    pub key_node_radius: f64,
    /// A tracked anchor this confident is a discovery (and remembered).
    pub discovery_confidence: f64,
    /// Progress must rise by more than this to count as progress.
    pub progress_epsilon: f64,
    /// Steps after the target was first seen before a weak track of it
    /// counts as uncertainty (before, it is still building confidence).
    pub settle_steps: u32,
    /// How fitness weighs the executor's self-confidence `c`:
    /// `base + (1 - base) * c`, before stalls and oscillation discount it.
    pub fitness_confidence_base: f64,
    /// Fitness multipliers while the executor is blocked / recovering.
    pub blocked_fitness: f64,
    pub recovering_fitness: f64,
    /// The fitness a just-started executor is given at least (warm-up).
    pub warmup_fitness: f64,
    /// Ambiguity when several instances of the target are in view.
    pub several_instances_ambiguity: f64,
    /// Ambiguity when a look-alike class is in view alongside the target
    /// with at least `lookalike_ratio` of its confidence.
    pub lookalike_ambiguity: f64,
    pub lookalike_ratio: f64,
    pub memory: MemoryConfig,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            latency: 1,
            confidence_gain: 0.5,
            confidence_decay: 0.9,
            drop_below: 0.05,
            success_radius: 2.0,
            fitness_window: 20,
            stall_scale: 30.0,
            fitness_warmup: 10,
            contradiction_failures: 2,
            stall_failure_steps: 60,
            max_suffix_repairs: 2,
            key_node_radius: 1.5,
            discovery_confidence: 0.3,
            progress_epsilon: 0.005,
            settle_steps: 5,
            fitness_confidence_base: 0.4,
            blocked_fitness: 0.2,
            recovering_fitness: 0.6,
            warmup_fitness: 0.7,
            several_instances_ambiguity: 0.5,
            lookalike_ambiguity: 0.6,
            lookalike_ratio: 0.5,
            memory: MemoryConfig::default(),
        }
    }
}

/// The deterministic monitor core.
#[derive(Debug, Clone)]
pub struct Monitor {
    cfg: MonitorConfig,
    bindings: Bindings,
    /// Slots of a packet.
    width: usize,
    kinds: Vec<LabelKind>,
    names: Vec<String>,
    /// Per class, the classes a detector confuses it with.
    similar: Vec<Vec<LabelId>>,
    /// Ambiguity of the active target seen this step (look-alikes, several instances).
    target_ambiguity: f64,
    pub memory: Memory,
    plan: PlanView,
    executor: Option<u32>,
    report: ExecutorReport,
    exec_steps: u32,
    last_status: ExecStatus,
    progress_hist: VecDeque<f64>,
    best_progress: f64,
    stalled: u32,
    region: Option<LabelId>,
    /// The region estimate when the active stage began.
    stage_region: Option<LabelId>,
    /// Executor changes since the active stage began.
    stage_transfers: u32,
    /// No executor report has arrived since the stage began.
    stage_fresh: bool,
    region_hist: VecDeque<Option<LabelId>>,
    /// Consecutive observations with the current region estimate.
    region_streak: u32,
    summary: String,
    step: u32,
}

impl Monitor {
    pub fn new(schema: &Schema, onto: &Ontology, cfg: MonitorConfig) -> Monitor {
        Monitor {
            cfg,
            bindings: schema.bindings,
            width: schema.slots.len(),
            kinds: onto.classes.iter().map(|c| c.kind).collect(),
            names: onto.classes.iter().map(|c| c.name.clone()).collect(),
            similar: onto
                .classes
                .iter()
                .map(|c| c.similar.iter().filter_map(|s| onto.lookup(s)).collect())
                .collect(),
            target_ambiguity: 0.0,
            memory: Memory::new(cfg.memory),
            plan: PlanView::default(),
            executor: None,
            report: ExecutorReport::default(),
            exec_steps: 0,
            last_status: ExecStatus::Idle,
            progress_hist: VecDeque::new(),
            best_progress: 0.0,
            stalled: 0,
            region: None,
            stage_region: None,
            stage_transfers: 0,
            stage_fresh: true,
            region_hist: VecDeque::new(),
            region_streak: 0,
            summary: String::new(),
            step: 0,
        }
    }

    pub fn config(&self) -> &MonitorConfig {
        &self.cfg
    }

    fn label_name(&self, l: LabelId) -> String {
        self.names
            .get(l as usize)
            .cloned()
            .unwrap_or_else(|| "?".into())
    }

    fn track(&self, l: LabelId) -> Option<&AnchorTrack> {
        self.memory.short.anchors.iter().find(|a| a.label == l)
    }

    /// Consumes one step's events and returns that step's packet.
    pub fn ingest(&mut self, ev: StepEvents) -> Packet {
        self.step = ev.step;
        let step = ev.step;
        for se in ev.stage_events {
            self.stage_event(step, se);
        }
        if let Some(p) = ev.plan {
            if p.active != self.plan.active {
                if let Some(a) = p.active {
                    self.begin_stage(a, step);
                }
            }
            self.plan = p;
        }
        if let Some(obs) = ev.observation {
            self.observe(step, obs);
        } else {
            self.decay(step);
        }
        if let Some((exec, report, steps)) = ev.executor {
            self.executor_event(step, exec, report, steps);
        }
        self.packet()
    }

    fn begin_stage(&mut self, stage: usize, step: u32) {
        // Keep anchors across the stage change: the world did not change.
        let anchors = std::mem::take(&mut self.memory.short.anchors);
        self.memory.begin_stage(stage, step);
        self.memory.short.anchors = anchors;
        self.stage_region = self.region;
        self.stage_transfers = 0;
        self.stage_fresh = true;
        self.progress_hist.clear();
        self.best_progress = 0.0;
        self.stalled = 0;
    }

    fn stage_event(&mut self, step: u32, se: StageEvent) {
        match se {
            StageEvent::Activated { stage } => self.begin_stage(stage, step),
            StageEvent::Completed {
                stage,
                id,
                status,
                reason,
            } => self.memory.complete(CompletedStage {
                stage,
                id,
                status,
                step,
                reason,
            }),
            StageEvent::Repaired {
                stage,
                scope,
                summary,
            } => {
                self.memory.repair(RepairSummary {
                    stage,
                    step,
                    scope,
                    summary,
                });
                self.begin_stage(stage, step);
            }
        }
    }

    fn decay(&mut self, _step: u32) {
        let (decay, drop) = (self.cfg.confidence_decay, self.cfg.drop_below);
        for a in self.memory.short.anchors.iter_mut() {
            a.confidence *= decay;
        }
        self.memory.short.anchors.retain(|a| a.confidence >= drop);
    }

    fn observe(&mut self, step: u32, obs: Observation) {
        self.decay(step);
        self.target_ambiguity = self.ambiguity(&obs.detections);
        // One detection per label: the most confident.
        let mut best: Vec<Detection> = vec![];
        for d in &obs.detections {
            match best.iter_mut().find(|b| b.label == d.label) {
                Some(b) if d.confidence > b.confidence => *b = *d,
                Some(_) => {}
                None => best.push(*d),
            }
        }
        let gain = self.cfg.confidence_gain;
        let decay = self.cfg.confidence_decay;
        for d in best {
            let c = d.confidence.clamp(0.0, 1.0);
            match self
                .memory
                .short
                .anchors
                .iter_mut()
                .find(|a| a.label == d.label)
            {
                Some(a) => {
                    // Undo this step's decay for a seen anchor, then move towards the detection.
                    let prev = a.confidence / decay;
                    a.confidence = (prev + gain * (c - prev)).clamp(0.0, 1.0);
                    a.distance = d.distance;
                    a.bearing = d.bearing;
                    a.streak = if a.last_seen + 1 == step {
                        a.streak + 1
                    } else {
                        1
                    };
                    a.last_seen = step;
                }
                None => self.memory.short.anchors.push(AnchorTrack {
                    label: d.label,
                    confidence: gain * c,
                    distance: d.distance,
                    bearing: d.bearing,
                    first_seen: step,
                    last_seen: step,
                    streak: 1,
                }),
            }
            let tracked = self.track(d.label).map(|a| a.confidence).unwrap_or(0.0);
            if tracked >= self.cfg.discovery_confidence {
                self.memory.discover(d.label, step, tracked, d.distance);
            }
            let kind = self.kinds.get(d.label as usize).copied();
            if matches!(kind, Some(LabelKind::Door | LabelKind::Room))
                && d.distance <= self.cfg.key_node_radius
            {
                self.memory.key_node(KeyNode {
                    label: d.label,
                    step,
                    stage: self.plan.active,
                });
            }
        }
        self.memory.short.anchors.sort_by_key(|a| a.label);
        if obs.region != self.region {
            if let (Some(a), Some(b)) = (self.region, obs.region) {
                self.memory.note(
                    step,
                    format!(
                        "region changed {} -> {}",
                        self.label_name(a),
                        self.label_name(b)
                    ),
                );
            }
        }
        self.region_streak = if obs.region == self.region {
            self.region_streak + 1
        } else {
            1
        };
        self.region = obs.region;
        if self.stage_region.is_none() {
            self.stage_region = obs.region;
        }
        if self.region_hist.len() == self.cfg.fitness_window {
            self.region_hist.pop_front();
        }
        self.region_hist.push_back(obs.region);
        if !obs.summary.is_empty() {
            self.memory.observation(step, obs.summary.clone());
        }
        self.summary = obs.summary;
    }

    fn executor_event(&mut self, step: u32, exec: Option<u32>, report: ExecutorReport, steps: u32) {
        if exec != self.executor {
            // The carrier a new stage starts with is no transfer.
            if self.executor.is_some() && exec.is_some() && !self.stage_fresh {
                self.stage_transfers += 1;
            }
            self.progress_hist.clear();
            self.best_progress = 0.0;
            self.stalled = 0;
            self.last_status = ExecStatus::Idle;
        }
        self.stage_fresh = false;
        self.executor = exec;
        self.exec_steps = steps;
        if self.progress_hist.len() == self.cfg.fitness_window {
            self.progress_hist.pop_front();
        }
        self.progress_hist.push_back(report.progress);
        if report.progress > self.best_progress + self.cfg.progress_epsilon {
            self.best_progress = report.progress;
            self.stalled = 0;
        } else {
            self.stalled += 1;
            if self.stalled % self.cfg.stall_failure_steps == 0
                && report.status == ExecStatus::Running
            {
                if let Some(stage) = self.plan.active {
                    self.memory.failure(FailurePoint {
                        stage,
                        step,
                        reason: format!("executor stalled {} steps without progress", self.stalled),
                    });
                }
            }
        }
        if report.recovering {
            self.memory.recovery(step, "executor recovering".into());
        }
        let became = report.status != self.last_status;
        if became {
            self.memory.feedback(FeedbackNote {
                step,
                executor: exec,
                status: report.status,
                progress: report.progress,
                confidence: report.confidence,
            });
            if let Some(stage) = self.plan.active {
                match report.status {
                    ExecStatus::Succeeded => {
                        let grounded = self.plan.target.is_none_or(|t| {
                            self.track(t).is_some_and(|a| {
                                a.last_seen == step && a.distance <= self.cfg.success_radius
                            })
                        });
                        if !grounded {
                            let t = self
                                .plan
                                .target
                                .map(|t| self.label_name(t))
                                .unwrap_or_default();
                            self.memory.failure(FailurePoint {
                                stage,
                                step,
                                reason: format!("executor claimed success without {t} in reach"),
                            });
                        }
                    }
                    ExecStatus::Failed | ExecStatus::Blocked => self.memory.failure(FailurePoint {
                        stage,
                        step,
                        reason: format!("executor {}", report.status.name()),
                    }),
                    _ => {}
                }
            }
        }
        self.last_status = report.status;
        self.report = report;
    }

    /// How ambiguous the active target is in this observation: several
    /// instances in view, or a look-alike class alongside it.
    fn ambiguity(&self, dets: &[Detection]) -> f64 {
        let Some(t) = self.plan.target else {
            return 0.0;
        };
        let instances = dets.iter().filter(|d| d.label == t).count();
        if instances == 0 {
            return 0.0;
        }
        let best = dets
            .iter()
            .filter(|d| d.label == t)
            .map(|d| d.confidence)
            .fold(0.0, f64::max);
        let lookalike = self.similar.get(t as usize).is_some_and(|sim| {
            dets.iter()
                .any(|d| sim.contains(&d.label) && d.confidence >= self.cfg.lookalike_ratio * best)
        });
        let mut a: f64 = 0.0;
        if instances > 1 {
            a = a.max(self.cfg.several_instances_ambiguity);
        }
        if lookalike {
            a = a.max(self.cfg.lookalike_ambiguity);
        }
        a
    }

    /// Share of sign changes among recent progress deltas: an executor
    /// going back and forth.
    fn oscillation(&self) -> f64 {
        let d: Vec<f64> = self
            .progress_hist
            .iter()
            .zip(self.progress_hist.iter().skip(1))
            .map(|(a, b)| b - a)
            .filter(|x| x.abs() > 1e-3)
            .collect();
        if d.len() < 3 {
            return 0.0;
        }
        let flips = d
            .windows(2)
            .filter(|w| w[0].signum() != w[1].signum())
            .count();
        flips as f64 / (d.len() - 1) as f64
    }

    fn fitness(&self) -> f64 {
        if self.executor.is_none() {
            return 0.0;
        }
        // Self-confidence counts, but an exploring executor is not unfit for
        // being unsure; stalling, oscillating and blockage are what show it.
        let conf = self.report.confidence.clamp(0.0, 1.0);
        let base = self.cfg.fitness_confidence_base;
        let mut f =
            (base + (1.0 - base) * conf) * (-(self.stalled as f64) / self.cfg.stall_scale).exp();
        f *= 1.0 - 0.5 * self.oscillation();
        if self.report.status == ExecStatus::Blocked {
            f *= self.cfg.blocked_fitness;
        }
        if self.report.recovering {
            f *= self.cfg.recovering_fitness;
        }
        // A just-started executor has not had time to show anything.
        if self.exec_steps < self.cfg.fitness_warmup {
            f = f.max(self.cfg.warmup_fitness);
        }
        f.clamp(0.0, 1.0)
    }

    fn region_instability(&self) -> f64 {
        let n = self.region_hist.len();
        if n < 2 {
            return 0.0;
        }
        let flips = self
            .region_hist
            .iter()
            .zip(self.region_hist.iter().skip(1))
            .filter(|(a, b)| a != b)
            .count();
        (flips as f64 / (n - 1) as f64 * 2.0).min(1.0)
    }

    fn packet(&self) -> Packet {
        let b = &self.bindings;
        let step = self.step;
        let mut ev = Evidence::empty(self.width);
        let slots = &mut ev.slots;
        slots[b.observation] = Val::Text(self.summary.clone());
        let a = &b.anchors;
        slots[a.slot] = Val::Map(
            self.memory
                .short
                .anchors
                .iter()
                .map(|t| {
                    let in_view = t.last_seen == step;
                    let mut fields = vec![Val::Absent; a.width];
                    fields[a.visible] = Val::Bool(in_view);
                    fields[a.distance] = Val::Num(t.distance);
                    fields[a.bearing] = Val::Num(t.bearing);
                    fields[a.confidence] = Val::Num(t.confidence);
                    fields[a.held] = Val::Num(if in_view { t.streak as f64 } else { 0.0 });
                    AnchorEntry {
                        label: t.label,
                        fields,
                    }
                })
                .collect(),
        );
        slots[b.progress] = Val::Num(self.report.progress.clamp(0.0, 1.0));
        slots[b.stalled_steps] = Val::Num(self.stalled as f64);
        let [none, recovering, blocked] = b.recovery.variants;
        slots[b.recovery.slot] = Val::Sym(if self.report.status == ExecStatus::Blocked {
            blocked
        } else if self.report.recovering {
            recovering
        } else {
            none
        });
        let active = self.plan.active;
        let later: Vec<LabelId> = match active {
            Some(k) => self
                .plan
                .stage_labels
                .iter()
                .skip(k + 1)
                .flatten()
                .copied()
                .collect(),
            None => vec![],
        };
        let mut disc: Vec<LabelId> = self
            .memory
            .short
            .anchors
            .iter()
            .filter(|a| a.confidence >= self.cfg.discovery_confidence && later.contains(&a.label))
            .map(|a| a.label)
            .collect();
        disc.sort_unstable();
        disc.dedup();
        slots[b.discoveries] = Val::Set(disc);
        slots[b.uncertainty] = Val::Num(self.uncertainty());
        let contradiction =
            active.is_some() && self.memory.short.failures >= self.cfg.contradiction_failures;
        slots[b.contradiction] = Val::Bool(contradiction);
        slots[b.contradicted] = Val::Set(match (contradiction, self.plan.target) {
            (true, Some(t)) => vec![t],
            _ => vec![],
        });
        slots[b.fitness] = Val::Num(self.fitness());
        if let Some(e) = self.executor {
            slots[b.executor_kind] = Val::Sym(e);
        }
        slots[b.executor_status.slot] =
            Val::Sym(b.executor_status.variants[self.report.status as usize]);
        slots[b.executor_confidence] = Val::Num(self.report.confidence.clamp(0.0, 1.0));
        slots[b.executor_steps] = Val::Num(self.exec_steps as f64);
        if let Some(r) = self.region {
            slots[b.region] = Val::Sym(r);
        }
        slots[b.region_held] = Val::Num(self.region_streak as f64);
        slots[b.region_changed] = Val::Bool(
            self.region.is_some()
                && self.stage_region.is_some()
                && self.region != self.stage_region,
        );
        let mut remembered: Vec<LabelId> = self
            .memory
            .long
            .discovered
            .iter()
            .map(|d| d.label)
            .collect();
        remembered.sort_unstable();
        slots[b.remembered] = Val::Set(remembered);
        slots[b.prefix_valid] = Val::Bool(
            active.is_none_or(|k| self.memory.repairs_at(k) < self.cfg.max_suffix_repairs),
        );
        slots[b.stage_failures] = Val::Num(self.memory.short.failures as f64);
        slots[b.stage_transfers] = Val::Num(self.stage_transfers as f64);
        slots[b.stage_steps] = Val::Num(step.saturating_sub(self.memory.short.since_step) as f64);
        Packet {
            step,
            evidence: ev,
            cues: self.cues(),
        }
    }

    /// How unsure the grounding is: the active target's ambiguity (look-alikes,
    /// several instances, or a settled track that stays weak) or the region
    /// estimate flickering.
    fn uncertainty(&self) -> f64 {
        let step = self.step;
        let target_track = self
            .plan
            .target
            .and_then(|t| self.track(t))
            .filter(|a| a.last_seen == step);
        // A settled track (seen a few steps) that stays weak is uncertain too;
        // a fresh one is only still building confidence.
        let weak = target_track
            .filter(|a| step.saturating_sub(a.first_seen) >= self.cfg.settle_steps)
            .map(|a| 1.0 - a.confidence)
            .unwrap_or(0.0);
        let ambiguity = if target_track.is_some() {
            self.target_ambiguity.max(weak)
        } else {
            0.0
        };
        ambiguity.max(self.region_instability()).clamp(0.0, 1.0)
    }

    /// Memory retrieved for the active stage and the labels it needs.
    fn cues(&self) -> Vec<MemoryCue> {
        let Some(k) = self.plan.active else {
            return vec![];
        };
        let names = |l: LabelId| self.label_name(l);
        let mut out = self.memory.by_stage(k);
        if let Some(labels) = self.plan.stage_labels.get(k) {
            for l in labels {
                out.extend(self.memory.by_label(*l, &names));
            }
        }
        out
    }
}

/// Inline delivery with latency: same packets as [`AsyncMonitor`].
#[derive(Debug, Clone)]
pub struct DelayedMonitor {
    core: Monitor,
    queue: VecDeque<Packet>,
}

impl DelayedMonitor {
    pub fn new(core: Monitor) -> Self {
        DelayedMonitor {
            core,
            queue: VecDeque::new(),
        }
    }

    /// Events of step `t` in; the packet of step `t - latency` out, if any.
    pub fn step(&mut self, events: StepEvents) -> Option<Packet> {
        let step = events.step;
        let latency = self.core.cfg.latency;
        self.queue.push_back(self.core.ingest(events));
        deliver(&mut self.queue, step, latency)
    }

    pub fn memory(&self) -> &Memory {
        &self.core.memory
    }
}

fn deliver(queue: &mut VecDeque<Packet>, step: u32, latency: u32) -> Option<Packet> {
    let due = step.checked_sub(latency)?;
    let mut out = None;
    while queue.front().is_some_and(|p| p.step <= due) {
        out = queue.pop_front();
    }
    out
}

/// Receives, spinning briefly before blocking: the other side usually
/// answers within microseconds, and a blocking wake-up costs more than that.
/// `None` once the sender is gone.
fn recv_soon<T>(rx: &mpsc::Receiver<T>) -> Option<T> {
    for i in 0..4096u32 {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(mpsc::TryRecvError::Disconnected) => return None,
            Err(mpsc::TryRecvError::Empty) => {
                if i % 64 == 63 {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
        }
    }
    rx.recv().ok()
}

/// The monitor on its own thread. Events are sent as they happen; the packet
/// for step `t - latency` is awaited at step `t`, so delivery never depends
/// on how the two threads are scheduled.
pub struct AsyncMonitor {
    tx: Option<mpsc::Sender<StepEvents>>,
    rx: mpsc::Receiver<Packet>,
    latency: u32,
    queue: VecDeque<Packet>,
    handle: Option<std::thread::JoinHandle<Memory>>,
    last_step: Option<u32>,
}

impl AsyncMonitor {
    pub fn spawn(core: Monitor) -> std::io::Result<AsyncMonitor> {
        let latency = core.cfg.latency;
        let (tx, events) = mpsc::channel::<StepEvents>();
        let (out, rx) = mpsc::channel::<Packet>();
        let handle = std::thread::Builder::new()
            .name("contextflow-monitor".into())
            .spawn(move || {
                let mut core = core;
                while let Some(ev) = recv_soon(&events) {
                    if out.send(core.ingest(ev)).is_err() {
                        break;
                    }
                }
                core.memory
            })?;
        Ok(AsyncMonitor {
            tx: Some(tx),
            rx,
            latency,
            queue: VecDeque::new(),
            handle: Some(handle),
            last_step: None,
        })
    }

    pub fn step(&mut self, events: StepEvents) -> Option<Packet> {
        let step = events.step;
        self.last_step = Some(step);
        if let Some(tx) = &self.tx {
            // A dead monitor thread means no more packets; the planner then continues.
            let _ = tx.send(events);
        }
        let due = step.checked_sub(self.latency)?;
        while self.queue.back().is_none_or(|p| p.step < due) {
            match recv_soon(&self.rx) {
                Some(p) => self.queue.push_back(p),
                None => break,
            }
        }
        deliver(&mut self.queue, step, self.latency)
    }

    /// Stops the thread and returns its memory.
    pub fn finish(mut self) -> Option<Memory> {
        self.tx.take();
        self.handle.take().and_then(|h| h.join().ok())
    }
}

impl Drop for AsyncMonitor {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

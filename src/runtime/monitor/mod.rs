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
    RepairSummary,
};
use super::port::{ExecStatus, ExecutorReport};
use crate::lang::Bindings;
use crate::lang::Schema;
use crate::ontology::{LabelId, LabelKind, Ontology};
use std::collections::VecDeque;

mod config;
mod delivery;
mod estimate;
mod packet;
mod place;

pub use config::MonitorConfig;
pub use delivery::{AsyncMonitor, DelayedMonitor};
pub use place::{Doorway, PlaceTracker, Visit};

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
    /// The task memory the monitor keeps (discoveries, failures, repairs).
    pub memory: Memory,
    plan: PlanView,
    executor: Option<u32>,
    report: ExecutorReport,
    exec_steps: u32,
    last_status: ExecStatus,
    /// The step of the last success claim already counted as a failure.
    claim_failed_at: Option<u32>,
    /// Where the active stage's last rejected claim was made (the host's
    /// position; `None` inside when it gives none).
    rejected_at: Option<Option<[f64; 2]>>,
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
    places: PlaceTracker,
    /// The host's last position, and metres moved from the one before it
    /// (none while the host gives no position).
    last_position: Option<[f64; 2]>,
    travelled: Option<f64>,
    /// The visit index of the place the active stage began in.
    stage_place: Option<usize>,
    summary: String,
    step: u32,
}

impl Monitor {
    /// A monitor publishing packets of `schema`'s layout.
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
            claim_failed_at: None,
            rejected_at: None,
            progress_hist: VecDeque::new(),
            best_progress: 0.0,
            stalled: 0,
            region: None,
            stage_region: None,
            stage_transfers: 0,
            stage_fresh: true,
            region_hist: VecDeque::new(),
            region_streak: 0,
            last_position: None,
            travelled: None,
            places: PlaceTracker::new(cfg.place_margin, cfg.place_radius, cfg.doorway),
            stage_place: None,
            summary: String::new(),
            step: 0,
        }
    }

    /// Its settings.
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
            self.travelled = self.travelled.map(|_| 0.0);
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
        self.stage_place = self.places.index();
        self.stage_transfers = 0;
        self.stage_fresh = true;
        self.progress_hist.clear();
        self.best_progress = 0.0;
        self.stalled = 0;
        self.rejected_at = None;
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
            StageEvent::ClaimRejected { stage, step: claim } => {
                // Once is a claim to check; the same claim again from the same
                // spot is an executor that cannot do better there.
                let here = self.last_position;
                let again = self.rejected_at.is_some_and(|before| match (before, here) {
                    (Some(a), Some(b)) => metres(a, b) < self.cfg.claim_spot_m,
                    (a, b) => a.is_none() && b.is_none(),
                });
                self.rejected_at = Some(here);
                if again && self.claim_failed_at != Some(claim) {
                    self.claim_failed_at = Some(claim);
                    self.memory.failure(FailurePoint {
                        stage,
                        step: claim,
                        reason:
                            "the executor's claim was not accepted: the handoff is not grounded"
                                .into(),
                    });
                }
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

    // Kept whole: one observation's effects in the order they depend on each
    // other (place, distance, anchors, memory cues).
    fn observe(&mut self, step: u32, obs: Observation) {
        self.decay(step);
        // The place first: what is seen this step is attributed to it.
        let changed = self.places.observe(obs.region, step);
        self.places.locate(obs.position);
        self.travelled = match (self.last_position, obs.position) {
            (Some(a), Some(b)) => Some(metres(a, b)),
            (None, Some(_)) => Some(0.0),
            (_, None) => None,
        };
        if obs.position.is_some() {
            self.last_position = obs.position;
        }
        let door = obs
            .detections
            .iter()
            .filter(|d| self.kinds.get(d.label as usize) == Some(&LabelKind::Door))
            .map(|d| d.distance)
            .min_by(f64::total_cmp);
        let through = self.places.pass_door(door, obs.position, step);
        for (v, how) in [(changed, ""), (through, " through a door")] {
            if let Some(v) = v {
                self.memory.note(
                    step,
                    format!(
                        "entered the {} (place {}){how}",
                        self.label_name(v.kind),
                        self.places.entered()
                    ),
                );
            }
        }
        if self.stage_place.is_none() {
            self.stage_place = self.places.index();
        }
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
                let place = self
                    .places
                    .current()
                    .map(|v| v.kind)
                    .zip(self.places.index());
                self.memory
                    .discover(d.label, step, tracked, d.distance, place);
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
                            self.claim_failed_at = Some(step);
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
}

/// The distance between two host positions.
fn metres(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

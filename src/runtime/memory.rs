//! Memory gives continuity across perception–action cycles. It never decides:
//! the monitor retrieves cues from it and attaches them to evidence packets,
//! where factors weigh them against the active contract and live evidence.

// Cues are the runtime's shared vocabulary (events.rs); memory makes them.
use super::events::ExecStatus;
pub use super::events::{CueKind, MemoryCue};
use crate::contract::StageStatus;
use crate::ontology::LabelId;
use crate::rules::RepairScope;
use serde::Serialize;
use std::collections::VecDeque;

/// How much memory keeps: every list is bounded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MemoryConfig {
    /// Entries kept per short-term list (observations, feedback, notes...).
    pub short_term_capacity: usize,
    /// Long-term lists are bounded too, so a long episode cannot grow memory
    /// without limit; the oldest entries go first.
    pub long_term_capacity: usize,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        MemoryConfig {
            short_term_capacity: 32,
            long_term_capacity: 256,
        }
    }
}

fn push_bounded<T>(q: &mut VecDeque<T>, cap: usize, item: T) {
    if q.len() == cap {
        q.pop_front();
    }
    q.push_back(item);
}

/// A line of text recorded at a step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Note {
    /// When.
    pub step: u32,
    /// What.
    pub text: String,
}

/// One executor report, as memory keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FeedbackNote {
    /// When.
    pub step: u32,
    /// Which executor (schema index).
    pub executor: Option<u32>,
    /// Its status.
    pub status: ExecStatus,
    /// Its progress, 0..1.
    pub progress: f64,
    /// Its confidence, 0..1.
    pub confidence: f64,
}

/// A grounded anchor tracked over time (confidence builds and decays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AnchorTrack {
    /// The label tracked.
    pub label: LabelId,
    /// Tracked confidence: builds with sightings, decays without.
    pub confidence: f64,
    /// Last distance (m).
    pub distance: f64,
    /// Last bearing (degrees, positive to the left).
    pub bearing: f64,
    /// Step first seen.
    pub first_seen: u32,
    /// Step last seen.
    pub last_seen: u32,
    /// Consecutive steps it has been seen, up to `last_seen`.
    pub streak: u32,
}

/// The active stage's working memory; cleared when the stage changes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ShortTermMemory {
    /// The stage it is about.
    pub stage: Option<usize>,
    /// The step that stage became active.
    pub since_step: u32,
    /// Observation summaries.
    pub observations: VecDeque<Note>,
    /// Anchors tracked in this stage.
    pub anchors: Vec<AnchorTrack>,
    /// Executor reports.
    pub executor_feedback: VecDeque<FeedbackNote>,
    /// (step, progress) pairs, for stall detection.
    pub progress: VecDeque<(u32, f64)>,
    /// Recoveries the executor reported.
    pub recovery_events: VecDeque<Note>,
    /// What the monitor noted.
    pub monitor_notes: VecDeque<Note>,
    /// Failures recorded since this stage was (re)activated.
    pub failures: u32,
}

/// A stage that was closed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompletedStage {
    /// Its index.
    pub stage: usize,
    /// Its id.
    pub id: String,
    /// Done or partial.
    pub status: StageStatus,
    /// When.
    pub step: u32,
    /// Why, in words.
    pub reason: String,
}

/// A door or room passed close by: a node of the route.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KeyNode {
    /// Its class.
    pub label: LabelId,
    /// When it was passed.
    pub step: u32,
    /// The stage active then.
    pub stage: Option<usize>,
}

/// A label seen during the task (what `remembered(label)` reads).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Discovered {
    /// Its class.
    pub label: LabelId,
    /// Step first seen.
    pub first_step: u32,
    /// Step last seen.
    pub last_step: u32,
    /// Highest confidence it was seen with.
    pub best_confidence: f64,
    /// Distance when last seen (m).
    pub last_distance: f64,
    /// Stage active when it was first seen.
    pub stage: Option<usize>,
    /// The place it was last seen from: (room kind, visit index; see the
    /// monitor's place tracker).
    pub place: Option<(LabelId, usize)>,
}

/// A failure recorded at a stage (an executor ending short, a claim not
/// grounded).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailurePoint {
    /// The stage.
    pub stage: usize,
    /// When.
    pub step: u32,
    /// Why, in words.
    pub reason: String,
}

/// A repair made.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairSummary {
    /// The first stage rewritten.
    pub stage: usize,
    /// When.
    pub step: u32,
    /// Suffix or global.
    pub scope: RepairScope,
    /// What changed, in words.
    pub summary: String,
}

/// The task's history: what was completed, found, failed and repaired.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LongTermMemory {
    /// Stages closed, oldest first.
    pub completed: VecDeque<CompletedStage>,
    /// Doors and rooms passed.
    pub key_nodes: VecDeque<KeyNode>,
    /// Labels seen.
    pub discovered: Vec<Discovered>,
    /// Failures recorded.
    pub failures: VecDeque<FailurePoint>,
    /// Repairs made.
    pub repairs: VecDeque<RepairSummary>,
}

/// Short-term and long-term memory together.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Memory {
    /// Its bounds.
    pub config: MemoryConfig,
    /// The active stage's working memory.
    pub short: ShortTermMemory,
    /// The task's history.
    pub long: LongTermMemory,
}

impl Memory {
    /// Empty memory with these bounds.
    pub fn new(config: MemoryConfig) -> Self {
        Memory {
            config,
            short: ShortTermMemory::default(),
            long: LongTermMemory::default(),
        }
    }

    /// A new active stage: short-term memory starts over.
    pub fn begin_stage(&mut self, stage: usize, step: u32) {
        self.short = ShortTermMemory {
            stage: Some(stage),
            since_step: step,
            ..ShortTermMemory::default()
        };
    }

    /// Records a monitor note.
    pub fn note(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.monitor_notes,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

    /// Records an observation summary.
    pub fn observation(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.observations,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

    /// Records an executor report (and its progress).
    pub fn feedback(&mut self, f: FeedbackNote) {
        push_bounded(
            &mut self.short.executor_feedback,
            self.config.short_term_capacity,
            f,
        );
        push_bounded(
            &mut self.short.progress,
            self.config.short_term_capacity,
            (f.step, f.progress),
        );
    }

    /// Records a recovery the executor reported.
    pub fn recovery(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.recovery_events,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

    /// Records a closed stage.
    pub fn complete(&mut self, c: CompletedStage) {
        push_bounded(&mut self.long.completed, self.config.long_term_capacity, c);
    }

    /// Records a key node, once per label and stage.
    pub fn key_node(&mut self, n: KeyNode) {
        if !self
            .long
            .key_nodes
            .iter()
            .any(|k| k.label == n.label && k.stage == n.stage)
        {
            push_bounded(&mut self.long.key_nodes, self.config.long_term_capacity, n);
        }
    }

    /// `label` seen at `step`, from `place` (room kind, visit index).
    pub fn discover(
        &mut self,
        label: LabelId,
        step: u32,
        confidence: f64,
        distance: f64,
        place: Option<(LabelId, usize)>,
    ) {
        let stage = self.short.stage;
        match self.long.discovered.iter_mut().find(|d| d.label == label) {
            Some(d) => {
                d.last_step = step;
                d.best_confidence = d.best_confidence.max(confidence);
                d.last_distance = distance;
                d.place = place;
            }
            None => {
                if self.long.discovered.len() == self.config.long_term_capacity {
                    self.long.discovered.remove(0);
                }
                self.long.discovered.push(Discovered {
                    label,
                    first_step: step,
                    last_step: step,
                    best_confidence: confidence,
                    last_distance: distance,
                    stage,
                    place,
                });
            }
        }
    }

    /// Records a failure (counted for the active stage when it is its).
    pub fn failure(&mut self, f: FailurePoint) {
        if self.short.stage == Some(f.stage) {
            self.short.failures += 1;
        }
        push_bounded(&mut self.long.failures, self.config.long_term_capacity, f);
    }

    /// Records a repair.
    pub fn repair(&mut self, r: RepairSummary) {
        push_bounded(&mut self.long.repairs, self.config.long_term_capacity, r);
    }

    /// Whether `label` was seen during the task.
    pub fn remembered(&self, label: LabelId) -> bool {
        self.long.discovered.iter().any(|d| d.label == label)
    }

    /// Suffix repairs already made at `stage`.
    pub fn repairs_at(&self, stage: usize) -> usize {
        self.long
            .repairs
            .iter()
            .filter(|r| r.stage == stage)
            .count()
    }

    /// Everything remembered about one label.
    pub fn by_label(&self, label: LabelId, names: &dyn Fn(LabelId) -> String) -> Vec<MemoryCue> {
        let mut out = vec![];
        if let Some(d) = self.long.discovered.iter().find(|d| d.label == label) {
            out.push(MemoryCue {
                kind: CueKind::Discovered,
                step: d.last_step,
                stage: d.stage,
                label: Some(label),
                text: format!(
                    "{} seen steps {}-{}, best confidence {:.2}, last {:.1} m away{}",
                    names(label),
                    d.first_step,
                    d.last_step,
                    d.best_confidence,
                    d.last_distance,
                    d.place
                        .map(|(kind, visit)| format!(", from the {} (place {visit})", names(kind)))
                        .unwrap_or_default()
                ),
            });
        }
        for k in self.long.key_nodes.iter().filter(|k| k.label == label) {
            out.push(MemoryCue {
                kind: CueKind::KeyNode,
                step: k.step,
                stage: k.stage,
                label: Some(label),
                text: format!("passed {} at step {}", names(label), k.step),
            });
        }
        out
    }

    /// Everything remembered about one stage.
    pub fn by_stage(&self, stage: usize) -> Vec<MemoryCue> {
        let mut out = vec![];
        for c in self.long.completed.iter().filter(|c| c.stage == stage) {
            out.push(MemoryCue {
                kind: CueKind::Completed,
                step: c.step,
                stage: Some(stage),
                label: None,
                text: format!("{} {} at step {}: {}", c.id, c.status, c.step, c.reason),
            });
        }
        for f in self.long.failures.iter().filter(|f| f.stage == stage) {
            out.push(MemoryCue {
                kind: CueKind::Failure,
                step: f.step,
                stage: Some(stage),
                label: None,
                text: format!("failure at step {}: {}", f.step, f.reason),
            });
        }
        for r in self.long.repairs.iter().filter(|r| r.stage == stage) {
            out.push(MemoryCue {
                kind: CueKind::Repair,
                step: r.step,
                stage: Some(stage),
                label: None,
                text: format!("{} repair at step {}: {}", r.scope, r.step, r.summary),
            });
        }
        out
    }
}

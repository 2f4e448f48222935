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

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Note {
    pub step: u32,
    pub text: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FeedbackNote {
    pub step: u32,
    pub executor: Option<u32>,
    pub status: ExecStatus,
    pub progress: f64,
    pub confidence: f64,
}

/// A grounded anchor tracked over time (confidence builds and decays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AnchorTrack {
    pub label: LabelId,
    pub confidence: f64,
    pub distance: f64,
    pub bearing: f64,
    pub first_seen: u32,
    pub last_seen: u32,
    /// Consecutive steps it has been seen, up to `last_seen`.
    pub streak: u32,
}

/// The active stage's working memory; cleared when the stage changes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ShortTermMemory {
    pub stage: Option<usize>,
    pub since_step: u32,
    pub observations: VecDeque<Note>,
    pub anchors: Vec<AnchorTrack>,
    pub executor_feedback: VecDeque<FeedbackNote>,
    pub progress: VecDeque<(u32, f64)>,
    pub recovery_events: VecDeque<Note>,
    pub monitor_notes: VecDeque<Note>,
    /// Failures recorded since this stage was (re)activated.
    pub failures: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompletedStage {
    pub stage: usize,
    pub id: String,
    pub status: StageStatus,
    pub step: u32,
    pub reason: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KeyNode {
    pub label: LabelId,
    pub step: u32,
    pub stage: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Discovered {
    pub label: LabelId,
    pub first_step: u32,
    pub last_step: u32,
    pub best_confidence: f64,
    pub last_distance: f64,
    /// Stage active when it was first seen.
    pub stage: Option<usize>,
    /// The place it was last seen from: (room kind, visit index; see the
    /// monitor's place tracker).
    pub place: Option<(LabelId, usize)>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailurePoint {
    pub stage: usize,
    pub step: u32,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairSummary {
    pub stage: usize,
    pub step: u32,
    pub scope: RepairScope,
    pub summary: String,
}

/// The task's history: what was completed, found, failed and repaired.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LongTermMemory {
    pub completed: VecDeque<CompletedStage>,
    pub key_nodes: VecDeque<KeyNode>,
    pub discovered: Vec<Discovered>,
    pub failures: VecDeque<FailurePoint>,
    pub repairs: VecDeque<RepairSummary>,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Memory {
    pub config: MemoryConfig,
    pub short: ShortTermMemory,
    pub long: LongTermMemory,
}

impl Memory {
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

    pub fn note(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.monitor_notes,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

    pub fn observation(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.observations,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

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

    pub fn recovery(&mut self, step: u32, text: String) {
        push_bounded(
            &mut self.short.recovery_events,
            self.config.short_term_capacity,
            Note { step, text },
        );
    }

    pub fn complete(&mut self, c: CompletedStage) {
        push_bounded(&mut self.long.completed, self.config.long_term_capacity, c);
    }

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

    pub fn failure(&mut self, f: FailurePoint) {
        if self.short.stage == Some(f.stage) {
            self.short.failures += 1;
        }
        push_bounded(&mut self.long.failures, self.config.long_term_capacity, f);
    }

    pub fn repair(&mut self, r: RepairSummary) {
        push_bounded(&mut self.long.repairs, self.config.long_term_capacity, r);
    }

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

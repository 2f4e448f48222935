//! The runtime's vocabulary: what perception hands the monitor
//! ([`Observation`], [`Detection`]), what the planner tells it
//! ([`PlanView`], [`StageEvent`]), one step's events together
//! ([`StepEvents`]) and the packet the monitor publishes ([`Packet`]).
//! Monitor, planner and session all speak it; none imports another for it.

use super::memory::MemoryCue;
use super::port::ExecutorReport;
use crate::contract::StageStatus;
use crate::lang::eval::Evidence;
use crate::ontology::LabelId;
use crate::rules::RepairScope;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    pub label: LabelId,
    /// Metres.
    pub distance: f64,
    /// Degrees, positive to the left.
    pub bearing: f64,
    pub confidence: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Observation {
    pub detections: Vec<Detection>,
    /// The perceived room type, if any.
    pub region: Option<LabelId>,
    /// Where the body believes it is (metres, in the host's frame: odometry,
    /// a graph's viewpoint), if the host says; used only to tell a place
    /// visited before from a new one of its kind.
    pub position: Option<[f64; 2]>,
    pub summary: String,
}

/// What the monitor needs to know of the plan: which stage is active and
/// which labels each stage mentions (for discoveries). Never the rules.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct PlanView {
    pub active: Option<usize>,
    pub target: Option<LabelId>,
    pub stage_labels: Vec<Vec<LabelId>>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum StageEvent {
    Activated {
        stage: usize,
    },
    Completed {
        stage: usize,
        id: String,
        status: StageStatus,
        reason: String,
    },
    Repaired {
        stage: usize,
        scope: RepairScope,
        summary: String,
    },
}

/// Everything that happened at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct StepEvents {
    pub step: u32,
    pub observation: Option<Observation>,
    /// (executor, its report, steps since it was started)
    pub executor: Option<(Option<u32>, ExecutorReport, u32)>,
    pub plan: Option<PlanView>,
    pub stage_events: Vec<StageEvent>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Packet {
    pub step: u32,
    pub evidence: Evidence,
    /// Memory retrieved for the active stage and its labels.
    pub cues: Vec<MemoryCue>,
}

//! The runtime's vocabulary: what perception hands the monitor
//! ([`Observation`], [`Detection`]), what the planner tells it
//! ([`PlanView`], [`StageEvent`]), one step's events together
//! ([`StepEvents`]), the packet the monitor publishes ([`Packet`]), what an
//! executor reports ([`ExecutorReport`]), the memory cues a packet carries
//! ([`MemoryCue`]) and what a host attaches to a trace record
//! ([`Annotation`]). Monitor, planner, port, memory, session and trace all
//! speak it; it imports none of them, so none imports another for it.

use crate::contract::StageStatus;
use crate::lang::eval::Evidence;
use crate::ontology::LabelId;
use crate::rules::RepairScope;
use serde::{Deserialize, Serialize};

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
    /// The executor claimed the stage done at `step` and the planner kept
    /// the stage as it was: a failed attempt, like a claim without the
    /// target in reach.
    ClaimRejected {
        stage: usize,
        step: u32,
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

/// What an executor says of its own loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ExecStatus {
    /// Not started.
    #[default]
    Idle,
    /// Working on its goal.
    Running,
    /// Ended, saying it reached its goal.
    Succeeded,
    /// Ended, saying it could not.
    Failed,
    /// Ended, unable to move on.
    Blocked,
}

impl ExecStatus {
    /// Every status, in the schema's order.
    pub const ALL: [ExecStatus; 5] = [
        ExecStatus::Idle,
        ExecStatus::Running,
        ExecStatus::Succeeded,
        ExecStatus::Failed,
        ExecStatus::Blocked,
    ];

    /// The status named `name` (`running`), as [`ExecStatus::name`] gives it.
    pub fn parse(name: &str) -> Option<ExecStatus> {
        ExecStatus::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Variant names as declared by `enum ExecutorStatus` in the schema.
    pub fn name(self) -> &'static str {
        match self {
            ExecStatus::Idle => "idle",
            ExecStatus::Running => "running",
            ExecStatus::Succeeded => "succeeded",
            ExecStatus::Failed => "failed",
            ExecStatus::Blocked => "blocked",
        }
    }

    /// The executor has ended its own loop.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            ExecStatus::Succeeded | ExecStatus::Failed | ExecStatus::Blocked
        )
    }
}

/// What an executor reports about itself each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ExecutorReport {
    /// Its own status.
    pub status: ExecStatus,
    /// Its own progress estimate on the delegated subtask, 0..1.
    pub progress: f64,
    /// Its own confidence, 0..1.
    pub confidence: f64,
    /// It is running a recovery behaviour (backing off, re-planning locally).
    pub recovering: bool,
}

/// What a memory cue recalls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CueKind {
    /// A label seen earlier (long-term memory).
    Discovered,
    /// A door or room passed close by.
    KeyNode,
    /// A stage that was closed.
    Completed,
    /// A failure recorded at a stage.
    Failure,
    /// A repair made at a stage.
    Repair,
}

impl CueKind {
    pub fn name(self) -> &'static str {
        match self {
            CueKind::Discovered => "discovered",
            CueKind::KeyNode => "key_node",
            CueKind::Completed => "completed",
            CueKind::Failure => "failure",
            CueKind::Repair => "repair",
        }
    }
}

/// A retrieved memory item, as attached to a packet and shown on the board.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemoryCue {
    pub kind: CueKind,
    pub step: u32,
    pub stage: Option<usize>,
    pub label: Option<LabelId>,
    pub text: String,
}

/// What the caller attached to a record for viewers; the engine never
/// reads it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Annotation {
    /// Where the agent was: x, y (metres), heading (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<[f64; 3]>,
    /// The navigation-graph viewpoint it stood on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viewpoint: Option<String>,
    /// Measurement: the place (room instance) the agent was truly in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_place: Option<String>,
    /// Measurement: whether the stage active at this step had truly achieved
    /// its goal, as the simulator judges it (none: the stage names nothing
    /// checkable). A promotion or stop whose record says `false` is an
    /// unsupported handoff.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_met: Option<bool>,
}

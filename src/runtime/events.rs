//! The runtime's vocabulary: what perception hands the monitor
//! ([`Observation`], [`Detection`]), what the planner tells it
//! ([`PlanView`], [`StageEvent`]), one step's events together
//! ([`StepEvents`]), the packet the monitor publishes ([`Packet`]), what an
//! executor reports ([`ExecutorReport`]), the memory cues a packet carries
//! ([`MemoryCue`]) and what a host attaches to a trace record
//! ([`Annotation`]). Monitor, planner, port, memory, session and trace all
//! speak it; it imports none of them, so none imports another for it.

use crate::contract::StageStatus;
use crate::lang::Evidence;
use crate::ontology::LabelId;
use crate::rules::RepairScope;
use serde::{Deserialize, Serialize};

/// One thing perception reports seeing this step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    /// Its class.
    pub label: LabelId,
    /// Metres.
    pub distance: f64,
    /// Degrees, positive to the left.
    pub bearing: f64,
    /// The detector's confidence, 0..1.
    pub confidence: f64,
}

/// What perception hands the monitor at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Observation {
    /// What is in view.
    pub detections: Vec<Detection>,
    /// The perceived room type, if any.
    pub region: Option<LabelId>,
    /// Where the body believes it is (metres, in the host's frame: odometry,
    /// a graph's viewpoint), if the host says; used only to tell a place
    /// visited before from a new one of its kind.
    pub position: Option<[f64; 2]>,
    /// A line of text for the board and the packet's `observation`.
    pub summary: String,
}

/// What the monitor needs to know of the plan: which stage is active and
/// which labels each stage mentions (for discoveries). Never the rules.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct PlanView {
    /// The active stage.
    pub active: Option<usize>,
    /// Its target.
    pub target: Option<LabelId>,
    /// Per stage, the labels its contract mentions.
    pub stage_labels: Vec<Vec<LabelId>>,
}

/// What the planner did to a stage, for the monitor's memory and clocks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum StageEvent {
    /// `stage` became active.
    Activated {
        /// Its index.
        stage: usize,
    },
    /// `stage` was closed.
    Completed {
        /// Its index.
        stage: usize,
        /// Its id.
        id: String,
        /// Done or partial.
        status: StageStatus,
        /// Why, in words.
        reason: String,
    },
    /// The plan was repaired from `stage` on.
    Repaired {
        /// The first stage rewritten.
        stage: usize,
        /// Suffix or global.
        scope: RepairScope,
        /// What changed, in words.
        summary: String,
    },
    /// The executor claimed the stage done at `step` and the planner kept
    /// the stage as it was: a failed attempt, like a claim without the
    /// target in reach.
    ClaimRejected {
        /// The stage claimed.
        stage: usize,
        /// The step of the claim.
        step: u32,
    },
}

/// Everything that happened at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct StepEvents {
    /// The step.
    pub step: u32,
    /// What perception saw, if it reported.
    pub observation: Option<Observation>,
    /// (executor, its report, steps since it was started)
    pub executor: Option<(Option<u32>, ExecutorReport, u32)>,
    /// The plan, when it changed.
    pub plan: Option<PlanView>,
    /// What the planner did since the last step.
    pub stage_events: Vec<StageEvent>,
}

/// An evidence packet as the monitor publishes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Packet {
    /// The step it describes (earlier than the decision's under latency).
    pub step: u32,
    /// The schema's fields, memory cues' fields included.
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
    /// Its name on the board and in traces (`key_node`).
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
    /// What it recalls.
    pub kind: CueKind,
    /// When it was recorded.
    pub step: u32,
    /// The stage it is about, if one.
    pub stage: Option<usize>,
    /// The label it is about, if one.
    pub label: Option<LabelId>,
    /// In words, for the board.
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

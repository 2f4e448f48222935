//! The alignment runtime: what runs between a planner and its executors, for
//! a simulator and for a real robot stack alike.
//!
//! Its modules are the crate's own, except three whose functions are named
//! for them ([`trace::read`], [`replay::replay`], [`fixture::follow`]):
//! what embedders use is re-exported here.
//!
//! * `events` — the vocabulary: observations, detections, stage events, plan view, packets
//! * `port` — how the engine drives an executor it does not see inside
//! * `memory` — short-term (active stage) and long-term (task) memory
//! * `belief` — the stage belief: which stage is in progress, and whether the active one is done
//! * `monitor` — turns observations and executor status into evidence packets,
//!   on its own thread ([`AsyncMonitor`]) with latency counted in steps
//! * `planner` — holds the workflow and applies scoped updates as plan diffs
//! * [`trace`] — the versioned, line-by-line decision trace and its reader
//! * `trace_writer` — writes it from the engine's own values, each field only when it changed
//! * `trust` — how far each executor's reports are believed: a reliability per executor, moved by later evidence
//! * `live` — the engine in force, swapped between two decisions on a reload
//! * `session` — one episode: monitor → decision → planner → port → trace
//! * [`replay`] — re-decides a recorded trace with edited rules
//! * `watch` — hot reload: re-checks edited rule and contract files and swaps the table

pub(crate) mod belief;
pub(crate) mod events;
pub mod fixture;
pub(crate) mod live;
pub(crate) mod memory;
pub(crate) mod monitor;
pub(crate) mod planner;
pub(crate) mod port;
pub mod replay;
pub(crate) mod session;
pub mod trace;
pub(crate) mod trace_writer;
pub(crate) mod trust;
pub(crate) mod view;
pub(crate) mod watch;

pub use belief::{
    BeliefConfig, BeliefSources, BeliefView, StageBelief, StageDuration, HOUSE_STAGE_SCALE,
};
pub use events::{
    Annotation, CueKind, Detection, ExecStatus, ExecutorReport, MemoryCue, Observation, Packet,
    PlanView, StageEvent, StepEvents,
};
pub use live::{EngineRef, LiveEngine};
pub use memory::{
    AnchorTrack, CompletedStage, Discovered, FailurePoint, FeedbackNote, KeyNode, LongTermMemory,
    Memory, MemoryConfig, Note, RepairSummary, ShortTermMemory,
};
pub use monitor::{
    AsyncMonitor, DelayedMonitor, Doorway, Monitor, MonitorConfig, PlaceTracker, Visit,
};
pub use planner::{
    Applied, Lesson, PlanDiff, Planner, PortAction, ReSearch, Reassignment, RepairContext, Rewrite,
    StageChange, StageField, SuffixRepairer,
};
pub use port::{Embodied, ExecutorPort, LoggingPort, StageGoal};
pub use session::{BoxedTrace, Lap, RunEnd, Session, SessionConfig, StepOutcome, Supervisor};
pub use trace_writer::{Decided, TraceWriter};
pub use trust::{claim_odds, Trust, Verdict};
pub use view::{board, BoardBuilder, BoardView, ContractView, Part, StepView};
pub use watch::{Reload, ReloadOutcome, RuleWatch, Watching};

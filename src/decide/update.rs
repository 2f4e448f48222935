//! The scoped update a decision resolves to: the planner's form, with
//! stage and executor indices ([`Update`]), and the outside form traces and
//! reports carry, with stage ids and executor names ([`UpdateRecord`]).

use crate::rules::RepairScope;
use serde::{Deserialize, Serialize};

/// The scoped update with its parameters resolved against the workflow
/// (stage indices, executor indices): what the planner applies. Its one
/// outside form, with stage ids and executor names, is [`UpdateRecord`].
#[derive(Debug, Clone, PartialEq)]
pub enum Update {
    /// Nothing changes: the active stage goes on with its executor.
    Continue,
    /// Sharpen the active stage's requirement; `fields` are what it reads.
    Refine {
        /// The stage refined (the active one).
        stage: usize,
        /// The fields and calls the added requirement reads.
        fields: Vec<String>,
    },
    /// Same stage, new carrier.
    Transfer {
        /// The stage transferred (the active one).
        stage: usize,
        /// Its executor until now, if one was assigned.
        from: Option<u32>,
        /// The executor it goes to (an index into the schema's executors).
        to: u32,
    },
    /// Activate `to`; stages `from..to` are closed.
    Promote {
        /// The first stage closed (the active one).
        from: usize,
        /// The stage activated.
        to: usize,
    },
    /// Rewrite stages `from..` (the prefix before `from` is kept).
    Repair {
        /// The first stage rewritten.
        from: usize,
        /// How much of the plan the repair may touch.
        scope: RepairScope,
    },
    /// The terminal stage is accepted: stop.
    Complete {
        /// The terminal stage.
        stage: usize,
    },
}

/// The kind of a scoped update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum UpdateKind {
    /// [`Update::Continue`].
    #[default]
    Continue,
    /// [`Update::Refine`].
    Refine,
    /// [`Update::Transfer`].
    Transfer,
    /// [`Update::Promote`].
    Promote,
    /// [`Update::Repair`].
    Repair,
    /// [`Update::Complete`].
    Complete,
}

impl UpdateKind {
    /// The rule files' spelling (`continue`, `promote`, …).
    pub fn name(self) -> &'static str {
        match self {
            UpdateKind::Continue => "continue",
            UpdateKind::Refine => "refine",
            UpdateKind::Transfer => "transfer",
            UpdateKind::Promote => "promote",
            UpdateKind::Repair => "repair",
            UpdateKind::Complete => "complete",
        }
    }
}

impl std::fmt::Display for UpdateKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Update {
    /// Which of the six updates it is.
    pub fn kind(&self) -> UpdateKind {
        match self {
            Update::Continue => UpdateKind::Continue,
            Update::Refine { .. } => UpdateKind::Refine,
            Update::Transfer { .. } => UpdateKind::Transfer,
            Update::Promote { .. } => UpdateKind::Promote,
            Update::Repair { .. } => UpdateKind::Repair,
            Update::Complete { .. } => UpdateKind::Complete,
        }
    }
}

/// An update as traces, replay, boards and `decide --json` show it: stage
/// ids and executor names instead of indices. Its `Display` is the one-line
/// text (`promote C1 -> C2`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UpdateRecord {
    /// [`Update::Continue`].
    Continue,
    /// [`Update::Refine`], by stage id.
    Refine {
        /// The stage's id.
        stage: String,
        /// The fields and calls the added requirement reads.
        fields: Vec<String>,
    },
    /// [`Update::Transfer`], by stage id and executor names.
    Transfer {
        /// The stage's id.
        stage: String,
        /// The executor it leaves, if one was assigned.
        from: Option<String>,
        /// The executor it goes to.
        to: String,
    },
    /// [`Update::Promote`], by stage ids.
    Promote {
        /// The stage closed first (the active one).
        from: String,
        /// The stage activated.
        to: String,
    },
    /// [`Update::Repair`], by stage id.
    Repair {
        /// The first stage rewritten.
        from: String,
        /// How much of the plan the repair may touch.
        scope: RepairScope,
        /// Stages of the prefix kept.
        kept: usize,
    },
    /// [`Update::Complete`], by stage id.
    Complete {
        /// The terminal stage's id.
        stage: String,
    },
}

impl UpdateRecord {
    /// Which of the six updates it is.
    pub fn kind(&self) -> UpdateKind {
        match self {
            UpdateRecord::Continue => UpdateKind::Continue,
            UpdateRecord::Refine { .. } => UpdateKind::Refine,
            UpdateRecord::Transfer { .. } => UpdateKind::Transfer,
            UpdateRecord::Promote { .. } => UpdateKind::Promote,
            UpdateRecord::Repair { .. } => UpdateKind::Repair,
            UpdateRecord::Complete { .. } => UpdateKind::Complete,
        }
    }
}

impl std::fmt::Display for UpdateRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UpdateRecord::Continue => f.write_str("continue"),
            UpdateRecord::Refine { stage, fields } => {
                write!(f, "refine {stage} (sharpen: {})", fields.join(", "))
            }
            UpdateRecord::Transfer { stage, from, to } => write!(
                f,
                "transfer {stage} from {} to {to}",
                from.as_deref().unwrap_or("none")
            ),
            UpdateRecord::Promote { from, to } => write!(f, "promote {from} -> {to}"),
            UpdateRecord::Repair { from, scope, kept } => match scope {
                RepairScope::Suffix => write!(
                    f,
                    "repair suffix from {from} (keep {kept} stage(s) of prefix)"
                ),
                RepairScope::Global => f.write_str("repair whole workflow"),
            },
            UpdateRecord::Complete { stage } => write!(f, "complete {stage} (stop)"),
        }
    }
}

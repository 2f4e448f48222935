//! The offline instantiator: a deterministic, rule-based reader of route
//! instructions. It splits an instruction into ordered clauses, finds each
//! clause's action, landmarks (through the ontology, with modifiers and
//! spatial relations) and the stop cue, and emits stage contracts whose
//! evidence, handoff and carriers follow from the action: a pass-through
//! landmark is not an endpoint, a search stage needs the target in view
//! before handoff, the terminal stage needs endpoint evidence.

mod clauses;
mod emit;

use super::text::{lemma, tokenize, Token};
use crate::contract::Workflow;
use crate::diag::{CheckCode, Diagnostic, ReadCode, SourceFile};
use crate::lang::quote;
use crate::lang::{ExecutorRole, Schema};
use crate::ontology::{LabelId, LabelKind, Ontology};
use serde::Serialize;

/// What a clause asks the agent to do: the stage's `action`, which decides
/// the evidence its contract is written with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Leave a room ("exit the bedroom").
    Exit,
    /// Go into a room ("enter the kitchen").
    Enter,
    /// Go to a landmark or room ("walk to the sofa").
    GoTo,
    /// Go by a landmark ("walk past the table").
    Pass,
    /// Keep to a space or along a feature ("follow the hallway").
    Follow,
    /// Change heading ("turn left").
    Turn,
    /// Look for something not yet known to be in view ("find the sink").
    Search,
    /// Close in on a target in view ("approach the chair").
    Approach,
    /// Stop (at a target, or where the route ends).
    Stop,
    /// Stop and stay ("wait by the door").
    Wait,
    /// Go across or through a space ("cross the living room").
    Cross,
}

impl Action {
    /// Every action, in the order of [`crate::contract::ACTIONS`].
    pub const ALL: [Action; 11] = [
        Action::Exit,
        Action::Enter,
        Action::GoTo,
        Action::Pass,
        Action::Follow,
        Action::Turn,
        Action::Search,
        Action::Approach,
        Action::Stop,
        Action::Wait,
        Action::Cross,
    ];

    /// The action a contract names `name`.
    pub fn from_dsl(name: &str) -> Option<Action> {
        Action::ALL.into_iter().find(|a| a.dsl() == name)
    }

    /// The contract DSL's spelling (`go_to`).
    pub fn dsl(self) -> &'static str {
        match self {
            Action::Exit => "exit",
            Action::Enter => "enter",
            Action::GoTo => "go_to",
            Action::Pass => "pass",
            Action::Follow => "follow",
            Action::Turn => "turn",
            Action::Search => "search",
            Action::Approach => "approach",
            Action::Stop => "stop",
            Action::Wait => "wait",
            Action::Cross => "cross",
        }
    }
}

/// How a clause relates to a landmark, read off the preposition before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// "past", "by", "beyond".
    Past,
    /// "through", "across", "via".
    Through,
    /// "to", "towards", "up to".
    Towards,
    /// "into", "in", "inside", "onto".
    Into,
    /// "out of", "outside".
    OutOf,
    /// "next to", "near", "beside".
    NextTo,
    /// "at the end of".
    AtEndOf,
    /// "at".
    At,
    /// "along", "down", "up".
    Along,
    /// "around".
    Around,
    /// "between".
    Between,
    /// "in front of".
    InFrontOf,
    /// No preposition ("exit the bedroom").
    Plain,
}

/// A landmark a clause names, resolved to the ontology.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Landmark {
    /// Its class.
    pub label: LabelId,
    /// The class's name.
    pub name: String,
    /// How the clause relates to it.
    pub relation: Relation,
    /// left/right, nearest/first/second, double, wooden, glass, open, colours...
    pub modifiers: Vec<String>,
    /// Index of its first word in the instruction's word tokens.
    pub word: usize,
}

/// One clause of an instruction: the words a stage comes from, with what
/// the analysis read in them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clause {
    /// Byte offset of its first word in the instruction.
    pub start: usize,
    /// Byte offset one past its last word.
    pub end: usize,
    /// Its text.
    pub text: String,
    /// First and one-past-last word index.
    pub words: (usize, usize),
    /// What it asks.
    pub action: Action,
    /// `left` or `right`, if it says one.
    pub direction: Option<String>,
    /// The landmarks it names, in the order written.
    pub landmarks: Vec<Landmark>,
    /// It says to stop ("stop", "wait", "your destination").
    pub stop_cue: bool,
    /// The executor a reading prefers for the stage, put first among its
    /// carriers when it is one of them (the offline analysis prefers none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub carrier: Option<String>,
}

/// An instruction instantiated: the workflow, its contract DSL, and the
/// clauses it was built from.
#[derive(Debug, Clone)]
pub struct Instantiated {
    /// The checked workflow.
    pub workflow: Workflow,
    /// The same workflow as contract DSL (what `instantiate` prints).
    pub dsl: String,
    /// The clauses, one per stage, in order.
    pub clauses: Vec<Clause>,
}

const STOP_VERBS: [&str; 9] = [
    "stop", "wait", "halt", "stand", "stay", "pause", "finish", "end", "remain",
];

/// Motion verbs (lemmas) that start a clause.
const VERBS: [&str; 48] = [
    "walk", "go", "turn", "stop", "exit", "wait", "enter", "take", "continue", "leave", "make",
    "head", "pass", "move", "keep", "follow", "stand", "step", "cross", "proceed", "veer", "start",
    "look", "travel", "descend", "climb", "locate", "find", "face", "approach", "get", "bear",
    "come", "stay", "pause", "halt", "ascend", "search", "navigate", "hang", "curve", "circle",
    "wander", "finish", "slow", "ease", "creep", "inch",
];

const SUBORDINATORS: [&str; 4] = ["once", "when", "after", "before"];

/// Words kept as a landmark's modifiers when they come right before it.
pub const MODIFIERS: [&str; 33] = [
    "left", "right", "nearest", "closest", "first", "second", "third", "fourth", "last", "next",
    "double", "wooden", "wood", "glass", "open", "closed", "big", "large", "small", "white",
    "black", "red", "blue", "green", "brown", "grey", "gray", "yellow", "round", "long", "far",
    "other", "front",
];

fn verb_lemma(w: &str) -> String {
    match w {
        "went" | "goes" | "going" | "gone" => "go".into(),
        "took" | "taking" | "takes" => "take".into(),
        "left" => "left".into(),
        "came" | "coming" => "come".into(),
        "stood" => "stand".into(),
        "made" | "making" => "make".into(),
        "leaving" | "leaves" => "leave".into(),
        "moving" | "moves" => "move".into(),
        "exiting" | "exits" => "exit".into(),
        "entering" | "enters" => "enter".into(),
        "facing" => "face".into(),
        "continuing" | "continues" => "continue".into(),
        "proceeding" => "proceed".into(),
        "approaching" => "approach".into(),
        "descending" => "descend".into(),
        "climbing" => "climb".into(),
        _ => lemma(w),
    }
}

fn is_verb(w: &str) -> bool {
    VERBS.contains(&verb_lemma(w).as_str())
}

/// The deterministic instantiator: segments an instruction into clauses,
/// reads each clause's action and landmarks through the ontology, and writes
/// one checked stage contract per clause. No network, no model.
pub struct OfflineInstantiator<'a> {
    /// The schema the contracts are checked against.
    pub schema: &'a Schema,
    /// The ontology landmarks are resolved through.
    pub onto: &'a Ontology,
    /// The world's scale for the distances written into contracts.
    pub reach: Reach,
}

/// How close "at" a landmark is in the world the contracts are for: the
/// distances written into `near(...)` conditions. Where an agent moves
/// freely (the houses) it can stand within a metre of a sink; on a
/// navigation graph it stands on the nearest viewpoint, and R2R's
/// annotations count an object as at a viewpoint within 3 m (REVERIE's
/// convention), so the same words need wider radii there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reach {
    /// Reached a landmark on the way (route navigation's tolerance).
    pub near_m: f64,
    /// At the stop target, or approached.
    pub close_m: f64,
    /// Still in the doorway.
    pub touch_m: f64,
    /// Consecutive observations a room reading or a sighting must hold
    /// before a stage counts it (1: a single one). Where perception flickers
    /// from step to step (the houses' room estimate near a door), one frame
    /// is no evidence; on the graph every observation is a new viewpoint.
    pub hold: u32,
    /// The stop stage needs the place to be of the room the route entered
    /// ("into the bathroom … stop at the sink": a sink in the kitchen is
    /// not the one). Right where the endpoint is within `close_m` (1 m) of
    /// an object; on R2R's graph an object counts from 3 m, through the
    /// door of its room, and a stop there is within the success radius
    /// (on R2R train the requirement cost 0.9 points of SR, 18.9 -> 18.0).
    pub stop_in_room: bool,
}

impl Default for Reach {
    /// An agent that moves freely.
    fn default() -> Self {
        Reach {
            near_m: 1.5,
            close_m: 1.0,
            touch_m: 0.5,
            hold: 3,
            stop_in_room: true,
        }
    }
}

/// Repairs at a clause after which its endpoint is taken at the route's
/// tolerance (`Reach::near_m`) rather than `close_m`. On generated seeds
/// 11-12, 1, 2 and 3 were level in SR (SPL +0.6, +0.4, +0.2 points over
/// never widening); 2 waits for the approach to fail on a re-read stage too.
const WIDEN_AFTER_REPAIRS: u32 = 2;

/// A distance as the DSL writes it: `1.5m`, `1.0m`.
fn metres(x: f64) -> String {
    format!("{x:.1}m")
}

impl<'a> OfflineInstantiator<'a> {
    /// An instantiator with the houses' reach ([`Reach::default`]).
    pub fn new(schema: &'a Schema, onto: &'a Ontology) -> Self {
        OfflineInstantiator {
            schema,
            onto,
            reach: Reach::default(),
        }
    }

    /// The same instantiator for a world of another positional resolution.
    pub fn with_reach(mut self, reach: Reach) -> Self {
        self.reach = reach;
        self
    }

    /// Splits, analyses and emits a checked workflow.
    pub fn instantiate(&self, instruction: &str) -> Result<Instantiated, Vec<Diagnostic>> {
        self.instantiate_learned(instruction, &Learned::default())
    }

    /// The same reading, with what an episode has learned about some of its
    /// clauses (a repair's re-reading): the clauses split the same way, and a
    /// clause with a lesson may read differently.
    pub fn instantiate_learned(
        &self,
        instruction: &str,
        learned: &Learned,
    ) -> Result<Instantiated, Vec<Diagnostic>> {
        let max = crate::limits::MAX_INSTRUCTION_BYTES;
        if instruction.len() > max {
            return Err(vec![Diagnostic::error(
                ReadCode::TooLarge,
                format!(
                    "the instruction is {} (limit {})",
                    crate::limits::bytes(instruction.len() as u64),
                    crate::limits::bytes(max as u64)
                ),
            )
            .in_file("<instruction>")
            .expected("a route instruction (R2R's longest is under 1 KB)")]);
        }
        let clauses = self.clauses(instruction);
        self.build(instruction, clauses, learned)
    }

    /// Contracts from a reading of `instruction` (this instantiator's own
    /// analysis, or a model's reply through [`super::reading::parse_reply`]):
    /// the one place where clauses become conditions, reach and carriers.
    pub fn build(
        &self,
        instruction: &str,
        clauses: Vec<Clause>,
        learned: &Learned,
    ) -> Result<Instantiated, Vec<Diagnostic>> {
        // Carriers are chosen by role: a schema that leaves one without an
        // executor cannot be written for.
        let missing: Vec<Diagnostic> = ExecutorRole::ALL
            .into_iter()
            .filter(|&r| self.schema.executor_for(r).is_none())
            .map(|r| {
                Diagnostic::error(
                    CheckCode::Schema,
                    format!("the schema declares no executor with role `{}`", r.name()),
                )
                .expected(format!(
                    "`NAME: {}` in the schema's `executors {{ … }}` block",
                    r.name()
                ))
            })
            .collect();
        if !missing.is_empty() {
            return Err(missing);
        }
        let dsl = self.emit(instruction, &clauses, learned);
        let src = SourceFile::new("<offline instantiator>", dsl.clone());
        let workflow = Workflow::from_source(&src, self.schema, self.onto)?;
        Ok(Instantiated {
            workflow,
            dsl,
            clauses,
        })
    }
}

/// A clause's turn direction: its first "left" or "right" (a landmark's
/// side, "the door on the left", counts too).
pub(super) fn direction(words: &[&str]) -> Option<String> {
    words
        .iter()
        .find(|w| matches!(**w, "left" | "right"))
        .map(|w| w.to_string())
}

/// What an episode has learned about the clauses of its instruction, for a
/// repair that re-reads it ([`OfflineInstantiator::instantiate_learned`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Learned {
    /// One lesson per clause something failed at.
    pub clauses: Vec<ClauseLesson>,
}

/// What failed at one clause (by its byte span in the instruction).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClauseLesson {
    /// The clause's byte span in the instruction.
    pub span: (usize, usize),
    /// Landmarks the monitor reported contradicted while the clause's stage was active.
    pub contradicted: Vec<LabelId>,
    /// Carriers (executor names) that were carrying it then, oldest first.
    pub failed_carriers: Vec<String>,
    /// Repairs made while the clause's stage was active.
    pub repairs: u32,
}

impl Learned {
    /// The lesson of the clause at `span`, if something failed there.
    pub fn at(&self, span: (usize, usize)) -> Option<&ClauseLesson> {
        self.clauses.iter().find(|c| c.span == span)
    }

    /// The lesson of `span`, created empty if there is none yet.
    pub fn at_mut(&mut self, span: (usize, usize)) -> &mut ClauseLesson {
        let k = match self.clauses.iter().position(|c| c.span == span) {
            Some(k) => k,
            None => {
                self.clauses.push(ClauseLesson {
                    span,
                    contradicted: vec![],
                    failed_carriers: vec![],
                    repairs: 0,
                });
                self.clauses.len() - 1
            }
        };
        &mut self.clauses[k]
    }
}

impl ClauseLesson {
    /// `carriers` ("a, b") with those that never failed here first, then the
    /// ones that did, the one that failed longest ago first.
    fn order_carriers(&self, carriers: &str) -> String {
        let last_failure = |c: &str| self.failed_carriers.iter().rposition(|f| f == c);
        let mut list: Vec<&str> = carriers.split(", ").collect();
        // Stable: carriers with the same history keep the instantiator's order.
        list.sort_by_key(|c| last_failure(c).map_or(0, |k| k + 1));
        list.join(", ")
    }
}

//! The offline instantiator: a deterministic, rule-based reader of route
//! instructions. It splits an instruction into ordered clauses, finds each
//! clause's action, landmarks (through the ontology, with modifiers and
//! spatial relations) and the stop cue, and emits stage contracts whose
//! evidence, handoff and carriers follow from the action: a pass-through
//! landmark is not an endpoint, a search stage needs the target in view
//! before handoff, the terminal stage needs endpoint evidence.

use super::text::{lemma, tokenize, Token};
use crate::contract::Workflow;
use crate::diag::{Diagnostic, SourceFile};
use crate::lang::ast::quote;
use crate::lang::schema::Schema;
use crate::ontology::{LabelId, LabelKind, Ontology};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Exit,
    Enter,
    GoTo,
    Pass,
    Follow,
    Turn,
    Search,
    Approach,
    Stop,
    Wait,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    Past,
    Through,
    Towards,
    Into,
    OutOf,
    NextTo,
    AtEndOf,
    At,
    Along,
    Around,
    Between,
    InFrontOf,
    Plain,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Landmark {
    pub label: LabelId,
    pub name: String,
    pub relation: Relation,
    /// left/right, nearest/first/second, double, wooden, glass, open, colours...
    pub modifiers: Vec<String>,
    /// Index of its first word in the instruction's word tokens.
    pub word: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clause {
    pub start: usize,
    pub end: usize,
    pub text: String,
    /// First and one-past-last word index.
    pub words: (usize, usize),
    pub action: Action,
    pub direction: Option<String>,
    pub landmarks: Vec<Landmark>,
    pub stop_cue: bool,
    /// The executor a reading prefers for the stage, put first among its
    /// carriers when it is one of them (the offline analysis prefers none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub carrier: Option<String>,
}

#[derive(Debug, Clone)]
pub struct Instantiated {
    pub workflow: Workflow,
    pub dsl: String,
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

pub struct OfflineInstantiator<'a> {
    pub schema: &'a Schema,
    pub onto: &'a Ontology,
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
                "too-large",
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
        let dsl = self.emit(instruction, &clauses, learned);
        let src = SourceFile::new("<offline instantiator>", dsl.clone());
        let workflow = Workflow::from_source(&src, self.schema, self.onto)?;
        Ok(Instantiated {
            workflow,
            dsl,
            clauses,
        })
    }

    /// The instruction's clauses, in order.
    pub fn clauses(&self, instruction: &str) -> Vec<Clause> {
        let blanked = super::directive::blank(instruction);
        let toks = tokenize(&blanked);
        let words: Vec<&Token> = toks.iter().filter(|t| !t.punct).collect();
        if words.is_empty() {
            return vec![];
        }
        // Word index of each token (punctuation gets the next word's index).
        let mut widx = Vec::with_capacity(toks.len());
        let mut n = 0;
        for t in &toks {
            widx.push(n);
            if !t.punct {
                n += 1;
            }
        }
        let mut starts = vec![0usize];
        let push = |starts: &mut Vec<usize>, w: usize| {
            if w < words.len() && starts.last().is_some_and(|&l| w > l) {
                starts.push(w);
            }
        };
        for (k, t) in toks.iter().enumerate() {
            let w = widx[k];
            if t.punct {
                let next = words.get(w).map(|t| t.text.as_str()).unwrap_or("");
                let next2 = words.get(w + 1).map(|t| t.text.as_str()).unwrap_or("");
                match t.text.as_str() {
                    "." | "!" | "?" | ";" | ":" => push(&mut starts, w),
                    "," => {
                        let starts_clause = is_verb(next)
                            || SUBORDINATORS.contains(&next)
                            || (matches!(next, "and" | "then")
                                && (is_verb(next2) || next2 == "then"))
                            || next == "then";
                        if starts_clause {
                            push(&mut starts, w);
                        }
                    }
                    _ => {}
                }
                continue;
            }
            let next = words.get(w + 1).map(|t| t.text.as_str()).unwrap_or("");
            let next2 = words.get(w + 2).map(|t| t.text.as_str()).unwrap_or("");
            let prev = if w > 0 {
                words[w - 1].text.as_str()
            } else {
                ""
            };
            match t.text.as_str() {
                "and" | "then" => {
                    // `and` / `then` / `and then` before a motion verb opens a clause;
                    // `and` inside a list of landmarks does not.
                    let after = if next == "then" { next2 } else { next };
                    let after =
                        if matches!(after, "immediately" | "slightly" | "carefully" | "just") {
                            if next == "then" {
                                words.get(w + 3).map(|t| t.text.as_str()).unwrap_or("")
                            } else {
                                next2
                            }
                        } else {
                            after
                        };
                    if (is_verb(after) || SUBORDINATORS.contains(&after))
                        && !(t.text == "then" && prev == "and")
                    {
                        push(&mut starts, w);
                    }
                }
                _ => {}
            }
        }
        // Clause word ranges.
        let mut ranges: Vec<(usize, usize)> = starts.windows(2).map(|p| (p[0], p[1])).collect();
        ranges.push((*starts.last().unwrap_or(&0), words.len()));
        // A clause with no verb ("Once out,", "With the bed behind you,")
        // sets the scene for the next one and joins it; at the very end it
        // joins its predecessor instead.
        let mut merged: Vec<(usize, usize)> = vec![];
        let mut carry: Option<usize> = None;
        let n_ranges = ranges.len();
        for (k, r) in ranges.into_iter().enumerate() {
            let has_verb = words[r.0..r.1].iter().any(|t| is_verb(&t.text));
            let start = carry.take().unwrap_or(r.0);
            if !has_verb && k + 1 < n_ranges {
                carry = Some(start);
                continue;
            }
            match merged.last_mut() {
                Some(last) if !has_verb => last.1 = r.1,
                _ => merged.push((start, r.1)),
            }
        }
        if let Some(start) = carry {
            merged.push((start, words.len()));
        }
        // A bare turn ("turn left", "turn around") before `and <verb>` reads as
        // one movement with it.
        let mut joined: Vec<(usize, usize)> = vec![];
        for r in merged {
            if let Some(last) = joined.last_mut() {
                let prev: Vec<&str> = words[last.0..last.1]
                    .iter()
                    .map(|t| t.text.as_str())
                    .collect();
                let bare_turn = prev.len() <= 3
                    && matches!(verb_lemma(prev[0]).as_str(), "turn" | "veer" | "bear")
                    && prev[1..].iter().all(|w| {
                        matches!(
                            *w,
                            "left" | "right" | "around" | "slightly" | "sharply" | "back"
                        )
                    });
                let opens_with_and = words[r.0].text == "and";
                if bare_turn && opens_with_and {
                    last.1 = r.1;
                    continue;
                }
            }
            joined.push(r);
        }
        let merged = joined;
        merged
            .into_iter()
            .map(|(a, b)| self.analyse(instruction, &words, a, b))
            .collect()
    }

    fn analyse(&self, instruction: &str, words: &[&Token], a: usize, b: usize) -> Clause {
        let ws: Vec<&str> = words[a..b].iter().map(|t| t.text.as_str()).collect();
        let lem: Vec<String> = ws.iter().map(|w| verb_lemma(w)).collect();
        let mut verb_pos = lem.iter().position(|l| VERBS.contains(&l.as_str()));
        // "turn right and find the sink": the turn is incidental; the clause
        // is about the verb after `and`.
        if let Some(v) = verb_pos {
            if matches!(lem[v].as_str(), "turn" | "veer" | "bear") {
                let later = (v + 1..lem.len())
                    .find(|&i| ws[i - 1] == "and" && VERBS.contains(&lem[i].as_str()));
                if let Some(l) = later {
                    verb_pos = Some(l);
                }
            }
        }
        let has = |w: &str| ws.contains(&w);
        let stop_cue = lem.iter().enumerate().any(|(i, l)| {
            STOP_VERBS.contains(&l.as_str())
                // "end" and "stand" only as verbs, not "the end of the hall".
                && !(matches!(l.as_str(), "end" | "stand") && i > 0 && matches!(ws[i - 1], "the" | "an" | "a"))
        }) || ws.windows(2).any(|p| p == ["your", "destination"] || p == ["are", "done"] || p == ["the", "destination"]);
        let verb = verb_pos.map(|i| lem[i].as_str()).unwrap_or("");
        let after_verb = verb_pos.and_then(|i| ws.get(i + 1).copied()).unwrap_or("");
        let landmarks = self.landmarks(words, a, b, verb_pos.map(|i| i + a));
        let direction = direction(&ws);
        let first_room = landmarks
            .iter()
            .find(|l| self.onto.kind(l.label) == Some(LabelKind::Room));
        let action = if stop_cue
            && !landmarks
                .iter()
                .any(|l| matches!(l.relation, Relation::Past))
            && {
                // The stop verb is the clause's main verb, or comes after a short approach.
                let stop_at = lem.iter().position(|l| STOP_VERBS.contains(&l.as_str()));
                stop_at.is_some_and(|s| verb_pos.is_none_or(|v| s <= v + 6)) || verb_pos.is_none()
            } {
            if verb == "wait" {
                Action::Wait
            } else {
                Action::Stop
            }
        } else {
            match verb {
                "exit" | "leave" => Action::Exit,
                "enter" => Action::Enter,
                "pass" => Action::Pass,
                "follow" => Action::Follow,
                "cross" => Action::Cross,
                "find" | "locate" | "search" | "look" => Action::Search,
                // Slowing down towards a target is the final approach:
                // "slow as you near the towel", "ease up to the sink".
                "approach" | "slow" | "ease" | "creep" | "inch" => Action::Approach,
                "turn" | "veer" | "bear" | "make" | "hang" | "curve" => {
                    if landmarks.iter().any(|l| l.relation == Relation::Into)
                        && first_room.is_some()
                    {
                        Action::Enter
                    } else if has("through")
                        && landmarks
                            .iter()
                            .any(|l| self.onto.kind(l.label) == Some(LabelKind::Door))
                    {
                        // "turn through the doorway": the door is passed, not reached.
                        Action::Cross
                    } else {
                        Action::Turn
                    }
                }
                "stop" | "wait" | "stand" | "stay" | "pause" | "halt" => Action::Stop,
                _ => {
                    if matches!(after_verb, "out" | "outside") || (has("out") && has("of")) {
                        Action::Exit
                    } else if landmarks.iter().any(|l| l.relation == Relation::Past) {
                        Action::Pass
                    } else if landmarks.iter().any(|l| l.relation == Relation::Into) {
                        Action::Enter
                    } else if matches!(after_verb, "up" | "down" | "along")
                        && landmarks
                            .first()
                            .is_some_and(|l| l.relation == Relation::Along)
                    {
                        Action::Follow
                    } else if has("through") || has("across") {
                        Action::Cross
                    } else if matches!(after_verb, "up") && has("to") {
                        Action::Approach
                    } else {
                        Action::GoTo
                    }
                }
            }
        };
        let start = words[a].start;
        let end = words[b - 1].end;
        Clause {
            start,
            end,
            text: instruction[start..end].to_string(),
            words: (a, b),
            action,
            direction,
            landmarks,
            stop_cue,
            carrier: None,
        }
    }

    /// Ontology labels among words[a..b], longest match first, skipping the verb.
    fn landmarks(
        &self,
        words: &[&Token],
        a: usize,
        b: usize,
        verb: Option<usize>,
    ) -> Vec<Landmark> {
        let mut out = vec![];
        let mut i = a;
        while i < b {
            if Some(i) == verb
                || matches!(
                    words[i].text.as_str(),
                    "left" | "right" | "room" | "area" | "way" | "side"
                )
            {
                i += 1;
                continue;
            }
            let mut found = None;
            for len in (1..=4usize).rev() {
                if i + len > b {
                    continue;
                }
                let span: Vec<&str> = words[i..i + len].iter().map(|t| t.text.as_str()).collect();
                let joined = span.join("_");
                let mut hit = self.onto.lookup(&joined);
                if hit.is_none() {
                    let mut sing: Vec<String> = span.iter().map(|s| s.to_string()).collect();
                    if let Some(last) = sing.last_mut() {
                        *last = lemma(last);
                    }
                    hit = self.onto.lookup(&sing.join("_"));
                }
                if let Some(id) = hit {
                    // A verb-like noun ("exit", "step", "stop") right after a
                    // clause start or "to" is the verb, not a landmark.
                    let as_verb =
                        len == 1 && is_verb(span[0]) && (i == a || words[i - 1].text == "to");
                    if !as_verb {
                        found = Some((id, len));
                        break;
                    }
                }
            }
            match found {
                Some((label, len)) => {
                    let before: Vec<&str> = words[a.max(i.saturating_sub(4))..i]
                        .iter()
                        .map(|t| t.text.as_str())
                        .collect();
                    let after: Vec<&str> = words[(i + len).min(b)..(i + len + 3).min(b)]
                        .iter()
                        .map(|t| t.text.as_str())
                        .collect();
                    let mut modifiers: Vec<String> = before
                        .iter()
                        .rev()
                        .take_while(|w| {
                            !matches!(**w, "past" | "to" | "into" | "through" | "of" | "by" | "at")
                        })
                        .filter(|w| MODIFIERS.contains(w))
                        .map(|w| w.to_string())
                        .collect();
                    modifiers.reverse();
                    if after.len() >= 3 && after[0] == "on" && matches!(after[2], "left" | "right")
                    {
                        modifiers.push(after[2].to_string());
                    }
                    let relation = relation_before(&before);
                    out.push(Landmark {
                        label,
                        name: self.onto.name(label).to_string(),
                        relation,
                        modifiers,
                        word: i,
                    });
                    i += len;
                }
                None => i += 1,
            }
        }
        out
    }

    fn emit(&self, instruction: &str, clauses: &[Clause], learned: &Learned) -> String {
        let mut s = String::from("workflow instantiated {\n");
        s.push_str(&format!("  instruction {}\n", quote(instruction)));
        if clauses.is_empty() {
            // Nothing to read: a single terminal stage that waits for the executor.
            s.push_str("  terminal stage S1 {\n    goal \"stop\"\n    action stop\n    handoff executor.status == succeeded;\n    carriers endpoint_approach, local_search\n  }\n}\n");
            return s;
        }
        // A route that ends on a search or approach without saying "stop"
        // still needs an endpoint: an implicit stop stage at its target.
        let mut stages: Vec<Clause> = clauses.to_vec();
        if let Some(last) = clauses.last() {
            let ends_open = !matches!(last.action, Action::Stop | Action::Wait) && !last.stop_cue;
            if let (true, Some(t)) = (ends_open, self.main_landmark(last, last.action)) {
                if let Some(l) = last.landmarks.iter().find(|l| l.label == t) {
                    // Word indices count the words left after blanking directives.
                    let ws = super::text::words(&super::directive::blank(instruction));
                    let mut k = l.word;
                    while k > last.words.0 && {
                        let w = ws[k - 1].text.as_str();
                        MODIFIERS.contains(&w) || matches!(w, "the" | "a" | "an" | "your")
                    } {
                        k -= 1;
                    }
                    let start = ws[k].start;
                    stages.push(Clause {
                        start,
                        end: last.end,
                        text: format!("stop at {}", &instruction[start..last.end]),
                        words: (k, last.words.1),
                        action: Action::Stop,
                        direction: None,
                        landmarks: vec![l.clone()],
                        stop_cue: false,
                        carrier: None,
                    });
                }
            }
        }
        let clauses = &stages;
        let n = clauses.len();
        let mut prev_target: Option<LabelId> = None;
        // The room the route is in by now, once a stage entered one: a later
        // landmark is expected there (the cabinet "in the laundry", not the
        // one in the start room), so evidence elsewhere cannot promote to it.
        let mut room: Option<LabelId> = None;
        // Rooms the route has exited so far.
        let mut left: Vec<LabelId> = vec![];
        for (i, c) in clauses.iter().enumerate() {
            let terminal = i + 1 == n;
            let mut action = c.action;
            if terminal
                && !matches!(action, Action::Stop | Action::Wait)
                && clauses.iter().any(|c| c.stop_cue)
                && c.stop_cue
            {
                action = Action::Stop;
            }
            let lesson = learned.at((c.start, c.end));
            let target = self.main_landmark_learned(c, action, lesson).or(
                if matches!(action, Action::Stop | Action::Wait) {
                    prev_target
                } else {
                    None
                },
            );
            let (mut expected, mut handoff, refine, carriers) =
                self.conditions(action, target, terminal, lesson);
            // "Exit the bedroom … into the bedroom": the second is another
            // bedroom, so being back where the agent stood in the first does
            // not hand the stage on (where the host gives no position,
            // `place_revisited` is never true and this changes nothing).
            let reentered = target
                .is_some_and(|t| self.onto.kind(t) == Some(LabelKind::Room) && left.contains(&t));
            if reentered && action != Action::Exit {
                // Every room handoff is a conjunction: no parentheses needed.
                handoff = format!("{handoff} and not place_revisited");
            }
            if action == Action::Exit {
                if let Some(t) = target {
                    left.push(t);
                }
            }
            let mut carriers = match lesson {
                Some(l) => l.order_carriers(carriers),
                None => carriers.to_string(),
            };
            if let Some(pref) = c.carrier.as_deref() {
                let mut list: Vec<&str> = carriers.split(", ").collect();
                if let Some(k) = list.iter().position(|e| *e == pref) {
                    let first = list.remove(k);
                    list.insert(0, first);
                    carriers = list.join(", ");
                }
            }
            let target_is_room = target.and_then(|t| self.onto.kind(t)) == Some(LabelKind::Room);
            if let (Some(r), false) = (room, target_is_room) {
                let r = self.onto.name(r);
                expected = expected.map(|e| format!("({e}) and region == {r}"));
                // The endpoint is the instance in the room the route entered:
                // one of its class elsewhere is a wrong stop. The place, not
                // the per-frame reading, so a target by a door still counts.
                if terminal && self.reach.stop_in_room {
                    handoff = format!("({handoff}) and place == {r}");
                }
            }
            match action {
                Action::Exit => room = None,
                _ if target_is_room => room = target,
                _ => {}
            }
            s.push('\n');
            s.push_str(&format!(
                "  {}stage S{} {{\n",
                if terminal { "terminal " } else { "" },
                i + 1
            ));
            s.push_str(&format!("    goal {}\n", quote(&c.text)));
            s.push_str(&format!("    action {}\n", action.dsl()));
            if let Some(t) = target {
                s.push_str(&format!("    target {}\n", self.onto.name(t)));
            }
            s.push_str(&format!("    span {}..{}\n", c.start, c.end));
            if let Some(e) = expected {
                s.push_str(&format!("    expected {e};\n"));
            }
            s.push_str(&format!("    handoff {handoff};\n"));
            if let Some(r) = refine {
                s.push_str(&format!("    refine {r};\n"));
            }
            s.push_str(&format!("    carriers {carriers}\n"));
            if i == 0 {
                s.push_str("    status active\n");
            }
            s.push_str("  }\n");
            if target.is_some() {
                prev_target = target;
            }
        }
        s.push_str("}\n");
        s
    }

    /// The landmark a clause is about, its contradicted landmarks set aside
    /// while another of the same kind remains ("walk to the sofa next to the
    /// table", the sofa never confirmed: the table). A room never gives way to
    /// a door the clause passes through: that re-reading sent the agent to the
    /// nearest door of the kind and cost 4.6 points (tuning seeds 11-12).
    /// With none left, the first reading stands.
    fn main_landmark_learned(
        &self,
        c: &Clause,
        action: Action,
        lesson: Option<&ClauseLesson>,
    ) -> Option<LabelId> {
        if let Some(l) = lesson.filter(|l| !l.contradicted.is_empty()) {
            let first = self.main_landmark(c, action);
            let kind = first.and_then(|t| self.onto.kind(t));
            let mut rest = c.clone();
            rest.landmarks
                .retain(|m| !l.contradicted.contains(&m.label) && self.onto.kind(m.label) == kind);
            if let Some(t) = self.main_landmark(&rest, action) {
                return Some(t);
            }
        }
        self.main_landmark(c, action)
    }

    /// The landmark a clause is about, by its action and relations.
    pub(super) fn main_landmark(&self, c: &Clause, action: Action) -> Option<LabelId> {
        let kind = |l: &Landmark| self.onto.kind(l.label);
        let rel = |r: Relation| c.landmarks.iter().find(|l| l.relation == r);
        let pick = match action {
            Action::Exit => c
                .landmarks
                .iter()
                .find(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| {
                    c.landmarks
                        .iter()
                        .find(|l| kind(l) == Some(LabelKind::Door))
                }),
            Action::Enter => rel(Relation::Into)
                .filter(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| {
                    c.landmarks
                        .iter()
                        .find(|l| kind(l) == Some(LabelKind::Room))
                })
                .or_else(|| rel(Relation::Into))
                .or_else(|| c.landmarks.first()),
            Action::Pass => rel(Relation::Past).or_else(|| c.landmarks.first()),
            // "follow the hallway past the banister", "cross the dining room
            // past the table": the space is the stage; the landmark is passed.
            Action::Follow | Action::Cross => c
                .landmarks
                .iter()
                .find(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| rel(Relation::Past))
                .or_else(|| rel(Relation::Along))
                .or_else(|| c.landmarks.last()),
            Action::Stop | Action::Wait => [
                Relation::NextTo,
                Relation::InFrontOf,
                Relation::At,
                Relation::Towards,
                Relation::Between,
                Relation::Into,
            ]
            .iter()
            .find_map(|r| rel(*r))
            .or_else(|| c.landmarks.last()),
            _ => rel(Relation::Towards)
                .or_else(|| rel(Relation::AtEndOf))
                .or_else(|| rel(Relation::At))
                .or_else(|| rel(Relation::Into))
                .or_else(|| rel(Relation::Along))
                .or_else(|| c.landmarks.last()),
        };
        pick.map(|l| l.label)
    }

    /// (expected, handoff, refine, carriers) for one stage.
    fn conditions(
        &self,
        action: Action,
        target: Option<LabelId>,
        terminal: bool,
        lesson: Option<&ClauseLesson>,
    ) -> (Option<String>, String, Option<String>, &'static str) {
        let kind = target.and_then(|t| self.onto.kind(t));
        let name = target
            .map(|t| self.onto.name(t).to_string())
            .unwrap_or_default();
        let is_room = kind == Some(LabelKind::Room);
        let is_door = kind == Some(LabelKind::Door);
        let (near, close, touch) = (
            metres(self.reach.near_m),
            metres(self.reach.close_m),
            metres(self.reach.touch_m),
        );
        // Room readings and sightings that must have held, not flickered.
        let hold = self.reach.hold;
        let sustained = |cond: String, counter: String| {
            if hold > 1 {
                format!("({cond} and {counter} >= {hold})")
            } else {
                cond
            }
        };
        let in_room = |r: &str| sustained(format!("region == {r}"), "region_held".into());
        let out_of = |r: &str| sustained(format!("region != {r}"), "region_held".into());
        let changed = sustained("region_changed".into(), "region_held".into());
        let sighted = |l: &str| sustained(format!("seen({l})"), format!("held({l})"));
        // An approach to within `close` that failed on repair after repair
        // is not going to get closer: the endpoint takes the landmark at
        // the route's own tolerance, still needing it recognised.
        let close = if lesson.is_some_and(|l| l.repairs >= WIDEN_AFTER_REPAIRS) {
            near.clone()
        } else {
            close
        };
        if terminal {
            // The stop stage needs endpoint evidence.
            return match (target, is_room) {
                (Some(_), true) => (
                    Some(format!("{} or {}", in_room(&name), sighted(&name))),
                    format!("region == {name} and executor.status == succeeded"),
                    None,
                    "endpoint_approach, local_search",
                ),
                (Some(_), false) => (
                    Some(sighted(&name)),
                    format!("near({name}, {close}) and confidence({name}) >= 0.6"),
                    Some(format!(
                        "near({name}, {close}) and confidence({name}) >= 0.75 and bearing({name}) <= 30deg and bearing({name}) >= -30deg"
                    )),
                    "endpoint_approach, local_search",
                ),
                (None, _) => (None, "executor.status == succeeded".to_string(), None, "endpoint_approach, local_search"),
            };
        }
        match (action, target) {
            // Out of the room, or through a door into another of its kind
            // (two bedrooms joined by double doors both read "bedroom").
            (Action::Exit, Some(_)) if is_room => (
                Some(format!("{} or {}", sighted("door"), out_of(&name))),
                format!(
                    "{} or (place_changed and place_through_door and place == {name} and not place_revisited)",
                    out_of(&name)
                ),
                None,
                "route_nav",
            ),
            (Action::Exit, _) => (Some(format!("{} or {changed}", sighted("door"))), changed.clone(), None, "route_nav"),
            (Action::Enter | Action::Turn | Action::GoTo | Action::Follow | Action::Cross, Some(_)) if is_room => {
                // Any door in view is no evidence of this room: the room itself
                // must be seen (through its door) or entered. Following a
                // hallway is entering it too: the executor cannot report how
                // much of a space is "followed", and the next stage's evidence
                // takes over from there.
                let (exp, hand) = (format!("{} or {}", sighted(&name), in_room(&name)), in_room(&name));
                (Some(exp), hand, None, "route_nav")
            }
            (Action::Enter | Action::Cross, Some(_)) if is_door => (
                Some(sighted(&name)),
                format!("{changed} or (remembered({name}) and not near({name}, {touch}) and not seen({name}))"),
                None,
                "route_nav",
            ),
            (Action::Pass, Some(_)) => (
                Some(sighted(&name)),
                format!("remembered({name}) and (not seen({name}) or bearing({name}) >= 75deg or bearing({name}) <= -75deg)"),
                None,
                "route_nav",
            ),
            (Action::Search, Some(_)) => (
                Some(sighted(&name)),
                format!("seen({name}) and confidence({name}) >= 0.6"),
                Some(format!("seen({name}) and confidence({name}) >= 0.8 and distance({name}) <= 3m")),
                "local_search, route_nav",
            ),
            (Action::Approach, Some(_)) => (
                Some(sighted(&name)),
                format!("near({name}, {close})"),
                None,
                "endpoint_approach, route_nav",
            ),
            // A look-alike seen with low confidence must not count as arriving.
            (_, Some(_)) => (
                Some(sighted(&name)),
                format!("near({name}, {near}) and confidence({name}) >= 0.6"),
                Some(format!("near({name}, {close}) and confidence({name}) >= 0.7")),
                // Route navigation stops within 1.5 m; the approach gets there.
                "route_nav, endpoint_approach",
            ),
            (_, None) => (None, "executor.status == succeeded".into(), None, "route_nav"),
        }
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

/// The spatial relation a landmark has, from the words before it.
fn relation_before(before: &[&str]) -> Relation {
    let n = before.len();
    let last = |k: usize| if k <= n { before[n - k] } else { "" };
    // Look back over articles and modifiers to the preposition.
    let mut k = 1;
    while k <= n
        && (matches!(last(k), "the" | "a" | "an" | "your" | "this" | "that")
            || MODIFIERS.contains(&last(k)))
    {
        k += 1;
    }
    let p = last(k);
    let p2 = if k < n { last(k + 1) } else { "" };
    match (p2, p) {
        ("end", "of") => Relation::AtEndOf,
        ("front", "of") => Relation::InFrontOf,
        ("out", "of") | (_, "outside") => Relation::OutOf,
        ("next", "to") => Relation::NextTo,
        ("up", "to") => Relation::Towards,
        (_, "past") | (_, "by") | (_, "beyond") => Relation::Past,
        (_, "through") | (_, "across") | (_, "via") => Relation::Through,
        (_, "to") | (_, "towards") | (_, "toward") => Relation::Towards,
        (_, "into") | (_, "in") | (_, "inside") | (_, "onto") => Relation::Into,
        (_, "near") | (_, "beside") | (_, "besides") => Relation::NextTo,
        (_, "at") => Relation::At,
        (_, "along") | (_, "down") | (_, "up") => Relation::Along,
        (_, "around") => Relation::Around,
        (_, "between") => Relation::Between,
        _ => Relation::Plain,
    }
}

/// What an episode has learned about the clauses of its instruction, for a
/// repair that re-reads it ([`OfflineInstantiator::instantiate_learned`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Learned {
    pub clauses: Vec<ClauseLesson>,
}

/// What failed at one clause (by its byte span in the instruction).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClauseLesson {
    pub span: (usize, usize),
    /// Landmarks the monitor reported contradicted while the clause's stage was active.
    pub contradicted: Vec<LabelId>,
    /// Carriers (executor names) that were carrying it then, oldest first.
    pub failed_carriers: Vec<String>,
    /// Repairs made while the clause's stage was active.
    pub repairs: u32,
}

impl Learned {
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

//! The compiled expression form and its evaluation over an evidence packet.
//!
//! [`Ir`] holds slot indices and label ids only, so evaluation does no name
//! lookups and no allocation. Type checking guarantees which of
//! [`Ir::eval_bool`], [`Ir::eval_num`] and [`Ir::eval_sym`] applies.

use super::ast::CmpOp;
use super::schema::Type;
use crate::ontology::LabelId;
use serde::Serialize;

/// An evidence value in one slot.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Val {
    /// Not in the packet: every test on it is false.
    Absent,
    /// A truth value.
    Bool(bool),
    /// A number (metres and degrees as plain numbers).
    Num(f64),
    /// Label id, enum variant index or executor index, by the slot's type.
    Sym(u32),
    /// Free text.
    Text(String),
    /// A set of label ids.
    Set(Vec<u32>),
    /// The anchor map's entries.
    Map(Vec<AnchorEntry>),
}

/// One entry of a `map<label, Record>` field; fields in record order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnchorEntry {
    /// The label it is about.
    pub label: LabelId,
    /// The record's fields, in declaration order.
    pub fields: Vec<Val>,
}

/// An evidence packet (plus attached memory cues), slot-indexed by the schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// One value per schema slot.
    pub slots: Vec<Val>,
}

/// `n` absent values. Cheaper than `vec![Val::Absent; n]`, which clones
/// through the enum's match once per slot: this is on every packet read.
pub fn absent(n: usize) -> Vec<Val> {
    std::iter::repeat_with(|| Val::Absent).take(n).collect()
}

impl Evidence {
    /// A packet with every one of `n_slots` slots absent.
    pub fn empty(n_slots: usize) -> Self {
        Evidence {
            slots: absent(n_slots),
        }
    }

    fn anchor(&self, map: u16, label: LabelId) -> Option<&AnchorEntry> {
        match self.slots.get(map as usize) {
            Some(Val::Map(entries)) => entries.iter().find(|e| e.label == label),
            _ => None,
        }
    }
}

/// Declares the engine context variables once: each one's enum variant,
/// rule path, type and doc. The enum, [`CtxVar::ALL`], the slot counts and
/// [`CtxVar::index`] all derive from this list. Adding a variable is one
/// line here, its computation in [`crate::decide::Engine::context`], and its
/// meaning stated again in `tests/common/reference.rs` (a test fails until
/// it is); `contextflow decide` then lists it, which the snapshot
/// `tests/snapshots/cli__decide_sink_c3.snap` pins (docs/extending.md).
/// Booleans come first and numbers after: each kind is indexed from 0 into
/// its own array of [`Context`].
macro_rules! context_variables {
    (
        bools { $($b:ident $bpath:literal $bdoc:literal,)* }
        nums { $($n:ident $npath:literal $nty:ident $ndoc:literal,)* }
    ) => {
        /// Values the engine computes from the workflow (and the stage
        /// belief) for rule files.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
        pub enum CtxVar {
            $(#[doc = $bdoc] $b,)*
            $(#[doc = $ndoc] $n,)*
        }

        /// How many boolean context variables there are.
        pub const N_CTX_BOOLS: usize = [$(CtxVar::$b),*].len();
        /// How many numeric context variables there are.
        pub const N_CTX_NUMS: usize = [$(CtxVar::$n),*].len();

        impl CtxVar {
            /// Every variable, booleans first, in declaration order.
            pub const ALL: [CtxVar; N_CTX_BOOLS + N_CTX_NUMS] = [$(CtxVar::$b,)* $(CtxVar::$n,)*];

            /// The name a rule or contract reads it by.
            pub fn path(self) -> &'static str {
                match self {
                    $(CtxVar::$b => $bpath,)*
                    $(CtxVar::$n => $npath,)*
                }
            }

            /// What it says, for `explain`, the checker and the docs.
            pub fn doc(self) -> &'static str {
                match self {
                    $(CtxVar::$b => $bdoc,)*
                    $(CtxVar::$n => $ndoc,)*
                }
            }

            /// Its type for the checker.
            pub fn ty(self) -> Type {
                match self {
                    $(CtxVar::$b => Type::Bool,)*
                    $(CtxVar::$n => Type::$nty,)*
                }
            }

            /// Index into [`Context::bools`] or [`Context::nums`].
            pub fn index(self) -> usize {
                let i = self as usize;
                if i < N_CTX_BOOLS { i } else { i - N_CTX_BOOLS }
            }
        }
    };
}

context_variables! {
    bools {
        ActiveHandoff "active.handoff" "the active stage's handoff condition holds",
        ActiveExpected "active.expected" "the active stage's expected evidence holds",
        ActiveRefinement "active.refinement" "the active stage's sharper (refine) requirement holds",
        ActiveRefined "active.refined" "the active stage has already been refined",
        ActiveCanRefine "active.can_refine" "the active stage has a refine requirement not yet applied",
        ActiveTerminal "active.terminal" "the active stage is the terminal (stop) stage",
        ActiveCarrierOk "active.carrier_ok" "the current executor is among the active stage's carriers",
        ActiveHasAlternative "active.has_alternative" "another compatible carrier exists for the active stage",
        DownstreamExpected "downstream.expected" "a later stage's expected evidence already holds",
        DownstreamHandoff "downstream.handoff" "a later stage's handoff condition already holds",
        ActiveTargetUnseen "active.target_unseen" "the active stage names a target that perception is not tracking (never seen, or faded) and that is not the current region",
        DownstreamPastExit "downstream.past_exit" "the first later stage whose expected evidence holds lies past an exit not yet made, out of a room of a kind the route enters again (\"exit the bedroom ... into the bedroom\"): being in such a room says nothing for it",
        ActiveRoomLost "active.room_lost" "the active stage expects the room the completed stage before it entered, and the agent is in neither: that room is part of what failed",
    }
    nums {
        ActiveIndex "active.index" Int "0-based index of the active stage",
        WorkflowRemaining "workflow.remaining" Int "number of stages after the active one",
        ActiveDoneP "active.done_p" Prob "the stage belief's probability that the active stage is done: that a later stage is the one in progress (1 without a belief: nothing is held back)",
        DownstreamP "downstream.p" Prob "the stage belief's probability that a stage past the next one is in progress: the plan lags by more than one stage (1 without a belief)",
        ExecutorTrust "executor.trust" Prob "the trust in the packet's executor: the posterior probability that its reports are true, from the prior the schema declares (or the host calibrated) and what later evidence said of its reports in this episode (the declared prior without a belief)",
        BeliefEntropy "belief.entropy" Prob "entropy of the stage belief over the workflow's stages, normalised to [0, 1] (0: certain, or no belief)",
    }
}

impl CtxVar {
    /// The variable a rule reads as `p` (`active.handoff`).
    pub fn from_path(p: &str) -> Option<CtxVar> {
        CtxVar::ALL.iter().copied().find(|v| v.path() == p)
    }
}

/// The engine context a rule factor may read; filled once per decision.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Context {
    /// The boolean variables, by [`CtxVar::index`].
    pub bools: [bool; N_CTX_BOOLS],
    /// The numeric variables, by [`CtxVar::index`].
    pub nums: [f64; N_CTX_NUMS],
}

impl Context {
    /// Sets boolean variable `v`.
    pub fn set_bool(&mut self, v: CtxVar, b: bool) {
        self.bools[v.index()] = b;
    }
    /// Sets numeric variable `v`.
    pub fn set_num(&mut self, v: CtxVar, n: f64) {
        self.nums[v.index()] = n;
    }
    /// Boolean variable `v`.
    pub fn get_bool(&self, v: CtxVar) -> bool {
        self.bools[v.index()]
    }
    /// Numeric variable `v`.
    pub fn get_num(&self, v: CtxVar) -> f64 {
        self.nums[v.index()]
    }
}

/// A checked expression compiled to slot indices and label ids.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Ir {
    /// A boolean constant.
    Bool(bool),
    /// A numeric constant (units converted).
    Num(f64),
    /// A symbol constant: label, enum variant or executor index.
    Sym(u32),
    /// A boolean slot (absent reads false).
    SlotBool(u16),
    /// A numeric slot (absent reads NaN).
    SlotNum(u16),
    /// A symbolic slot.
    SlotSym(u16),
    /// An engine context variable.
    Ctx(CtxVar),
    /// `seen(label)`: the anchor is tracked and in view.
    AnchorSeen {
        /// The anchor map's slot.
        map: u16,
        /// The label looked up.
        label: LabelId,
        /// The record's `visible` field.
        visible: u16,
    },
    /// `confidence(label)`, `distance(label)`, `bearing(label)`, `held(label)`.
    AnchorNum {
        /// The anchor map's slot.
        map: u16,
        /// The label looked up.
        label: LabelId,
        /// The record field read.
        field: u16,
        /// What it reads when the label is not tracked.
        absent: Absent,
    },
    /// `near(label, r)`: in view within `radius` metres.
    Near {
        /// The anchor map's slot.
        map: u16,
        /// The label looked up.
        label: LabelId,
        /// The record's `visible` field.
        visible: u16,
        /// The record's `distance` field.
        distance: u16,
        /// The radius, metres.
        radius: f64,
    },
    /// `remembered(label)`, `discovered(label)`, `contradicted(label)`: the
    /// set holds the label.
    SetHas {
        /// The set's slot.
        slot: u16,
        /// The label looked for.
        label: LabelId,
    },
    /// Negation.
    Not(Box<Ir>),
    /// Conjunction.
    And(Box<[Ir]>),
    /// Disjunction.
    Or(Box<[Ir]>),
    /// A numeric comparison (false on NaN).
    CmpNum(CmpOp, Box<Ir>, Box<Ir>),
    /// Symbol `==` (true) or `!=` (false); an absent symbol makes it false.
    CmpSym(bool, Box<Ir>, Box<Ir>),
    /// Boolean `==` (true) or `!=` (false).
    CmpBool(bool, Box<Ir>, Box<Ir>),
}

const ABSENT_SYM: u32 = u32::MAX;

/// The smallest logistic scale [`Ir::eval_grade`] uses, so that a threshold
/// of 0 still grades.
pub const GRADE_MIN_SCALE: f64 = 0.05;

/// What an anchor reading is when the label is not tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Absent {
    /// Confidence of an untracked label.
    Zero,
    /// Distance to an untracked label.
    Infinity,
    /// Bearing of an untracked label: every comparison is false.
    Undefined,
}

impl Absent {
    /// The number it reads as.
    pub fn value(self) -> f64 {
        match self {
            Absent::Zero => 0.0,
            Absent::Infinity => f64::INFINITY,
            Absent::Undefined => f64::NAN,
        }
    }
}

impl Ir {
    /// Whether the expression reads the packet field in `slot`.
    pub fn reads_slot(&self, slot: usize) -> bool {
        match self {
            Ir::SlotBool(s) | Ir::SlotNum(s) | Ir::SlotSym(s) | Ir::SetHas { slot: s, .. } => {
                *s as usize == slot
            }
            Ir::AnchorSeen { map, .. } | Ir::AnchorNum { map, .. } | Ir::Near { map, .. } => {
                *map as usize == slot
            }
            Ir::Not(e) => e.reads_slot(slot),
            Ir::And(es) | Ir::Or(es) => es.iter().any(|e| e.reads_slot(slot)),
            Ir::CmpNum(_, a, b) | Ir::CmpSym(_, a, b) | Ir::CmpBool(_, a, b) => {
                a.reads_slot(slot) || b.reads_slot(slot)
            }
            Ir::Bool(_) | Ir::Num(_) | Ir::Sym(_) | Ir::Ctx(_) => false,
        }
    }

    /// The value of a boolean expression.
    pub fn eval_bool(&self, ev: &Evidence, cx: &Context) -> bool {
        match self {
            Ir::Bool(b) => *b,
            Ir::SlotBool(s) => matches!(ev.slots.get(*s as usize), Some(Val::Bool(true))),
            Ir::Ctx(v) => cx.bools[v.index()],
            Ir::AnchorSeen { map, label, visible } => ev
                .anchor(*map, *label)
                .is_some_and(|a| matches!(a.fields.get(*visible as usize), Some(Val::Bool(true)))),
            Ir::Near { map, label, visible, distance, radius } => ev.anchor(*map, *label).is_some_and(|a| {
                matches!(a.fields.get(*visible as usize), Some(Val::Bool(true)))
                    && matches!(a.fields.get(*distance as usize), Some(Val::Num(d)) if *d <= *radius)
            }),
            Ir::SetHas { slot, label } => {
                matches!(ev.slots.get(*slot as usize), Some(Val::Set(s)) if s.contains(label))
            }
            Ir::Not(e) => !e.eval_bool(ev, cx),
            Ir::And(es) => es.iter().all(|e| e.eval_bool(ev, cx)),
            Ir::Or(es) => es.iter().any(|e| e.eval_bool(ev, cx)),
            Ir::CmpNum(op, a, b) => op.holds(a.eval_num(ev, cx), b.eval_num(ev, cx)),
            Ir::CmpSym(eq, a, b) => {
                let (x, y) = (a.eval_sym(ev), b.eval_sym(ev));
                // An absent symbol equals nothing and differs from nothing.
                if x == ABSENT_SYM || y == ABSENT_SYM {
                    false
                } else {
                    (x == y) == *eq
                }
            }
            Ir::CmpBool(eq, a, b) => (a.eval_bool(ev, cx) == b.eval_bool(ev, cx)) == *eq,
            Ir::Num(_) | Ir::Sym(_) | Ir::SlotNum(_) | Ir::SlotSym(_) | Ir::AnchorNum { .. } => false,
        }
    }

    /// A graded reading of a boolean expression in [0, 1], for the stage
    /// belief: a numeric comparison gives a logistic of its margin instead
    /// of a step (at the threshold 0.5; `softness` of the threshold's size,
    /// at least [`GRADE_MIN_SCALE`], moves it to 1/(1+e) ≈ 0.27 or 0.73),
    /// `near` the same over its radius; `and` multiplies, `or` takes the
    /// largest, `not` complements. Everything else reads as 0 or 1, exactly
    /// as [`Ir::eval_bool`] does: where the schema has no confidence,
    /// distance or count there is nothing to grade.
    pub fn eval_grade(&self, ev: &Evidence, cx: &Context, softness: f64) -> f64 {
        let logistic = |margin: f64, threshold: f64| {
            let scale = (threshold.abs() * softness).max(GRADE_MIN_SCALE);
            1.0 / (1.0 + (-margin / scale).exp())
        };
        match self {
            Ir::Near {
                map,
                label,
                visible,
                distance,
                radius,
            } => match ev.anchor(*map, *label) {
                Some(a) if matches!(a.fields.get(*visible as usize), Some(Val::Bool(true))) => {
                    match a.fields.get(*distance as usize) {
                        Some(Val::Num(d)) => logistic(radius - d, *radius),
                        _ => 0.0,
                    }
                }
                _ => 0.0,
            },
            Ir::Not(e) => 1.0 - e.eval_grade(ev, cx, softness),
            Ir::And(es) => es.iter().map(|e| e.eval_grade(ev, cx, softness)).product(),
            Ir::Or(es) => es
                .iter()
                .map(|e| e.eval_grade(ev, cx, softness))
                .fold(0.0, f64::max),
            Ir::CmpNum(op @ (CmpOp::Lt | CmpOp::Le | CmpOp::Gt | CmpOp::Ge), a, b) => {
                let (x, y) = (a.eval_num(ev, cx), b.eval_num(ev, cx));
                if !x.is_finite() || !y.is_finite() {
                    return if op.holds(x, y) { 1.0 } else { 0.0 };
                }
                let margin = if matches!(op, CmpOp::Gt | CmpOp::Ge) {
                    x - y
                } else {
                    y - x
                };
                logistic(margin, y)
            }
            e => {
                if e.eval_bool(ev, cx) {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// The value of a numeric expression (NaN when it reads an absent
    /// value).
    pub fn eval_num(&self, ev: &Evidence, cx: &Context) -> f64 {
        match self {
            Ir::Num(n) => *n,
            Ir::SlotNum(s) => match ev.slots.get(*s as usize) {
                Some(Val::Num(n)) => *n,
                _ => f64::NAN,
            },
            Ir::Ctx(v) => cx.nums[v.index()],
            Ir::AnchorNum {
                map,
                label,
                field,
                absent,
            } => match ev.anchor(*map, *label) {
                Some(a) => match a.fields.get(*field as usize) {
                    Some(Val::Num(n)) => *n,
                    _ => absent.value(),
                },
                None => absent.value(),
            },
            _ => f64::NAN,
        }
    }

    /// The value of a symbolic expression (`u32::MAX` when absent).
    pub fn eval_sym(&self, ev: &Evidence) -> u32 {
        match self {
            Ir::Sym(s) => *s,
            Ir::SlotSym(s) => match ev.slots.get(*s as usize) {
                Some(Val::Sym(v)) => *v,
                _ => ABSENT_SYM,
            },
            _ => ABSENT_SYM,
        }
    }
}

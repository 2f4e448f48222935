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
    Absent,
    Bool(bool),
    Num(f64),
    /// Label id, enum variant index or executor index, by the slot's type.
    Sym(u32),
    Text(String),
    Set(Vec<u32>),
    Map(Vec<AnchorEntry>),
}

/// One entry of a `map<label, Record>` field; fields in record order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnchorEntry {
    pub label: LabelId,
    pub fields: Vec<Val>,
}

/// An evidence packet (plus attached memory cues), slot-indexed by the schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    pub slots: Vec<Val>,
}

impl Evidence {
    pub fn empty(n_slots: usize) -> Self {
        Evidence {
            slots: vec![Val::Absent; n_slots],
        }
    }

    fn anchor(&self, map: u16, label: LabelId) -> Option<&AnchorEntry> {
        match self.slots.get(map as usize) {
            Some(Val::Map(entries)) => entries.iter().find(|e| e.label == label),
            _ => None,
        }
    }
}

/// Values the engine computes from the workflow for rule files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CtxVar {
    ActiveHandoff,
    ActiveExpected,
    ActiveRefinement,
    ActiveRefined,
    ActiveCanRefine,
    ActiveTerminal,
    ActiveCarrierOk,
    ActiveHasAlternative,
    DownstreamExpected,
    DownstreamHandoff,
    ActiveTargetUnseen,
    DownstreamPastExit,
    ActiveRoomLost,
    ActiveIndex,
    WorkflowRemaining,
}

pub const N_CTX_BOOLS: usize = 13;
pub const N_CTX_NUMS: usize = 2;

impl CtxVar {
    pub const ALL: [CtxVar; 15] = [
        CtxVar::ActiveHandoff,
        CtxVar::ActiveExpected,
        CtxVar::ActiveRefinement,
        CtxVar::ActiveRefined,
        CtxVar::ActiveCanRefine,
        CtxVar::ActiveTerminal,
        CtxVar::ActiveCarrierOk,
        CtxVar::ActiveHasAlternative,
        CtxVar::DownstreamExpected,
        CtxVar::DownstreamHandoff,
        CtxVar::ActiveTargetUnseen,
        CtxVar::DownstreamPastExit,
        CtxVar::ActiveRoomLost,
        CtxVar::ActiveIndex,
        CtxVar::WorkflowRemaining,
    ];

    pub fn path(self) -> &'static str {
        match self {
            CtxVar::ActiveHandoff => "active.handoff",
            CtxVar::ActiveExpected => "active.expected",
            CtxVar::ActiveRefinement => "active.refinement",
            CtxVar::ActiveRefined => "active.refined",
            CtxVar::ActiveCanRefine => "active.can_refine",
            CtxVar::ActiveTerminal => "active.terminal",
            CtxVar::ActiveCarrierOk => "active.carrier_ok",
            CtxVar::ActiveHasAlternative => "active.has_alternative",
            CtxVar::DownstreamExpected => "downstream.expected",
            CtxVar::DownstreamHandoff => "downstream.handoff",
            CtxVar::ActiveTargetUnseen => "active.target_unseen",
            CtxVar::DownstreamPastExit => "downstream.past_exit",
            CtxVar::ActiveRoomLost => "active.room_lost",
            CtxVar::ActiveIndex => "active.index",
            CtxVar::WorkflowRemaining => "workflow.remaining",
        }
    }

    pub fn doc(self) -> &'static str {
        match self {
            CtxVar::ActiveHandoff => "the active stage's handoff condition holds",
            CtxVar::ActiveExpected => "the active stage's expected evidence holds",
            CtxVar::ActiveRefinement => "the active stage's sharper (refine) requirement holds",
            CtxVar::ActiveRefined => "the active stage has already been refined",
            CtxVar::ActiveCanRefine => "the active stage has a refine requirement not yet applied",
            CtxVar::ActiveTerminal => "the active stage is the terminal (stop) stage",
            CtxVar::ActiveCarrierOk => "the current executor is among the active stage's carriers",
            CtxVar::ActiveHasAlternative => {
                "another compatible carrier exists for the active stage"
            }
            CtxVar::DownstreamExpected => "a later stage's expected evidence already holds",
            CtxVar::DownstreamHandoff => "a later stage's handoff condition already holds",
            CtxVar::ActiveTargetUnseen => {
                "the active stage names a target that perception is not tracking (never seen, or faded) and that is not the current region"
            }
            CtxVar::DownstreamPastExit => {
                "the first later stage whose expected evidence holds lies past an exit not yet made, out of a room of a kind the route enters again (\"exit the bedroom ... into the bedroom\"): being in such a room says nothing for it"
            }
            CtxVar::ActiveRoomLost => {
                "the active stage expects the room the completed stage before it entered, and the agent is in neither: that room is part of what failed"
            }
            CtxVar::ActiveIndex => "0-based index of the active stage",
            CtxVar::WorkflowRemaining => "number of stages after the active one",
        }
    }

    pub fn from_path(p: &str) -> Option<CtxVar> {
        CtxVar::ALL.iter().copied().find(|v| v.path() == p)
    }

    pub fn ty(self) -> Type {
        match self {
            CtxVar::ActiveIndex | CtxVar::WorkflowRemaining => Type::Int,
            _ => Type::Bool,
        }
    }

    /// Index into [`Context::bools`] or [`Context::nums`].
    pub fn index(self) -> usize {
        match self {
            CtxVar::ActiveIndex => 0,
            CtxVar::WorkflowRemaining => 1,
            v => v as usize,
        }
    }
}

/// The engine context a rule factor may read; filled once per decision.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Context {
    pub bools: [bool; N_CTX_BOOLS],
    pub nums: [f64; N_CTX_NUMS],
}

impl Context {
    pub fn set_bool(&mut self, v: CtxVar, b: bool) {
        self.bools[v.index()] = b;
    }
    pub fn set_num(&mut self, v: CtxVar, n: f64) {
        self.nums[v.index()] = n;
    }
    pub fn get_bool(&self, v: CtxVar) -> bool {
        self.bools[v.index()]
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Ir {
    Bool(bool),
    Num(f64),
    Sym(u32),
    SlotBool(u16),
    SlotNum(u16),
    SlotSym(u16),
    Ctx(CtxVar),
    AnchorSeen {
        map: u16,
        label: LabelId,
        visible: u16,
    },
    AnchorNum {
        map: u16,
        label: LabelId,
        field: u16,
        absent: Absent,
    },
    Near {
        map: u16,
        label: LabelId,
        visible: u16,
        distance: u16,
        radius: f64,
    },
    SetHas {
        slot: u16,
        label: LabelId,
    },
    Not(Box<Ir>),
    And(Box<[Ir]>),
    Or(Box<[Ir]>),
    CmpNum(CmpOp, Box<Ir>, Box<Ir>),
    CmpSym(bool, Box<Ir>, Box<Ir>),
    CmpBool(bool, Box<Ir>, Box<Ir>),
}

const ABSENT_SYM: u32 = u32::MAX;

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

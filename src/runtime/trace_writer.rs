//! Writing the decision trace at the speed of the engine.
//!
//! A record is serialised straight from the values the session already
//! holds (the packet's slots, the context, the factor values), with no
//! intermediate JSON tree, into one reused buffer, and written with one
//! write and a flush, so a crash loses at most the record being written.
//! Most of a record is what the record before it said: the packet of a
//! stationary robot, the context and factor values between two events,
//! Since trace version 3 such a field is left out when it equals the last
//! one written, and the reader ([`super::trace::TraceStream`]) carries the
//! last value forward. The rows tried, a function of the factor values
//! alone, are never written: the header lists the table's rows and the
//! reader words them. Every record read back is whole.

use super::events::Packet;
use super::memory::MemoryCue;
use super::planner::PlanDiff;
use super::trace::{
    Annotation, CueRecord, RowTests, RulesChange, StageState, TraceHeader, TRACE_VERSION,
};
use crate::contract::{StageStatus, Workflow};
use crate::decide::{Decision, Engine, FactorValue, UpdateRecord};
use crate::evidence::write::{slot_paths, PacketJson};
use crate::lang::Type;
use crate::lang::{Context, CtxVar, Evidence};
use crate::ontology::Ontology;
use crate::rules::{FactorKind, FactorValues};
use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use serde::Serialize;
use std::io::Write;

/// One decision as the session took it, borrowed for the writer.
pub struct Decided<'a> {
    /// The engine that decided.
    pub engine: &'a Engine,
    /// The session's step.
    pub step: u32,
    /// The packet decided on.
    pub packet: &'a Packet,
    /// The decision.
    pub decision: &'a Decision,
    /// The update in its outside form, named in the workflow it was
    /// decided in (a repair renames the stages after it).
    pub update: &'a UpdateRecord,
    /// The fired row's explanation, rendered before the update applied.
    pub explanation: &'a str,
    /// The executor carrying the stage when the packet came.
    pub executor_before: Option<u32>,
    /// What the update changed in the plan.
    pub plan_diff: &'a PlanDiff,
    /// The executor carrying the (new) active stage after it.
    pub executor_after: Option<u32>,
    /// The whole workflow after a repair, as contract DSL.
    pub workflow_after: Option<&'a str>,
    /// What the host attached for viewers.
    pub annotation: &'a Annotation,
    /// The stage belief after this packet, if the session runs one.
    pub belief: Option<&'a [f64]>,
}

/// What the last record written said, field by field.
#[derive(Default)]
struct Written {
    state: Vec<StageState>,
    evidence: Option<Evidence>,
    cues: Option<Vec<MemoryCue>>,
    context: Option<Context>,
    factors: Option<FactorValues>,
    explanation: Option<String>,
    belief: Option<Vec<f64>>,
}

/// Writes a trace: the header at creation, then one flushed line per record.
/// Per decision, [`TraceWriter::before`] takes the workflow it is decided in
/// and [`TraceWriter::record`] the decision once applied (a
/// [`super::session::Session`] does both).
pub struct TraceWriter<W: Write> {
    out: W,
    records: usize,
    line: Vec<u8>,
    written: Written,
    /// The workflow's stage states when the decision was taken, if they
    /// differ from the last record's ([`TraceWriter::before`]).
    state_changed: bool,
    active: Option<String>,
    /// Each slot's path split at its dots, once.
    paths: Vec<Vec<String>>,
    /// The digest of the rule set the last record (or the header) names.
    digest: String,
}

impl<W: Write> TraceWriter<W> {
    /// Writes `header` as the first line of `out` and is ready for records.
    pub fn new(mut out: W, header: &TraceHeader) -> std::io::Result<Self> {
        serde_json::to_writer(&mut out, header)?;
        out.write_all(b"\n")?;
        out.flush()?;
        Ok(TraceWriter {
            out,
            records: 0,
            line: Vec::with_capacity(4096),
            written: Written::default(),
            state_changed: true,
            active: None,
            paths: vec![],
            digest: header.digest.clone().unwrap_or_default(),
        })
    }

    /// Notes the workflow's state before the update applies: the record
    /// carries the state the decision was taken in.
    pub fn before(&mut self, wf: &Workflow) {
        let same = self.records > 0
            && self.written.state.len() == wf.stages.len()
            && self
                .written
                .state
                .iter()
                .zip(&wf.stages)
                .all(|(w, s)| w.id == s.id && w.status == s.status && w.refined == s.refined);
        self.state_changed = !same;
        if self.state_changed {
            self.written.state = wf
                .stages
                .iter()
                .map(|s| StageState {
                    id: s.id.clone(),
                    status: s.status,
                    refined: s.refined,
                })
                .collect();
            self.active = self
                .written
                .state
                .iter()
                .find(|s| s.status == StageStatus::Active)
                .map(|s| s.id.clone());
        }
    }

    /// Writes the record of one decision, leaving out what the last record
    /// said already.
    pub fn record(&mut self, d: &Decided<'_>) -> std::io::Result<()> {
        let engine = d.engine;
        let ev = &d.packet.evidence;
        let w = &mut self.written;
        // A record decided with another table than the last is written
        // whole: its factors and context need not mean what they did.
        let rules_changed = engine.table.digest != self.digest;
        let first = self.records == 0 || rules_changed;
        let packet_changed = first || w.evidence.as_ref() != Some(ev);
        let cues_changed = first || w.cues.as_deref() != Some(d.packet.cues.as_slice());
        let context_changed = first || w.context.as_ref() != Some(&d.decision.context);
        let factors_changed = first || w.factors.as_ref() != Some(&d.decision.factors);
        let explanation_changed = first || w.explanation.as_deref() != Some(d.explanation);
        let belief_changed = d.belief.is_some() && (first || w.belief.as_deref() != d.belief);
        if self.paths.len() != engine.schema.slots.len() {
            self.paths = slot_paths(&engine.schema);
        }
        let executor = |e: Option<u32>| e.map(|e| engine.executor_name(e));
        let out = RecordOut {
            v: TRACE_VERSION,
            step: d.step,
            packet_step: d.packet.step,
            state: (self.state_changed || rules_changed).then_some(w.state.as_slice()),
            active: self.active.as_deref(),
            executor: executor(d.executor_before),
            packet: packet_changed.then_some(PacketJson {
                ev,
                schema: &engine.schema,
                onto: &engine.ontology,
                paths: &self.paths,
            }),
            memory: cues_changed.then_some(CuesJson {
                cues: &d.packet.cues,
                onto: &engine.ontology,
            }),
            context: context_changed.then_some(ContextJson(&d.decision.context)),
            factors: factors_changed.then_some(FactorsJson {
                engine,
                fv: &d.decision.factors,
            }),
            fired: d.decision.row.map(|r| engine.table.rows[r].id.as_str()),
            update: d.update,
            explanation: explanation_changed.then_some(d.explanation),
            plan_diff: d.plan_diff,
            executor_after: executor(d.executor_after),
            workflow_after: d.workflow_after,
            annotation: d.annotation,
            belief: d.belief.filter(|_| belief_changed),
            rules: rules_changed.then(|| RulesChange {
                name: engine.table.name.clone(),
                digest: engine.table.digest.clone(),
                rows: RowTests::of(&engine.table),
            }),
        };
        self.line.clear();
        serde_json::to_writer(&mut self.line, &out)?;
        self.line.push(b'\n');
        // One write per record: a reader never sees half of an earlier one.
        self.out.write_all(&self.line)?;
        self.out.flush()?;
        self.records += 1;
        self.state_changed = false;
        if rules_changed {
            self.digest.clone_from(&engine.table.digest);
        }
        if packet_changed {
            clone_into(&mut w.evidence, ev);
        }
        if cues_changed {
            clone_into(&mut w.cues, &d.packet.cues);
        }
        if context_changed {
            w.context = Some(d.decision.context);
        }
        if let (true, Some(b)) = (belief_changed, d.belief) {
            match &mut w.belief {
                Some(v) => {
                    v.clear();
                    v.extend_from_slice(b);
                }
                none => *none = Some(b.to_vec()),
            }
        }
        if factors_changed {
            clone_into(&mut w.factors, &d.decision.factors);
        }
        if explanation_changed {
            match &mut w.explanation {
                Some(s) => {
                    s.clear();
                    s.push_str(d.explanation);
                }
                none => *none = Some(d.explanation.to_string()),
            }
        }
        Ok(())
    }

    /// Records written so far.
    pub fn records(&self) -> usize {
        self.records
    }

    /// The writer back (flushed after every record).
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Keeps `value` in `slot`, reusing its allocation.
fn clone_into<T: Clone>(slot: &mut Option<T>, value: &T) {
    match slot {
        Some(old) => old.clone_from(value),
        none => *none = Some(value.clone()),
    }
}

/// A record as it is written: the fields [`super::trace::TraceRecord`]
/// reads, those equal to the last record's left out.
#[derive(Serialize)]
struct RecordOut<'a> {
    v: u32,
    step: u32,
    packet_step: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    state: Option<&'a [StageState]>,
    active: Option<&'a str>,
    executor: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    packet: Option<PacketJson<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    memory: Option<CuesJson<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    context: Option<ContextJson<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    factors: Option<FactorsJson<'a>>,
    fired: Option<&'a str>,
    update: &'a UpdateRecord,
    #[serde(skip_serializing_if = "Option::is_none")]
    explanation: Option<&'a str>,
    plan_diff: &'a PlanDiff,
    executor_after: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    workflow_after: Option<&'a str>,
    #[serde(skip_serializing_if = "Annotation::is_empty")]
    annotation: &'a Annotation,
    #[serde(skip_serializing_if = "Option::is_none")]
    belief: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rules: Option<RulesChange>,
}

struct CuesJson<'a> {
    cues: &'a [MemoryCue],
    onto: &'a Ontology,
}

impl Serialize for CuesJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.cues.len()))?;
        for c in self.cues {
            seq.serialize_element(&CueRecord {
                kind: c.kind,
                step: c.step,
                stage: c.stage,
                label: c.label.map(|l| self.onto.name(l).to_string()),
                text: c.text.clone(),
            })?;
        }
        seq.end()
    }
}

/// The engine context by path, in the order of [`CtxVar::ALL`].
struct ContextJson<'a>(&'a Context);

impl Serialize for ContextJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(CtxVar::ALL.len()))?;
        for v in CtxVar::ALL {
            let value = match v.ty() {
                Type::Bool => FactorValue::Bool(self.0.get_bool(v)),
                _ => FactorValue::Num(self.0.nums[v.index()]),
            };
            map.serialize_entry(v.path(), &value)?;
        }
        map.end()
    }
}

/// The factor values by name, in the table's order.
struct FactorsJson<'a> {
    engine: &'a Engine,
    fv: &'a FactorValues,
}

impl Serialize for FactorsJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let factors = &self.engine.table.factors;
        let mut map = s.serialize_map(Some(factors.len()))?;
        for (i, f) in factors.iter().enumerate() {
            let value = match f.kind {
                FactorKind::Bool => FactorValue::Bool(self.fv.bools[i]),
                FactorKind::Num => FactorValue::Num(self.fv.nums[i]),
            };
            map.serialize_entry(&f.name, &value)?;
        }
        map.end()
    }
}

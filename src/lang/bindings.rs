//! The schema fields the runtime itself reads and writes, resolved once when
//! the schema loads into typed slot handles. The monitor publishes every one
//! of them, the engine and the checker read them through these handles, never
//! by name; a schema that lacks one (or declares it with another type) is a
//! located error at load time, not a field that is silently never published.

use super::ast::{FieldAst, SchemaAst, Span};
use super::eval::{Evidence, Val};
use super::schema::{Schema, Type};
use crate::diag::{CheckCode, Diagnostic, SourceFile};

/// A field of enum type and the variants the runtime writes, in the order
/// of the runtime's own enum (`ExecStatus`, the recovery states).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnumSlot<const N: usize> {
    /// The field's slot.
    pub slot: usize,
    /// The schema's variant index of each runtime state.
    pub variants: [u32; N],
}

impl<const N: usize> EnumSlot<N> {
    /// Whether the packet's field holds the runtime's state `state` (its
    /// index in the runtime's enum, `ExecStatus::Succeeded as usize`).
    pub fn holds(&self, ev: &Evidence, state: usize) -> bool {
        matches!(ev.slots.get(self.slot), Some(Val::Sym(v)) if *v == self.variants[state])
    }
}

impl<const N: usize> Default for EnumSlot<N> {
    fn default() -> Self {
        EnumSlot {
            slot: 0,
            variants: [0; N],
        }
    }
}

/// The anchor map and the fields of its record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AnchorSlots {
    /// The map's slot.
    pub slot: usize,
    /// The record type of one anchor.
    pub record: usize,
    /// `visible`'s index among the record's fields.
    pub visible: usize,
    /// `distance`'s index.
    pub distance: usize,
    /// `bearing`'s index.
    pub bearing: usize,
    /// `confidence`'s index.
    pub confidence: usize,
    /// `held`'s index.
    pub held: usize,
    /// How many fields the record has in all.
    pub width: usize,
}

/// The executor states the runtime reports, as `ExecStatus` orders them.
pub const EXECUTOR_STATES: [&str; 5] = ["idle", "running", "succeeded", "failed", "blocked"];
/// The recovery states the monitor reports: none, recovering, blocked.
pub const RECOVERY_STATES: [&str; 3] = ["none", "recovering", "blocked"];

/// Slot handles of every field the runtime publishes or reads. (`Default`
/// only stands in while a schema is being resolved: no schema is returned
/// before its bindings are.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Bindings {
    /// `observation`: the observation summary.
    pub observation: usize,
    /// `anchors`: the grounded objects, rooms and landmarks.
    pub anchors: AnchorSlots,
    /// `progress`: the executor's reported progress.
    pub progress: usize,
    /// `stalled_steps`: steps without measurable progress.
    pub stalled_steps: usize,
    /// `recovery`: none, recovering, blocked.
    pub recovery: EnumSlot<3>,
    /// `discoveries`: labels seen that later stages need.
    pub discoveries: usize,
    /// `uncertainty`: ambiguity of the current grounding.
    pub uncertainty: usize,
    /// `contradiction`: a live cue contradicts the remaining plan.
    pub contradiction: usize,
    /// `contradicted`: the labels contradicted.
    pub contradicted: usize,
    /// `fitness`: the executor's fitness for the active stage.
    pub fitness: usize,
    /// `executor.kind`: which executor carries the stage.
    pub executor_kind: usize,
    /// `executor.status`: the executor's own report.
    pub executor_status: EnumSlot<5>,
    /// `executor.confidence`: its self-reported confidence.
    pub executor_confidence: usize,
    /// `executor.steps`: steps since it was started.
    pub executor_steps: usize,
    /// `region`: the room-type estimate.
    pub region: usize,
    /// `region_changed`: it differs from where the stage began.
    pub region_changed: usize,
    /// `region_held`: observations it has held.
    pub region_held: usize,
    /// `place`: the room kind of the place the agent is in.
    pub place: usize,
    /// `place_held`: steps since the place was entered.
    pub place_held: usize,
    /// `place_visits`: places entered since the start.
    pub place_visits: usize,
    /// `place_changed`: the place differs from where the stage began.
    pub place_changed: usize,
    /// `place_revisited`: the place was visited before.
    pub place_revisited: usize,
    /// `place_through_door`: the place was entered through a door.
    pub place_through_door: usize,
    /// `travelled`: metres moved since the previous observation.
    pub travelled: usize,
    /// `memory.remembered`: labels in long-term memory.
    pub remembered: usize,
    /// `memory.prefix_valid`: the completed stages still hold.
    pub prefix_valid: usize,
    /// `memory.stage_failures`: failures of the active stage.
    pub stage_failures: usize,
    /// `memory.stage_steps`: steps in the active stage.
    pub stage_steps: usize,
    /// `memory.stage_transfers`: transfers within the active stage.
    pub stage_transfers: usize,
}

/// What a bound field must be.
enum Want {
    Is(Type),
    SetOfLabels,
    Enum(&'static [&'static str]),
    AnchorMap,
}

impl Want {
    fn describe(&self) -> String {
        match self {
            Want::Is(t) => match t {
                Type::Bool => "bool",
                Type::Int => "int",
                Type::Prob => "prob",
                Type::Text => "text",
                Type::Label => "label",
                Type::Executor => "executor",
                Type::Length => "length",
                Type::Angle => "angle",
                Type::Number => "number",
                _ => "?",
            }
            .to_string(),
            Want::SetOfLabels => "set<label>".into(),
            Want::Enum(vs) => format!("an enum with the variants {}", vs.join(", ")),
            Want::AnchorMap => {
                "map<label, Anchor> (Anchor: visible: bool, distance: length, bearing: angle, confidence: prob, held: int)".into()
            }
        }
    }
}

/// Resolves the bindings of a schema whose names and types already resolved.
/// `ast` gives the spans the diagnostics point at.
pub(crate) fn resolve(
    src: &SourceFile,
    ast: &SchemaAst,
    schema: &Schema,
) -> Result<Bindings, Vec<Diagnostic>> {
    let mut r = Resolver {
        src,
        ast,
        schema,
        diags: vec![],
    };
    let b = r.bindings();
    match b {
        Some(b) if r.diags.is_empty() => Ok(b),
        _ => Err(r.diags),
    }
}

struct Resolver<'a> {
    src: &'a SourceFile,
    ast: &'a SchemaAst,
    schema: &'a Schema,
    diags: Vec<Diagnostic>,
}

impl Resolver<'_> {
    fn bindings(&mut self) -> Option<Bindings> {
        use Want::{Is, SetOfLabels};
        // Every field is looked up before any `?`, so one load reports all
        // that are missing.
        let observation = self.slot("observation", Is(Type::Text));
        let anchors = self.anchors();
        let progress = self.slot("progress", Is(Type::Prob));
        let stalled_steps = self.slot("stalled_steps", Is(Type::Int));
        let recovery = self.enum_slot("recovery", &RECOVERY_STATES);
        let discoveries = self.slot("discoveries", SetOfLabels);
        let uncertainty = self.slot("uncertainty", Is(Type::Prob));
        let contradiction = self.slot("contradiction", Is(Type::Bool));
        let contradicted = self.slot("contradicted", SetOfLabels);
        let fitness = self.slot("fitness", Is(Type::Prob));
        let executor_kind = self.slot("executor.kind", Is(Type::Executor));
        let executor_status = self.enum_slot("executor.status", &EXECUTOR_STATES);
        let executor_confidence = self.slot("executor.confidence", Is(Type::Prob));
        let executor_steps = self.slot("executor.steps", Is(Type::Int));
        let region = self.slot("region", Is(Type::Label));
        let region_changed = self.slot("region_changed", Is(Type::Bool));
        let region_held = self.slot("region_held", Is(Type::Int));
        let place = self.slot("place", Is(Type::Label));
        let place_held = self.slot("place_held", Is(Type::Int));
        let place_visits = self.slot("place_visits", Is(Type::Int));
        let place_changed = self.slot("place_changed", Is(Type::Bool));
        let place_revisited = self.slot("place_revisited", Is(Type::Bool));
        let place_through_door = self.slot("place_through_door", Is(Type::Bool));
        let travelled = self.slot("travelled", Is(Type::Length));
        let remembered = self.slot("memory.remembered", SetOfLabels);
        let prefix_valid = self.slot("memory.prefix_valid", Is(Type::Bool));
        let stage_failures = self.slot("memory.stage_failures", Is(Type::Int));
        let stage_steps = self.slot("memory.stage_steps", Is(Type::Int));
        let stage_transfers = self.slot("memory.stage_transfers", Is(Type::Int));
        Some(Bindings {
            observation: observation?,
            anchors: anchors?,
            progress: progress?,
            stalled_steps: stalled_steps?,
            recovery: recovery?,
            discoveries: discoveries?,
            uncertainty: uncertainty?,
            contradiction: contradiction?,
            contradicted: contradicted?,
            fitness: fitness?,
            executor_kind: executor_kind?,
            executor_status: executor_status?,
            executor_confidence: executor_confidence?,
            executor_steps: executor_steps?,
            region: region?,
            region_changed: region_changed?,
            region_held: region_held?,
            place: place?,
            place_held: place_held?,
            place_visits: place_visits?,
            place_changed: place_changed?,
            place_revisited: place_revisited?,
            place_through_door: place_through_door?,
            travelled: travelled?,
            remembered: remembered?,
            prefix_valid: prefix_valid?,
            stage_failures: stage_failures?,
            stage_steps: stage_steps?,
            stage_transfers: stage_transfers?,
        })
    }

    /// The declaration of a dotted path, for its span.
    fn declaration(&self, path: &str) -> Option<&FieldAst> {
        let mut parts = path.split('.');
        let first = parts.next()?;
        let (top, rest): (&[FieldAst], Vec<&str>) = if first == "memory" {
            (&self.ast.memory, parts.collect())
        } else {
            (
                &self.ast.packet,
                std::iter::once(first).chain(parts).collect(),
            )
        };
        let mut fields = top;
        let mut found = None;
        for (i, name) in rest.iter().enumerate() {
            let f = fields.iter().find(|f| f.name.text == *name)?;
            found = Some(f);
            if i + 1 < rest.len() {
                let super::ast::TypeExpr::Named(record) = &f.ty else {
                    return None;
                };
                fields = &self
                    .ast
                    .records
                    .iter()
                    .find(|(n, _)| n.text == record.text)?
                    .1;
            }
        }
        found
    }

    fn missing(&mut self, path: &str, want: &Want) {
        let (block, at) = if path.starts_with("memory.") {
            ("memory", self.ast.memory_at)
        } else {
            ("packet", self.ast.packet_at)
        };
        let span = at.unwrap_or(self.ast.name.span);
        let field = path.strip_prefix("memory.").unwrap_or(path);
        self.diags.push(
            Diagnostic::error(
                CheckCode::MissingField,
                format!(
                    "the runtime needs the {block} field `{field}`, which this schema does not declare"
                ),
            )
            .at(self.src, span.start, span.len())
            .expected(format!("`{field}: {}` in the {block} block", want.describe()))
            .help("the monitor publishes it and the engine reads it; declare it (see grammar/evidence.cfs)"),
        );
    }

    fn wrong(&mut self, path: &str, want: &Want) {
        let span = self
            .declaration(path)
            .map(|f| f.ty_span)
            .unwrap_or(self.ast.name.span);
        // A path that names a record is flattened into sub-slots: no slot.
        let found = self
            .schema
            .slot(path)
            .map(|i| self.schema.slots[i].ty.describe(self.schema))
            .unwrap_or_else(|| "a record".into());
        self.diags.push(
            Diagnostic::error(
                CheckCode::BindingType,
                format!(
                    "the runtime reads `{path}` as {}, but it is declared {found}",
                    want.describe()
                ),
            )
            .at(self.src, span.start, span.len())
            .expected(want.describe()),
        );
    }

    fn slot(&mut self, path: &str, want: Want) -> Option<usize> {
        let Some(i) = self.schema.slot(path) else {
            if self.declaration(path).is_some() {
                self.wrong(path, &want);
            } else {
                self.missing(path, &want);
            }
            return None;
        };
        let ty = &self.schema.slots[i].ty;
        let ok = match &want {
            Want::Is(t) => ty == t,
            Want::SetOfLabels => matches!(ty, Type::Set(t) if **t == Type::Label),
            Want::Enum(_) => matches!(ty, Type::Enum(_)),
            Want::AnchorMap => matches!(ty, Type::Map(_)),
        };
        if ok {
            Some(i)
        } else {
            self.wrong(path, &want);
            None
        }
    }

    fn enum_slot<const N: usize>(
        &mut self,
        path: &str,
        names: &'static [&'static str; N],
    ) -> Option<EnumSlot<N>> {
        let slot = self.slot(path, Want::Enum(names))?;
        let Type::Enum(e) = self.schema.slots[slot].ty else {
            return None;
        };
        let mut variants = [0u32; N];
        let mut missing = vec![];
        for (k, name) in names.iter().enumerate() {
            match self.schema.enum_variant(e, name) {
                Some(v) => variants[k] = v as u32,
                None => missing.push(*name),
            }
        }
        if missing.is_empty() {
            return Some(EnumSlot { slot, variants });
        }
        let decl = &self.schema.enums[e].name;
        let span = self
            .ast
            .enums
            .iter()
            .find(|(n, _)| n.text == *decl)
            .map(|(n, _)| n.span)
            .unwrap_or(self.ast.name.span);
        self.diags.push(
            Diagnostic::error(
                CheckCode::MissingVariant,
                format!(
                    "`{path}` is of enum `{decl}`, which lacks the variant(s) {} the runtime reports",
                    missing.join(", ")
                ),
            )
            .at(self.src, span.start, span.len())
            .expected(format!("`enum {decl} {{ {} }}`", names.join(", "))),
        );
        None
    }

    fn anchors(&mut self) -> Option<AnchorSlots> {
        let slot = self.slot("anchors", Want::AnchorMap)?;
        let Type::Map(record) = self.schema.slots[slot].ty else {
            return None;
        };
        let rec = &self.schema.records[record];
        let want = [
            ("visible", Type::Bool),
            ("distance", Type::Length),
            ("bearing", Type::Angle),
            ("confidence", Type::Prob),
            ("held", Type::Int),
        ];
        let mut idx = [0usize; 5];
        let mut bad = vec![];
        for (k, (name, ty)) in want.iter().enumerate() {
            match rec.fields.iter().position(|f| f.name == *name) {
                Some(i) if rec.fields[i].ty == *ty => idx[k] = i,
                _ => bad.push(format!("{name}: {}", ty.describe(self.schema))),
            }
        }
        if bad.is_empty() {
            return Some(AnchorSlots {
                slot,
                record,
                visible: idx[0],
                distance: idx[1],
                bearing: idx[2],
                confidence: idx[3],
                held: idx[4],
                width: rec.fields.len(),
            });
        }
        let span: Span = self
            .ast
            .records
            .iter()
            .find(|(n, _)| n.text == rec.name)
            .map(|(n, _)| n.span)
            .unwrap_or(self.ast.name.span);
        self.diags.push(
            Diagnostic::error(
                CheckCode::BindingType,
                format!(
                    "the anchor record `{}` lacks what the runtime writes: {}",
                    rec.name,
                    bad.join(", ")
                ),
            )
            .at(self.src, span.start, span.len())
            .expected(Want::AnchorMap.describe()),
        );
        None
    }
}

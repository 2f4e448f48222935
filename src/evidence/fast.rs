//! The fast path for reading evidence: serde straight into the slot-indexed
//! packet, no syntax tree and no source positions. It accepts exactly what
//! the positioned reader accepts and produces the same packet; on anything
//! it does not accept it gives up, and the positioned reader runs to say
//! where and why (see [`super::from_str`]).

use crate::lang::eval::{AnchorEntry, Evidence, Val};
use crate::lang::schema::{FieldDecl, Schema, Type};
use crate::ontology::Ontology;
use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use std::fmt;

/// The schema's fields with their slot indices resolved once (paths are
/// not formatted per packet).
#[derive(Debug)]
pub struct Plan {
    packet: Vec<PlanField>,
    memory: Vec<PlanField>,
}

#[derive(Debug)]
struct PlanField {
    name: String,
    kind: PlanKind,
}

#[derive(Debug)]
enum PlanKind {
    /// A value stored in a slot (`None`: declared but not flattened).
    Value {
        ty: Type,
        slot: Option<usize>,
    },
    Record(Vec<PlanField>),
}

impl Plan {
    pub fn new(schema: &Schema) -> Plan {
        Plan {
            packet: fields(schema, &schema.packet, ""),
            memory: fields(schema, &schema.memory, "memory."),
        }
    }
}

fn fields(schema: &Schema, decls: &[FieldDecl], prefix: &str) -> Vec<PlanField> {
    decls
        .iter()
        .map(|f| {
            let path = format!("{prefix}{}", f.name);
            let kind = match &f.ty {
                Type::Record(r) => PlanKind::Record(fields(
                    schema,
                    &schema.records[*r].fields,
                    &format!("{path}."),
                )),
                ty => PlanKind::Value {
                    ty: ty.clone(),
                    slot: schema.slot(&path),
                },
            };
            PlanField {
                name: f.name.clone(),
                kind,
            }
        })
        .collect()
}

/// The packet, or `None` when the text is not a packet this path accepts.
pub fn parse(text: &str, plan: &Plan, schema: &Schema, onto: &Ontology) -> Option<Evidence> {
    let mut ev = Evidence::empty(schema.slots.len());
    let mut de = serde_json::Deserializer::from_str(text);
    let cx = Cx { schema, onto };
    Object {
        cx: &cx,
        fields: &plan.packet,
        memory: Some(&plan.memory),
        ev: &mut ev,
    }
    .deserialize(&mut de)
    .ok()?;
    de.end().ok()?;
    Some(ev)
}

struct Cx<'a> {
    schema: &'a Schema,
    onto: &'a Ontology,
}

/// Any refusal: the positioned reader will explain it.
fn no<E: de::Error>() -> E {
    E::custom("not on the fast path")
}

struct Object<'a, 'b> {
    cx: &'a Cx<'a>,
    fields: &'a [PlanField],
    /// The top level also holds the memory cues.
    memory: Option<&'a [PlanField]>,
    ev: &'b mut Evidence,
}

impl<'de> DeserializeSeed<'de> for Object<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for Object<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let Object {
            cx,
            fields,
            memory,
            ev,
        } = self;
        while let Some(key) = map.next_key_seed(Key { fields, memory })? {
            match key {
                Found::Memory(mem) => map.next_value_seed(Object {
                    cx,
                    fields: mem,
                    memory: None,
                    ev: &mut *ev,
                })?,
                Found::Field(f) => match &f.kind {
                    PlanKind::Record(sub) => map.next_value_seed(Object {
                        cx,
                        fields: sub,
                        memory: None,
                        ev: &mut *ev,
                    })?,
                    PlanKind::Value { ty, slot } => {
                        let v = map.next_value_seed(Value { cx, ty })?;
                        if let Some(slot) = slot {
                            ev.slots[*slot] = v;
                        }
                    }
                },
            }
        }
        Ok(())
    }
}

enum Found<'a> {
    Field(&'a PlanField),
    Memory(&'a [PlanField]),
}

/// Resolves a key to its field without allocating; unknown keys refuse.
struct Key<'a> {
    fields: &'a [PlanField],
    memory: Option<&'a [PlanField]>,
}

impl<'de, 'a> DeserializeSeed<'de> for Key<'a> {
    type Value = Found<'a>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Found<'a>, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de, 'a> Visitor<'de> for Key<'a> {
    type Value = Found<'a>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a field name")
    }
    fn visit_str<E: de::Error>(self, k: &str) -> Result<Found<'a>, E> {
        if let (Some(m), "memory") = (self.memory, k) {
            return Ok(Found::Memory(m));
        }
        self.fields
            .iter()
            .find(|f| f.name == k)
            .map(Found::Field)
            .ok_or_else(no)
    }
}

/// One value of a declared type.
struct Value<'a> {
    cx: &'a Cx<'a>,
    ty: &'a Type,
}

impl<'de> DeserializeSeed<'de> for Value<'_> {
    type Value = Val;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Val, D::Error> {
        d.deserialize_any(self)
    }
}

impl Value<'_> {
    fn number<E: de::Error>(&self, n: f64) -> Result<Val, E> {
        match self.ty {
            Type::Int if n.fract() == 0.0 => Ok(Val::Num(n)),
            Type::Prob if (0.0..=1.0).contains(&n) => Ok(Val::Num(n)),
            Type::Length if n >= 0.0 => Ok(Val::Num(n)),
            Type::Number | Type::Angle => Ok(Val::Num(n)),
            _ => Err(no()),
        }
    }

    fn symbol(&self, ty: &Type, s: &str) -> Option<u32> {
        let schema = self.cx.schema;
        match ty {
            Type::Label => self.cx.onto.lookup(s),
            Type::Executor => schema.executor(s).map(|i| i as u32),
            Type::Enum(e) => schema.enum_variant(*e, s).map(|i| i as u32),
            _ => None,
        }
    }
}

impl<'de> Visitor<'de> for Value<'_> {
    type Value = Val;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an evidence value")
    }
    fn visit_unit<E: de::Error>(self) -> Result<Val, E> {
        Ok(Val::Absent)
    }
    fn visit_bool<E: de::Error>(self, b: bool) -> Result<Val, E> {
        match self.ty {
            Type::Bool => Ok(Val::Bool(b)),
            _ => Err(no()),
        }
    }
    fn visit_u64<E: de::Error>(self, n: u64) -> Result<Val, E> {
        self.number(n as f64)
    }
    fn visit_i64<E: de::Error>(self, n: i64) -> Result<Val, E> {
        self.number(n as f64)
    }
    fn visit_f64<E: de::Error>(self, n: f64) -> Result<Val, E> {
        self.number(n)
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Val, E> {
        match self.ty {
            Type::Text => Ok(Val::Text(s.to_string())),
            Type::Label | Type::Executor | Type::Enum(_) => {
                self.symbol(self.ty, s).map(Val::Sym).ok_or_else(no)
            }
            _ => Err(no()),
        }
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Val, A::Error> {
        let Type::Set(elem) = self.ty else {
            return Err(no());
        };
        let mut out: Vec<u32> = vec![];
        while let Some(name) = seq.next_element_seed(Name)? {
            let id = self.symbol(elem, &name).ok_or_else(no)?;
            if !out.contains(&id) {
                out.push(id);
            }
        }
        out.sort_unstable();
        Ok(Val::Set(out))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Val, A::Error> {
        let Type::Map(rec) = self.ty else {
            return Err(no());
        };
        let fields = &self.cx.schema.records[*rec].fields;
        let mut out: Vec<AnchorEntry> = vec![];
        while let Some(key) = map.next_key_seed(Name)? {
            let label = self.cx.onto.lookup(&key).ok_or_else(no)?;
            let vals = map.next_value_seed(Record {
                cx: self.cx,
                fields,
            })?;
            super::merge_anchor(&mut out, label, vals);
        }
        out.sort_by_key(|e| e.label);
        Ok(Val::Map(out))
    }
}

/// A string, borrowed from the input where it has no escapes.
struct Name;

impl<'de> DeserializeSeed<'de> for Name {
    type Value = std::borrow::Cow<'de, str>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for Name {
    type Value = std::borrow::Cow<'de, str>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a name")
    }
    fn visit_borrowed_str<E: de::Error>(self, s: &'de str) -> Result<Self::Value, E> {
        Ok(s.into())
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Self::Value, E> {
        Ok(s.to_string().into())
    }
}

/// The fields of one map entry (an anchor), in record order.
struct Record<'a> {
    cx: &'a Cx<'a>,
    fields: &'a [FieldDecl],
}

impl<'de> DeserializeSeed<'de> for Record<'_> {
    type Value = Vec<Val>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Vec<Val>, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for Record<'_> {
    type Value = Vec<Val>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an anchor object")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Vec<Val>, A::Error> {
        let mut vals = vec![Val::Absent; self.fields.len()];
        while let Some(key) = map.next_key_seed(Name)? {
            let i = self
                .fields
                .iter()
                .position(|f| f.name == key)
                .ok_or_else(no)?;
            vals[i] = map.next_value_seed(Value {
                cx: self.cx,
                ty: &self.fields[i].ty,
            })?;
        }
        Ok(vals)
    }
}

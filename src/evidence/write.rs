//! Evidence back to JSON, straight from the slots: one serialisation that
//! the trace writer sends to its buffer and [`super::to_json`] to a value.

use crate::lang::{Evidence, Val};
use crate::lang::{FieldDecl, Schema, Type};
use crate::ontology::Ontology;
use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use serde::Serialize;

/// The packet in its JSON form, serialised from the slots (records nest by
/// path, absent fields are left out): the trace writer serialises it
/// straight into its line, [`super::to_json`] into a value. Slots of one record are
/// contiguous (the schema flattens records depth first), so nesting
/// follows the path prefixes of consecutive present slots.
pub struct PacketJson<'a> {
    /// The packet.
    pub ev: &'a Evidence,
    /// The schema its slots were laid out by.
    pub schema: &'a Schema,
    /// Names the label ids in anchors and symbols.
    pub onto: &'a Ontology,
    /// Each slot's path, split at its dots ([`slot_paths`]).
    pub paths: &'a [Vec<String>],
}

/// Each slot's path split at its dots: computed once by a writer of many
/// packets.
pub fn slot_paths(schema: &Schema) -> Vec<Vec<String>> {
    schema
        .slots
        .iter()
        .map(|s| s.path.split('.').map(str::to_string).collect())
        .collect()
}

impl Serialize for PacketJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let present: Vec<usize> = (0..self.schema.slots.len())
            .filter(|&i| !matches!(self.ev.slots.get(i), None | Some(Val::Absent)))
            .collect();
        Level {
            packet: self,
            slots: &present,
            depth: 0,
        }
        .serialize(s)
    }
}

/// The present slots sharing the first `depth` parts of their paths,
/// written as one object.
struct Level<'a> {
    packet: &'a PacketJson<'a>,
    slots: &'a [usize],
    depth: usize,
}

impl Level<'_> {
    fn part(&self, slot: usize) -> &str {
        self.packet.paths[slot]
            .get(self.depth)
            .map_or("", String::as_str)
    }
    fn is_leaf(&self, slot: usize) -> bool {
        self.packet.paths[slot].len() == self.depth + 1
    }
}

impl Serialize for Level<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        let mut i = 0;
        while i < self.slots.len() {
            let slot = self.slots[i];
            let key = self.part(slot);
            if self.is_leaf(slot) {
                let p = self.packet;
                let ty = &p.schema.slots[slot].ty;
                map.serialize_entry(
                    key,
                    &ValJson {
                        v: &p.ev.slots[slot],
                        ty,
                        p,
                    },
                )?;
                i += 1;
            } else {
                let end = i + self.slots[i..]
                    .iter()
                    .take_while(|&&o| !self.is_leaf(o) && self.part(o) == key)
                    .count();
                map.serialize_entry(
                    key,
                    &Level {
                        packet: self.packet,
                        slots: &self.slots[i..end],
                        depth: self.depth + 1,
                    },
                )?;
                i = end;
            }
        }
        map.end()
    }
}

struct ValJson<'a> {
    v: &'a Val,
    ty: &'a Type,
    p: &'a PacketJson<'a>,
}

impl ValJson<'_> {
    fn sym(&self, s: u32, ty: &Type) -> &str {
        let schema = self.p.schema;
        match ty {
            Type::Label => self.p.onto.name(s),
            Type::Executor => schema
                .executors
                .get(s as usize)
                .map_or("", |e| e.name.as_str()),
            Type::Enum(e) => schema.enums[*e]
                .variants
                .get(s as usize)
                .map_or("", String::as_str),
            _ => "",
        }
    }
}

impl Serialize for ValJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match (self.v, self.ty) {
            (Val::Absent, _) => s.serialize_none(),
            (Val::Bool(b), _) => s.serialize_bool(*b),
            (Val::Num(n), Type::Int) => s.serialize_i64(*n as i64),
            // As `json!(f64)`: a non-finite number is null.
            (Val::Num(n), _) if n.is_finite() => s.serialize_f64(*n),
            (Val::Num(_), _) => s.serialize_none(),
            (Val::Sym(v), Type::Executor | Type::Label | Type::Enum(_)) => {
                s.serialize_str(self.sym(*v, self.ty))
            }
            (Val::Sym(v), _) => s.serialize_str(&v.to_string()),
            (Val::Text(t), _) => s.serialize_str(t),
            (Val::Set(items), Type::Set(elem)) => {
                let mut seq = s.serialize_seq(Some(items.len()))?;
                for i in items {
                    seq.serialize_element(self.sym(*i, elem))?;
                }
                seq.end()
            }
            (Val::Map(entries), Type::Map(rec)) => {
                let fields = &self.p.schema.records[*rec].fields;
                let mut map = s.serialize_map(Some(entries.len()))?;
                for e in entries {
                    map.serialize_entry(
                        self.p.onto.name(e.label),
                        &EntryJson {
                            fields,
                            vals: &e.fields,
                            p: self.p,
                        },
                    )?;
                }
                map.end()
            }
            _ => s.serialize_none(),
        }
    }
}

struct EntryJson<'a> {
    fields: &'a [FieldDecl],
    vals: &'a [Val],
    p: &'a PacketJson<'a>,
}

impl Serialize for EntryJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        for (f, v) in self.fields.iter().zip(self.vals) {
            if !matches!(v, Val::Absent) {
                map.serialize_entry(
                    &f.name,
                    &ValJson {
                        v,
                        ty: &f.ty,
                        p: self.p,
                    },
                )?;
            }
        }
        map.end()
    }
}

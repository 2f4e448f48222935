//! Evidence packets as JSON: reading (validated against the schema, with
//! positioned errors) and writing (names, not ids, for traces and humans).

use crate::diag::{did_you_mean, Diagnostic, EvidenceCode, Sink, SourceFile};
use crate::json::{self, JKind, JNode};
use crate::lang::{AnchorEntry, Evidence, Val};
use crate::lang::{FieldDecl, Schema, Type};
use crate::ontology::Ontology;
use serde_json::Value;

pub(crate) mod fast;
pub mod write;

/// Reads a packet file (at most [`crate::limits::MAX_PACKET_BYTES`]).
pub fn read(
    path: &std::path::Path,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Evidence, Vec<Diagnostic>> {
    let src =
        SourceFile::read_limited(path, crate::limits::MAX_PACKET_BYTES).map_err(|d| vec![d])?;
    from_source(&src, schema, onto)
}

/// A packet from JSON text. Valid packets take the fast path (one scan of the
/// bytes straight into the slots); only when it refuses is the text read
/// again with source positions, to read what it leaves or to say where and
/// why the packet is wrong.
pub fn from_str(
    name: &str,
    text: &str,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Evidence, Vec<Diagnostic>> {
    match fast::parse(text, schema, onto) {
        Some(ev) => Ok(ev),
        None => positioned(&SourceFile::new(name, text), schema, onto),
    }
}

/// [`from_str`] for a loaded source.
pub fn from_source(
    src: &SourceFile,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Evidence, Vec<Diagnostic>> {
    match fast::parse(&src.text, schema, onto) {
        Some(ev) => Ok(ev),
        None => positioned(src, schema, onto),
    }
}

/// The positioned reader alone: every error located, the reference the fast
/// path is tested against.
pub fn positioned(
    src: &SourceFile,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Evidence, Vec<Diagnostic>> {
    let root = json::parse(src).map_err(|d| vec![d])?;
    from_node(src, &root, schema, onto)
}

/// An evidence packet from JSON already parsed (`root`), read against the
/// schema's fields; errors are located in `src`.
pub fn from_node(
    src: &SourceFile,
    root: &JNode,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Evidence, Vec<Diagnostic>> {
    let mut r = Reader {
        src,
        schema,
        onto,
        diags: Sink::default(),
        ev: Evidence::empty(schema.slots.len()),
    };
    r.object(root, &schema.packet, "", true);
    if r.diags.is_empty() {
        Ok(r.ev)
    } else {
        Err(r.diags.finish())
    }
}

struct Reader<'a> {
    src: &'a SourceFile,
    schema: &'a Schema,
    onto: &'a Ontology,
    diags: Sink,
    ev: Evidence,
}

impl Reader<'_> {
    fn err(
        &mut self,
        node_span: crate::lang::Span,
        code: EvidenceCode,
        msg: String,
        expected: String,
    ) {
        self.diags.push(
            Diagnostic::error(code, msg)
                .at(self.src, node_span.start, node_span.len().min(40))
                .expected(expected),
        );
    }

    fn object(&mut self, node: &JNode, fields: &[FieldDecl], prefix: &str, top: bool) {
        let JKind::Obj(entries) = &node.kind else {
            let what = if top {
                "an evidence packet"
            } else {
                "a record"
            };
            self.err(
                node.span,
                EvidenceCode::Evidence,
                format!("expected {what}, found {}", node.kind_name()),
                "a JSON object".into(),
            );
            return;
        };
        for (key, kspan, value) in entries {
            if top && key == "memory" {
                let mem = self.schema.memory.clone();
                self.object(value, &mem, "memory.", false);
                continue;
            }
            match fields.iter().find(|f| &f.name == key) {
                Some(f) => {
                    let path = format!("{prefix}{}", f.name);
                    if let Type::Record(r) = &f.ty {
                        let sub = self.schema.records[*r].fields.clone();
                        self.object(value, &sub, &format!("{path}."), false);
                    } else {
                        let v = self.value(value, &f.ty, &path);
                        if let (Some(v), Some(slot)) = (v, self.schema.slot(&path)) {
                            self.ev.slots[slot] = v;
                        }
                    }
                }
                None => {
                    let mut names: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
                    if top {
                        names.push("memory");
                    }
                    let help = did_you_mean(key, names.iter().copied());
                    self.diags.push(
                        Diagnostic::error(
                            EvidenceCode::UnknownField,
                            format!("unknown evidence field `{prefix}{key}`"),
                        )
                        .at(self.src, kspan.start, kspan.len())
                        .expected(format!("one of {}", names.join(", ")))
                        .maybe_help(help),
                    );
                }
            }
        }
    }

    // Kept whole: one match over the schema's types, an arm per type.
    fn value(&mut self, node: &JNode, ty: &Type, path: &str) -> Option<Val> {
        let want = ty.describe(self.schema);
        let mismatch = |r: &mut Self| {
            r.err(
                node.span,
                EvidenceCode::EvidenceType,
                format!("`{path}` must be a {want}, found {}", node.kind_name()),
                format!("a {want}"),
            );
            None
        };
        match (ty, &node.kind) {
            (_, JKind::Null) => Some(Val::Absent),
            (Type::Bool, JKind::Bool(b)) => Some(Val::Bool(*b)),
            (Type::Int, JKind::Num(n)) if n.fract() == 0.0 => Some(Val::Num(*n)),
            (Type::Prob, JKind::Num(n)) => {
                if (0.0..=1.0).contains(n) {
                    Some(Val::Num(*n))
                } else {
                    self.err(
                        node.span,
                        EvidenceCode::Range,
                        format!("`{path}` = {n} is not a probability"),
                        "a number between 0 and 1".into(),
                    );
                    None
                }
            }
            (Type::Length, JKind::Num(n)) if *n < 0.0 => {
                self.err(
                    node.span,
                    EvidenceCode::Range,
                    format!("`{path}` = {n} is a negative distance"),
                    "metres, 0 or more".into(),
                );
                None
            }
            (Type::Number | Type::Length | Type::Angle, JKind::Num(n)) => Some(Val::Num(*n)),
            (Type::Text, JKind::Str(s)) => Some(Val::Text(s.clone())),
            (Type::Label | Type::Executor | Type::Enum(_), JKind::Str(s)) => {
                self.symbol(node, ty, s, path).map(Val::Sym)
            }
            (Type::Set(elem), JKind::Arr(items)) => {
                let mut out = vec![];
                for it in items {
                    match &it.kind {
                        JKind::Str(s) => {
                            if let Some(id) = self.symbol(it, elem, s, path) {
                                if !out.contains(&id) {
                                    out.push(id);
                                }
                            }
                        }
                        _ => {
                            self.err(
                                it.span,
                                EvidenceCode::EvidenceType,
                                format!(
                                    "entries of `{path}` must be names, found {}",
                                    it.kind_name()
                                ),
                                format!("a {} name", elem.describe(self.schema)),
                            );
                        }
                    }
                }
                out.sort_unstable();
                Some(Val::Set(out))
            }
            (Type::Map(rec), JKind::Obj(entries)) => {
                let fields = self.schema.records[*rec].fields.clone();
                let mut out: Vec<AnchorEntry> = vec![];
                for (key, kspan, v) in entries {
                    let Some(label) = self.onto.lookup(key) else {
                        // A recorder writing raw detector classes can send
                        // thousands: past the cap, count them, search no hints.
                        if !self.diags.wants(EvidenceCode::UnknownLabel) {
                            self.diags.count_dropped(EvidenceCode::UnknownLabel);
                            continue;
                        }
                        let help = if self.diags.wants_hint(EvidenceCode::UnknownLabel) {
                            self.onto.suggest(key)
                        } else {
                            None
                        };
                        self.diags.push(
                            Diagnostic::error(
                                EvidenceCode::UnknownLabel,
                                format!("unknown label `{key}` in `{path}`"),
                            )
                            .at(self.src, kspan.start, kspan.len())
                            .expected("a class of the label ontology")
                            .maybe_help(help),
                        );
                        continue;
                    };
                    let mut vals = crate::lang::eval::absent(fields.len());
                    match &v.kind {
                        JKind::Obj(fs) => {
                            for (fk, fspan, fv) in fs {
                                match fields.iter().position(|f| &f.name == fk) {
                                    Some(i) => {
                                        let sub = format!("{path}.{key}.{fk}");
                                        if let Some(x) = self.value(fv, &fields[i].ty, &sub) {
                                            vals[i] = x;
                                        }
                                    }
                                    None => {
                                        let names: Vec<&str> =
                                            fields.iter().map(|f| f.name.as_str()).collect();
                                        let help = did_you_mean(fk, names.iter().copied());
                                        self.diags.push(
                                            Diagnostic::error(
                                                EvidenceCode::UnknownField,
                                                format!("unknown anchor field `{fk}`"),
                                            )
                                            .at(self.src, fspan.start, fspan.len())
                                            .expected(format!("one of {}", names.join(", ")))
                                            .maybe_help(help),
                                        );
                                    }
                                }
                            }
                        }
                        _ => {
                            self.err(
                                v.span,
                                EvidenceCode::EvidenceType,
                                format!(
                                    "anchor `{key}` must be an object, found {}",
                                    v.kind_name()
                                ),
                                "an object such as {\"visible\": true, \"distance\": 2.0}".into(),
                            );
                            continue;
                        }
                    }
                    merge_anchor(&mut out, label, vals);
                }
                out.sort_by_key(|e| e.label);
                Some(Val::Map(out))
            }
            _ => mismatch(self),
        }
    }

    fn symbol(&mut self, node: &JNode, ty: &Type, s: &str, path: &str) -> Option<u32> {
        let found = match ty {
            Type::Label => self.onto.lookup(s),
            Type::Executor => self.schema.executor(s).map(|i| i as u32),
            Type::Enum(e) => self.schema.enum_variant(*e, s).map(|i| i as u32),
            _ => None,
        };
        if found.is_none() {
            if !self.diags.wants(EvidenceCode::UnknownValue) {
                self.diags.count_dropped(EvidenceCode::UnknownValue);
                return None;
            }
            let hint = self.diags.wants_hint(EvidenceCode::UnknownValue);
            let (expected, help) = match ty {
                Type::Label => (
                    "a class of the label ontology".to_string(),
                    if hint { self.onto.suggest(s) } else { None },
                ),
                Type::Executor => (
                    "an executor declared in the schema".to_string(),
                    did_you_mean(s, self.schema.executors.iter().map(|e| e.name.as_str())),
                ),
                Type::Enum(e) => {
                    let d = &self.schema.enums[*e];
                    (
                        format!("one of {}", d.variants.join(", ")),
                        did_you_mean(s, d.variants.iter().map(String::as_str)),
                    )
                }
                _ => ("a name".to_string(), None),
            };
            self.diags.push(
                Diagnostic::error(
                    EvidenceCode::UnknownValue,
                    format!(
                        "`{s}` is not a valid {} for `{path}`",
                        ty.describe(self.schema)
                    ),
                )
                .at(self.src, node.span.start, node.span.len())
                .expected(expected)
                .maybe_help(help),
            );
        }
        found
    }
}

/// A map entry into a packet's anchors: a label given twice keeps its first
/// place and its last fields (JSON objects: the last key wins).
fn merge_anchor(out: &mut Vec<AnchorEntry>, label: u32, fields: Vec<Val>) {
    match out.iter_mut().find(|e| e.label == label) {
        Some(e) => e.fields = fields,
        None => out.push(AnchorEntry { label, fields }),
    }
}

/// Evidence back to JSON with names; the inverse of [`from_source`].
pub fn to_json(ev: &Evidence, schema: &Schema, onto: &Ontology) -> Value {
    let paths = write::slot_paths(schema);
    let packet = write::PacketJson {
        ev,
        schema,
        onto,
        paths: &paths,
    };
    // Serialising into a value fails only on a map key that is not a
    // string; every key here is a field or label name.
    serde_json::to_value(packet).unwrap_or(Value::Null)
}

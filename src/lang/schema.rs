//! The evidence schema: the typed fields of an evidence packet
//! `E = <o, a, p, r, d, u, q>` plus executor status, region and the memory
//! cues the monitor attaches. Rules and contracts are type-checked against it,
//! and evidence JSON is validated against it.
//!
//! Fields are flattened into *slots* (`executor.status` is one slot) so the
//! compiled evaluator reads evidence by index, never by name.

use super::ast::*;
use super::bindings::Bindings;
use super::parse::parse_schema;
use crate::diag::{did_you_mean, CheckCode, Diagnostic, SourceFile};
use serde::Serialize;

/// The type of a schema field or a DSL expression.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum Type {
    /// A truth value.
    Bool,
    /// A whole number (counts, steps).
    Int,
    /// Any number.
    Number,
    /// A number in [0, 1].
    Prob,
    /// Metres.
    Length,
    /// Degrees.
    Angle,
    /// Free text (never compared, shown).
    Text,
    /// A class of the label ontology.
    Label,
    /// One of the executors declared in the schema.
    Executor,
    /// One of a declared enum's variants (enum index).
    Enum(usize),
    /// A set of values (`set<label>`).
    Set(Box<Type>),
    /// `map<label, Record>`: record index.
    Map(usize),
    /// A record (record index); its fields are slots of their own.
    Record(usize),
}

impl Type {
    /// Compares with numbers (`<`, `>=`) and takes numeric thresholds.
    pub fn is_numeric(&self) -> bool {
        matches!(
            self,
            Type::Int | Type::Number | Type::Prob | Type::Length | Type::Angle
        )
    }

    /// Symbolic types compare with `==`/`!=` against bare identifiers.
    pub fn is_symbolic(&self) -> bool {
        matches!(self, Type::Label | Type::Executor | Type::Enum(_))
    }

    /// The type as the schema language writes it (`prob`, `set<label>`).
    pub fn describe(&self, schema: &Schema) -> String {
        match self {
            Type::Bool => "bool".into(),
            Type::Int => "int".into(),
            Type::Number => "number".into(),
            Type::Prob => "prob".into(),
            Type::Length => "length".into(),
            Type::Angle => "angle".into(),
            Type::Text => "text".into(),
            Type::Label => "label".into(),
            Type::Executor => "executor".into(),
            Type::Enum(i) => schema.enums[*i].name.clone(),
            Type::Set(t) => format!("set<{}>", t.describe(schema)),
            Type::Map(r) => format!("map<label, {}>", schema.records[*r].name),
            Type::Record(r) => schema.records[*r].name.clone(),
        }
    }
}

/// A declared enum.
#[derive(Debug, Clone, Serialize)]
pub struct EnumDecl {
    /// Its name (`ExecutorStatus`).
    pub name: String,
    /// Its variants, in declaration order.
    pub variants: Vec<String>,
}

/// A declared field, its type resolved.
#[derive(Debug, Clone, Serialize)]
pub struct FieldDecl {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: Type,
    /// The packet component it belongs to ([`PACKET_TAGS`]).
    pub tag: Option<String>,
    /// Its doc string.
    pub doc: Option<String>,
}

/// A declared record type.
#[derive(Debug, Clone, Serialize)]
pub struct RecordDecl {
    /// Its name (`Anchor`).
    pub name: String,
    /// Its fields, in declaration order.
    pub fields: Vec<FieldDecl>,
}

/// An executor of the schema's `executors { … }` block: the one list of
/// executor names contracts, rules and both worlds use.
#[derive(Debug, Clone, Serialize)]
pub struct ExecutorDecl {
    /// Its name (`route_nav`).
    pub name: String,
    /// The part it plays, if declared: what the offline instantiator names
    /// it for and what a world builds for it.
    pub role: Option<ExecutorRole>,
    /// The prior probability that a report of this executor is true (its
    /// claims of success and its "still walking"): the stage belief weighs
    /// its reports by it and the trust model starts from it
    /// (`docs/belief.md`). [`DEFAULT_RELIABILITY`] when not declared.
    pub reliability: f64,
    /// What it does.
    pub doc: Option<String>,
}

/// The reliability of an executor the schema declares none for: a claim of
/// success doubles the odds that its stage is done, as the stage belief
/// read every claim before executors had reliabilities (`report_hit` 0.6
/// against `report_false` 0.3).
pub const DEFAULT_RELIABILITY: f64 = 2.0 / 3.0;

/// The part an executor plays in a task, as the paper splits them (written
/// after its name: `route_nav: route "..."`). The instantiator chooses
/// carriers by role, never by name, so a schema may call its executors
/// anything.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExecutorRole {
    /// Route-scale navigation towards a door, room or landmark.
    Route,
    /// Room-scale search for an object.
    Search,
    /// The precise final approach to a visible target.
    Approach,
}

impl ExecutorRole {
    /// Every role, in the order the schema language lists them.
    pub const ALL: [ExecutorRole; 3] = [
        ExecutorRole::Route,
        ExecutorRole::Search,
        ExecutorRole::Approach,
    ];

    /// The role as written in a schema.
    pub const fn name(self) -> &'static str {
        match self {
            ExecutorRole::Route => "route",
            ExecutorRole::Search => "search",
            ExecutorRole::Approach => "approach",
        }
    }

    /// The role written `name`, if there is one.
    pub fn parse(name: &str) -> Option<ExecutorRole> {
        ExecutorRole::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// One flattened, scalar-or-collection evidence value.
#[derive(Debug, Clone, Serialize)]
pub struct Slot {
    /// Dotted path, e.g. `executor.status`, `memory.prefix_valid`.
    pub path: String,
    /// Its type (never a record: records are flattened).
    pub ty: Type,
    /// Its field's packet component.
    pub tag: Option<String>,
    /// Its field's doc string.
    pub doc: Option<String>,
}

/// The evidence schema, checked: types, executors, the packet's and
/// memory's fields, and their slots.
#[derive(Debug, Clone, Serialize)]
pub struct Schema {
    /// The name after `schema`.
    pub name: String,
    /// Its `version`.
    pub version: u32,
    /// Declared enums.
    pub enums: Vec<EnumDecl>,
    /// Declared records.
    pub records: Vec<RecordDecl>,
    /// Declared executors, in order (contracts' carriers index them).
    pub executors: Vec<ExecutorDecl>,
    /// Top-level packet fields as declared (records not flattened).
    pub packet: Vec<FieldDecl>,
    /// The memory cues' fields (read as `memory.*`).
    pub memory: Vec<FieldDecl>,
    /// Every field flattened, packet first, then memory.
    pub slots: Vec<Slot>,
    /// The fields the runtime publishes and reads, resolved once.
    #[serde(skip)]
    pub bindings: Bindings,
    /// The declared fields as a tree with their slots resolved, for readers
    /// that walk a packet's keys (paths are not formatted per packet).
    #[serde(skip)]
    pub fields: FieldTree,
}

/// The packet's and memory's fields, each with its slot or its record's
/// fields: what a reader needs to place a key's value without formatting a
/// path.
#[derive(Debug, Clone, Default)]
pub struct FieldTree {
    /// The packet's top-level fields.
    pub packet: Vec<FieldNode>,
    /// The memory's fields.
    pub memory: Vec<FieldNode>,
}

/// A field of the tree: its key and what it holds.
#[derive(Debug, Clone)]
pub struct FieldNode {
    /// The JSON key.
    pub name: String,
    /// A value's slot, or a record's fields.
    pub kind: FieldKind,
}

/// What a field of the tree holds.
#[derive(Debug, Clone)]
pub enum FieldKind {
    /// A value stored in a slot.
    Value {
        /// Its type.
        ty: Type,
        /// Its slot.
        slot: usize,
    },
    /// A record, read field by field into its own slots.
    Record(Vec<FieldNode>),
}

/// Flattens the declared fields into slots and the tree that points at them,
/// in one walk so the two cannot disagree on an index.
fn lay_out(schema: &Schema) -> (Vec<Slot>, FieldTree) {
    let mut slots = vec![];
    let packet = lay_out_fields(schema, &schema.packet, "", &mut slots);
    let memory = lay_out_fields(schema, &schema.memory, "memory.", &mut slots);
    (slots, FieldTree { packet, memory })
}

fn lay_out_fields(
    schema: &Schema,
    decls: &[FieldDecl],
    prefix: &str,
    slots: &mut Vec<Slot>,
) -> Vec<FieldNode> {
    decls
        .iter()
        .map(|f| {
            let path = format!("{prefix}{}", f.name);
            let kind = match &f.ty {
                Type::Record(r) => FieldKind::Record(lay_out_fields(
                    schema,
                    &schema.records[*r].fields,
                    &format!("{path}."),
                    slots,
                )),
                ty => {
                    slots.push(Slot {
                        path,
                        ty: ty.clone(),
                        tag: f.tag.clone(),
                        doc: f.doc.clone(),
                    });
                    FieldKind::Value {
                        ty: ty.clone(),
                        slot: slots.len() - 1,
                    }
                }
            };
            FieldNode {
                name: f.name.clone(),
                kind,
            }
        })
        .collect()
}

/// The packet components of the paper, `<o, a, p, r, d, u, q>`.
pub const PACKET_TAGS: [&str; 7] = ["o", "a", "p", "r", "d", "u", "q"];

impl Schema {
    /// Reads and checks a schema file.
    pub fn load(path: &std::path::Path) -> Result<Schema, Vec<Diagnostic>> {
        let src = SourceFile::read(path).map_err(|d| vec![d])?;
        Schema::from_source(&src)
    }

    /// Parses and checks schema text already read, bindings included;
    /// every error found is returned, located in `src`.
    pub fn from_source(src: &SourceFile) -> Result<Schema, Vec<Diagnostic>> {
        let ast = parse_schema(src).map_err(|d| vec![d])?;
        resolve(src, &ast)
    }

    /// The slot of dotted `path` (`executor.status`).
    pub fn slot(&self, path: &str) -> Option<usize> {
        self.slots.iter().position(|s| s.path == path)
    }

    /// The index of the executor called `name`.
    pub fn executor(&self, name: &str) -> Option<usize> {
        self.executors.iter().position(|e| e.name == name)
    }

    /// The index of the first executor declared with `role`.
    pub fn executor_for(&self, role: ExecutorRole) -> Option<usize> {
        self.executors.iter().position(|e| e.role == Some(role))
    }

    /// The index of variant `name` of enum `e`.
    pub fn enum_variant(&self, e: usize, name: &str) -> Option<usize> {
        self.enums[e].variants.iter().position(|v| v == name)
    }

    /// The index of field `name` of record `r`.
    pub fn record_field(&self, r: usize, name: &str) -> Option<usize> {
        self.records[r].fields.iter().position(|f| f.name == name)
    }

    /// Every slot's dotted path, in slot order.
    pub fn slot_paths(&self) -> impl Iterator<Item = &str> {
        self.slots.iter().map(|s| s.path.as_str())
    }
}

// Kept whole: declarations resolve in dependency order (names, records,
// sections, slots, bindings), each step reading the ones before.
fn resolve(src: &SourceFile, ast: &SchemaAst) -> Result<Schema, Vec<Diagnostic>> {
    let mut diags = vec![];
    let mut schema = Schema {
        name: ast.name.text.clone(),
        version: ast.version,
        enums: vec![],
        records: vec![],
        executors: vec![],
        packet: vec![],
        memory: vec![],
        slots: vec![],
        bindings: Bindings::default(),
        fields: FieldTree::default(),
    };
    let mut declared: Vec<(String, Span)> = vec![];
    let mut declare = |n: &Name, diags: &mut Vec<Diagnostic>| {
        if let Some((_, first)) = declared.iter().find(|(t, _)| *t == n.text) {
            let (l, c) = src.line_col(first.start);
            diags.push(
                Diagnostic::error(
                    CheckCode::Duplicate,
                    format!("`{}` is declared twice", n.text),
                )
                .at(src, n.span.start, n.span.len())
                .expected("a new name")
                .help(format!("first declared at {}:{l}:{c}", src.name)),
            );
        } else {
            declared.push((n.text.clone(), n.span));
        }
    };
    for (n, vs) in &ast.enums {
        declare(n, &mut diags);
        let mut variants: Vec<String> = vec![];
        for v in vs {
            if variants.contains(&v.text) {
                diags.push(
                    Diagnostic::error(
                        CheckCode::Duplicate,
                        format!("variant `{}` appears twice", v.text),
                    )
                    .at(src, v.span.start, v.span.len())
                    .expected("distinct variants"),
                );
            }
            variants.push(v.text.clone());
        }
        schema.enums.push(EnumDecl {
            name: n.text.clone(),
            variants,
        });
    }
    for (n, _) in &ast.records {
        declare(n, &mut diags);
        schema.records.push(RecordDecl {
            name: n.text.clone(),
            fields: vec![],
        });
    }
    for ExecutorAst {
        name: n,
        role,
        reliability,
        doc,
    } in &ast.executors
    {
        if schema.executors.iter().any(|e| e.name == n.text) {
            diags.push(
                Diagnostic::error(
                    CheckCode::Duplicate,
                    format!("executor `{}` appears twice", n.text),
                )
                .at(src, n.span.start, n.span.len())
                .expected("distinct executor names"),
            );
        }
        let role = role.as_ref().and_then(|r| {
            let known = ExecutorRole::parse(&r.text);
            if known.is_none() {
                diags.push(
                    Diagnostic::error(
                        CheckCode::UnknownRole,
                        format!("unknown executor role `{}`", r.text),
                    )
                    .at(src, r.span.start, r.span.len())
                    .expected("`route`, `search` or `approach`")
                    .maybe_help(did_you_mean(
                        &r.text,
                        ExecutorRole::ALL.map(ExecutorRole::name),
                    )),
                );
            }
            known
        });
        let reliability = match reliability {
            None => DEFAULT_RELIABILITY,
            Some(r) => match r.text.parse::<f64>() {
                Ok(p) if (0.5..1.0).contains(&p) => p,
                _ => {
                    diags.push(
                        Diagnostic::error(
                            CheckCode::Range,
                            format!("reliability {} of executor `{}` is out of range", r.text, n.text),
                        )
                        .at(src, r.span.start, r.span.len())
                        .expected("a probability in [0.5, 1): 0.5 says its reports carry no information, 1 would make one report certain"),
                    );
                    DEFAULT_RELIABILITY
                }
            },
        };
        schema.executors.push(ExecutorDecl {
            name: n.text.clone(),
            role,
            reliability,
            doc: doc.clone(),
        });
    }
    // Record bodies may name records declared later, so resolve after names.
    for (i, (_, fields)) in ast.records.iter().enumerate() {
        let resolved = resolve_fields(src, &schema, fields, &mut diags);
        schema.records[i].fields = resolved;
    }
    schema.packet = resolve_fields(src, &schema, &ast.packet, &mut diags);
    schema.memory = resolve_fields(src, &schema, &ast.memory, &mut diags);
    for f in &ast.packet {
        if let Some(tag) = &f.tag {
            if !PACKET_TAGS.contains(&tag.text.as_str()) {
                diags.push(
                    Diagnostic::error(
                        CheckCode::UnknownTag,
                        format!("unknown packet tag `@{}`", tag.text),
                    )
                    .at(src, tag.span.start, tag.span.len())
                    .expected("one of @o @a @p @r @d @u @q")
                    .maybe_help(did_you_mean(&tag.text, PACKET_TAGS)),
                );
            }
        }
    }
    // A record used as a field type must not contain itself.
    for (i, r) in schema.records.iter().enumerate() {
        if record_reaches(&schema, i, i, 0) {
            let (n, _) = &ast.records[i];
            diags.push(
                Diagnostic::error(
                    CheckCode::RecursiveRecord,
                    format!("record `{}` contains itself", r.name),
                )
                .at(src, n.span.start, n.span.len())
                .expected("records that nest without cycles"),
            );
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    (schema.slots, schema.fields) = lay_out(&schema);
    schema.bindings = super::bindings::resolve(src, ast, &schema)?;
    Ok(schema)
}

fn record_reaches(schema: &Schema, from: usize, target: usize, depth: usize) -> bool {
    if depth > schema.records.len() {
        return true;
    }
    schema.records[from].fields.iter().any(|f| match &f.ty {
        Type::Record(r) => *r == target || record_reaches(schema, *r, target, depth + 1),
        _ => false,
    })
}

const PRIMITIVES: [&str; 9] = [
    "bool", "int", "number", "prob", "length", "angle", "text", "label", "executor",
];

fn resolve_fields(
    src: &SourceFile,
    schema: &Schema,
    fields: &[FieldAst],
    diags: &mut Vec<Diagnostic>,
) -> Vec<FieldDecl> {
    let mut out: Vec<FieldDecl> = vec![];
    for f in fields {
        if out.iter().any(|o| o.name == f.name.text) {
            diags.push(
                Diagnostic::error(
                    CheckCode::Duplicate,
                    format!("field `{}` is declared twice", f.name.text),
                )
                .at(src, f.name.span.start, f.name.span.len())
                .expected("a new field name"),
            );
            continue;
        }
        let ty = match &f.ty {
            TypeExpr::Named(n) => named_type(src, schema, n, diags),
            TypeExpr::Set(n) => match named_type(src, schema, n, diags) {
                Some(t @ (Type::Label | Type::Executor | Type::Enum(_))) => {
                    Some(Type::Set(Box::new(t)))
                }
                Some(_) => {
                    diags.push(
                        Diagnostic::error(
                            CheckCode::Type,
                            "sets hold labels, executors or enum values",
                        )
                        .at(src, n.span.start, n.span.len())
                        .expected("`set<label>`, `set<executor>` or `set<SomeEnum>`"),
                    );
                    None
                }
                None => None,
            },
            TypeExpr::Map(k, v) => {
                if k.text != "label" {
                    diags.push(
                        Diagnostic::error(CheckCode::Type, "maps are keyed by label")
                            .at(src, k.span.start, k.span.len())
                            .expected("`label`"),
                    );
                }
                match named_type(src, schema, v, diags) {
                    Some(Type::Record(r)) => Some(Type::Map(r)),
                    Some(_) => {
                        diags.push(
                            Diagnostic::error(CheckCode::Type, "map values must be records")
                                .at(src, v.span.start, v.span.len())
                                .expected("the name of a record declared in this schema"),
                        );
                        None
                    }
                    None => None,
                }
            }
        };
        if let Some(ty) = ty {
            out.push(FieldDecl {
                name: f.name.text.clone(),
                ty,
                tag: f.tag.as_ref().map(|t| t.text.clone()),
                doc: f.doc.clone(),
            });
        }
    }
    out
}

fn named_type(
    src: &SourceFile,
    schema: &Schema,
    n: &Name,
    diags: &mut Vec<Diagnostic>,
) -> Option<Type> {
    let t = match n.text.as_str() {
        "bool" => Type::Bool,
        "int" => Type::Int,
        "number" => Type::Number,
        "prob" => Type::Prob,
        "length" => Type::Length,
        "angle" => Type::Angle,
        "text" => Type::Text,
        "label" => Type::Label,
        "executor" => Type::Executor,
        other => {
            if let Some(i) = schema.enums.iter().position(|e| e.name == other) {
                Type::Enum(i)
            } else if let Some(i) = schema.records.iter().position(|r| r.name == other) {
                Type::Record(i)
            } else {
                let candidates = PRIMITIVES
                    .iter()
                    .copied()
                    .chain(schema.enums.iter().map(|e| e.name.as_str()))
                    .chain(schema.records.iter().map(|r| r.name.as_str()));
                diags.push(
                    Diagnostic::error(CheckCode::UnknownType, format!("unknown type `{other}`"))
                        .at(src, n.span.start, n.span.len())
                        .expected("a primitive type or an enum/record declared in this schema")
                        .maybe_help(did_you_mean(other, candidates)),
                );
                return None;
            }
        }
    };
    Some(t)
}

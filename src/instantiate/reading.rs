//! A *reading* of a route instruction: its clauses in order, each with its
//! span, action, the landmark it is about (with relation and modifiers), an
//! optional preferred carrier and whether it is the stop. It is what an
//! instantiator decides, as distinct from the contracts built from it.
//!
//! The offline instantiator reaches a reading through its own analysis; a
//! language model writes one as JSON, constrained by the schema or grammar
//! made here from the project's own files (the ontology's labels, the
//! evidence schema's executors, the contract actions). Either way
//! [`OfflineInstantiator::build`] turns it into contracts, so a model
//! decides segmentation and grounding and never writes condition syntax.
//!
//! The reply format, one object per clause, keys in this order:
//!
//! ```json
//! {"stages": [{"text": "Walk past the bed", "action": "pass", "target": "bed",
//!   "relation": "past", "modifiers": [], "executor": null, "terminal": false}, ...]}
//! ```
//!
//! `text` is the clause quoted verbatim from the instruction: it is the
//! stage's span, located in order (a quote is what a model copies reliably;
//! byte offsets are not). Exactly the last stage is `"terminal": true`.

use super::offline::{
    direction, Action, Clause, Landmark, OfflineInstantiator, Relation, MODIFIERS,
};
use super::text::words;
use crate::contract::ACTIONS;
use crate::diag::{did_you_mean, Diagnostic, InstantiateCode, SourceFile};
use crate::json::{self, JKind, JNode};
use crate::lang::Schema;
use crate::ontology::Ontology;
use serde_json::{json, Value};

/// At most this many stages in a reply (R2R's longest instructions have 8
/// sub-instructions): bounds what a looping model can make us build.
pub const MAX_STAGES: usize = 12;
/// At most this many modifiers on a target.
pub const MAX_MODIFIERS: usize = 3;

/// The relations a reply may name, as it writes them.
pub const RELATIONS: [(&str, Relation); 13] = [
    ("past", Relation::Past),
    ("through", Relation::Through),
    ("towards", Relation::Towards),
    ("into", Relation::Into),
    ("out_of", Relation::OutOf),
    ("next_to", Relation::NextTo),
    ("at_end_of", Relation::AtEndOf),
    ("at", Relation::At),
    ("along", Relation::Along),
    ("around", Relation::Around),
    ("between", Relation::Between),
    ("in_front_of", Relation::InFrontOf),
    ("plain", Relation::Plain),
];

/// The closed vocabularies of a reading, from the project's files.
pub struct Vocabulary {
    /// The stage actions ([`crate::contract::ACTIONS`]).
    pub actions: Vec<String>,
    /// The ontology's class names.
    pub labels: Vec<String>,
    /// The relations a landmark may have to its clause.
    pub relations: Vec<String>,
    /// The landmark modifiers the offline reader keeps.
    pub modifiers: Vec<String>,
    /// The schema's executors.
    pub executors: Vec<String>,
}

impl Vocabulary {
    /// The vocabularies of `schema` and `onto`.
    pub fn new(schema: &Schema, onto: &Ontology) -> Vocabulary {
        Vocabulary {
            actions: ACTIONS.iter().map(|a| a.to_string()).collect(),
            labels: onto.classes.iter().map(|c| c.name.clone()).collect(),
            relations: RELATIONS.iter().map(|(r, _)| r.to_string()).collect(),
            modifiers: MODIFIERS.iter().map(|m| m.to_string()).collect(),
            executors: schema.executors.iter().map(|e| e.name.clone()).collect(),
        }
    }

    /// The same, its targets narrowed to the labels `instruction` names
    /// (through the ontology's names and synonyms, as the offline reader
    /// finds them): a stage is about something its instruction mentions.
    /// For a request's constraint; a reply is still checked against the
    /// whole ontology.
    pub fn named_in(mut self, inst: &OfflineInstantiator, instruction: &str) -> Vocabulary {
        let mut named: Vec<String> = vec![];
        for c in inst.clauses(instruction) {
            for l in c.landmarks {
                if !named.contains(&l.name) {
                    named.push(l.name);
                }
            }
        }
        // In the ontology's order, so the constraint does not depend on the
        // order of mention.
        self.labels.retain(|l| named.contains(l));
        self
    }
}

/// The JSON schema of a reply (draft 2020-12, in the subset that OpenAI's
/// strict mode, vLLM and llama.cpp all accept: every key required, nullable
/// fields as `anyOf` with null, no additional properties).
pub fn json_schema(v: &Vocabulary) -> Value {
    let nullable_enum = |names: &[String]| {
        if names.is_empty() {
            json!({"type": "null"})
        } else {
            json!({"anyOf": [{"type": "string", "enum": names}, {"type": "null"}]})
        }
    };
    json!({
        "type": "object",
        "properties": {
            "stages": {
                "type": "array",
                "minItems": 1,
                "maxItems": MAX_STAGES,
                "items": {
                    "type": "object",
                    "properties": {
                        "text": {"type": "string", "minLength": 1, "maxLength": crate::limits::MAX_INSTRUCTION_BYTES},
                        "action": {"type": "string", "enum": v.actions},
                        "target": nullable_enum(&v.labels),
                        "relation": nullable_enum(&v.relations),
                        "modifiers": {"type": "array", "maxItems": MAX_MODIFIERS, "items": {"type": "string", "enum": v.modifiers}},
                        "executor": nullable_enum(&v.executors),
                        "terminal": {"type": "boolean"}
                    },
                    "required": ["text", "action", "target", "relation", "modifiers", "executor", "terminal"],
                    "additionalProperties": false
                }
            }
        },
        "required": ["stages"],
        "additionalProperties": false
    })
}

/// A GBNF literal (llama.cpp's grammar format) that matches `s` exactly:
/// its escapes are the DSL's own.
fn lit(s: &str) -> String {
    crate::lang::quote(s)
}

/// `s` as a JSON string literal.
fn json_str(s: &str) -> String {
    Value::String(s.to_string()).to_string()
}

fn alternatives(names: &[String], nullable: bool) -> String {
    let mut alts: Vec<String> = names.iter().map(|n| lit(&json_str(n))).collect();
    if nullable {
        alts.insert(0, lit("null"));
    }
    alts.join(" | ")
}

/// The llama.cpp grammar (GBNF) of a reply, in the compact layout of
/// [`to_reply`] (a key whose value is null, empty or false may be left
/// out: fewer tokens to generate on a small machine).
///
/// With `instruction` it says more than any JSON schema can: the stages'
/// texts are the instruction's own whitespace-separated pieces, copied
/// exactly, in order, each piece in exactly one stage, at most
/// [`MAX_STAGES`] of them, a sentence's end also a stage's, and the stage
/// that reaches the last piece is the terminal one. All a model chooses is
/// where each stage ends inside a sentence and what it is about; a reply
/// under it cannot overlap, skip, repeat or loop.
pub fn gbnf(v: &Vocabulary, instruction: Option<&str>) -> String {
    let mut g = String::new();
    let target = if v.labels.is_empty() {
        String::new()
    } else {
        format!(
            " ({} target ({} relation)? ({} modifiers)?)?",
            lit(", \"target\": "),
            lit(", \"relation\": "),
            lit(", \"modifiers\": "),
        )
    };
    let fields = format!(
        "{} action{target} ({} executor)?",
        lit("\", \"action\": "),
        lit(", \"executor\": "),
    );
    g.push_str(&format!("action ::= {}\n", alternatives(&v.actions, false)));
    if !v.labels.is_empty() {
        g.push_str(&format!("target ::= {}\n", alternatives(&v.labels, false)));
    }
    g.push_str(&format!(
        "relation ::= {}\n",
        alternatives(&v.relations, false)
    ));
    g.push_str(&format!(
        "modifiers ::= {} modifier ({} modifier){{0,{}}} {}\n",
        lit("["),
        lit(", "),
        MAX_MODIFIERS - 1,
        lit("]")
    ));
    g.push_str(&format!(
        "modifier ::= {}\n",
        alternatives(&v.modifiers, false)
    ));
    g.push_str(&format!(
        "executor ::= {}\n",
        alternatives(&v.executors, false)
    ));
    g.push_str(&format!("fields ::= {fields}\n"));
    let pieces = instruction.map(pieces).unwrap_or_default();
    let open = lit("{\"text\": \"");
    let last = lit(", \"terminal\": true}]}");
    if pieces.is_empty() {
        g.push_str(&format!(
            "root ::= {} ({open} text fields {}){{0,{}}} {open} text fields {last}\n",
            lit("{\"stages\": ["),
            lit("}, "),
            MAX_STAGES - 1
        ));
        g.push_str("text ::= char{1,400}\n");
        g.push_str("char ::= [^\"\\\\\\x00-\\x1F] | \"\\\\\" [\"\\\\/bfnrt]\n");
        return g;
    }
    // s<k>-<i>: stage k (0-based) opens at piece i. w<k>-<i>: piece i's
    // word has been copied into stage k; the stage takes the piece's
    // trailing punctuation and the next piece, or ends there (with or
    // without the punctuation: a clause is quoted as its words, "Walk past
    // the bed", whatever mark follows).
    let n = pieces.len();
    g.push_str(&format!("root ::= {} s0-0\n", lit("{\"stages\": [")));
    for k in 0..MAX_STAGES {
        for i in k..n {
            let (word, punct) = split_punct(&pieces[i].0);
            g.push_str(&format!(
                "s{k}-{i} ::= {open} {} w{k}-{i}\n",
                lit(&json_inner(word))
            ));
            let punct = if punct.is_empty() {
                String::new()
            } else {
                format!("{} ", lit(&json_inner(punct)))
            };
            let close_punct = if punct.is_empty() {
                String::new()
            } else {
                format!("{punct}? ")
            };
            let mut alts = vec![];
            if i + 1 == n {
                alts.push(format!("{close_punct}fields {last}"));
            } else {
                let sep = lit(&json_inner(pieces[i].1.as_deref().unwrap_or(" ")));
                let (next, _) = split_punct(&pieces[i + 1].0);
                let last_stage = k + 1 == MAX_STAGES;
                if !ends_sentence(&pieces[i].0) || last_stage {
                    alts.push(format!(
                        "{punct}{sep} {} w{k}-{}",
                        lit(&json_inner(next)),
                        i + 1
                    ));
                }
                if !last_stage {
                    alts.push(format!(
                        "{close_punct}fields {} s{}-{}",
                        lit("}, "),
                        k + 1,
                        i + 1
                    ));
                }
            }
            g.push_str(&format!("w{k}-{i} ::= {}\n", alts.join(" | ")));
        }
    }
    g
}

/// Whether a piece ends a sentence: a stage ends with it. Sentences are
/// where people end a step of a route (FGR2R's sub-instructions almost
/// never run across one), and Gemma 3 270M, left free, copies on through
/// them and reads a whole route as one stage; inside a sentence the model
/// chooses.
fn ends_sentence(piece: &str) -> bool {
    piece.ends_with(['.', '!', '?', ';'])
}

/// A piece's word and the punctuation after it ("door." -> "door", ".");
/// a piece of punctuation alone is all word.
fn split_punct(piece: &str) -> (&str, &str) {
    let word = piece.trim_end_matches(|c: char| c.is_ascii_punctuation());
    if word.is_empty() {
        (piece, "")
    } else {
        (word, &piece[word.len()..])
    }
}

/// The JSON-escaped body of a string (no quotes).
fn json_inner(s: &str) -> String {
    let q = json_str(s);
    q[1..q.len() - 1].to_string()
}

/// The instruction's maximal runs of non-whitespace, each with the
/// whitespace after it (none after the last).
fn pieces(instruction: &str) -> Vec<(String, Option<String>)> {
    let mut out: Vec<(String, Option<String>)> = vec![];
    let mut cur = String::new();
    let mut sep = String::new();
    for c in instruction.chars() {
        if c.is_whitespace() {
            if !cur.is_empty() {
                sep.push(c);
            }
        } else {
            if !sep.is_empty() {
                out.push((std::mem::take(&mut cur), Some(std::mem::take(&mut sep))));
            }
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        out.push((cur, None));
    }
    out
}

/// One clause of a reading as JSON, in the reply format (few-shot examples,
/// the cache, `instantiate --json`).
pub fn clause_json(c: &Clause, target: Option<&Landmark>, terminal: bool) -> Value {
    let relation = target.map(|l| {
        RELATIONS
            .iter()
            .find(|(_, r)| *r == l.relation)
            .map_or("plain", |(n, _)| n)
    });
    json!({
        "text": c.text,
        "action": c.action.dsl(),
        "target": target.map(|l| l.name.clone()),
        "relation": relation,
        "modifiers": target.map(|l| l.modifiers.iter().take(MAX_MODIFIERS).cloned().collect::<Vec<_>>()).unwrap_or_default(),
        "executor": c.carrier,
        "terminal": terminal,
    })
}

/// A reading in the reply's compact layout, the one [`gbnf`] allows: keys
/// in schema order, those whose value is null, empty or false left out. A
/// few-shot example in it shows exactly what to write.
pub fn to_reply(stages: &[Value]) -> String {
    let mut s = String::from("{\"stages\": [");
    for (i, st) in stages.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let mut parts = vec![];
        for key in [
            "text",
            "action",
            "target",
            "relation",
            "modifiers",
            "executor",
            "terminal",
        ] {
            let value = st.get(key).cloned().unwrap_or(Value::Null);
            let empty = match &value {
                Value::Null | Value::Bool(false) => true,
                Value::Array(a) => a.is_empty(),
                _ => false,
            };
            // A relation or modifiers without a target say nothing.
            let orphan = matches!(key, "relation" | "modifiers") && st["target"].is_null();
            if !empty && !orphan {
                let shown = match &value {
                    Value::Array(a) => format!(
                        "[{}]",
                        a.iter()
                            .map(Value::to_string)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    v => v.to_string(),
                };
                parts.push(format!("{}: {shown}", json_str(key)));
            }
        }
        s.push_str(&format!("{{{}}}", parts.join(", ")));
    }
    s.push_str("]}");
    s
}

/// A reply's reading as the instantiator's clauses, or located errors (the
/// file is the reply: line and column point into it).
pub fn parse_reply(
    reply: &SourceFile,
    instruction: &str,
    schema: &Schema,
    onto: &Ontology,
) -> Result<Vec<Clause>, Vec<Diagnostic>> {
    let vocab = Vocabulary::new(schema, onto);
    let root = json::parse(reply).map_err(|d| vec![d])?;
    let mut diags = vec![];
    let stages = match field(&root, "stages") {
        Some(JNode {
            kind: JKind::Arr(items),
            ..
        }) => items,
        Some(other) => {
            return Err(vec![reply_error(
                reply,
                other,
                InstantiateCode::ReplyShape,
                format!("`stages` is {}", other.kind_name()),
                "an array of stage objects".into(),
            )])
        }
        None => {
            return Err(vec![reply_error(
                reply,
                &root,
                InstantiateCode::ReplyShape,
                "the reply has no `stages`".into(),
                "{\"stages\": [...]}".into(),
            )])
        }
    };
    if stages.is_empty() || stages.len() > MAX_STAGES {
        return Err(vec![reply_error(
            reply,
            &root,
            InstantiateCode::ReplyShape,
            format!("the reply has {} stages", stages.len()),
            format!("1 to {MAX_STAGES} stages"),
        )]);
    }
    let ws = words(&super::directive::blank(instruction));
    let mut clauses = vec![];
    let mut from = 0usize;
    for (k, st) in stages.iter().enumerate() {
        let n = k + 1;
        let span = stage_span(st, n, instruction, from, reply, &mut diags);
        let action = enum_field(st, "action", &vocab.actions, false, n, reply, &mut diags);
        let target = enum_field(st, "target", &vocab.labels, true, n, reply, &mut diags);
        let relation = enum_field(st, "relation", &vocab.relations, true, n, reply, &mut diags);
        let executor = enum_field(st, "executor", &vocab.executors, true, n, reply, &mut diags);
        let modifiers = stage_modifiers(st, n, &vocab, reply, &mut diags);
        let last = n == stages.len();
        stage_terminal(st, n, stages.len(), reply, &mut diags);
        let (Some((start, end)), Some(action)) = (span, action.flatten()) else {
            continue;
        };
        from = end;
        let Some(action) = Action::from_dsl(&action) else {
            continue;
        };
        let first = ws.iter().position(|w| w.end > start).unwrap_or(ws.len());
        let past = ws.iter().position(|w| w.start >= end).unwrap_or(ws.len());
        let landmarks = target
            .flatten()
            .and_then(|t| onto.lookup(&t))
            .map(|label| {
                let name = onto.name(label).to_string();
                let head = name.split('_').next().unwrap_or("").to_string();
                let word = (first..past)
                    .find(|&i| ws[i].text.starts_with(&head))
                    .unwrap_or(first);
                let relation = relation
                    .flatten()
                    .and_then(|r| RELATIONS.iter().find(|(n, _)| *n == r))
                    .map_or(Relation::Plain, |(_, r)| *r);
                vec![Landmark {
                    label,
                    name,
                    relation,
                    modifiers: modifiers.clone(),
                    word,
                }]
            })
            .unwrap_or_default();
        clauses.push(Clause {
            start,
            end,
            text: instruction[start..end].to_string(),
            words: (first, past.max(first)),
            action,
            direction: direction(
                &ws[first..past.max(first)]
                    .iter()
                    .map(|w| w.text.as_str())
                    .collect::<Vec<_>>(),
            ),
            landmarks,
            // The terminal stage is the stop the instruction asks for.
            stop_cue: last,
            carrier: executor.flatten(),
        });
    }
    if diags.is_empty() {
        Ok(clauses)
    } else {
        Err(diags)
    }
}

/// A located error in a reply.
fn reply_error(
    reply: &SourceFile,
    node: &JNode,
    code: InstantiateCode,
    msg: String,
    expected: String,
) -> Diagnostic {
    Diagnostic::error(code, msg)
        .at(reply, node.span.start, node.span.end - node.span.start)
        .expected(expected)
}

/// Where stage `n`'s quoted text lies in the instruction, at or after byte
/// `from` (stages quote it in order, without overlap).
fn stage_span(
    st: &JNode,
    n: usize,
    instruction: &str,
    from: usize,
    reply: &SourceFile,
    diags: &mut Vec<Diagnostic>,
) -> Option<(usize, usize)> {
    let text = match field(st, "text") {
        Some(JNode {
            kind: JKind::Str(s),
            ..
        }) => Some((s.as_str(), field(st, "text").unwrap_or(st))),
        Some(other) => {
            diags.push(reply_error(
                reply,
                other,
                InstantiateCode::ReplyShape,
                format!("stage {n}'s `text` is {}", other.kind_name()),
                "the clause quoted from the instruction".into(),
            ));
            None
        }
        None => {
            diags.push(reply_error(
                reply,
                st,
                InstantiateCode::ReplyShape,
                format!("stage {n} has no `text`"),
                "the clause quoted from the instruction".into(),
            ));
            None
        }
    };
    text.and_then(|(t, node)| match locate(instruction, t, from) {
        Some(span) => Some(span),
        None => {
            let before = locate(instruction, t, 0).is_some();
            diags.push(reply_error(
                reply,
                node,
                InstantiateCode::ReplySpan,
                if before {
                    format!("stage {n}'s text repeats or overlaps an earlier stage's")
                } else {
                    format!("stage {n}'s text is not in the instruction")
                },
                format!(
                    "words of the instruction after byte {from}, in order: {}",
                    preview(&instruction[from.min(instruction.len())..])
                ),
            ));
            None
        }
    })
}

/// Stage `n`'s modifiers, the unknown ones reported.
fn stage_modifiers(
    st: &JNode,
    n: usize,
    vocab: &Vocabulary,
    reply: &SourceFile,
    diags: &mut Vec<Diagnostic>,
) -> Vec<String> {
    let mut modifiers = vec![];
    match field(st, "modifiers") {
        None
        | Some(JNode {
            kind: JKind::Null, ..
        }) => {}
        Some(JNode {
            kind: JKind::Arr(items),
            ..
        }) => {
            for m in items.iter().take(MAX_MODIFIERS) {
                match &m.kind {
                    JKind::Str(s) if vocab.modifiers.contains(s) => modifiers.push(s.clone()),
                    _ => diags.push(
                        reply_error(
                            reply,
                            m,
                            InstantiateCode::ReplyVocabulary,
                            format!("stage {n} has an unknown modifier"),
                            format!("one of {}", vocab.modifiers.join(", ")),
                        )
                        .maybe_help(match &m.kind {
                            JKind::Str(s) => {
                                did_you_mean(s, vocab.modifiers.iter().map(String::as_str))
                            }
                            _ => None,
                        }),
                    ),
                }
            }
        }
        Some(other) => diags.push(reply_error(
            reply,
            other,
            InstantiateCode::ReplyShape,
            format!("stage {n}'s `modifiers` is {}", other.kind_name()),
            "an array of modifiers".into(),
        )),
    }
    modifiers
}

/// Checks that stage `n` of `count` says it is terminal exactly when it is
/// the last.
fn stage_terminal(
    st: &JNode,
    n: usize,
    count: usize,
    reply: &SourceFile,
    diags: &mut Vec<Diagnostic>,
) {
    let terminal = match field(st, "terminal") {
        Some(JNode {
            kind: JKind::Bool(b),
            ..
        }) => *b,
        Some(other) => {
            diags.push(reply_error(
                reply,
                other,
                InstantiateCode::ReplyShape,
                format!("stage {n}'s `terminal` is {}", other.kind_name()),
                "true or false".into(),
            ));
            false
        }
        None => false,
    };
    let last = n == count;
    if terminal != last {
        diags.push(reply_error(
            reply,
            field(st, "terminal").unwrap_or(st),
            InstantiateCode::ReplyTerminal,
            if last {
                format!("the last stage ({n}) is not terminal: the route has no stop")
            } else {
                format!(
                    "stage {n} is terminal but {} more follow{}",
                    count - n,
                    if count - n == 1 { "s" } else { "" }
                )
            },
            "exactly the last stage terminal".into(),
        ));
    }
}

fn field<'n>(node: &'n JNode, key: &str) -> Option<&'n JNode> {
    match &node.kind {
        JKind::Obj(kv) => kv.iter().find(|(k, _, _)| k == key).map(|(_, _, v)| v),
        _ => None,
    }
}

/// A string field from a closed list: `Some(None)` for an allowed null,
/// `None` after recording why it is wrong.
fn enum_field(
    st: &JNode,
    key: &str,
    names: &[String],
    nullable: bool,
    n: usize,
    reply: &SourceFile,
    diags: &mut Vec<Diagnostic>,
) -> Option<Option<String>> {
    let what = match key {
        "target" => "label",
        k => k,
    };
    match field(st, key) {
        None if nullable => Some(None),
        Some(JNode {
            kind: JKind::Null, ..
        }) if nullable => Some(None),
        Some(JNode {
            kind: JKind::Str(s),
            ..
        }) if names.contains(s) => Some(Some(s.clone())),
        got => {
            let node = got.unwrap_or(st);
            let (msg, help) = match &node.kind {
                JKind::Str(s) => (
                    format!("stage {n} names an unknown {what} `{s}`"),
                    did_you_mean(s, names.iter().map(String::as_str)),
                ),
                _ if got.is_none() => (format!("stage {n} has no `{key}`"), None),
                _ => (format!("stage {n}'s `{key}` is {}", node.kind_name()), None),
            };
            let shown: Vec<&str> = names.iter().take(12).map(String::as_str).collect();
            let more = if names.len() > 12 { ", ..." } else { "" };
            diags.push(
                Diagnostic::error(InstantiateCode::ReplyVocabulary, msg)
                    .at(reply, node.span.start, node.span.end - node.span.start)
                    .expected(format!(
                        "{}one of {}{more}",
                        if nullable { "null or " } else { "" },
                        shown.join(", ")
                    ))
                    .maybe_help(help),
            );
            None
        }
    }
}

/// Where `quote` stands in `instruction` at or after byte `from`: exactly,
/// else ignoring case and runs of whitespace, and ignoring punctuation at
/// either end of the quote. The span is trimmed to the words it covers.
pub fn locate(instruction: &str, quote: &str, from: usize) -> Option<(usize, usize)> {
    let quote = quote.trim_matches(|c: char| c.is_whitespace() || c.is_ascii_punctuation());
    if quote.is_empty() || from > instruction.len() {
        return None;
    }
    if let Some(k) = instruction.get(from..).and_then(|rest| rest.find(quote)) {
        return Some((from + k, from + k + quote.len()));
    }
    // Tolerant match over normalised characters, mapping back to bytes.
    let norm = |s: &str| -> Vec<(usize, usize, char)> {
        let mut out: Vec<(usize, usize, char)> = vec![];
        for (i, c) in s.char_indices() {
            if c.is_whitespace() {
                if out.last().is_some_and(|(_, _, p)| *p != ' ') {
                    out.push((i, c.len_utf8(), ' '));
                }
            } else {
                out.extend(c.to_lowercase().map(|l| (i, c.len_utf8(), l)));
            }
        }
        out
    };
    let hay = norm(&instruction[from..]);
    let needle: Vec<char> = norm(quote).into_iter().map(|(_, _, c)| c).collect();
    if needle.is_empty() || needle.len() > hay.len() {
        return None;
    }
    (0..=hay.len() - needle.len())
        .find(|&i| {
            hay[i..i + needle.len()]
                .iter()
                .map(|(_, _, c)| *c)
                .eq(needle.iter().copied())
        })
        .map(|i| {
            let (a, _, _) = hay[i];
            let (b, len, _) = hay[i + needle.len() - 1];
            (from + a, from + b + len)
        })
}

fn preview(s: &str) -> String {
    let s = s.trim();
    match s.char_indices().nth(60) {
        Some((k, _)) => format!("\"{}…\"", &s[..k]),
        None => format!("\"{s}\""),
    }
}

impl OfflineInstantiator<'_> {
    /// The instantiator's own reading of `instruction` in the reply format:
    /// each clause with the landmark its stage is about.
    pub fn reading(&self, instruction: &str) -> Vec<Value> {
        let clauses = self.clauses(instruction);
        let n = clauses.len();
        clauses
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let terminal = i + 1 == n;
                // The stop stage's landmark as the builder will choose it.
                let action = if terminal && c.stop_cue {
                    Action::Stop
                } else {
                    c.action
                };
                let target = self
                    .main_landmark(c, action)
                    .and_then(|t| c.landmarks.iter().find(|l| l.label == t));
                clause_json(c, target, terminal)
            })
            .collect()
    }
}

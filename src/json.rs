//! A JSON reader that keeps source spans, so evidence errors can point at the
//! exact value (serde_json reports only syntax positions).

use crate::diag::{Diagnostic, SourceFile};
use crate::lang::ast::Span;
use pest::Parser;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/json.pest"]
struct JsonParser;

#[derive(Debug, Clone, PartialEq)]
pub enum JKind {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<JNode>),
    /// Keys in source order, each with its span.
    Obj(Vec<(String, Span, JNode)>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct JNode {
    pub kind: JKind,
    pub span: Span,
}

impl JNode {
    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            JKind::Null => "null",
            JKind::Bool(_) => "a boolean",
            JKind::Num(_) => "a number",
            JKind::Str(_) => "a string",
            JKind::Arr(_) => "an array",
            JKind::Obj(_) => "an object",
        }
    }
}

/// Nesting deeper than this is refused rather than risking the stack.
const MAX_DEPTH: usize = 64;

pub fn parse(src: &SourceFile) -> Result<JNode, Diagnostic> {
    // Guard the recursive builder against pathological nesting up front.
    let mut depth = 0usize;
    let mut in_str = false;
    let mut escaped = false;
    for (i, c) in src.text.char_indices() {
        if in_str {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_str = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_str = true,
            '[' | '{' => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(Diagnostic::error("json", "JSON nests too deeply")
                        .at(src, i, 1)
                        .expected(format!("at most {MAX_DEPTH} levels of nesting")));
                }
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    let mut pairs = JsonParser::parse(Rule::json_file, &src.text).map_err(|e| {
        use pest::error::{ErrorVariant, InputLocation};
        let pos = match e.location {
            InputLocation::Pos(p) => p,
            InputLocation::Span((s, _)) => s,
        };
        let expected = match &e.variant {
            ErrorVariant::ParsingError { positives, .. } if !positives.is_empty() => {
                let mut names: Vec<&str> = positives
                    .iter()
                    .map(|r| match r {
                        Rule::object => "an object",
                        Rule::array => "an array",
                        Rule::string | Rule::inner | Rule::char => "a string",
                        Rule::number => "a number",
                        Rule::boolean => "true or false",
                        Rule::null => "null",
                        Rule::pair => "a \"key\": value pair",
                        Rule::EOI => "end of input",
                        _ => "a JSON value",
                    })
                    .collect();
                names.sort();
                names.dedup();
                names.join(", ")
            }
            _ => "valid JSON".to_string(),
        };
        let expected = if expected.contains("a JSON value") || expected.is_empty() {
            "a JSON value".to_string()
        } else {
            expected
        };
        Diagnostic::error("json", "invalid JSON")
            .at(src, pos, 1)
            .expected(expected)
    })?;
    let file = pairs.next().expect("json_file");
    let v = file.into_inner().next().expect("value");
    Ok(build(v))
}

fn build(p: pest::iterators::Pair<Rule>) -> JNode {
    let s = p.as_span();
    let span = Span::new(s.start(), s.end());
    let kind = match p.as_rule() {
        Rule::null => JKind::Null,
        Rule::boolean => JKind::Bool(p.as_str() == "true"),
        Rule::number => JKind::Num(p.as_str().parse().unwrap_or(f64::NAN)),
        Rule::string => JKind::Str(unescape(
            p.into_inner().next().map(|i| i.as_str()).unwrap_or(""),
        )),
        Rule::array => JKind::Arr(p.into_inner().map(build).collect()),
        Rule::object => JKind::Obj(
            p.into_inner()
                .map(|pair| {
                    let mut it = pair.into_inner();
                    let k = it.next().expect("key");
                    let ks = k.as_span();
                    let key = unescape(k.into_inner().next().map(|i| i.as_str()).unwrap_or(""));
                    let v = build(it.next().expect("value"));
                    (key, Span::new(ks.start(), ks.end()), v)
                })
                .collect(),
        ),
        r => unreachable!("unexpected JSON rule {r:?}"),
    };
    JNode { kind, span }
}

fn unescape(s: &str) -> String {
    // The grammar admits only valid escapes, so serde_json can decode them.
    serde_json::from_str::<String>(&format!("\"{s}\"")).unwrap_or_else(|_| s.to_string())
}

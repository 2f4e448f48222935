//! Walking YAML with source positions. Rule files and the ontology are read
//! as marked nodes (not through a serde derive) so that every semantic error,
//! including one inside an expression string, can name its line and column.

use crate::diag::{did_you_mean, Diagnostic, ReadCode, SourceFile};
use marked_yaml::types::{MarkedMappingNode, MarkedScalarNode, MarkedSequenceNode};
use marked_yaml::{LoadError, LoaderOptions, Node, Span as YSpan};

pub fn parse(src: &SourceFile) -> Result<Node, Diagnostic> {
    let opts = LoaderOptions::default().error_on_duplicate_keys(true);
    marked_yaml::parse_yaml_with_options(0, &src.text, opts).map_err(|e| load_error(src, e))
}

fn load_error(src: &SourceFile, e: LoadError) -> Diagnostic {
    let (marker, msg, expected) = match &e {
        LoadError::TopLevelMustBeMapping(m) => (
            Some(*m),
            "the top level must be a mapping".to_string(),
            "`key: value` pairs",
        ),
        LoadError::TopLevelMustBeSequence(m) => (
            Some(*m),
            "the top level must be a sequence".to_string(),
            "a list",
        ),
        LoadError::UnexpectedAnchor(m) => (
            Some(*m),
            "YAML anchors and aliases are not supported".to_string(),
            "plain values",
        ),
        LoadError::MappingKeyMustBeScalar(m) => (
            Some(*m),
            "mapping keys must be plain strings".to_string(),
            "a plain key",
        ),
        LoadError::UnexpectedTag(m) => (
            Some(*m),
            "YAML tags are not supported".to_string(),
            "plain values",
        ),
        LoadError::DuplicateKey(inner) => (
            inner.key.span().start().copied(),
            format!("key `{}` appears twice in one mapping", inner.key.as_str()),
            "each key once",
        ),
        LoadError::ScanError(m, se) => {
            let text = se.to_string();
            // yaml-rust appends " at byte N line L column C" — drop it, we show our own.
            let msg = text.split(" at byte").next().unwrap_or(&text).to_string();
            (Some(*m), format!("invalid YAML: {msg}"), "well-formed YAML")
        }
    };
    let d = Diagnostic::error(ReadCode::Yaml, msg).expected(expected);
    match marker {
        Some(m) => at_marker(d, src, m.line(), m.column(), 1),
        None => d.in_file(&src.name),
    }
}

/// Locates `d` at a YAML marker's 1-based line and column. YAML breaks
/// lines at `\r\n`, `\r` and `\n`, the source file at `\n` only: the
/// marker's line is counted YAML's way in the text, and the place found
/// there is what the file's own numbering then reports, so a lone `\r`
/// cannot put an error past the file's last line.
fn at_marker(
    d: Diagnostic,
    src: &SourceFile,
    line: usize,
    column: usize,
    len: usize,
) -> Diagnostic {
    if !src.text.contains('\r') {
        return d.at_line_col(src, line.max(1), column.max(1), len);
    }
    let text: &str = &src.text;
    let mut start = 0;
    let mut at_line = 1;
    let bytes = text.as_bytes();
    let mut i = 0;
    while at_line < line.max(1) && i < bytes.len() {
        match bytes[i] {
            b'\n' => {
                at_line += 1;
                start = i + 1;
            }
            b'\r' => {
                at_line += 1;
                if bytes.get(i + 1) == Some(&b'\n') {
                    i += 1;
                }
                start = i + 1;
            }
            _ => {}
        }
        i += 1;
    }
    let offset = text[start.min(text.len())..]
        .char_indices()
        .take_while(|&(_, c)| c != '\n' && c != '\r')
        .nth(column.max(1) - 1)
        .map_or_else(
            || {
                let rest = &text[start.min(text.len())..];
                start + rest.find(['\n', '\r']).unwrap_or(rest.len())
            },
            |(k, _)| start + k,
        );
    d.at(src, offset.min(text.len()), len)
}

/// Attach the start of a YAML span to a diagnostic.
pub fn at(d: Diagnostic, src: &SourceFile, span: &YSpan, len: usize) -> Diagnostic {
    match span.start() {
        Some(m) => at_marker(d, src, m.line(), m.column(), len),
        None => d.in_file(&src.name),
    }
}

pub fn node_kind(n: &Node) -> &'static str {
    match n {
        Node::Scalar(_) => "a scalar",
        Node::Mapping(_) => "a mapping",
        Node::Sequence(_) => "a list",
    }
}

pub fn as_map<'a>(
    src: &SourceFile,
    n: &'a Node,
    what: &str,
) -> Result<&'a MarkedMappingNode, Diagnostic> {
    n.as_mapping().ok_or_else(|| {
        at(
            Diagnostic::error(
                ReadCode::Shape,
                format!("{what} must be a mapping, found {}", node_kind(n)),
            )
            .expected("`key: value` pairs"),
            src,
            n.span(),
            1,
        )
    })
}

pub fn as_seq<'a>(
    src: &SourceFile,
    n: &'a Node,
    what: &str,
) -> Result<&'a MarkedSequenceNode, Diagnostic> {
    n.as_sequence().ok_or_else(|| {
        at(
            Diagnostic::error(
                ReadCode::Shape,
                format!("{what} must be a list, found {}", node_kind(n)),
            )
            .expected("a list of `- item` entries"),
            src,
            n.span(),
            1,
        )
    })
}

pub fn as_scalar<'a>(
    src: &SourceFile,
    n: &'a Node,
    what: &str,
) -> Result<&'a MarkedScalarNode, Diagnostic> {
    n.as_scalar().ok_or_else(|| {
        at(
            Diagnostic::error(
                ReadCode::Shape,
                format!("{what} must be a single value, found {}", node_kind(n)),
            )
            .expected("a string, number or boolean"),
            src,
            n.span(),
            1,
        )
    })
}

/// Reports keys outside `allowed`, with a suggestion.
pub fn check_keys(
    src: &SourceFile,
    map: &MarkedMappingNode,
    allowed: &[&str],
    what: &str,
    diags: &mut Vec<Diagnostic>,
) {
    for k in map.keys() {
        if !allowed.contains(&k.as_str()) {
            diags.push(at(
                Diagnostic::error(
                    ReadCode::UnknownKey,
                    format!("unknown key `{}` in {what}", k.as_str()),
                )
                .expected(format!("one of {}", allowed.join(", ")))
                .maybe_help(did_you_mean(k.as_str(), allowed.iter().copied())),
                src,
                k.span(),
                k.as_str().chars().count(),
            ));
        }
    }
}

pub fn required<'a>(
    src: &SourceFile,
    map: &'a MarkedMappingNode,
    key: &str,
    what: &str,
) -> Result<&'a Node, Diagnostic> {
    map.get_node(key).ok_or_else(|| {
        at(
            Diagnostic::error(ReadCode::MissingKey, format!("{what} has no `{key}`"))
                .expected(format!("a `{key}:` entry")),
            src,
            map.span(),
            1,
        )
    })
}

/// Byte offset in `src` where the scalar's text begins, so an expression
/// written inside a YAML string can be parsed with file-accurate spans.
/// Returns `None` when the scalar is not a simple one-line value (block
/// scalars, folded lines), in which case positions fall back to the start.
pub fn scalar_text_offset(src: &SourceFile, s: &MarkedScalarNode) -> Option<usize> {
    let m = s.span().start()?;
    let off = src.offset_of(m.line(), m.column());
    let rest = src.text.get(off..)?;
    let (skip, quote) = match rest.chars().next()? {
        '"' => (1, Some('"')),
        '\'' => (1, Some('\'')),
        '|' | '>' => return None,
        _ => (0, None),
    };
    let body = &rest[skip..];
    let line_end = body.find('\n').unwrap_or(body.len());
    let line = &body[..line_end];
    // Only trust the offset if the value really is on this line verbatim.
    let matches = match quote {
        Some(q) => line.starts_with(s.as_str()) && line[s.as_str().len()..].starts_with(q),
        None => line.starts_with(s.as_str()),
    };
    matches.then_some(off + skip)
}

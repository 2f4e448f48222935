//! A JSON reader that keeps source spans, so evidence errors can point at the
//! exact value (serde_json reports only syntax positions). Valid packets take
//! the byte scanner's fast path (`evidence::fast`); this reader runs to read
//! what it leaves (escapes) and to locate errors,
//! so it is written for bounded memory on huge bad inputs: one pass, no token
//! queue, nesting limited before recursion.

use crate::diag::{Diagnostic, ReadCode, SourceFile};
use crate::lang::Span;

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
const MAX_DEPTH: usize = crate::limits::MAX_JSON_DEPTH;

/// Parses RFC 8259 JSON, every value with its span.
pub fn parse(src: &SourceFile) -> Result<JNode, Diagnostic> {
    let mut p = Parser {
        text: &src.text,
        bytes: src.text.as_bytes(),
        pos: 0,
        depth: 0,
    };
    let result = p.ws().and_then(|_| p.value()).and_then(|v| {
        p.ws()?;
        if p.pos < p.bytes.len() {
            return Err((p.pos, "end of input"));
        }
        Ok(v)
    });
    result.map_err(|(pos, expected)| {
        if expected == NESTING {
            Diagnostic::error(ReadCode::Json, "JSON nests too deeply")
                .at(src, pos, 1)
                .expected(format!("at most {MAX_DEPTH} levels of nesting"))
        } else {
            Diagnostic::error(ReadCode::Json, "invalid JSON")
                .at(src, pos, 1)
                .expected(expected)
        }
    })
}

const NESTING: &str = "less nesting";

/// A syntax error: the byte offset and what was expected there.
type Fail = (usize, &'static str);

struct Parser<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
    depth: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    fn ws(&mut self) -> Result<(), Fail> {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\r' | b'\n')) {
            self.pos += 1;
        }
        Ok(())
    }

    fn literal(&mut self, word: &str, kind: JKind) -> Result<JNode, Fail> {
        let start = self.pos;
        if self.bytes[start..].starts_with(word.as_bytes()) {
            self.pos += word.len();
            Ok(JNode {
                kind,
                span: Span::new(start, self.pos),
            })
        } else {
            Err((start, "a JSON value"))
        }
    }

    fn value(&mut self) -> Result<JNode, Fail> {
        match self.peek() {
            Some(b'{') => self.object(),
            Some(b'[') => self.array(),
            Some(b'"') => {
                let start = self.pos;
                let s = self.string()?;
                Ok(JNode {
                    kind: JKind::Str(s),
                    span: Span::new(start, self.pos),
                })
            }
            Some(b't') => self.literal("true", JKind::Bool(true)),
            Some(b'f') => self.literal("false", JKind::Bool(false)),
            Some(b'n') => self.literal("null", JKind::Null),
            Some(b'-' | b'0'..=b'9') => self.number(),
            _ => Err((self.pos, "a JSON value")),
        }
    }

    fn enter(&mut self) -> Result<(), Fail> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err((self.pos, NESTING));
        }
        Ok(())
    }

    fn object(&mut self) -> Result<JNode, Fail> {
        let start = self.pos;
        self.enter()?;
        self.pos += 1;
        self.ws()?;
        let mut entries = vec![];
        if self.peek() == Some(b'}') {
            self.pos += 1;
        } else {
            loop {
                if self.peek() != Some(b'"') {
                    return Err((self.pos, "a string"));
                }
                let ks = self.pos;
                let key = self.string()?;
                let kspan = Span::new(ks, self.pos);
                self.ws()?;
                if self.peek() != Some(b':') {
                    return Err((self.pos, "`:`"));
                }
                self.pos += 1;
                self.ws()?;
                let v = self.value()?;
                entries.push((key, kspan, v));
                self.ws()?;
                match self.peek() {
                    Some(b',') => {
                        self.pos += 1;
                        self.ws()?;
                    }
                    Some(b'}') => {
                        self.pos += 1;
                        break;
                    }
                    _ => return Err((self.pos, "`,` or `}`")),
                }
            }
        }
        self.depth -= 1;
        Ok(JNode {
            kind: JKind::Obj(entries),
            span: Span::new(start, self.pos),
        })
    }

    fn array(&mut self) -> Result<JNode, Fail> {
        let start = self.pos;
        self.enter()?;
        self.pos += 1;
        self.ws()?;
        let mut items = vec![];
        if self.peek() == Some(b']') {
            self.pos += 1;
        } else {
            loop {
                items.push(self.value()?);
                self.ws()?;
                match self.peek() {
                    Some(b',') => {
                        self.pos += 1;
                        self.ws()?;
                    }
                    Some(b']') => {
                        self.pos += 1;
                        break;
                    }
                    _ => return Err((self.pos, "`,` or `]`")),
                }
            }
        }
        self.depth -= 1;
        Ok(JNode {
            kind: JKind::Arr(items),
            span: Span::new(start, self.pos),
        })
    }

    /// A string literal at `self.pos` (on its opening quote), decoded.
    fn string(&mut self) -> Result<String, Fail> {
        self.pos += 1;
        let mut out = String::new();
        let mut run = self.pos;
        loop {
            match self.peek() {
                None => return Err((self.pos, "a closing `\"`")),
                Some(b'"') => {
                    out.push_str(&self.text[run..self.pos]);
                    self.pos += 1;
                    return Ok(out);
                }
                Some(b'\\') => {
                    out.push_str(&self.text[run..self.pos]);
                    let at = self.pos;
                    let c = match self.bytes.get(at + 1) {
                        Some(b'"') => '"',
                        Some(b'\\') => '\\',
                        Some(b'/') => '/',
                        Some(b'b') => '\u{8}',
                        Some(b'f') => '\u{c}',
                        Some(b'n') => '\n',
                        Some(b'r') => '\r',
                        Some(b't') => '\t',
                        Some(b'u') => {
                            self.pos = at + 2;
                            let c = self.unicode_escape()?;
                            out.push(c);
                            run = self.pos;
                            continue;
                        }
                        _ => {
                            return Err((
                                at,
                                "a valid escape (\\\" \\\\ \\/ \\b \\f \\n \\r \\t \\uXXXX)",
                            ))
                        }
                    };
                    out.push(c);
                    self.pos = at + 2;
                    run = self.pos;
                }
                Some(b) if b < 0x20 => return Err((self.pos, "no control characters in a string")),
                Some(_) => self.pos += 1,
            }
        }
    }

    fn hex4(&mut self) -> Result<u32, Fail> {
        let digits = self
            .text
            .get(self.pos..self.pos + 4)
            .filter(|d| d.bytes().all(|b| b.is_ascii_hexdigit()))
            .ok_or((self.pos, "four hex digits"))?;
        self.pos += 4;
        u32::from_str_radix(digits, 16).map_err(|_| (self.pos, "four hex digits"))
    }

    /// `XXXX` after `\u`, joining a surrogate pair; a lone surrogate becomes
    /// U+FFFD (serde_json refuses it, so such a packet is never on the fast
    /// path, and here it still reads).
    fn unicode_escape(&mut self) -> Result<char, Fail> {
        let hi = self.hex4()?;
        if (0xD800..0xDC00).contains(&hi) && self.bytes[self.pos..].starts_with(b"\\u") {
            let save = self.pos;
            self.pos += 2;
            let lo = self.hex4()?;
            if (0xDC00..0xE000).contains(&lo) {
                let c = 0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00);
                return Ok(char::from_u32(c).unwrap_or('\u{FFFD}'));
            }
            self.pos = save;
        }
        Ok(char::from_u32(hi).unwrap_or('\u{FFFD}'))
    }

    fn number(&mut self) -> Result<JNode, Fail> {
        let start = self.pos;
        let digits = |p: &mut Self| {
            let s = p.pos;
            while matches!(p.peek(), Some(b'0'..=b'9')) {
                p.pos += 1;
            }
            p.pos > s
        };
        if self.peek() == Some(b'-') {
            self.pos += 1;
        }
        match self.peek() {
            Some(b'0') => self.pos += 1,
            Some(b'1'..=b'9') => {
                digits(self);
            }
            _ => return Err((self.pos, "a digit")),
        }
        if self.peek() == Some(b'.') {
            self.pos += 1;
            if !digits(self) {
                return Err((self.pos, "a digit"));
            }
        }
        if matches!(self.peek(), Some(b'e' | b'E')) {
            self.pos += 1;
            if matches!(self.peek(), Some(b'+' | b'-')) {
                self.pos += 1;
            }
            if !digits(self) {
                return Err((self.pos, "a digit"));
            }
        }
        let n = self.text[start..self.pos].parse().unwrap_or(f64::NAN);
        Ok(JNode {
            kind: JKind::Num(n),
            span: Span::new(start, self.pos),
        })
    }
}

//! The fast path for reading evidence: one pass over the bytes straight into
//! the slot-indexed packet, with no syntax tree, no source positions and no
//! intermediate values. It accepts a subset of what the positioned reader
//! accepts (no string escapes; every packet a robot or the simulator writes)
//! and produces the same packet; on anything else it gives up, and the
//! positioned reader runs to read it or to say where and why it is wrong
//! (see [`super::from_str`]).
//!
//! Why not serde: a visitor over `serde_json` spent most of its time in
//! dispatch and in parsing what it then looked up again; scanning the bytes
//! the schema expects costs a fraction of it (figures in
//! `docs/performance.md`).

use crate::lang::eval::{absent, AnchorEntry, Evidence, Val};
use crate::lang::{FieldDecl, FieldKind, FieldNode, Schema, Type};
use crate::ontology::Ontology;

/// The packet, or `None` when the text is not a packet this path accepts.
pub fn parse(text: &str, schema: &Schema, onto: &Ontology) -> Option<Evidence> {
    let mut scan = Scan {
        text,
        bytes: text.as_bytes(),
        pos: 0,
        schema,
        onto,
    };
    let mut ev = Evidence::empty(schema.slots.len());
    scan.ws();
    scan.object(&schema.fields.packet, Some(&schema.fields.memory), &mut ev)?;
    scan.ws();
    (scan.pos == scan.bytes.len()).then_some(ev)
}

struct Scan<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
    schema: &'a Schema,
    onto: &'a Ontology,
}

impl<'a> Scan<'a> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    fn ws(&mut self) {
        loop {
            match self.peek() {
                Some(b'\n' | b'\r' | b'\t') => self.pos += 1,
                Some(b' ') => self.pos += spaces(&self.bytes[self.pos..]),
                _ => return,
            }
        }
    }

    fn eat(&mut self, byte: u8) -> Option<()> {
        (self.peek() == Some(byte)).then(|| self.pos += 1)
    }

    /// Whitespace, then `,` (more follows: true) or `close` (done: false).
    fn next_or_close(&mut self, close: u8) -> Option<bool> {
        self.ws();
        match self.peek()? {
            b',' => {
                self.pos += 1;
                self.ws();
                Some(true)
            }
            b if b == close => {
                self.pos += 1;
                Some(false)
            }
            _ => None,
        }
    }

    /// An opening `open` and whether the container has any entries.
    fn open(&mut self, open: u8, close: u8) -> Option<bool> {
        self.eat(open)?;
        self.ws();
        if self.peek() == Some(close) {
            self.pos += 1;
            return Some(false);
        }
        Some(true)
    }

    /// A string without escapes or control characters, borrowed.
    fn string(&mut self) -> Option<&'a str> {
        self.eat(b'"')?;
        let start = self.pos;
        let len = string_len(&self.bytes[start..]);
        self.pos += len;
        self.eat(b'"')?;
        self.text.get(start..start + len)
    }

    /// A key and its colon.
    fn key(&mut self) -> Option<&'a str> {
        let k = self.string()?;
        self.ws();
        self.eat(b':')?;
        self.ws();
        Some(k)
    }

    fn number(&mut self) -> Option<f64> {
        let (n, len) = number(&self.text[self.pos..])?;
        self.pos += len;
        Some(n)
    }

    fn literal(&mut self, word: &[u8]) -> Option<()> {
        if self.bytes[self.pos..].starts_with(word) {
            self.pos += word.len();
            Some(())
        } else {
            None
        }
    }

    /// An object's fields into their slots; `memory` at the top level.
    fn object(
        &mut self,
        fields: &[FieldNode],
        memory: Option<&[FieldNode]>,
        ev: &mut Evidence,
    ) -> Option<()> {
        let mut more = self.open(b'{', b'}')?;
        // Packets mostly list fields in schema order: look from the last
        // one found.
        let mut hint = 0;
        while more {
            let key = self.key()?;
            match (memory, key) {
                (Some(mem), "memory") => self.object(mem, None, ev)?,
                _ => {
                    let at = find(fields, hint, key, |f| &f.name)?;
                    hint = at + 1;
                    match &fields[at].kind {
                        FieldKind::Record(sub) => self.object(sub, None, ev)?,
                        FieldKind::Value { ty, slot } => ev.slots[*slot] = self.value(ty)?,
                    }
                }
            }
            more = self.next_or_close(b'}')?;
        }
        Some(())
    }

    /// One value of a declared (non-record) type.
    fn value(&mut self, ty: &Type) -> Option<Val> {
        match (self.peek()?, ty) {
            (b'n', _) => self.literal(b"null").map(|()| Val::Absent),
            (b't', Type::Bool) => self.literal(b"true").map(|()| Val::Bool(true)),
            (b'f', Type::Bool) => self.literal(b"false").map(|()| Val::Bool(false)),
            (b'-' | b'0'..=b'9', _) => {
                let n = self.number()?;
                let fits = match ty {
                    Type::Int => n.fract() == 0.0,
                    Type::Prob => (0.0..=1.0).contains(&n),
                    Type::Length => n >= 0.0,
                    Type::Number | Type::Angle => true,
                    _ => false,
                };
                fits.then_some(Val::Num(n))
            }
            (b'"', Type::Text) => self.string().map(|s| Val::Text(s.to_string())),
            (b'"', Type::Label | Type::Executor | Type::Enum(_)) => {
                let s = self.string()?;
                self.symbol(ty, s).map(Val::Sym)
            }
            (b'[', Type::Set(elem)) => self.set(elem),
            (b'{', Type::Map(rec)) => self.map(&self.schema.records[*rec].fields),
            _ => None,
        }
    }

    fn symbol(&self, ty: &Type, s: &str) -> Option<u32> {
        match ty {
            Type::Label => self.onto.lookup(s),
            Type::Executor => self.schema.executor(s).map(|i| i as u32),
            Type::Enum(e) => self.schema.enum_variant(*e, s).map(|i| i as u32),
            _ => None,
        }
    }

    fn set(&mut self, elem: &Type) -> Option<Val> {
        let mut out: Vec<u32> = vec![];
        let mut more = self.open(b'[', b']')?;
        while more {
            let s = self.string()?;
            let id = self.symbol(elem, s)?;
            if !out.contains(&id) {
                out.push(id);
            }
            more = self.next_or_close(b']')?;
        }
        out.sort_unstable();
        Some(Val::Set(out))
    }

    /// A `map<label, Record>`: one anchor per key, fields in record order.
    fn map(&mut self, fields: &[FieldDecl]) -> Option<Val> {
        let mut out: Vec<AnchorEntry> = vec![];
        let mut more = self.open(b'{', b'}')?;
        while more {
            let label = self.onto.lookup(self.key()?)?;
            let mut vals = absent(fields.len());
            let mut inner = self.open(b'{', b'}')?;
            let mut hint = 0;
            while inner {
                let key = self.key()?;
                let at = find(fields, hint, key, |f| &f.name)?;
                hint = at + 1;
                vals[at] = self.value(&fields[at].ty)?;
                inner = self.next_or_close(b'}')?;
            }
            super::merge_anchor(&mut out, label, vals);
            more = self.next_or_close(b'}')?;
        }
        out.sort_by_key(|e| e.label);
        Some(Val::Map(out))
    }
}

/// The JSON number `text` starts with and its length, rounded as `str::parse` rounds it (the positioned
/// reader's rule): exactly when the digits and the power of ten are
/// exact doubles, by `str::parse` otherwise.
fn number(text: &str) -> Option<(f64, usize)> {
    let bytes = text.as_bytes();
    let peek = |at: usize| bytes.get(at).copied();
    let mut pos = 0;
    let negative = peek(pos) == Some(b'-');
    if negative {
        pos += 1;
    }
    let mut mantissa: u64 = 0;
    let mut digits = 0u32;
    let mut digit = |m: &mut u64, b: u8| {
        digits += 1;
        *m = m.wrapping_mul(10).wrapping_add(u64::from(b - b'0'));
    };
    match peek(pos)? {
        b'0' => pos += 1,
        b'1'..=b'9' => {
            while let Some(b @ b'0'..=b'9') = peek(pos) {
                digit(&mut mantissa, b);
                pos += 1;
            }
        }
        _ => return None,
    }
    let mut scale: i32 = 0;
    if peek(pos) == Some(b'.') {
        pos += 1;
        let first = pos;
        while let Some(b @ b'0'..=b'9') = peek(pos) {
            digit(&mut mantissa, b);
            scale -= 1;
            pos += 1;
        }
        if pos == first {
            return None;
        }
    }
    let mut exact = true;
    if let Some(b'e' | b'E') = peek(pos) {
        // Rare in packets: the standard library reads it.
        exact = false;
        pos += 1;
        if let Some(b'+' | b'-') = peek(pos) {
            pos += 1;
        }
        let first = pos;
        while let Some(b'0'..=b'9') = peek(pos) {
            pos += 1;
        }
        if pos == first {
            return None;
        }
    }
    // Clinger's fast path: one correctly rounded operation on two exact
    // doubles is the correctly rounded value.
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    if exact && digits <= 15 && scale >= -22 {
        let m = mantissa as f64;
        let v = m / POW10[(-scale) as usize];
        return Some((if negative { -v } else { v }, pos));
    }
    Some((text[..pos].parse().ok()?, pos))
}

/// The field named `key`, searched from `hint` round the list. Lengths and
/// first bytes are compared before the bytes: most candidates fail there,
/// and a call to `memcmp` per candidate was most of a packet's cost.
fn find<F>(fields: &[F], hint: usize, key: &str, name: impl Fn(&F) -> &String) -> Option<usize> {
    let key = key.as_bytes();
    let first = *key.first()?;
    let hint = hint.min(fields.len());
    (hint..fields.len()).chain(0..hint).find(|&i| {
        let n = name(&fields[i]).as_bytes();
        n.len() == key.len() && n[0] == first && n == key
    })
}

// Eight bytes at a time (SWAR): the packet's bytes are most of its cost, and
// the pretty-printed packets people write are mostly spaces.
const ONES: u64 = u64::from_ne_bytes([0x01; 8]);
const HIGHS: u64 = u64::from_ne_bytes([0x80; 8]);

/// The high bit of every byte of `x` that is zero.
fn zero_bytes(x: u64) -> u64 {
    x.wrapping_sub(ONES) & !x & HIGHS
}

/// The number of bytes before the first marked one (`marks` from
/// [`zero_bytes`] of a little-endian load).
fn before_first(marks: u64) -> usize {
    (marks.trailing_zeros() / 8) as usize
}

fn load(bytes: &[u8]) -> Option<u64> {
    bytes.first_chunk::<8>().map(|c| u64::from_le_bytes(*c))
}

/// How many spaces `bytes` starts with.
fn spaces(bytes: &[u8]) -> usize {
    let mut n = 0;
    while let Some(x) = load(&bytes[n..]) {
        let not_space = x ^ u64::from_ne_bytes([b' '; 8]);
        if not_space == 0 {
            n += 8;
            continue;
        }
        return n + (not_space.trailing_zeros() / 8) as usize;
    }
    n + bytes[n..].iter().take_while(|&&b| b == b' ').count()
}

/// The length of the run before the first `"`, `\\` or control character.
fn string_len(bytes: &[u8]) -> usize {
    let mut n = 0;
    while let Some(x) = load(&bytes[n..]) {
        let quote = zero_bytes(x ^ u64::from_ne_bytes([b'"'; 8]));
        let backslash = zero_bytes(x ^ u64::from_ne_bytes([b'\\'; 8]));
        // Bytes below 0x20: `x - 0x20` borrows into their high bit (bytes
        // with the high bit already set are excluded by `!x`).
        let control = x.wrapping_sub(u64::from_ne_bytes([0x20; 8])) & !x & HIGHS;
        let marks = quote | backslash | control;
        if marks != 0 {
            return n + before_first(marks);
        }
        n += 8;
    }
    n + bytes[n..]
        .iter()
        .take_while(|&&b| b != b'"' && b != b'\\' && b >= 0x20)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::SourceFile;
    use crate::project::Project;
    use proptest::prelude::*;

    fn defaults() -> (Schema, Ontology) {
        let project = Project {
            root: Some(env!("CARGO_MANIFEST_DIR").into()),
        };
        (project.schema().unwrap(), project.ontology().unwrap())
    }

    /// The fast path must *take* the packets it exists for, not just agree
    /// with the positioned reader by refusing them.
    fn takes(text: &str, schema: &Schema, onto: &Ontology) {
        let fast = parse(text, schema, onto);
        let slow = super::super::positioned(&SourceFile::new("e.json", text), schema, onto);
        assert!(fast.is_some(), "fast path refused a valid packet:\n{text}");
        assert_eq!(fast, slow.ok(), "{text}");
    }

    #[test]
    fn takes_the_shipped_packet_pretty_compact_and_reordered() {
        let (schema, onto) = defaults();
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/contracts/examples/evidence/sink_search_in_view.json"
        );
        let pretty = std::fs::read_to_string(path).unwrap();
        takes(&pretty, &schema, &onto);
        let value: serde_json::Value = serde_json::from_str(&pretty).unwrap();
        // serde_json's map is sorted: the keys arrive out of schema order.
        takes(&value.to_string(), &schema, &onto);
        takes(
            &serde_json::to_string_pretty(&value).unwrap(),
            &schema,
            &onto,
        );
        takes(&format!("\r\n\t{pretty}\n\n"), &schema, &onto);
    }

    #[test]
    fn takes_what_the_writer_writes() {
        let (schema, onto) = defaults();
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/contracts/examples/evidence/sink_search_in_view.json"
        );
        let ev = crate::evidence::read(std::path::Path::new(path), &schema, &onto).unwrap();
        let text = crate::evidence::to_json(&ev, &schema, &onto).to_string();
        takes(&text, &schema, &onto);
    }

    #[test]
    fn leaves_escapes_to_the_positioned_reader() {
        let (schema, onto) = defaults();
        let text = r#"{"observation": "a \"basin\""}"#;
        assert!(parse(text, &schema, &onto).is_none());
        let ev = crate::evidence::from_str("e.json", text, &schema, &onto).unwrap();
        assert!(ev.slots.contains(&Val::Text("a \"basin\"".into())));
    }

    proptest! {
        /// Numbers as people and formatters write them round exactly as
        /// `str::parse` rounds them (the positioned reader's rule).
        #[test]
        fn numbers_round_as_the_standard_library(
            bits in any::<u64>(),
            digits in 0usize..20,
            style in 0u8..4,
        ) {
            let x = f64::from_bits(bits);
            prop_assume!(x.is_finite());
            let text = match style {
                0 => format!("{x}"),
                1 => format!("{x:e}"),
                2 => format!("{x:.digits$}"),
                _ => format!("{:.digits$}", x.abs().fract() * 10f64.powi(digits as i32 % 8)),
            };
            let std: f64 = text.parse().unwrap();
            let (fast, len) = number(&text).unwrap();
            prop_assert_eq!(fast.to_bits(), std.to_bits(), "{}", text);
            prop_assert_eq!(len, text.len());
        }

        /// Whitespace and string runs found eight bytes at a time end where
        /// a byte-at-a-time scan ends.
        #[test]
        fn runs_end_where_bytes_say(bytes in proptest::collection::vec(prop_oneof![
            Just(b' '), Just(b'"'), Just(b'\\'), Just(b'a'), Just(0x1fu8), Just(0x20u8),
            Just(0x7fu8), Just(0x80u8), Just(0xffu8), Just(b'\n'), any::<u8>()
        ], 0..40)) {
            prop_assert_eq!(spaces(&bytes), bytes.iter().take_while(|&&b| b == b' ').count());
            let plain = bytes.iter().take_while(|&&b| b != b'"' && b != b'\\' && b >= 0x20).count();
            prop_assert_eq!(string_len(&bytes), plain);
        }
    }
}

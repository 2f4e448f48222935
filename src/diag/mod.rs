//! Diagnostics: every error a user can cause names the file, line and column,
//! shows the offending line with a caret, and says what was expected.
//!
//! The format follows rustc/cedar so it is familiar to engineers:
//!
//! ```text
//! error[unknown-label]: unknown label `snk`
//!   --> rules/default.yaml:12:20
//!    |
//! 12 |     expr: seen(snk)
//!    |                ^^^ expected a label from the ontology
//!    = help: did you mean `sink`?
//! ```

mod code;

pub use code::{
    CheckCode, Code, EvidenceCode, InstantiateCode, ParseCode, ReadCode, RulesCode, RunCode,
};

use serde::{Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
/// How bad a diagnostic is: `check` exits 1 on either, the loaders refuse
/// only errors.
pub enum Severity {
    /// The input cannot be used as written.
    Error,
    /// The input works but is probably not what was meant (an unreachable
    /// rule row, an empty rule file).
    Warning,
}

/// A location in a source file. Lines and columns are 1-based; columns count
/// characters, not bytes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Location {
    /// The file as it was named when read (a path, or `<stdin>`).
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// Number of characters to underline (at least 1).
    pub len: usize,
}

/// One error or warning about an input: what is wrong, where, what was
/// expected there and, where one is close, what was probably meant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// The error class and the phase that found it; it renders as a
    /// stable kebab-case name, e.g. `unknown-field`.
    pub code: Code,
    /// One sentence for a person: what is wrong.
    pub message: String,
    /// Where, when the input has a place to point at.
    pub location: Option<Location>,
    /// What the parser or checker expected at the location.
    pub expected: Option<String>,
    /// A suggestion, e.g. "did you mean `sink`?".
    pub help: Option<String>,
    /// The offending source line, filled in when the source is known. It
    /// shares the file's text (one copy per file, however many diagnostics
    /// point into it) and is quoted as a window around the column.
    pub source_line: Option<SourceLine>,
}

/// One line of a shared source text, with the byte offset a diagnostic
/// points at. Serialised (in `--json`) as the quoted window of the line.
#[derive(Debug, Clone)]
pub struct SourceLine {
    text: Arc<str>,
    line: std::ops::Range<usize>,
    offset: usize,
}

impl PartialEq for SourceLine {
    fn eq(&self, other: &Self) -> bool {
        self.quote() == other.quote()
    }
}

impl SourceLine {
    /// The line as quoted: at most [`MAX_QUOTE`] characters around the
    /// offset, with `…` where it was cut, and the 1-based character column of
    /// the offset within the quote. Costs O(MAX_QUOTE), whatever the line's
    /// length.
    pub fn quote(&self) -> (String, usize) {
        let line = &self.text[self.line.clone()];
        let at = self.offset.clamp(self.line.start, self.line.end) - self.line.start;
        let at = floor_char_boundary(line, at);
        // Up to half the window before the offset, the rest after it.
        let before: Vec<(usize, char)> = line[..at]
            .char_indices()
            .rev()
            .take(MAX_QUOTE / 2)
            .collect();
        let from = before.last().map(|(i, _)| *i).unwrap_or(at);
        let budget = MAX_QUOTE - before.len();
        let to = line[at..]
            .char_indices()
            .nth(budget)
            .map(|(i, _)| at + i)
            .unwrap_or(line.len());
        let prefix = if from > 0 { "…" } else { "" };
        let suffix = if to < line.len() { "…" } else { "" };
        let column = before.len() + 1 + usize::from(from > 0);
        (format!("{prefix}{}{suffix}", &line[from..to]), column)
    }
}

impl Serialize for SourceLine {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.quote().0)
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

impl Diagnostic {
    /// A file over its size limit (the limits are in [`crate::limits`]).
    pub fn too_large(name: &str, size: u64, max: u64) -> Diagnostic {
        use crate::limits::bytes;
        Diagnostic::error(
            ReadCode::TooLarge,
            format!("`{name}` is {} (limit {})", bytes(size), bytes(max)),
        )
        .in_file(name)
        .expected(format!("a file of at most {}", bytes(max)))
        .help("split the input, or check that this is the file you meant")
    }

    /// An error of class `code`, not yet located.
    pub fn error(code: impl Into<Code>, message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Error,
            code: code.into(),
            message: message.into(),
            location: None,
            expected: None,
            help: None,
            source_line: None,
        }
    }

    /// A warning of class `code`, not yet located.
    pub fn warning(code: impl Into<Code>, message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    /// Locates the diagnostic at byte `offset` of `src`, underlining `len`
    /// characters, and quotes the line.
    pub fn at(mut self, src: &SourceFile, offset: usize, len: usize) -> Self {
        let (line, column) = src.line_col(offset);
        self.location = Some(Location {
            file: src.name.clone(),
            line,
            column,
            len: len.max(1),
        });
        self.source_line = Some(src.source_line(line, offset));
        self
    }

    /// Location given directly as 1-based line and column (YAML markers).
    pub fn at_line_col(self, src: &SourceFile, line: usize, column: usize, len: usize) -> Self {
        let offset = src.offset_of(line, column);
        let mut d = self.at(src, offset, len);
        if let Some(loc) = &mut d.location {
            // The marker's own line and column, even past the end of a line.
            (loc.line, loc.column) = (line, column);
        }
        d
    }

    /// Names the file when nothing more precise is known (line 1, column
    /// 1); a location already set is kept.
    pub fn in_file(mut self, file: &str) -> Self {
        if self.location.is_none() {
            self.location = Some(Location {
                file: file.to_string(),
                line: 1,
                column: 1,
                len: 1,
            });
        }
        self
    }

    /// Says what was expected at the location.
    pub fn expected(mut self, what: impl Into<String>) -> Self {
        self.expected = Some(what.into());
        self
    }

    /// Adds a suggestion ("did you mean …", how to fix it).
    pub fn help(mut self, what: impl Into<String>) -> Self {
        self.help = Some(what.into());
        self
    }

    /// [`Diagnostic::help`] when there is a suggestion.
    pub fn maybe_help(self, what: Option<String>) -> Self {
        match what {
            Some(h) => self.help(h),
            None => self,
        }
    }

    /// Whether it is an error (not a warning).
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        writeln!(f, "{sev}[{}]: {}", self.code, self.message)?;
        if let Some(loc) = &self.location {
            let gutter = loc.line.to_string().len();
            let pad = " ".repeat(gutter);
            writeln!(f, "{pad}--> {}:{}:{}", loc.file, loc.line, loc.column)?;
            if let Some(quoted) = &self.source_line {
                // A window of very long lines around the column.
                let (text, column) = quoted.quote();
                let loc = &Location {
                    column,
                    ..loc.clone()
                };
                let text = &text;
                writeln!(f, "{pad} |")?;
                writeln!(f, "{} | {}", loc.line, text)?;
                let lead: String = text
                    .chars()
                    .take(loc.column.saturating_sub(1))
                    .map(|c| if c == '\t' { '\t' } else { ' ' })
                    .collect();
                let avail = text.chars().count().saturating_sub(loc.column - 1).max(1);
                let carets = "^".repeat(loc.len.min(avail));
                match &self.expected {
                    Some(e) => writeln!(f, "{pad} | {lead}{carets} expected {e}")?,
                    None => writeln!(f, "{pad} | {lead}{carets}")?,
                }
            } else if let Some(e) = &self.expected {
                writeln!(f, "{pad} = expected {e}")?;
            }
            if let Some(h) = &self.help {
                writeln!(f, "{pad} = help: {h}")?;
            }
        } else {
            if let Some(e) = &self.expected {
                writeln!(f, "  = expected {e}")?;
            }
            if let Some(h) = &self.help {
                writeln!(f, "  = help: {h}")?;
            }
        }
        Ok(())
    }
}

/// The most characters of a source line a diagnostic quotes.
pub const MAX_QUOTE: usize = 120;

/// Bytes between checkpoints of the character index of a long line.
const CHAR_BLOCK: usize = 4096;

/// A loaded source file, kept so diagnostics can quote it. The text is
/// shared: cloning the file or quoting it in a diagnostic copies no text.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// The name diagnostics print (a path, or `<stdin>`).
    pub name: String,
    /// The whole text.
    pub text: Arc<str>,
    line_starts: Arc<[usize]>,
    /// Characters before each [`CHAR_BLOCK`]-byte block (empty for ASCII
    /// text, where characters are bytes), so a column costs O(block), not
    /// O(line).
    char_checkpoints: Arc<[usize]>,
}

impl SourceFile {
    /// A source of `text` named `name`; indexes its lines once.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let text: String = text.into();
        let mut line_starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                line_starts.push(i + 1);
            }
        }
        let char_checkpoints: Vec<usize> = if text.is_ascii() {
            vec![]
        } else {
            let mut out = Vec::with_capacity(text.len() / CHAR_BLOCK + 1);
            let mut chars = 0;
            for block in text.as_bytes().chunks(CHAR_BLOCK) {
                out.push(chars);
                // Continuation bytes are not characters.
                chars += block.iter().filter(|b| (**b as i8) >= -0x40).count();
            }
            out
        };
        SourceFile {
            name: name.into(),
            text: text.into(),
            line_starts: line_starts.into(),
            char_checkpoints: char_checkpoints.into(),
        }
    }

    /// Reads a file; an unreadable file becomes a diagnostic, never a panic.
    pub fn read(path: &std::path::Path) -> Result<Self, Diagnostic> {
        Self::read_limited(path, crate::limits::MAX_SOURCE_BYTES)
    }

    /// Reads a file of at most `max_bytes`; a larger one is refused before
    /// anything is allocated for it.
    pub fn read_limited(path: &std::path::Path, max_bytes: u64) -> Result<Self, Diagnostic> {
        let name = path.display().to_string();
        let io = |e: std::io::Error| {
            Diagnostic::error(ReadCode::Io, format!("cannot read `{name}`: {e}")).in_file(&name)
        };
        let size = std::fs::metadata(path).map_err(io)?.len();
        if size > max_bytes {
            return Err(Diagnostic::too_large(&name, size, max_bytes));
        }
        let bytes = std::fs::read(path).map_err(io)?;
        let text = String::from_utf8(bytes).map_err(|e| {
            Diagnostic::error(ReadCode::Encoding, format!("`{name}` is not valid UTF-8"))
                .in_file(&name)
                .expected(format!(
                    "UTF-8 text (invalid byte at offset {})",
                    e.utf8_error().valid_up_to()
                ))
        })?;
        Ok(SourceFile::new(name, text))
    }

    /// 1-based line and character column of a byte offset (clamped to the text).
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line_idx = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let start = self.line_starts[line_idx];
        let end = floor_char_boundary(&self.text, offset);
        let column = self.chars_before(end) - self.chars_before(start) + 1;
        (line_idx + 1, column)
    }

    /// Characters before byte `offset` (a character boundary).
    fn chars_before(&self, offset: usize) -> usize {
        if self.char_checkpoints.is_empty() {
            return offset;
        }
        let block = offset / CHAR_BLOCK;
        let from = block * CHAR_BLOCK;
        self.char_checkpoints[block]
            + self.text.as_bytes()[from..offset]
                .iter()
                .filter(|b| (**b as i8) >= -0x40)
                .count()
    }

    /// The 1-based `line`, shared, pointing at byte `offset`.
    pub fn source_line(&self, line: usize, offset: usize) -> SourceLine {
        let start = self
            .line_starts
            .get(line.saturating_sub(1))
            .copied()
            .unwrap_or(self.text.len());
        let text = self.line_text(line);
        SourceLine {
            text: self.text.clone(),
            line: start..start + text.len(),
            offset,
        }
    }

    /// Byte offset of a 1-based line and character column (clamped).
    pub fn offset_of(&self, line: usize, column: usize) -> usize {
        let Some(&start) = self.line_starts.get(line.saturating_sub(1)) else {
            return self.text.len();
        };
        let line_end = self
            .line_starts
            .get(line)
            .copied()
            .unwrap_or(self.text.len());
        if self.char_checkpoints.is_empty() {
            return (start + column.saturating_sub(1)).min(line_end.max(start));
        }
        let rest = &self.text[start..];
        let mut off = start;
        for (n, (i, _)) in rest.char_indices().enumerate() {
            if n + 1 == column {
                return start + i;
            }
            off = start + i;
        }
        off.min(self.text.len())
    }

    /// The text of 1-based `line`, without its line break (empty past the
    /// end).
    pub fn line_text(&self, line: usize) -> &str {
        let Some(&start) = self.line_starts.get(line.saturating_sub(1)) else {
            return "";
        };
        let end = self
            .line_starts
            .get(line)
            .map(|e| e.saturating_sub(1))
            .unwrap_or(self.text.len());
        self.text[start..end.max(start)].trim_end_matches('\r')
    }
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest candidate within a third of the word's length, if any.
pub fn did_you_mean<'a, I>(word: &str, candidates: I) -> Option<String>
where
    I: IntoIterator<Item = &'a str>,
{
    let n = word.chars().count();
    if n <= 2 {
        // Every short word is one edit from every other: no useful hint.
        return None;
    }
    let limit = (n / 3).max(1) + 1;
    candidates
        .into_iter()
        // The distance is at least the difference in length: skip the
        // search where that alone is over the limit.
        .filter(|c| c.chars().count().abs_diff(n) <= limit)
        .map(|c| (edit_distance(word, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(b.1)))
        .map(|(_, c)| format!("did you mean `{c}`?"))
}

/// Diagnostics of one kind in one file that a terminal shows in full; the
/// rest are counted in a closing line (all of them are in `--json`).
pub const SHOWN_PER_KIND: usize = 20;

/// Renders diagnostics for a terminal: at most [`SHOWN_PER_KIND`] of each
/// kind per file, then "… and N more `kind` errors in FILE".
pub fn render_all(diags: &[Diagnostic]) -> String {
    render_capped(diags, SHOWN_PER_KIND)
}

/// [`render_all`] with another cap (`usize::MAX`: every diagnostic).
pub fn render_capped(diags: &[Diagnostic], per_kind: usize) -> String {
    let mut out = String::new();
    let mut shown: BTreeMap<(Option<&str>, &str, Severity), usize> = BTreeMap::new();
    for d in diags {
        let file = d.location.as_ref().map(|l| l.file.as_str());
        let n = shown
            .entry((file, d.code.as_str(), d.severity))
            .or_default();
        *n += 1;
        if *n <= per_kind {
            out.push_str(&d.to_string());
            out.push('\n');
        }
    }
    for ((file, code, sev), n) in shown {
        if n > per_kind {
            let what = match sev {
                Severity::Error => "error",
                Severity::Warning => "warning",
            };
            let s = if n - per_kind == 1 { "" } else { "s" };
            let place = file.map(|f| format!(" in {f}")).unwrap_or_default();
            out.push_str(&format!(
                "… and {} more `{code}` {what}{s}{place} (all of them with --json)\n",
                n - per_kind
            ));
        }
    }
    out
}

/// Collects diagnostics up to a bound per kind and counts the rest, so a
/// reader fed a huge bad input keeps memory bounded. What it drops is only
/// counted: [`Sink::finish`] appends one closing diagnostic per kind.
#[derive(Debug, Default)]
pub struct Sink {
    /// The diagnostics kept, in the order pushed.
    pub diags: Vec<Diagnostic>,
    // Kinds are counted by name: one bound per name a reader sees, and the
    // closing diagnostics in the order of their names.
    kept: BTreeMap<&'static str, usize>,
    dropped: BTreeMap<&'static str, usize>,
    file: Option<String>,
}

impl Sink {
    /// Whether one more diagnostic of `code` would be kept. Check it before
    /// building an expensive one (a "did you mean" search).
    pub fn wants(&self, code: impl Into<Code>) -> bool {
        self.kept.get(code.into().as_str()).copied().unwrap_or(0)
            < crate::limits::MAX_DIAGNOSTICS_PER_KIND
    }

    /// Keeps `d` if its kind is under the bound, else only counts it.
    pub fn push(&mut self, d: Diagnostic) {
        if self.wants(d.code) {
            *self.kept.entry(d.code.as_str()).or_default() += 1;
            if self.file.is_none() {
                self.file = d.location.as_ref().map(|l| l.file.clone());
            }
            self.diags.push(d);
        } else {
            self.count_dropped(d.code);
        }
    }

    /// Whether a diagnostic of `code` should still search for a "did you
    /// mean" hint: only the first [`crate::limits::MAX_HINTS_PER_KIND`] do,
    /// since a search costs an edit distance per known name.
    pub fn wants_hint(&self, code: impl Into<Code>) -> bool {
        self.kept.get(code.into().as_str()).copied().unwrap_or(0)
            < crate::limits::MAX_HINTS_PER_KIND
    }

    /// Counts a diagnostic that was not built because [`Sink::wants`] said no.
    pub fn count_dropped(&mut self, code: impl Into<Code>) {
        *self.dropped.entry(code.into().as_str()).or_default() += 1;
    }

    /// Whether nothing was kept.
    pub fn is_empty(&self) -> bool {
        self.diags.is_empty()
    }

    /// The kept diagnostics, and one per kind that was cut, saying how many.
    pub fn finish(mut self) -> Vec<Diagnostic> {
        for (code, n) in std::mem::take(&mut self.dropped) {
            let mut d = Diagnostic::error(
                ReadCode::TooManyErrors,
                format!(
                    "{n} more `{code}` errors were not recorded (at most {} per kind)",
                    crate::limits::MAX_DIAGNOSTICS_PER_KIND
                ),
            );
            if let Some(f) = &self.file {
                d = d.in_file(f);
            }
            self.diags.push(d);
        }
        self.diags
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_characters() {
        let src = SourceFile::new("t", "ab\ncé d\n");
        assert_eq!(src.line_col(0), (1, 1));
        assert_eq!(src.line_col(3), (2, 1));
        assert_eq!(src.line_col(6), (2, 3));
        assert_eq!(src.offset_of(2, 3), 6);
        assert_eq!(src.line_text(2), "cé d");
    }

    #[test]
    fn long_lines_are_quoted_as_a_window_without_copying() {
        let line = format!("{}é{}", "a".repeat(50_000), "b".repeat(50_000));
        let src = SourceFile::new("t", line.clone());
        let d = Diagnostic::error(CheckCode::Type, "m").at(&src, 50_000, 1);
        assert_eq!(d.location.as_ref().map(|l| l.column), Some(50_001));
        let (quote, col) = d.source_line.as_ref().expect("quoted").quote();
        assert!(quote.chars().count() <= MAX_QUOTE + 2, "{}", quote.len());
        assert_eq!(quote.chars().nth(col - 1), Some('é'));
        // Many diagnostics share the one text.
        let ds: Vec<Diagnostic> = (0..1000)
            .map(|k| Diagnostic::error(CheckCode::Type, "m").at(&src, k * 90, 1))
            .collect();
        assert_eq!(Arc::strong_count(&src.text), 1 + 1 + ds.len());
        assert!(render_all(&ds).contains("… and 980 more `type` errors in t"));
    }

    #[test]
    fn suggestions_are_close_matches_only() {
        assert_eq!(
            did_you_mean("snk", ["sink", "bed"]).as_deref(),
            Some("did you mean `sink`?")
        );
        assert_eq!(did_you_mean("zzzzzz", ["sink", "bed"]), None);
    }
}

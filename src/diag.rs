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

use serde::Serialize;
use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

/// A location in a source file. Lines and columns are 1-based; columns count
/// characters, not bytes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Location {
    pub file: String,
    pub line: usize,
    pub column: usize,
    /// Number of characters to underline (at least 1).
    pub len: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Stable, kebab-case identifier of the error class, e.g. `unknown-field`.
    pub code: &'static str,
    pub message: String,
    pub location: Option<Location>,
    /// What the parser or checker expected at the location.
    pub expected: Option<String>,
    /// A suggestion, e.g. "did you mean `sink`?".
    pub help: Option<String>,
    /// The offending source line, filled in when the source is known.
    pub source_line: Option<String>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            location: None,
            expected: None,
            help: None,
            source_line: None,
        }
    }

    pub fn warning(code: &'static str, message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    pub fn at(mut self, src: &SourceFile, offset: usize, len: usize) -> Self {
        let (line, column) = src.line_col(offset);
        self.location = Some(Location {
            file: src.name.clone(),
            line,
            column,
            len: len.max(1),
        });
        self.source_line = Some(src.line_text(line).to_string());
        self
    }

    /// Location given directly as 1-based line and column (YAML markers).
    pub fn at_line_col(mut self, src: &SourceFile, line: usize, column: usize, len: usize) -> Self {
        self.location = Some(Location {
            file: src.name.clone(),
            line,
            column,
            len: len.max(1),
        });
        self.source_line = Some(src.line_text(line).to_string());
        self
    }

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

    pub fn expected(mut self, what: impl Into<String>) -> Self {
        self.expected = Some(what.into());
        self
    }

    pub fn help(mut self, what: impl Into<String>) -> Self {
        self.help = Some(what.into());
        self
    }

    pub fn maybe_help(self, what: Option<String>) -> Self {
        match what {
            Some(h) => self.help(h),
            None => self,
        }
    }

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
            if let Some(full) = &self.source_line {
                // Quote a window of very long lines around the column.
                let (text, column) = window(full, loc.column);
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

const MAX_QUOTE: usize = 120;

fn window(line: &str, column: usize) -> (String, usize) {
    let n = line.chars().count();
    if n <= MAX_QUOTE {
        return (line.to_string(), column);
    }
    let start = column
        .saturating_sub(MAX_QUOTE / 2)
        .min(n.saturating_sub(MAX_QUOTE));
    let body: String = line.chars().skip(start).take(MAX_QUOTE).collect();
    let prefix = if start > 0 { "…" } else { "" };
    let suffix = if start + MAX_QUOTE < n { "…" } else { "" };
    (
        format!("{prefix}{body}{suffix}"),
        column - start + prefix.chars().count(),
    )
}

/// A loaded source file, kept so diagnostics can quote it.
#[derive(Debug, Clone)]
pub struct SourceFile {
    pub name: String,
    pub text: String,
    line_starts: Vec<usize>,
}

impl SourceFile {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        let mut line_starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                line_starts.push(i + 1);
            }
        }
        SourceFile {
            name: name.into(),
            text,
            line_starts,
        }
    }

    /// Reads a file; an unreadable file becomes a diagnostic, never a panic.
    pub fn read(path: &std::path::Path) -> Result<Self, Diagnostic> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| {
            Diagnostic::error("io", format!("cannot read `{name}`: {e}")).in_file(&name)
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            Diagnostic::error("encoding", format!("`{name}` is not valid UTF-8"))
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
        let mut end = offset;
        while !self.text.is_char_boundary(end) {
            end -= 1;
        }
        let column = self.text[start..end].chars().count() + 1;
        (line_idx + 1, column)
    }

    /// Byte offset of a 1-based line and character column (clamped).
    pub fn offset_of(&self, line: usize, column: usize) -> usize {
        let Some(&start) = self.line_starts.get(line.saturating_sub(1)) else {
            return self.text.len();
        };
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
        .map(|c| (edit_distance(word, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(b.1)))
        .map(|(_, c)| format!("did you mean `{c}`?"))
}

/// Renders a list of diagnostics for a terminal.
pub fn render_all(diags: &[Diagnostic]) -> String {
    let mut out = String::new();
    for d in diags {
        out.push_str(&d.to_string());
        out.push('\n');
    }
    out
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
    fn suggestions_are_close_matches_only() {
        assert_eq!(
            did_you_mean("snk", ["sink", "bed"]).as_deref(),
            Some("did you mean `sink`?")
        );
        assert_eq!(did_you_mean("zzzzzz", ["sink", "bed"]), None);
    }
}

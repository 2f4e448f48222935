//! Tokens with byte offsets, shared by the instantiator and its evaluation.

/// A word or a punctuation mark of a text, where it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Token {
    /// Lower-cased word, or the punctuation character.
    pub text: String,
    /// Byte offset of its first character.
    pub start: usize,
    /// Byte offset one past its last.
    pub end: usize,
    /// A punctuation mark rather than a word.
    pub punct: bool,
}

/// Words (letters, digits, inner apostrophes and hyphens) and the
/// punctuation marks that separate clauses.
pub fn tokenize(s: &str) -> Vec<Token> {
    let mut out = vec![];
    let mut cur: Option<usize> = None;
    let chars: Vec<(usize, char)> = s.char_indices().collect();
    for (k, &(i, c)) in chars.iter().enumerate() {
        let next_alnum = chars.get(k + 1).is_some_and(|(_, n)| n.is_alphanumeric());
        let inner = (c == '\'' || c == '-' || c == '’') && cur.is_some() && next_alnum;
        if c.is_alphanumeric() || inner {
            cur.get_or_insert(i);
            continue;
        }
        if let Some(st) = cur.take() {
            out.push(Token {
                text: s[st..i].to_lowercase().replace('’', "'"),
                start: st,
                end: i,
                punct: false,
            });
        }
        if matches!(c, '.' | ',' | ';' | '!' | '?' | ':') {
            out.push(Token {
                text: c.to_string(),
                start: i,
                end: i + c.len_utf8(),
                punct: true,
            });
        }
    }
    if let Some(st) = cur {
        out.push(Token {
            text: s[st..].to_lowercase().replace('’', "'"),
            start: st,
            end: s.len(),
            punct: false,
        });
    }
    out
}

/// Word tokens only.
pub fn words(s: &str) -> Vec<Token> {
    tokenize(s).into_iter().filter(|t| !t.punct).collect()
}

/// A crude lemma, enough to align inflected words with FGR2R's lemmas and
/// to match plurals against the ontology.
pub fn lemma(w: &str) -> String {
    let irregular = [
        ("went", "go"),
        ("gone", "go"),
        ("left", "left"),
        ("took", "take"),
        ("taken", "take"),
        ("came", "come"),
        ("stood", "stand"),
        ("ran", "run"),
        ("found", "find"),
        ("saw", "see"),
        ("seen", "see"),
        ("led", "lead"),
        ("is", "be"),
        ("are", "be"),
        ("was", "be"),
        ("were", "be"),
        ("an", "a"),
        ("stairs", "stair"),
        ("steps", "step"),
        ("doors", "door"),
    ];
    if let Some((_, l)) = irregular.iter().find(|(a, _)| *a == w) {
        return l.to_string();
    }
    for suf in ["ing", "ed", "es", "s"] {
        // "pass", "cross", "across": a double s is the word, not a plural.
        if suf == "s" && w.ends_with("ss") {
            continue;
        }
        if let Some(stem) = w.strip_suffix(suf) {
            if stem.len() >= 3 {
                return stem.to_string();
            }
        }
    }
    w.to_string()
}

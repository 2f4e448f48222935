//! Reading an instruction into clauses: where each clause starts, its action,
//! its landmarks (through the ontology, with modifiers and spatial relations)
//! and its stop cue.

use super::*;

impl OfflineInstantiator<'_> {
    /// The instruction's clauses, in order.
    pub fn clauses(&self, instruction: &str) -> Vec<Clause> {
        let blanked = crate::instantiate::directive::blank(instruction);
        let toks = tokenize(&blanked);
        let words: Vec<&Token> = toks.iter().filter(|t| !t.punct).collect();
        if words.is_empty() {
            return vec![];
        }
        // Word index of each token (punctuation gets the next word's index).
        let mut widx = Vec::with_capacity(toks.len());
        let mut n = 0;
        for t in &toks {
            widx.push(n);
            if !t.punct {
                n += 1;
            }
        }
        let mut starts = vec![0usize];
        let push = |starts: &mut Vec<usize>, w: usize| {
            if w < words.len() && starts.last().is_some_and(|&l| w > l) {
                starts.push(w);
            }
        };
        for (k, t) in toks.iter().enumerate() {
            let w = widx[k];
            if t.punct {
                let next = words.get(w).map(|t| t.text.as_str()).unwrap_or("");
                let next2 = words.get(w + 1).map(|t| t.text.as_str()).unwrap_or("");
                match t.text.as_str() {
                    "." | "!" | "?" | ";" | ":" => push(&mut starts, w),
                    "," => {
                        let starts_clause = is_verb(next)
                            || SUBORDINATORS.contains(&next)
                            || (matches!(next, "and" | "then")
                                && (is_verb(next2) || next2 == "then"))
                            || next == "then";
                        if starts_clause {
                            push(&mut starts, w);
                        }
                    }
                    _ => {}
                }
                continue;
            }
            let next = words.get(w + 1).map(|t| t.text.as_str()).unwrap_or("");
            let next2 = words.get(w + 2).map(|t| t.text.as_str()).unwrap_or("");
            let prev = if w > 0 {
                words[w - 1].text.as_str()
            } else {
                ""
            };
            match t.text.as_str() {
                "and" | "then" => {
                    // `and` / `then` / `and then` before a motion verb opens a clause;
                    // `and` inside a list of landmarks does not.
                    let after = if next == "then" { next2 } else { next };
                    let after =
                        if matches!(after, "immediately" | "slightly" | "carefully" | "just") {
                            if next == "then" {
                                words.get(w + 3).map(|t| t.text.as_str()).unwrap_or("")
                            } else {
                                next2
                            }
                        } else {
                            after
                        };
                    if (is_verb(after) || SUBORDINATORS.contains(&after))
                        && !(t.text == "then" && prev == "and")
                    {
                        push(&mut starts, w);
                    }
                }
                _ => {}
            }
        }
        // Clause word ranges.
        let mut ranges: Vec<(usize, usize)> = starts.windows(2).map(|p| (p[0], p[1])).collect();
        ranges.push((*starts.last().unwrap_or(&0), words.len()));
        // A clause with no verb ("Once out,", "With the bed behind you,")
        // sets the scene for the next one and joins it; at the very end it
        // joins its predecessor instead.
        let mut merged: Vec<(usize, usize)> = vec![];
        let mut carry: Option<usize> = None;
        let n_ranges = ranges.len();
        for (k, r) in ranges.into_iter().enumerate() {
            let has_verb = words[r.0..r.1].iter().any(|t| is_verb(&t.text));
            let start = carry.take().unwrap_or(r.0);
            if !has_verb && k + 1 < n_ranges {
                carry = Some(start);
                continue;
            }
            match merged.last_mut() {
                Some(last) if !has_verb => last.1 = r.1,
                _ => merged.push((start, r.1)),
            }
        }
        if let Some(start) = carry {
            merged.push((start, words.len()));
        }
        // A bare turn ("turn left", "turn around") before `and <verb>` reads as
        // one movement with it.
        let mut joined: Vec<(usize, usize)> = vec![];
        for r in merged {
            if let Some(last) = joined.last_mut() {
                let prev: Vec<&str> = words[last.0..last.1]
                    .iter()
                    .map(|t| t.text.as_str())
                    .collect();
                let bare_turn = prev.len() <= 3
                    && matches!(verb_lemma(prev[0]).as_str(), "turn" | "veer" | "bear")
                    && prev[1..].iter().all(|w| {
                        matches!(
                            *w,
                            "left" | "right" | "around" | "slightly" | "sharply" | "back"
                        )
                    });
                let opens_with_and = words[r.0].text == "and";
                if bare_turn && opens_with_and {
                    last.1 = r.1;
                    continue;
                }
            }
            joined.push(r);
        }
        let merged = joined;
        merged
            .into_iter()
            .map(|(a, b)| self.analyse(instruction, &words, a, b))
            .collect()
    }

    fn analyse(&self, instruction: &str, words: &[&Token], a: usize, b: usize) -> Clause {
        let ws: Vec<&str> = words[a..b].iter().map(|t| t.text.as_str()).collect();
        let lem: Vec<String> = ws.iter().map(|w| verb_lemma(w)).collect();
        let mut verb_pos = lem.iter().position(|l| VERBS.contains(&l.as_str()));
        // "turn right and find the sink": the turn is incidental; the clause
        // is about the verb after `and`.
        if let Some(v) = verb_pos {
            if matches!(lem[v].as_str(), "turn" | "veer" | "bear") {
                let later = (v + 1..lem.len())
                    .find(|&i| ws[i - 1] == "and" && VERBS.contains(&lem[i].as_str()));
                if let Some(l) = later {
                    verb_pos = Some(l);
                }
            }
        }
        let has = |w: &str| ws.contains(&w);
        let stop_cue = lem.iter().enumerate().any(|(i, l)| {
            STOP_VERBS.contains(&l.as_str())
                // "end" and "stand" only as verbs, not "the end of the hall".
                && !(matches!(l.as_str(), "end" | "stand") && i > 0 && matches!(ws[i - 1], "the" | "an" | "a"))
        }) || ws.windows(2).any(|p| p == ["your", "destination"] || p == ["are", "done"] || p == ["the", "destination"]);
        let verb = verb_pos.map(|i| lem[i].as_str()).unwrap_or("");
        let after_verb = verb_pos.and_then(|i| ws.get(i + 1).copied()).unwrap_or("");
        let landmarks = self.landmarks(words, a, b, verb_pos.map(|i| i + a));
        let direction = direction(&ws);
        let first_room = landmarks
            .iter()
            .find(|l| self.onto.kind(l.label) == Some(LabelKind::Room));
        let action = if stop_cue
            && !landmarks
                .iter()
                .any(|l| matches!(l.relation, Relation::Past))
            && {
                // The stop verb is the clause's main verb, or comes after a short approach.
                let stop_at = lem.iter().position(|l| STOP_VERBS.contains(&l.as_str()));
                stop_at.is_some_and(|s| verb_pos.is_none_or(|v| s <= v + 6)) || verb_pos.is_none()
            } {
            if verb == "wait" {
                Action::Wait
            } else {
                Action::Stop
            }
        } else {
            match verb {
                "exit" | "leave" => Action::Exit,
                "enter" => Action::Enter,
                "pass" => Action::Pass,
                "follow" => Action::Follow,
                "cross" => Action::Cross,
                "find" | "locate" | "search" | "look" => Action::Search,
                // Slowing down towards a target is the final approach:
                // "slow as you near the towel", "ease up to the sink".
                "approach" | "slow" | "ease" | "creep" | "inch" => Action::Approach,
                "turn" | "veer" | "bear" | "make" | "hang" | "curve" => {
                    if landmarks.iter().any(|l| l.relation == Relation::Into)
                        && first_room.is_some()
                    {
                        Action::Enter
                    } else if has("through")
                        && landmarks
                            .iter()
                            .any(|l| self.onto.kind(l.label) == Some(LabelKind::Door))
                    {
                        // "turn through the doorway": the door is passed, not reached.
                        Action::Cross
                    } else {
                        Action::Turn
                    }
                }
                "stop" | "wait" | "stand" | "stay" | "pause" | "halt" => Action::Stop,
                _ => {
                    if matches!(after_verb, "out" | "outside") || (has("out") && has("of")) {
                        Action::Exit
                    } else if landmarks.iter().any(|l| l.relation == Relation::Past) {
                        Action::Pass
                    } else if landmarks.iter().any(|l| l.relation == Relation::Into) {
                        Action::Enter
                    } else if matches!(after_verb, "up" | "down" | "along")
                        && landmarks
                            .first()
                            .is_some_and(|l| l.relation == Relation::Along)
                    {
                        Action::Follow
                    } else if has("through") || has("across") {
                        Action::Cross
                    } else if matches!(after_verb, "up") && has("to") {
                        Action::Approach
                    } else {
                        Action::GoTo
                    }
                }
            }
        };
        let start = words[a].start;
        let end = words[b - 1].end;
        Clause {
            start,
            end,
            text: instruction[start..end].to_string(),
            words: (a, b),
            action,
            direction,
            landmarks,
            stop_cue,
            carrier: None,
        }
    }

    /// Ontology labels among words[a..b], longest match first, skipping the verb.
    fn landmarks(
        &self,
        words: &[&Token],
        a: usize,
        b: usize,
        verb: Option<usize>,
    ) -> Vec<Landmark> {
        let mut out = vec![];
        let mut i = a;
        while i < b {
            if Some(i) == verb
                || matches!(
                    words[i].text.as_str(),
                    "left" | "right" | "room" | "area" | "way" | "side"
                )
            {
                i += 1;
                continue;
            }
            let mut found = None;
            for len in (1..=4usize).rev() {
                if i + len > b {
                    continue;
                }
                let span: Vec<&str> = words[i..i + len].iter().map(|t| t.text.as_str()).collect();
                let joined = span.join("_");
                let mut hit = self.onto.lookup(&joined);
                if hit.is_none() {
                    let mut sing: Vec<String> = span.iter().map(|s| s.to_string()).collect();
                    if let Some(last) = sing.last_mut() {
                        *last = lemma(last);
                    }
                    hit = self.onto.lookup(&sing.join("_"));
                }
                if let Some(id) = hit {
                    // A verb-like noun ("exit", "step", "stop") right after a
                    // clause start or "to" is the verb, not a landmark.
                    let as_verb =
                        len == 1 && is_verb(span[0]) && (i == a || words[i - 1].text == "to");
                    if !as_verb {
                        found = Some((id, len));
                        break;
                    }
                }
            }
            match found {
                Some((label, len)) => {
                    let before: Vec<&str> = words[a.max(i.saturating_sub(6))..i]
                        .iter()
                        .map(|t| t.text.as_str())
                        .collect();
                    let after: Vec<&str> = words[(i + len).min(b)..(i + len + 3).min(b)]
                        .iter()
                        .map(|t| t.text.as_str())
                        .collect();
                    let mut modifiers: Vec<String> = before
                        .iter()
                        .rev()
                        .take_while(|w| {
                            !matches!(**w, "past" | "to" | "into" | "through" | "of" | "by" | "at")
                        })
                        .filter(|w| MODIFIERS.contains(w))
                        .map(|w| w.to_string())
                        .collect();
                    modifiers.reverse();
                    if after.len() >= 3 && after[0] == "on" && matches!(after[2], "left" | "right")
                    {
                        modifiers.push(after[2].to_string());
                    }
                    let relation = relation_before(&before);
                    out.push(Landmark {
                        label,
                        name: self.onto.name(label).to_string(),
                        relation,
                        modifiers,
                        word: i,
                    });
                    i += len;
                }
                None => i += 1,
            }
        }
        out
    }
}

/// The words a landmark's relation can be read from.
const RELATION_WORDS: [&str; 26] = [
    "of", "to", "outside", "past", "passed", "by", "beyond", "through", "across", "via", "towards",
    "toward", "into", "in", "inside", "onto", "near", "beside", "besides", "at", "along", "down",
    "up", "around", "between", "from",
];

/// Nouns that count things ("a flight of stairs", "the set of doors"): the
/// relation is the one before them.
const QUANTITY_NOUNS: [&str; 6] = ["flight", "set", "pair", "row", "couple", "series"];

/// Words the look-back for a relation does not cross: a verb or a new
/// clause means the landmark has no preposition of its own.
const RELATION_BARRIERS: [&str; 10] = [
    "and", "then", "until", "once", "when", "after", "before", "while", "you", "it",
];

/// The spatial relation a landmark has, from the words before it. The
/// look-back crosses the landmark's noun phrase: articles, known modifiers,
/// counting nouns ("flight of") and up to two other words ("past the
/// dinning table", "by the salon chair": people's adjectives, nouns used as
/// modifiers and misspellings are open-ended), but no verb or clause word.
fn relation_before(before: &[&str]) -> Relation {
    let n = before.len();
    let last = |k: usize| if k <= n { before[n - k] } else { "" };
    let mut k = 1;
    let mut unknown = 0;
    while k <= n {
        let w = last(k);
        if matches!(w, "the" | "a" | "an" | "your" | "this" | "that") || MODIFIERS.contains(&w) {
            k += 1;
        } else if w == "of" && QUANTITY_NOUNS.contains(&last(k + 1)) {
            k += 2;
        } else if RELATION_WORDS.contains(&w)
            || RELATION_BARRIERS.contains(&w)
            || is_verb(w)
            || unknown == 2
        {
            break;
        } else {
            unknown += 1;
            k += 1;
        }
    }
    let p = last(k);
    let p2 = if k < n { last(k + 1) } else { "" };
    match (p2, p) {
        ("end", "of") => Relation::AtEndOf,
        ("front", "of") => Relation::InFrontOf,
        ("out", "of") | (_, "outside") => Relation::OutOf,
        ("next", "to") => Relation::NextTo,
        ("up", "to") => Relation::Towards,
        // "passed" as people often write "past": "go passed the tub".
        (_, "past") | (_, "passed") | (_, "by") | (_, "beyond") => Relation::Past,
        (_, "through") | (_, "across") | (_, "via") => Relation::Through,
        (_, "to") | (_, "towards") | (_, "toward") => Relation::Towards,
        (_, "into") | (_, "in") | (_, "inside") | (_, "onto") => Relation::Into,
        (_, "near") | (_, "beside") | (_, "besides") => Relation::NextTo,
        (_, "at") => Relation::At,
        (_, "along") | (_, "down") | (_, "up") => Relation::Along,
        (_, "around") => Relation::Around,
        (_, "between") => Relation::Between,
        _ => Relation::Plain,
    }
}

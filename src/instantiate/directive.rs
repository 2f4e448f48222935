//! Route-management directives: clauses that say *how* to carry out the
//! route rather than *where* it goes — how to treat a landmark ("treat the
//! lamp as a waypoint, not the goal"), how to recover ("if you miss a turn,
//! redo only that turn"), how to move ("use careful motion throughout"), or
//! to carry on ("and keep going"). They carry no stage of their own, so the
//! instantiator blanks them before splitting.
//!
//! They are recognised by their structure — a role-assigning verb with a
//! role noun, plan-management vocabulary or a failure conditional, a manner
//! noun, a bare continuation — not by a list of phrases, so paraphrases no
//! template wrote are recognised too.

use super::text::{lemma, tokenize, Token};
use std::ops::Range;

/// Verbs that assign a landmark a role in the task.
const ROLE_VERBS: [&str; 9] = [
    "treat", "consider", "regard", "count", "view", "think", "take", "mark", "note",
];

/// Roles a landmark can be given.
const ROLE_NOUNS: [&str; 13] = [
    "point",
    "waypoint",
    "checkpoint",
    "marker",
    "endpoint",
    "destination",
    "goal",
    "target",
    "intermediate",
    "midpoint",
    "finish",
    "reference",
    "landmark",
];

/// What the final stop may be called after a negation ("not the endpoint").
const END_NOUNS: [&str; 6] = ["endpoint", "destination", "goal", "end", "target", "finish"];

/// The vocabulary of managing a plan rather than walking it.
const PLAN_WORDS: [&str; 11] = [
    "prefix",
    "stage",
    "repair",
    "redo",
    "replan",
    "re-plan",
    "recover",
    "recovery",
    "backtrack",
    "retrace",
    "fix",
];

/// What a failure conditional ("if … missed") is about.
const FAILURE_WORDS: [&str; 10] = [
    "miss",
    "missed",
    "need",
    "needed",
    "necessary",
    "lose",
    "lost",
    "wrong",
    "fail",
    "overshoot",
];

/// How one moves, as opposed to where.
const MANNER_NOUNS: [&str; 6] = ["motion", "movement", "speed", "pace", "gait", "manner"];

/// Words a bare continuation is made of ("and keep going", "carry on").
const CONTINUATION: [&str; 9] = [
    "and", "then", "just", "keep", "going", "moving", "carry", "on", "continue",
];

/// Byte ranges of `instruction` that are directives, in order.
pub fn ranges(instruction: &str) -> Vec<Range<usize>> {
    let toks = tokenize(instruction);
    let mut out: Vec<Range<usize>> = vec![];
    // Segments between punctuation marks; in each, the whole segment or a
    // tail from an `and`/`then` may be a directive.
    let mut seg_start = 0;
    for k in 0..=toks.len() {
        if k < toks.len() && !toks[k].punct {
            continue;
        }
        let seg = &toks[seg_start..k];
        seg_start = k + 1;
        if seg.is_empty() {
            continue;
        }
        let found = std::iter::once(0)
            .chain((1..seg.len()).filter(|&i| matches!(seg[i].text.as_str(), "and" | "then")))
            .find(|&i| is_directive(&seg[i..]));
        if let Some(i) = found {
            out.push(seg[i].start..seg[seg.len() - 1].end);
        }
    }
    out
}

/// The instruction with its directives blanked out, byte for byte, so every
/// span still indexes the original text.
pub fn blank(instruction: &str) -> String {
    let mut out = instruction.as_bytes().to_vec();
    for r in ranges(instruction) {
        for b in &mut out[r] {
            *b = b' ';
        }
    }
    // Only ASCII spaces replaced whole tokens (which start and end on
    // character boundaries), so this is valid UTF-8.
    String::from_utf8(out).unwrap_or_else(|_| instruction.to_string())
}

fn is_directive(words: &[Token]) -> bool {
    let lem: Vec<String> = words.iter().map(|t| lemma(&t.text)).collect();
    let has = |set: &[&str]| lem.iter().any(|l| set.contains(&l.as_str()));
    let raw = |w: &str| words.iter().any(|t| t.text == w);
    // "treat the lamp as a waypoint", "consider the sofa only a marker"
    let role = has(&ROLE_VERBS) && has(&ROLE_NOUNS);
    // "…, not the endpoint", "rather than your destination", "don't stop at it"
    let negated_end = words.windows(3).any(|w| {
        matches!(
            w[0].text.as_str(),
            "not" | "than" | "instead" | "isn't" | "never"
        ) && END_NOUNS.contains(&lemma(&w[2].text).as_str())
    });
    // "don't stop at the first sink" (but "do not stop until the kitchen"
    // is a route: it says where the stop is).
    let negated_stop = words.windows(2).any(|w| {
        matches!(w[0].text.as_str(), "don't" | "not" | "never")
            && matches!(w[1].text.as_str(), "stop" | "halt" | "end" | "finish")
    }) && !["until", "till", "before", "when", "unless"]
        .iter()
        .any(|w| raw(w));
    // "if a doorway is missed", "if needed", "only if necessary"
    let conditional_failure = lem
        .iter()
        .enumerate()
        .filter(|(_, l)| matches!(l.as_str(), "if" | "unless" | "should"))
        .any(|(i, _)| {
            lem[i + 1..]
                .iter()
                .take(7)
                .any(|l| FAILURE_WORDS.contains(&l.as_str()))
        });
    let plan = has(&PLAN_WORDS) || conditional_failure;
    let manner = has(&MANNER_NOUNS);
    let continuation = words
        .iter()
        .all(|t| CONTINUATION.contains(&t.text.as_str()))
        && (raw("keep") || raw("carry") || raw("continue"))
        && words.len() >= 2;
    role || negated_end || negated_stop || plan || manner || continuation
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kept(s: &str) -> String {
        blank(s).split_whitespace().collect::<Vec<_>>().join(" ")
    }

    #[test]
    fn directives_are_blanked_and_routes_kept() {
        assert_eq!(
            kept("Exit the kitchen and keep going. Treat the painting as an intermediate point, not the endpoint. Then stop at the mirror."),
            "Exit the kitchen . , . Then stop at the mirror."
        );
        assert_eq!(
            kept("Keep going straight past the sofa."),
            "Keep going straight past the sofa."
        );
        assert_eq!(
            kept("Walk past the bed and continue into the hallway."),
            "Walk past the bed and continue into the hallway."
        );
    }

    #[test]
    fn paraphrases_no_template_wrote() {
        for (text, rest) in [
            (
                "Consider the lamp a waypoint rather than the goal. Stop at the sink.",
                ". Stop at the sink.",
            ),
            (
                "Think of the plant as a checkpoint; enter the office.",
                "; enter the office.",
            ),
            (
                "If you miss a door, fix only that turn. Go left.",
                ", . Go left.",
            ),
            (
                "Redo only the next turn should it be wrong, then stop by the bed.",
                ", then stop by the bed.",
            ),
            (
                "Don't stop at the first sink. Find the sink in the bathroom.",
                ". Find the sink in the bathroom.",
            ),
            (
                "Adjust your pace to each part of the route: exit the bedroom.",
                ": exit the bedroom.",
            ),
            ("Leave the den and carry on.", "Leave the den ."),
            (
                "Walk down the hall and do not stop until you reach the kitchen.",
                "Walk down the hall and do not stop until you reach the kitchen.",
            ),
        ] {
            assert_eq!(kept(text), rest, "{text}");
        }
    }

    #[test]
    fn spans_stay_valid() {
        let s = "Ve à la cuisine and keep going. Stop.";
        assert_eq!(blank(s).len(), s.len());
    }
}

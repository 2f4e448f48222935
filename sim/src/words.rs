//! What executors read off a stage's words, the same in both worlds: the
//! words, and the turn they ask for.

/// The words of `text`, lower-cased, punctuation dropped.
pub fn words_of(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

/// The heading a stage's words ask for on its first move, in degrees
/// positive to the left; `None` when they name no direction.
///
/// The first turn the words name decides ("turn right and pass the sofa on
/// your left" turns right; "go straight, then left" goes straight). A side
/// is not a turn: "on your left", "on the right", "the left side", "to the
/// left of the door" place a landmark. "Slightly" halves the turn; "around"
/// and "back" turn about only after a turning verb ("walk around the table"
/// does not), "behind" only as "behind you".
pub fn direction_of(text: &str) -> Option<f32> {
    let words = words_of(text);
    let at = |i: usize| words.get(i).map(String::as_str);
    let before = |i: usize, k: usize| i.checked_sub(k).and_then(&at);
    let turning = |w: Option<&str>| matches!(w, Some("turn" | "turning" | "turned" | "spin"));
    let returning =
        |w: Option<&str>| turning(w) || matches!(w, Some("go" | "head" | "walk" | "come" | "step"));
    for (i, w) in words.iter().enumerate() {
        match w.as_str() {
            "left" | "right" => {
                let side = before(i, 1) == Some("on")
                    || (matches!(before(i, 1), Some("your" | "the")) && before(i, 2) == Some("on"))
                    || matches!(at(i + 1), Some("side" | "of" | "hand"));
                if side {
                    continue;
                }
                let slight = [1, 2]
                    .iter()
                    .any(|&k| matches!(before(i, k), Some("slight" | "slightly")));
                let turn = if w == "left" { 90.0 } else { -90.0 };
                return Some(if slight { turn / 2.0 } else { turn });
            }
            "around" if turning(before(i, 1)) => return Some(180.0),
            "back" if returning(before(i, 1)) => return Some(180.0),
            "behind" if at(i + 1) == Some("you") => return Some(180.0),
            "straight" | "forward" | "ahead" => return Some(0.0),
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::direction_of;

    #[test]
    fn the_first_turn_decides_and_a_side_is_not_a_turn() {
        assert_eq!(direction_of("Turn left"), Some(90.0));
        assert_eq!(
            direction_of("Turn right and pass the sofa on your left"),
            Some(-90.0)
        );
        assert_eq!(direction_of("Go straight, then turn left"), Some(0.0));
        assert_eq!(direction_of("Walk past the table on the left"), None);
        assert_eq!(direction_of("Keep the couch on your right side"), None);
        assert_eq!(
            direction_of("Enter the door to the left of the mirror"),
            None
        );
        assert_eq!(
            direction_of("Walk down the hall and to the right"),
            Some(-90.0)
        );
        assert_eq!(direction_of("Veer slightly left"), Some(45.0));
        assert_eq!(direction_of("Take a slight right"), Some(-45.0));
    }

    #[test]
    fn around_and_back_turn_about_only_after_a_turn() {
        assert_eq!(direction_of("Turn around"), Some(180.0));
        assert_eq!(direction_of("Walk around the table"), None);
        assert_eq!(direction_of("Go back into the hall"), Some(180.0));
        assert_eq!(direction_of("The door behind you"), Some(180.0));
        assert_eq!(direction_of("Stand behind the couch"), None);
    }
}

//! What a wrong decision costs, as a rule file states it, and the
//! thresholds on the stage belief that follow from it.
//!
//! A row that promotes on the layer's own evidence, or takes an executor's
//! claim, is a bet that the active stage is done. With `p` the belief's
//! probability that it is (`active.done_p`), promoting costs
//! `(1 - p) · early_promotion` in expectation and waiting a step costs
//! `p · late_promotion`, so a promotion is worth it once
//! `p >= early / (early + late)`: that is the `promote` threshold. Taking a
//! claim costs `(1 - p) · missed_fault`, doubting it `p · false_rejection`:
//! the `accept` threshold is `missed / (missed + false_rejection)`. An
//! executor is `trusted`, and waited for while it walks, when its reports
//! are right at least as often as a promotion must be: `trusted` is the
//! `promote` threshold read as a reliability. Rows name these in place of
//! numbers (`belief_done: ">= promote"`), so changing a cost moves every
//! row that bets on it (`docs/belief.md`, "Trust").

use crate::diag::{did_you_mean, Diagnostic, RulesCode, SourceFile};
use crate::yamlx;

/// The costs of the four mistakes, in any common unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Costs {
    /// Handing a stage on before it is done.
    pub early_promotion: f64,
    /// Handing it on a step later than it could have been.
    pub late_promotion: f64,
    /// Doubting a true claim (a refine, retry or transfer it did not need).
    pub false_rejection: f64,
    /// Taking a false claim.
    pub missed_fault: f64,
}

/// The names a row's threshold may use, with what each means.
pub const THRESHOLDS: [(&str, &str); 3] = [
    (
        "promote",
        "early_promotion / (early_promotion + late_promotion): the stage belief a promotion needs",
    ),
    (
        "accept",
        "missed_fault / (missed_fault + false_rejection): the stage belief a claim needs to be taken",
    ),
    (
        "trusted",
        "the promote threshold read as a reliability: an executor at least this reliable is waited for",
    ),
];

const KEYS: [&str; 4] = [
    "early_promotion",
    "late_promotion",
    "false_rejection",
    "missed_fault",
];

impl Costs {
    /// The value of the threshold called `name`, if there is one.
    pub fn threshold(&self, name: &str) -> Option<f64> {
        let ratio = |a: f64, b: f64| a / (a + b);
        match name {
            "promote" | "trusted" => Some(ratio(self.early_promotion, self.late_promotion)),
            "accept" => Some(ratio(self.missed_fault, self.false_rejection)),
            _ => None,
        }
    }

    /// Reads a rule file's `costs:` mapping: every key once, each a
    /// positive finite number.
    pub fn load(
        src: &SourceFile,
        node: &marked_yaml::Node,
        diags: &mut Vec<Diagnostic>,
    ) -> Result<Costs, Diagnostic> {
        let map = yamlx::as_map(src, node, "`costs`")?;
        yamlx::check_keys(src, map, &KEYS, "`costs`", diags);
        let mut values = [0.0; 4];
        for (slot, key) in values.iter_mut().zip(KEYS) {
            let v = yamlx::required(src, map, key, "`costs`")?;
            let s = yamlx::as_scalar(src, v, &format!("`{key}`"))?;
            match s.as_str().trim().parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => *slot = x,
                _ => {
                    return Err(yamlx::at(
                        Diagnostic::error(
                            RulesCode::Range,
                            format!("cost `{key}` is `{}`", s.as_str()),
                        )
                        .expected(
                            "a positive number (costs are compared with each other, in any unit)",
                        ),
                        src,
                        s.span(),
                        s.as_str().len(),
                    ))
                }
            }
        }
        let [early_promotion, late_promotion, false_rejection, missed_fault] = values;
        Ok(Costs {
            early_promotion,
            late_promotion,
            false_rejection,
            missed_fault,
        })
    }
}

/// Why a named threshold could not be read, as the text a diagnostic
/// expects (`None`: the name is known and `costs` gives it).
pub fn resolve(name: &str, costs: Option<&Costs>) -> Result<f64, String> {
    let known = THRESHOLDS.iter().map(|(n, _)| *n);
    if !THRESHOLDS.iter().any(|(n, _)| *n == name) {
        let hint = did_you_mean(name, known)
            .map(|h| format!(" ({h})"))
            .unwrap_or_default();
        return Err(format!(
            "a number, or a threshold the costs set: `promote`, `accept` or `trusted`{hint}"
        ));
    }
    match costs {
        Some(c) => Ok(c.threshold(name).expect("known threshold")),
        None => Err(format!(
            "a `costs:` section before the rows that use `{name}` (early_promotion, late_promotion, false_rejection, missed_fault)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_follow_from_the_costs() {
        let c = Costs {
            early_promotion: 3.0,
            late_promotion: 1.0,
            false_rejection: 1.0,
            missed_fault: 1.0,
        };
        assert_eq!(c.threshold("promote"), Some(0.75));
        assert_eq!(c.threshold("trusted"), Some(0.75));
        assert_eq!(c.threshold("accept"), Some(0.5));
        assert_eq!(c.threshold("patience"), None);
        assert!(resolve("promot", Some(&c)).unwrap_err().contains("promote"));
        assert!(resolve("accept", None).unwrap_err().contains("costs:"));
    }
}

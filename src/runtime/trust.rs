//! How far to believe each executor: a reliability per executor, the
//! probability that a report of its is true, held as a Beta posterior.
//!
//! The schema declares a prior per executor (`route_nav: route reliability
//! 0.8`), a host may calibrate it ([`BeliefConfig::reliability`]), and the
//! posterior moves within an episode as later evidence corroborates or
//! contradicts what the executor said. The stage belief reads a report
//! through it (`docs/belief.md`, "Trust"): a claim of success multiplies the
//! odds that the active stage is done by `r / (1 - r)`, and an executor that
//! has acted and still walks divides them by the same ratio raised to
//! [`BeliefConfig::walking_weight`], so the layer's own evidence must
//! outweigh a reliable executor before a promotion goes ahead of it.

use super::belief::BeliefConfig;
use crate::lang::Schema;

/// One executor's posterior: `Beta(true_reports, false_reports)`, the prior
/// counted as [`BeliefConfig::trust_strength`] reports.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Posterior {
    true_reports: f64,
    false_reports: f64,
}

impl Posterior {
    fn mean(self) -> f64 {
        self.true_reports / (self.true_reports + self.false_reports)
    }
}

/// Why the trust in an executor moved, for whoever reads a trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Its claim of success came where the stage's own handoff holds.
    ClaimCorroborated,
    /// Its claim of success came with a live cue against the plan.
    ClaimContradicted,
    /// It says it walks, and has made no progress for
    /// [`BeliefConfig::stall_steps`] steps.
    Stalled,
    /// It says it walks, and a live cue turned against the plan.
    WalkContradicted,
}

/// The reliability of every executor the schema declares, by index.
#[derive(Debug, Clone, PartialEq)]
pub struct Trust {
    prior: Vec<f64>,
    posterior: Vec<Posterior>,
    strength: f64,
}

impl Trust {
    /// Every executor at its prior: the host's calibrated value where
    /// `cfg.reliability` names it, else the schema's declared one.
    pub fn new(schema: &Schema, cfg: &BeliefConfig) -> Trust {
        let prior: Vec<f64> = schema
            .executors
            .iter()
            .map(|e| {
                cfg.reliability
                    .get(&e.name)
                    .copied()
                    .unwrap_or(e.reliability)
                    .clamp(0.5, 0.999)
            })
            .collect();
        let strength = cfg.trust_strength.max(1e-3);
        let posterior = prior
            .iter()
            .map(|&r| Posterior {
                true_reports: r * strength,
                false_reports: (1.0 - r) * strength,
            })
            .collect();
        Trust {
            prior,
            posterior,
            strength,
        }
    }

    /// The posterior mean reliability of executor `e`; an executor the
    /// schema does not declare (a packet naming none) is the default.
    pub fn reliability(&self, e: Option<usize>) -> f64 {
        e.and_then(|e| self.posterior.get(e))
            .map_or(crate::lang::DEFAULT_RELIABILITY, |p| p.mean())
    }

    /// Counts `weight` reports of executor `e` as true (`verdict` says why).
    pub fn judge(&mut self, e: usize, verdict: Verdict, weight: f64) {
        let Some(p) = self.posterior.get_mut(e) else {
            return;
        };
        let w = weight.clamp(0.0, 1.0);
        match verdict {
            Verdict::ClaimCorroborated => p.true_reports += w,
            Verdict::ClaimContradicted | Verdict::Stalled | Verdict::WalkContradicted => {
                p.false_reports += w
            }
        }
    }

    /// Back to the priors (a new episode).
    pub fn reset(&mut self) {
        let s = self.strength;
        for (p, &r) in self.posterior.iter_mut().zip(&self.prior) {
            *p = Posterior {
                true_reports: r * s,
                false_reports: (1.0 - r) * s,
            };
        }
    }
}

/// The odds factor a report of an executor with reliability `r` puts on
/// "the active stage is done": `r / (1 - r)` for a claim.
pub fn claim_odds(r: f64) -> f64 {
    let r = r.clamp(0.5, 0.999);
    r / (1.0 - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Schema {
        let text = crate::project::EMBEDDED_SCHEMA.replacen(
            "route_nav: route reliability 0.5",
            "route_nav: route reliability 0.9",
            1,
        );
        let src = crate::diag::SourceFile::new("evidence.cfs", text);
        Schema::from_source(&src).expect("schema")
    }

    #[test]
    fn priors_come_from_the_schema_unless_the_host_calibrates_them() {
        let s = schema();
        let t = Trust::new(&s, &BeliefConfig::default());
        assert!((t.reliability(Some(0)) - 0.9).abs() < 1e-12);
        assert!((t.reliability(Some(1)) - 0.5).abs() < 1e-12);
        assert!((t.reliability(None) - crate::lang::DEFAULT_RELIABILITY).abs() < 1e-12);
        let mut cfg = BeliefConfig::default();
        cfg.reliability.insert("local_search".into(), 0.8);
        let t = Trust::new(&s, &cfg);
        assert!((t.reliability(Some(1)) - 0.8).abs() < 1e-12);
    }

    #[test]
    fn contradicted_reports_lower_trust_and_corroborated_ones_raise_it() {
        let s = schema();
        let mut t = Trust::new(&s, &BeliefConfig::default());
        let before = t.reliability(Some(0));
        t.judge(0, Verdict::Stalled, 1.0);
        let after = t.reliability(Some(0));
        assert!(after < before, "{after} < {before}");
        t.judge(0, Verdict::ClaimCorroborated, 1.0);
        t.judge(0, Verdict::ClaimCorroborated, 1.0);
        assert!(t.reliability(Some(0)) > after);
        t.reset();
        assert_eq!(t.reliability(Some(0)), before);
    }

    #[test]
    fn a_claim_doubles_the_odds_at_the_default_reliability() {
        assert!((claim_odds(crate::lang::DEFAULT_RELIABILITY) - 2.0).abs() < 1e-9);
        assert!((claim_odds(0.9) - 9.0).abs() < 1e-9);
    }
}

//! What the monitor estimates from the history it keeps: the active
//! target's ambiguity, the executor's oscillation and fitness, the region
//! estimate's instability, and the packet's uncertainty from them.

use super::Monitor;
use crate::runtime::events::Detection;
use crate::runtime::port::ExecStatus;

impl Monitor {
    /// How ambiguous the active target is in this observation: several
    /// instances in view, or a look-alike class alongside it.
    pub(super) fn ambiguity(&self, dets: &[Detection]) -> f64 {
        let Some(t) = self.plan.target else {
            return 0.0;
        };
        let instances = dets.iter().filter(|d| d.label == t).count();
        if instances == 0 {
            return 0.0;
        }
        let best = dets
            .iter()
            .filter(|d| d.label == t)
            .map(|d| d.confidence)
            .fold(0.0, f64::max);
        let lookalike = self.similar.get(t as usize).is_some_and(|sim| {
            dets.iter()
                .any(|d| sim.contains(&d.label) && d.confidence >= self.cfg.lookalike_ratio * best)
        });
        let mut a: f64 = 0.0;
        if instances > 1 {
            a = a.max(self.cfg.several_instances_ambiguity);
        }
        if lookalike {
            a = a.max(self.cfg.lookalike_ambiguity);
        }
        a
    }

    /// Share of sign changes among recent progress deltas: an executor
    /// going back and forth.
    pub(super) fn oscillation(&self) -> f64 {
        let d: Vec<f64> = self
            .progress_hist
            .iter()
            .zip(self.progress_hist.iter().skip(1))
            .map(|(a, b)| b - a)
            .filter(|x| x.abs() > 1e-3)
            .collect();
        if d.len() < 3 {
            return 0.0;
        }
        let flips = d
            .windows(2)
            .filter(|w| w[0].signum() != w[1].signum())
            .count();
        flips as f64 / (d.len() - 1) as f64
    }

    pub(super) fn fitness(&self) -> f64 {
        if self.executor.is_none() {
            return 0.0;
        }
        // Self-confidence counts, but an exploring executor is not unfit for
        // being unsure; stalling, oscillating and blockage are what show it.
        let conf = self.report.confidence.clamp(0.0, 1.0);
        let base = self.cfg.fitness_confidence_base;
        let mut f =
            (base + (1.0 - base) * conf) * (-(self.stalled as f64) / self.cfg.stall_scale).exp();
        f *= 1.0 - 0.5 * self.oscillation();
        if self.report.status == ExecStatus::Blocked {
            f *= self.cfg.blocked_fitness;
        }
        if self.report.recovering {
            f *= self.cfg.recovering_fitness;
        }
        // A just-started executor has not had time to show anything.
        if self.exec_steps < self.cfg.fitness_warmup {
            f = f.max(self.cfg.warmup_fitness);
        }
        f.clamp(0.0, 1.0)
    }

    pub(super) fn region_instability(&self) -> f64 {
        let n = self.region_hist.len();
        if n < 2 {
            return 0.0;
        }
        let flips = self
            .region_hist
            .iter()
            .zip(self.region_hist.iter().skip(1))
            .filter(|(a, b)| a != b)
            .count();
        (flips as f64 / (n - 1) as f64 * 2.0).min(1.0)
    }

    /// How unsure the grounding is: the active target's ambiguity (look-alikes,
    /// several instances, or a settled track that stays weak) or the region
    /// estimate flickering.
    pub(super) fn uncertainty(&self) -> f64 {
        let step = self.step;
        let target_track = self
            .plan
            .target
            .and_then(|t| self.track(t))
            .filter(|a| a.last_seen == step);
        // A settled track (seen a few steps) that stays weak is uncertain too;
        // a fresh one is only still building confidence.
        let weak = target_track
            .filter(|a| step.saturating_sub(a.first_seen) >= self.cfg.settle_steps)
            .map(|a| 1.0 - a.confidence)
            .unwrap_or(0.0);
        let ambiguity = if target_track.is_some() {
            self.target_ambiguity.max(weak)
        } else {
            0.0
        };
        ambiguity.max(self.region_instability()).clamp(0.0, 1.0)
    }
}

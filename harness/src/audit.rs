//! Whether a handoff was supported: the simulator knows the truth (the room
//! the body is truly in, the landmarks truly near it), so the harness can
//! judge, for every stage an agent hands on, whether that stage's goal was
//! achieved. The engine never sees any of this; it is measurement only.
//!
//! A stage is judged by what its contract names: an exit by leaving the
//! place (room instance) it began in; a room target by being in a room of
//! that kind; an object or door target by having been within reach of an
//! instance of that class at some point during the stage (reach: 2 m in line
//! of sight in the houses, the 3 m annotation radius on R2R's graph). A stage
//! that names nothing checkable (a bare turn, "go straight") is not judged,
//! and each stage is judged once, on its first handoff (a repair that re-runs
//! a validated prefix hands its stages on again).
//!
//! A STOP is judged by the stop stage's goal where the body stands: in a room
//! of the target's kind, or within reach of an instance of the target class
//! now (not at some point during the stage).

use contextflow::Workflow;
use contextflow::{LabelKind, Ontology};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// The true state where the body is, this step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Truth {
    /// The room instance (house room id; on the graph, the region).
    pub place: Option<String>,
    /// Its kind, as the ontology names it.
    pub room: Option<String>,
    /// Classes with an instance within reach.
    pub reached: Vec<String>,
}

/// Counts of an episode's judged handoffs.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Support {
    /// Stages handed on whose goal could be judged.
    pub handoffs: u32,
    /// Of those, the ones whose goal was not achieved.
    pub unsupported: u32,
    /// STOPs whose stop stage could be judged (absent in older outputs).
    #[serde(default)]
    pub stops: u32,
    /// Of those, the ones made away from the stop stage's target.
    #[serde(default)]
    pub unsupported_stops: u32,
    /// Per executor, its claims of success whose stage could be judged, and
    /// how many were true: what a reliability prior is calibrated from
    /// (counted where executors run undisturbed, by the baselines).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub claims: BTreeMap<String, ClaimTally>,
}

/// A report [`StageAudit::reported`] tallies, by the executor that made it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reported<'a> {
    /// It claimed the stage done.
    Claim(&'a str),
    /// It walked on, having acted.
    Walk(&'a str),
}

/// An executor's judged claims.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClaimTally {
    /// Claims whose stage names something checkable.
    pub judged: u32,
    /// Of those, the ones made where the stage's goal was achieved.
    pub true_claims: u32,
    /// Steps it walked on, having acted, in a stage that names something
    /// checkable.
    #[serde(default)]
    pub walks_judged: u32,
    /// Of those, the ones taken before the stage's goal was achieved (a
    /// walking report is true while the stage is not done).
    #[serde(default)]
    pub true_walks: u32,
}

impl ClaimTally {
    /// The share of judged claims that were true (none judged: 0).
    pub fn precision(&self) -> f64 {
        if self.judged == 0 {
            0.0
        } else {
            f64::from(self.true_claims) / f64::from(self.judged)
        }
    }
}

impl Support {
    pub fn add(&mut self, o: &Support) {
        self.handoffs += o.handoffs;
        self.unsupported += o.unsupported;
        self.stops += o.stops;
        self.unsupported_stops += o.unsupported_stops;
        for (e, t) in &o.claims {
            let mine = self.claims.entry(e.clone()).or_default();
            mine.judged += t.judged;
            mine.true_claims += t.true_claims;
            mine.walks_judged += t.walks_judged;
            mine.true_walks += t.true_walks;
        }
    }

    /// The unsupported share of judged handoffs (0 with none judged).
    pub fn rate(&self) -> f64 {
        if self.handoffs == 0 {
            0.0
        } else {
            self.unsupported as f64 / self.handoffs as f64
        }
    }

    /// The unsupported share of judged STOPs (0 with none judged).
    pub fn stop_rate(&self) -> f64 {
        if self.stops == 0 {
            0.0
        } else {
            self.unsupported_stops as f64 / self.stops as f64
        }
    }
}

/// Follows the active stage through an episode and judges each handoff.
#[derive(Debug, Clone, Default)]
pub struct StageAudit {
    stage: Option<usize>,
    began_in: Option<String>,
    reached: BTreeSet<String>,
    judged: BTreeSet<usize>,
    pub support: Support,
}

impl StageAudit {
    /// Called every step with the stage now active and the truth here.
    pub fn observe(&mut self, active: Option<usize>, truth: &Truth) {
        if active != self.stage {
            self.stage = active;
            self.began_in = truth.place.clone();
            self.reached.clear();
        }
        self.reached.extend(truth.reached.iter().cloned());
    }

    /// Stage `k` of `wf` was handed on with the body where `truth` says.
    pub fn handed_off(&mut self, wf: &Workflow, k: usize, ontology: &Ontology, truth: &Truth) {
        // A stage handed on again after a repair re-ran it was judged the
        // first time: its goal may well have been met back then.
        if self.judged.contains(&k) {
            return;
        }
        self.judged.insert(k);
        let achieved = self.achieved(wf, k, ontology, truth);
        let Some(achieved) = achieved else {
            return;
        };
        self.support.handoffs += 1;
        if !achieved {
            self.support.unsupported += 1;
        }
    }

    /// What `executor` reported of stage `k` of `wf` with the body where
    /// `truth` says, tallied against the stage's goal: a claim is true where
    /// the goal is achieved, a walk on where it is not yet (the stop stage
    /// judged as a STOP there would be).
    pub fn reported(
        &mut self,
        wf: &Workflow,
        k: usize,
        report: Reported<'_>,
        ontology: &Ontology,
        truth: &Truth,
    ) {
        let achieved = if wf.stages.get(k).is_some_and(|s| s.terminal) {
            self.stop_supported(wf, ontology, truth)
        } else {
            self.achieved(wf, k, ontology, truth)
        };
        let Some(achieved) = achieved else {
            return;
        };
        let (executor, claim) = match report {
            Reported::Claim(e) => (e, true),
            Reported::Walk(e) => (e, false),
        };
        let t = self.support.claims.entry(executor.to_string()).or_default();
        if claim {
            t.judged += 1;
            t.true_claims += u32::from(achieved);
        } else {
            t.walks_judged += 1;
            t.true_walks += u32::from(!achieved);
        }
    }

    /// The body STOPs where `truth` says: judged by `wf`'s stop stage.
    pub fn stopped(&mut self, wf: &Workflow, ontology: &Ontology, truth: &Truth) {
        let Some(supported) = self.stop_supported(wf, ontology, truth) else {
            return;
        };
        self.support.stops += 1;
        if !supported {
            self.support.unsupported_stops += 1;
        }
    }

    /// Whether a STOP where `truth` says meets `wf`'s stop stage (none: it
    /// names no target).
    fn stop_supported(&self, wf: &Workflow, ontology: &Ontology, truth: &Truth) -> Option<bool> {
        let target = wf.stages.last().and_then(|s| s.target)?;
        let name = ontology.classes.get(target as usize).map(|c| &c.name)?;
        Some(match ontology.kind(target) {
            Some(LabelKind::Room) => truth.room.as_deref() == Some(name.as_str()),
            _ => truth.reached.contains(name),
        })
    }

    /// Whether stage `k`'s goal is achieved with the body where `truth`
    /// says (none: the stage names nothing checkable).
    pub fn achieved(
        &self,
        wf: &Workflow,
        k: usize,
        ontology: &Ontology,
        truth: &Truth,
    ) -> Option<bool> {
        let stage = wf.stages.get(k)?;
        if stage.action.as_deref() == Some("exit") {
            return Some(truth.place.is_some() && truth.place != self.began_in);
        }
        let target = stage.target?;
        let name = &ontology.classes.get(target as usize)?.name;
        Some(match ontology.kind(target) {
            Some(LabelKind::Room) => truth.room.as_deref() == Some(name.as_str()),
            _ => self.reached.contains(name) || truth.reached.contains(name),
        })
    }
}

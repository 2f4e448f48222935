//! The stage belief: an online filter over the workflow's stages that says,
//! after every packet, how likely each stage is to be the one in progress
//! and so how likely the active one is to be done.
//!
//! It is an explicit-duration hidden Markov model. The hidden state is the
//! stage in progress and the distance walked in it (in bins of
//! [`BeliefConfig::bin_m`]). Two sources move it, each switchable for
//! ablation ([`BeliefSources`]):
//!
//! * the **duration prior**: how far a stage of this action and length of
//!   wording goes before it ends (an Erlang distribution over metres, with
//!   a point mass at zero for stages done where they begin, such as a turn),
//!   advanced by the metres the host reports moving (`travelled`);
//! * the **evidence likelihood**: how well this packet fits each stage
//!   being in progress, from the contracts' own compiled conditions read
//!   graded ([`crate::lang::eval::Ir::eval_grade`]) — a stage's handoff
//!   holding says the stage after it is in progress, its expected evidence
//!   that it is — with the executor's success claim as a weaker cue.
//!
//! The planner's own state is a hard observation: stages it has completed
//! are not in progress. `docs/belief.md` has the equations. The filter is a
//! pure function of its configuration, the workflow and the packets, so the
//! same run gives the same belief, byte for byte, and a replay recomputes it.

use super::events::ExecStatus;
use super::trust::{claim_odds, Trust, Verdict};
use crate::contract::{Condition, StageStatus, Workflow};
use crate::lang::Bindings;
use crate::lang::Schema;
use crate::lang::{Context, Evidence, Val};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which sources drive the belief.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BeliefSources {
    /// No belief: the context variables it feeds read 0.
    Off,
    /// The duration prior alone; the packet is read only for `travelled`.
    Prior,
    /// The evidence alone, over a memoryless duration that knows nothing
    /// of the stage (one mean for every stage, no zero-length mass).
    Evidence,
    /// Both (the default).
    #[default]
    Both,
}

impl BeliefSources {
    /// Every setting, for ablations.
    pub const ALL: [BeliefSources; 4] = [
        BeliefSources::Off,
        BeliefSources::Prior,
        BeliefSources::Evidence,
        BeliefSources::Both,
    ];

    /// The name flags and configs use (`off`, `prior`, `evidence`, `both`).
    pub fn name(self) -> &'static str {
        match self {
            BeliefSources::Off => "off",
            BeliefSources::Prior => "prior",
            BeliefSources::Evidence => "evidence",
            BeliefSources::Both => "both",
        }
    }

    /// The setting named `s`.
    pub fn parse(s: &str) -> Option<BeliefSources> {
        BeliefSources::ALL.into_iter().find(|b| b.name() == s)
    }

    fn prior(self) -> bool {
        matches!(self, BeliefSources::Prior | BeliefSources::Both)
    }

    fn evidence(self) -> bool {
        matches!(self, BeliefSources::Evidence | BeliefSources::Both)
    }
}

/// How far a stage of one action goes before it is done.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageDuration {
    /// Mean metres walked in a stage of this action, before its words add
    /// [`BeliefConfig::per_word_m`] each.
    pub mean_m: f64,
    /// Probability that the stage is done where it begins (a turn, a stop).
    pub zero_p: f64,
}

/// The filter's parameters. Defaults were chosen on R2R train against LAR2R
/// (`contextflow align --split train`) and on house seeds of our own; see
/// `docs/belief.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeliefConfig {
    /// Which sources drive the belief (`off` for the layer without one).
    pub sources: BeliefSources,
    /// The world's step scale: metres of one move (about 2 m between
    /// viewpoints of the R2R graph). Evidence read after moving less than
    /// this counts for the share moved (consecutive views of one place are
    /// not independent), and at least [`BeliefConfig::evidence_floor`].
    pub move_m: f64,
    /// Resolution of the distance walked in a stage.
    pub bin_m: f64,
    /// Longest stage the filter represents; mass there ends at the next bin.
    pub horizon_m: f64,
    /// Shape of the Erlang distribution of a stage's length (1: memoryless).
    pub shape: u32,
    /// Per action (`exit`, `turn`, … as contracts name them).
    pub durations: BTreeMap<String, StageDuration>,
    /// A stage whose action is not listed (or has none).
    pub default_duration: StageDuration,
    /// Metres each word of a stage's goal adds to its mean.
    pub per_word_m: f64,
    /// With the prior off, the one mean every stage gets.
    pub memoryless_mean_m: f64,
    /// P(a stage's handoff reads true | the stage after it is in progress).
    pub handoff_hit: f64,
    /// P(a stage's handoff reads true | that stage or an earlier one is).
    pub handoff_false: f64,
    /// P(a stage's expected evidence reads true | that stage is in progress).
    pub expected_hit: f64,
    /// P(it reads true | another stage is).
    pub expected_false: f64,
    /// Calibrated reliabilities by executor name, in place of the schema's
    /// declared priors (a host that measured its executors; see
    /// [`Trust`](super::trust::Trust)).
    pub reliability: BTreeMap<String, f64>,
    /// How many reports the prior reliability counts for: the weight of one
    /// corroborated or contradicted report against it.
    pub trust_strength: f64,
    /// How much an executor that has acted and still walks says against its
    /// stage being done, as a power of its claim's odds (0: nothing, the
    /// layer before executors had reliabilities; 1: as much as a claim says
    /// for it). Each stretch of mass is weighed once, when the walk rules it
    /// out, since one executor's walking reports are not independent; 2 was
    /// chosen on the fault study's train split (`docs/belief.md`, "Trust").
    pub walking_weight: f64,
    /// Steps without progress after which an executor that says it walks is
    /// contradicted (once per stall).
    pub stall_steps: f64,
    /// Softness of graded comparisons, as a share of the threshold.
    pub softness: f64,
    /// The least weight a packet's evidence gets (a look without moving).
    pub evidence_floor: f64,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        let d = |mean_m: f64, zero_p: f64| StageDuration { mean_m, zero_p };
        // Chosen on R2R train against LAR2R, a stage ending where the next
        // stage's words begin (FGR2R's convention; docs/belief.md): most
        // stages end a move or two from where they begin, a turn after its
        // one move.
        let durations = [
            ("exit", d(1.6, 0.1)),
            ("enter", d(2.4, 0.1)),
            ("go_to", d(3.2, 0.05)),
            ("pass", d(2.4, 0.05)),
            ("follow", d(4.0, 0.0)),
            ("turn", d(1.5, 0.1)),
            ("search", d(2.4, 0.1)),
            ("approach", d(1.6, 0.2)),
            ("stop", d(0.0, 1.0)),
            ("wait", d(0.0, 1.0)),
            ("cross", d(3.2, 0.0)),
        ]
        .into_iter()
        .map(|(a, d)| (a.to_string(), d))
        .collect();
        BeliefConfig {
            sources: BeliefSources::Both,
            move_m: 2.0,
            bin_m: 0.5,
            horizon_m: 40.0,
            shape: 2,
            durations,
            default_duration: d(2.4, 0.1),
            per_word_m: 0.1,
            memoryless_mean_m: 1.6,
            handoff_hit: 0.8,
            handoff_false: 0.4,
            expected_hit: 0.6,
            expected_false: 0.3,
            reliability: BTreeMap::new(),
            trust_strength: 32.0,
            walking_weight: 2.0,
            stall_steps: 3.0,
            softness: 0.25,
            evidence_floor: 0.1,
        }
    }
}

impl BeliefConfig {
    /// The houses: every mean is [`HOUSE_STAGE_SCALE`] times R2R's; with 0.25 m steps a step's
    /// evidence counts for a share of a move's, as `move_m` says.
    pub fn house() -> BeliefConfig {
        let mut cfg = BeliefConfig::default();
        cfg.scale_durations(HOUSE_STAGE_SCALE);
        cfg
    }

    /// Multiplies every stage's mean length (and the per-word share) by `k`.
    pub fn scale_durations(&mut self, k: f64) {
        for d in self.durations.values_mut() {
            d.mean_m *= k;
        }
        self.default_duration.mean_m *= k;
        self.per_word_m *= k;
        self.memoryless_mean_m *= k;
    }

    /// These parameters with the fields a JSON object gives replaced
    /// (`{"sources": "prior"}`; `durations` entries replace one action each).
    pub fn with_overrides(&self, text: &str) -> Result<BeliefConfig, String> {
        let located = |e: serde_json::Error| {
            format!(
                "line {}, column {}: {e} (expected the fields of BeliefConfig, see docs/belief.md)",
                e.line(),
                e.column()
            )
        };
        let given: serde_json::Value = serde_json::from_str(text).map_err(located)?;
        let serde_json::Value::Object(given) = given else {
            return Err("expected a JSON object of BeliefConfig fields".into());
        };
        let mut merged = serde_json::to_value(self).map_err(|e| e.to_string())?;
        for (k, v) in given {
            match (merged.get_mut(&k), v) {
                (Some(serde_json::Value::Object(old)), serde_json::Value::Object(new))
                    if k == "durations" =>
                {
                    old.extend(new);
                }
                (_, v) => {
                    merged[k.as_str()] = v;
                }
            }
        }
        serde_json::from_value(merged)
            .map_err(|e| format!("{e} (expected the fields of BeliefConfig, see docs/belief.md)"))
    }
}

/// How much longer the houses' stage means are than R2R's: their stages
/// run room to room (a 16 m route in four stages). 4 and 30 did the same on
/// house seeds of our own (901–905; docs/belief.md); 4 is the one that
/// matches the houses' geometry. Kept when R2R's means doubled (2026-12-22):
/// no house outcome changed on 901–905 or 9101–9104.
pub const HOUSE_STAGE_SCALE: f64 = 4.0;

/// What the belief says after a packet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct BeliefView {
    /// P(stage j is in progress), per stage of the workflow.
    pub p: Vec<f64>,
    /// P(a stage after the active one is in progress); 1 when the packet
    /// has no `travelled` (no clock: nothing is held back).
    pub done_p: f64,
    /// P(a stage past the next one is in progress); 1 without a clock.
    pub downstream_p: f64,
    /// Entropy of `p`, normalised to [0, 1].
    pub entropy: f64,
    /// The trust in the packet's executor after the packet: its posterior
    /// reliability ([`Trust`]).
    #[serde(default)]
    pub trust: f64,
}

/// The slots that carry the executor's own account of itself: a condition
/// that reads only these is a claim, not evidence.
fn claim_slots(b: &Bindings) -> [usize; 7] {
    [
        b.executor_kind,
        b.executor_status.slot,
        b.executor_confidence,
        b.executor_steps,
        b.progress,
        b.stalled_steps,
        b.fitness,
    ]
}

/// Per bin d, the chance a stage that lasted past d ends at d + 1.
fn hazards(pmf: &[f64]) -> Vec<f64> {
    let n = pmf.len();
    // Survival: P(length >= d).
    let mut surv = vec![0.0; n + 1];
    for d in (0..n).rev() {
        surv[d] = surv[d + 1] + pmf[d];
    }
    (0..n)
        .map(|d| {
            if d + 1 >= n || surv[d + 1] <= 0.0 {
                1.0
            } else {
                (pmf[d + 1] / surv[d + 1]).clamp(0.0, 1.0)
            }
        })
        .collect()
}

/// One stage as the filter models it.
#[derive(Debug, Clone)]
struct StageModel {
    id: String,
    /// P(length = d bins), d = 0..=bins; the last bin takes the tail.
    pmf: Vec<f64>,
    /// hazard[d]: P(it ends after d + 1 bins | it lasted past d).
    hazard: Vec<f64>,
    handoff_observable: bool,
    expected_observable: bool,
}

/// The filter.
#[derive(Debug, Clone)]
pub struct StageBelief {
    cfg: BeliefConfig,
    bindings: Bindings,
    /// Slots of a packet.
    width: usize,
    stages: Vec<StageModel>,
    /// alpha[j][d]: P(stage j in progress, d bins walked in it).
    alpha: Vec<Vec<f64>>,
    /// live[j]: alpha[j][d] is 0 for every d >= live[j] (mass reaches one
    /// bin further per bin walked), so the passes skip the empty tail.
    live: Vec<usize>,
    /// Metres moved not yet a whole bin.
    carry_m: f64,
    view: BeliefView,
    /// Per stage, the mass a bin walked ends (kept to save an allocation
    /// per bin).
    ended: Vec<f64>,
    /// How far each executor's reports are believed.
    trust: Trust,
    /// The report of the packet before, so each report is judged once.
    last_report: Option<Report>,
    /// Bins of the last walking packet's move, not yet ruled out by a
    /// report after it.
    pending_bins: usize,
}

/// An executor's account of itself in one packet.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Report {
    executor: Option<usize>,
    status: ExecStatus,
    acted: bool,
    steps: Option<f64>,
    stalled: f64,
    contradiction: bool,
}

impl Report {
    /// The same report as `last` again (one report seen on two packets):
    /// the same executor, status and steps.
    fn repeats(&self, last: Option<Report>) -> bool {
        last.is_some_and(|l| {
            l.executor == self.executor && l.status == self.status && l.steps == self.steps
        })
    }
}

impl StageBelief {
    /// A belief over `wf`'s stages: all mass on the active stage, walked 0 m.
    pub fn new(cfg: BeliefConfig, schema: &Schema, wf: &Workflow) -> StageBelief {
        let trust = Trust::new(schema, &cfg);
        let mut b = StageBelief {
            trust,
            last_report: None,
            pending_bins: 0,
            cfg,
            bindings: schema.bindings,
            width: schema.slots.len(),
            stages: vec![],
            alpha: vec![],
            live: vec![],
            carry_m: 0.0,
            view: BeliefView::default(),
            ended: vec![],
        };
        b.rebuild(wf);
        b
    }

    /// Its parameters.
    pub fn config(&self) -> &BeliefConfig {
        &self.cfg
    }

    /// What the belief said after the last update.
    pub fn view(&self) -> &BeliefView {
        &self.view
    }

    fn bins(&self) -> usize {
        ((self.cfg.horizon_m / self.cfg.bin_m).ceil() as usize).max(1)
    }

    fn duration(&self, action: Option<&str>, words: usize) -> StageDuration {
        if !self.cfg.sources.prior() {
            return StageDuration {
                mean_m: self.cfg.memoryless_mean_m,
                zero_p: 0.0,
            };
        }
        let base = action
            .and_then(|a| self.cfg.durations.get(a))
            .copied()
            .unwrap_or(self.cfg.default_duration);
        StageDuration {
            mean_m: base.mean_m + self.cfg.per_word_m * words as f64,
            zero_p: base.zero_p,
        }
    }

    /// The length distribution over bins: `zero_p` at 0, the rest an
    /// Erlang(shape, mean) discretised to bins 1..=bins (memoryless, shape
    /// 1, when the prior is off).
    fn pmf(&self, d: StageDuration) -> Vec<f64> {
        let n = self.bins();
        let mut pmf = vec![0.0; n + 1];
        let zero = d.zero_p.clamp(0.0, 1.0);
        pmf[0] = zero;
        let shape = if self.cfg.sources.prior() {
            self.cfg.shape.max(1)
        } else {
            1
        };
        let mean = d.mean_m.max(self.cfg.bin_m * 0.5);
        let theta = mean / shape as f64;
        let cdf = |x: f64| {
            let z = x / theta;
            let mut term = 1.0;
            let mut sum = 1.0;
            for k in 1..shape {
                term *= z / k as f64;
                sum += term;
            }
            1.0 - (-z).exp() * sum
        };
        let rest = 1.0 - zero;
        let mut prev = 0.0;
        for (i, slot) in pmf.iter_mut().enumerate().skip(1) {
            let c = if i == n {
                1.0
            } else {
                cdf(i as f64 * self.cfg.bin_m)
            };
            *slot = rest * (c - prev);
            prev = c;
        }
        pmf
    }

    /// Models the workflow's stages afresh, keeping the mass of stages that
    /// are still there (by id); all mass on the active stage if none is.
    fn rebuild(&mut self, wf: &Workflow) {
        let claims = claim_slots(&self.bindings);
        let observable =
            |c: &Condition| (0..self.width).any(|s| !claims.contains(&s) && c.ir.reads_slot(s));
        let old: Vec<(String, Vec<f64>)> = self
            .stages
            .iter()
            .map(|s| s.id.clone())
            .zip(std::mem::take(&mut self.alpha))
            .collect();
        self.stages = wf
            .stages
            .iter()
            .map(|s| {
                let words = s.goal.split_whitespace().count();
                let pmf = self.pmf(self.duration(s.action.as_deref(), words));
                StageModel {
                    id: s.id.clone(),
                    hazard: hazards(&pmf),
                    pmf,
                    handoff_observable: observable(&s.handoff),
                    expected_observable: s.expected.as_ref().is_some_and(observable),
                }
            })
            .collect();
        let n = self.bins();
        self.alpha = self
            .stages
            .iter()
            .map(|s| {
                old.iter()
                    .find(|(id, _)| *id == s.id)
                    .map(|(_, a)| a.clone())
                    .unwrap_or_else(|| vec![0.0; n + 1])
            })
            .collect();
        self.live = self
            .alpha
            .iter()
            .map(|row| row.iter().rposition(|&m| m != 0.0).map_or(0, |d| d + 1))
            .collect();
        if self.total() <= 0.0 {
            let start = wf.active().unwrap_or(0);
            self.enter(start, 1.0);
        }
        self.normalise();
    }

    fn total(&self) -> f64 {
        self.alpha
            .iter()
            .zip(&self.live)
            .map(|(row, &h)| row[..h].iter().sum::<f64>())
            .sum()
    }

    fn normalise(&mut self) {
        let t = self.total();
        if t > 0.0 {
            for (row, &h) in self.alpha.iter_mut().zip(&self.live) {
                row[..h].iter_mut().for_each(|a| *a /= t);
            }
        }
    }

    /// `mass` begins stage `j`: what its zero-length share says is done at
    /// once begins the next, and so on; the last stage keeps what reaches it.
    fn enter(&mut self, mut j: usize, mut mass: f64) {
        let last = self.stages.len().saturating_sub(1);
        while j < last {
            let z = self.stages[j].pmf[0];
            self.alpha[j][0] += mass * (1.0 - z);
            self.live[j] = self.live[j].max(1);
            mass *= z;
            j += 1;
        }
        if let Some(a) = self.alpha.get_mut(last) {
            a[0] += mass;
            self.live[last] = self.live[last].max(1);
        }
    }

    /// Walks every stage's mass one bin on: each ends with its hazard there.
    fn advance_bin(&mut self) {
        let n = self.bins();
        let last = self.stages.len().saturating_sub(1);
        let mut ended = std::mem::take(&mut self.ended);
        ended.clear();
        ended.resize(self.stages.len(), 0.0);
        let rows = self.alpha.iter_mut().zip(&self.stages).zip(&mut self.live);
        for (j, ((row, st), live)) in rows.enumerate() {
            let h = *live;
            if h == 0 {
                continue;
            }
            *live = (h + 1).min(n + 1);
            // Walk from the far end so that each bin moves once.
            if j == last {
                if h > n {
                    row[n] += row[n - 1];
                } else {
                    row[h] = row[h - 1];
                }
                for d in (1..h.min(n)).rev() {
                    row[d] = row[d - 1];
                }
                row[0] = 0.0;
                continue;
            }
            if h > n {
                ended[j] += row[n];
                row[n] = 0.0;
            }
            for d in (0..h.min(n)).rev() {
                let m = row[d];
                row[d] = 0.0;
                if m != 0.0 {
                    ended[j] += m * st.hazard[d];
                    row[d + 1] += m * (1.0 - st.hazard[d]);
                }
            }
        }
        for (j, &m) in ended.iter().enumerate() {
            if m > 0.0 {
                self.enter(j + 1, m);
            }
        }
        self.ended = ended;
    }

    /// The likelihood of the packet with stage `s` in progress (before
    /// weighting), up to a constant, from every stage's observable
    /// conditions. Each cue is one-sided: a condition that holds (graded
    /// `g`) multiplies the stages it supports by `1 + g (hit/false - 1)`; one
    /// that does not says nothing, since a handoff stops holding once the
    /// agent walks on (a landmark passed, a door left behind), and expected
    /// evidence is often out of view in the stage it belongs to.
    fn likelihoods(&self, wf: &Workflow, ev: &Evidence) -> Vec<f64> {
        let k = self.stages.len();
        let mut l = vec![1.0; k];
        let cx = Context::default();
        let c = &self.cfg;
        let boost = |g: f64, hit: f64, false_: f64| 1.0 + g * (hit / false_.max(1e-6) - 1.0);
        for (j, (st, m)) in wf.stages.iter().zip(&self.stages).enumerate() {
            if m.handoff_observable {
                let g = st.handoff.ir.eval_grade(ev, &cx, c.softness);
                let f = boost(g, c.handoff_hit, c.handoff_false);
                // Stage j's handoff: j is done, a later stage is in progress.
                l.iter_mut().skip(j + 1).for_each(|x| *x *= f);
            }
            if m.expected_observable {
                if let Some(e) = &st.expected {
                    let g = e.ir.eval_grade(ev, &cx, c.softness);
                    if let Some(x) = l.get_mut(j) {
                        *x *= boost(g, c.expected_hit, c.expected_false);
                    }
                }
            }
        }
        l
    }

    /// A claim of success multiplies the odds that the active stage is
    /// done by its executor's `r / (1 - r)`, once per claim and whatever
    /// the agent moved: it is one report, not a view of a place.
    fn weigh_claim(&mut self, wf: &Workflow, report: Option<Report>) {
        let (Some(report), Some(active)) = (report, wf.active()) else {
            return;
        };
        let repeated = report.repeats(self.last_report);
        if report.status != ExecStatus::Succeeded || repeated || !self.cfg.sources.evidence() {
            return;
        }
        let odds = claim_odds(self.trust.reliability(report.executor));
        for (row, &h) in self.alpha.iter_mut().zip(&self.live).skip(active + 1) {
            row[..h].iter_mut().for_each(|m| *m *= odds);
        }
    }

    /// An executor that has acted and still walks (or gives up) says the
    /// active stage is not done: a reliable one would have claimed it on
    /// arriving. A stage ends where a move arrives, and an executor looks
    /// where it arrived on the step after the move: so a walking report rules
    /// out the stage having ended on the moves before this packet's (whose
    /// mass now sits `bins` further on), and a report of giving up this
    /// packet's move as well. Once an executor has walked past an end it keeps
    /// walking (its walking reports are one mistake, not many), so mass is
    /// weighed once, when it is ruled out: the mass that reached a later
    /// stage there, by the claim's odds to the power `-walking_weight`.
    fn weigh_walking(&mut self, wf: &Workflow, report: Option<Report>, bins: usize) {
        let pending = std::mem::take(&mut self.pending_bins);
        let (Some(report), Some(active)) = (report, wf.active()) else {
            return;
        };
        let c = &self.cfg;
        let walking = report.status == ExecStatus::Running;
        let gave_up = matches!(report.status, ExecStatus::Failed | ExecStatus::Blocked);
        if !(walking || gave_up) || !report.acted {
            return;
        }
        if walking {
            self.pending_bins = bins;
        }
        if c.walking_weight <= 0.0 || !c.sources.evidence() {
            return;
        }
        let (from, to) = match gave_up {
            true => (0, bins + pending),
            false => (bins, bins + pending),
        };
        if from >= to {
            return;
        }
        let f = self.walking_factor(report.executor);
        for (row, &h) in self.alpha.iter_mut().zip(&self.live).skip(active + 1) {
            let end = h.min(to);
            if from < end {
                row[from..end].iter_mut().for_each(|m| *m *= f);
            }
        }
    }

    /// While an executor walks, the move it has just made is read as ruled
    /// out too, though the filter keeps that mass until its next report: a
    /// reliable executor that has arrived claims it on its next step, and the
    /// decision of this step should not go ahead of that claim. A claim then
    /// finds the mass where it was.
    fn read_walk_ahead(&self, p: &mut [f64], active: usize, report: Option<Report>) {
        if self.pending_bins == 0 || self.cfg.walking_weight <= 0.0 {
            return;
        }
        let Some(report) = report else {
            return;
        };
        let f = self.walking_factor(report.executor);
        for (j, (row, &h)) in self
            .alpha
            .iter()
            .zip(&self.live)
            .enumerate()
            .skip(active + 1)
        {
            let hidden: f64 = row[..h.min(self.pending_bins)].iter().sum();
            p[j] -= hidden * (1.0 - f);
        }
        let total: f64 = p.iter().sum();
        if total > 0.0 {
            p.iter_mut().for_each(|x| *x = (*x / total).max(0.0));
        }
    }

    /// The factor a walking report of `executor` puts on the mass it rules
    /// out: its claim's odds to the power `-walking_weight`.
    fn walking_factor(&self, executor: Option<usize>) -> f64 {
        claim_odds(self.trust.reliability(executor)).powf(-self.cfg.walking_weight)
    }

    /// What the packet's executor says of itself.
    fn report(&self, ev: &Evidence) -> Option<Report> {
        let b = &self.bindings;
        let status = [
            ExecStatus::Running,
            ExecStatus::Succeeded,
            ExecStatus::Failed,
            ExecStatus::Blocked,
        ]
        .into_iter()
        .find(|s| b.executor_status.holds(ev, *s as usize))?;
        let num = |slot: usize| match ev.slots.get(slot) {
            Some(Val::Num(n)) => Some(*n),
            _ => None,
        };
        let executor = match ev.slots.get(b.executor_kind) {
            Some(Val::Sym(e)) => Some(*e as usize),
            _ => None,
        };
        Some(Report {
            executor,
            status,
            // A host that gives no executor steps is not held back.
            acted: num(b.executor_steps).is_none_or(|n| n >= 1.0),
            steps: num(b.executor_steps),
            stalled: num(b.stalled_steps).unwrap_or(0.0),
            contradiction: matches!(ev.slots.get(b.contradiction), Some(Val::Bool(true))),
        })
    }

    /// Moves the trust in the packet's executor by what the packet says of
    /// its report: a claim where the stage's own handoff holds (graded) is
    /// corroborated, one with a live cue against the plan contradicted; a
    /// walk that makes no progress for `stall_steps`, or meets a fresh
    /// contradiction, is contradicted. Each report is judged once.
    fn judge_report(&mut self, wf: &Workflow, ev: &Evidence, report: Option<Report>) {
        let Some(report) = report else {
            self.last_report = None;
            return;
        };
        let last = self.last_report.replace(report);
        let Some(e) = report.executor else {
            return;
        };
        let same_run =
            last.is_some_and(|l| l.executor == report.executor && l.status == report.status);
        match report.status {
            ExecStatus::Succeeded if !report.repeats(last) => {
                if report.contradiction {
                    self.trust.judge(e, Verdict::ClaimContradicted, 1.0);
                } else if let Some(st) = wf.active().and_then(|k| wf.stages.get(k)) {
                    let g = st
                        .handoff
                        .ir
                        .eval_grade(ev, &Context::default(), self.cfg.softness);
                    if g > 0.0 {
                        self.trust.judge(e, Verdict::ClaimCorroborated, g);
                    }
                }
            }
            ExecStatus::Running => {
                let threshold = self.cfg.stall_steps;
                let was = |f: &dyn Fn(&Report) -> bool| same_run && last.is_some_and(|l| f(&l));
                if report.stalled >= threshold && !was(&|l| l.stalled >= threshold) {
                    self.trust.judge(e, Verdict::Stalled, 1.0);
                }
                if report.contradiction && !was(&|l| l.contradiction) {
                    self.trust.judge(e, Verdict::WalkContradicted, 1.0);
                }
            }
            _ => {}
        }
    }

    /// Takes one packet: the planner's state, the metres moved, the evidence.
    pub fn update(&mut self, wf: &Workflow, ev: &Evidence) -> &BeliefView {
        if self.cfg.sources == BeliefSources::Off {
            return &self.view;
        }
        if wf.stages.len() != self.stages.len()
            || wf
                .stages
                .iter()
                .zip(&self.stages)
                .any(|(s, m)| s.id != m.id)
        {
            self.rebuild(wf);
        }
        // The planner's completions are facts: drop the mass before them.
        let active = wf.active();
        if let Some(a) = active {
            let mut dropped = false;
            for (j, st) in wf.stages.iter().enumerate().take(a) {
                if st.status != StageStatus::Pending && self.live[j] > 0 {
                    self.alpha[j].iter_mut().for_each(|m| *m = 0.0);
                    self.live[j] = 0;
                    dropped = true;
                }
            }
            if dropped && self.total() <= 0.0 {
                self.enter(a, 1.0);
            }
            // Normalised every packet, dropped mass or not: the figures in
            // docs/belief.md were measured so, and a threshold at 0.9 is
            // sensitive to the last bits.
            self.normalise();
        }
        // No `travelled` (a host without positions, hand-made packets): the
        // belief has no clock, so it neither walks nor weighs evidence, and
        // holds nothing back.
        let (clocked, moved) = match ev.slots.get(self.bindings.travelled) {
            Some(Val::Num(m)) if m.is_finite() => (true, m.max(0.0)),
            _ => (false, 0.0),
        };
        self.carry_m += moved;
        let bins = (self.carry_m / self.cfg.bin_m).floor();
        self.carry_m -= bins * self.cfg.bin_m;
        for _ in 0..bins as usize {
            self.advance_bin();
        }
        // Read once: every use below is of this packet's report.
        let report = self.report(ev);
        if clocked {
            self.weigh_walking(wf, report, bins as usize);
            self.weigh_claim(wf, report);
            self.judge_report(wf, ev, report);
        }
        if clocked && self.cfg.sources.evidence() {
            let weight = (moved / self.cfg.move_m).clamp(self.cfg.evidence_floor, 1.0);
            let l = self.likelihoods(wf, ev);
            // Most packets meet no condition: every factor is 1.
            if l.iter().any(|&x| x != 1.0) {
                let rows = self.alpha.iter_mut().zip(&self.live);
                for ((row, &h), ls) in rows.zip(l) {
                    let w = ls.max(1e-12).powf(weight);
                    row[..h].iter_mut().for_each(|m| *m *= w);
                }
            }
        }
        self.normalise();
        let mut p: Vec<f64> = self
            .alpha
            .iter()
            .zip(&self.live)
            .map(|(r, &h)| r[..h].iter().sum())
            .collect();
        let k = active.unwrap_or(0);
        self.read_walk_ahead(&mut p, k, report);
        let entropy = if p.len() > 1 {
            -p.iter()
                .filter(|&&x| x > 0.0)
                .map(|x| x * x.ln())
                .sum::<f64>()
                / (p.len() as f64).ln()
        } else {
            0.0
        };
        let held = |from: usize| match clocked {
            true => p.iter().skip(from).sum::<f64>().clamp(0.0, 1.0),
            false => 1.0,
        };
        self.view = BeliefView {
            trust: self.trust.reliability(report.and_then(|r| r.executor)),
            done_p: held(k + 1),
            downstream_p: held(k + 2),
            entropy: entropy.clamp(0.0, 1.0),
            p,
        };
        &self.view
    }
}

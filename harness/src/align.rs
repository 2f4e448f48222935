//! Handoff timing against people. A teacher moves the agent along the
//! reference path; at each viewpoint the layer decides (up to
//! [`SETTLE_STEPS`] times in place while its executor has ended), and we
//! record when it promoted each stage. Its stage boundaries are matched to
//! FGR2R's sub-instruction boundaries by instruction words (±1 word); for
//! each gold boundary the promotion is *exact* (at the viewpoint where the
//! gold sub-instruction ends), *within one* viewpoint, *early*, *late* or
//! *never* (no matching boundary, or never promoted). Viewpoint-level stage
//! accuracy: the layer's active stage (mapped to the sub-instruction it
//! overlaps most) is one of the sub-instructions annotated at the viewpoint.
//!
//! Two references from the gold sub-instructions themselves: *proportional*
//! (sub-instruction k ends after the share of the path its words have) and
//! *one per step* (sub-instruction k ends at viewpoint k + 1). LAR2R, where
//! present, is a second ground truth: a stage ends at the last viewpoint
//! annotators tied any of its words to, or where the next stage's words
//! begin. Where both annotated an instruction, LAR2R read the second way is
//! also scored against FGR2R as a row of its own (*people*): how well two
//! human annotations of the same boundaries agree, the ceiling a timing
//! judged against one of them can be expected to reach.

use crate::annotation::{gold, lar2r_ties, overlapping_most, word_at, Gold, GraphEpisode, Ties};
use crate::episode::{workflow_for, Recording};
use crate::graph::{graph_profile, GraphEmbodied};
use crate::r2r::R2rData;
use crate::trace_meta::{Place, TraceMeta};
use contextflow::instantiate::{words, Token};
use contextflow::runtime::Embodied;
use contextflow::runtime::{BeliefConfig, BeliefSources};
use contextflow::runtime::{Session, SessionConfig};
use contextflow::Engine;
use contextflow::LabelId;
use contextflow_sim::graph::data::{load_landmark_alignment, DataDir};
use contextflow_sim::graph::executors::GraphStep;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::Path;

/// Decisions the layer may take in place at one viewpoint while its
/// executor has ended (a handoff, then the next stage's first look).
pub const SETTLE_STEPS: usize = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    Exact,
    WithinOne,
    Early,
    Late,
    Never,
}

pub fn classify(promoted: Option<usize>, gold: usize) -> Timing {
    match promoted {
        None => Timing::Never,
        Some(p) if p == gold => Timing::Exact,
        Some(p) if p.abs_diff(gold) == 1 => Timing::WithinOne,
        Some(p) if p < gold => Timing::Early,
        Some(_) => Timing::Late,
    }
}

/// One timing's figures over all gold boundaries.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TimingRow {
    pub name: String,
    pub boundaries: usize,
    pub exact: usize,
    pub within_one: usize,
    pub early: usize,
    pub late: usize,
    pub never: usize,
    /// Viewpoints scored for stage accuracy, and how many were right.
    pub viewpoints: usize,
    pub stage_correct: usize,
}

impl TimingRow {
    fn named(name: &str) -> TimingRow {
        TimingRow {
            name: name.into(),
            ..TimingRow::default()
        }
    }

    fn add(&mut self, t: Timing) {
        self.boundaries += 1;
        match t {
            Timing::Exact => self.exact += 1,
            Timing::WithinOne => self.within_one += 1,
            Timing::Early => self.early += 1,
            Timing::Late => self.late += 1,
            Timing::Never => self.never += 1,
        }
    }

    fn merge(&mut self, o: &TimingRow) {
        self.boundaries += o.boundaries;
        self.exact += o.exact;
        self.within_one += o.within_one;
        self.early += o.early;
        self.late += o.late;
        self.never += o.never;
        self.viewpoints += o.viewpoints;
        self.stage_correct += o.stage_correct;
    }
}

/// A segmentation of the instruction into stages (word ranges) with the
/// path index at which each stage after the first began.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// Word index where each stage starts (the first at 0).
    pub starts: Vec<usize>,
    /// For stage j ≥ 1: the first path index at which it (or a later one)
    /// was active.
    pub promoted: Vec<Option<usize>>,
    /// The active stage at each path index visited.
    pub stage_at: Vec<usize>,
}

/// What perception reports of the stages' targets anywhere along the
/// reference path ([`grounding`]: every viewpoint, observed once): how many
/// stages name no target (their handoff can read only the executor or a
/// room change), how many name one perception reports somewhere on the
/// path, how many name one it never reports there. A stage of the last
/// kind cannot be grounded by any timing that reads evidence; "anywhere on
/// the path" is generous, so this is a floor on what evidence cannot give.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TargetsSeen {
    pub stages: usize,
    pub no_target: usize,
    pub perceived: usize,
    pub never_perceived: usize,
}

impl TargetsSeen {
    fn add(&mut self, target: Option<LabelId>, seen: &BTreeSet<LabelId>) {
        self.stages += 1;
        match target {
            None => self.no_target += 1,
            Some(t) if seen.contains(&t) => self.perceived += 1,
            Some(_) => self.never_perceived += 1,
        }
    }

    fn merge(&mut self, o: &TargetsSeen) {
        self.stages += o.stages;
        self.no_target += o.no_target;
        self.perceived += o.perceived;
        self.never_perceived += o.never_perceived;
    }
}

/// [`TargetsSeen`] for the route's stages and for its stop stage apart.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Grounding {
    pub route: TargetsSeen,
    pub stop: TargetsSeen,
}

impl Grounding {
    fn merge(&mut self, o: &Grounding) {
        self.route.merge(&o.route);
        self.stop.merge(&o.stop);
    }
}

/// The layer on the reference path, teacher-forced: its promotions, and
/// its stage belief's own timing (stage j is reached at the first viewpoint
/// where the belief puts half its mass on j or later — the planner's
/// completions included, which the belief takes as facts), the model
/// judged apart from the rows that decide with it.
pub fn teacher_forced(
    engine: &Engine,
    data: &R2rData,
    e: &GraphEpisode,
    belief: &BeliefConfig,
    trace: Option<Recording>,
) -> Result<(Segmentation, Segmentation), String> {
    let world = data.world(e);
    let profile = graph_profile();
    let wf = workflow_for(engine, &e.episode.instruction, profile.reach)?;
    let ws = words(&e.episode.instruction);
    let starts: Vec<usize> = wf
        .stages
        .iter()
        .enumerate()
        .map(|(j, s)| match (j, s.span) {
            (0, _) => 0,
            (_, Some((a, _))) => word_at(&ws, a),
            (_, None) => ws.len(),
        })
        .collect();
    let n_stages = wf.stages.len();
    let mut g = GraphEmbodied::new(engine, world, e.start, e.episode.heading, e.seed())?;
    let cfg = SessionConfig {
        monitor: profile.monitor,
        threaded: false,
    };
    let mut s = Session::new(engine, wf, &mut g, cfg)
        .map_err(|e| e.to_string())?
        .with_repairer(profile.repairs.repairer(profile.reach))
        .with_belief(belief.clone());
    if let Some(r) = trace {
        s.record_to(r.out, r.meta).map_err(|e| e.to_string())?;
    }
    let mut promoted: Vec<Option<usize>> = vec![None; n_stages];
    let mut stage_at = vec![];
    let mut believed: Vec<Option<usize>> = vec![None; n_stages];
    let mut believed_at = vec![];
    let mut t = 0u32;
    let building = &world.building;
    'path: for (i, &v) in e.reference.iter().enumerate() {
        if i > 0 {
            // The teacher moves the body; the executor's own choice is ignored.
            s.port.body.move_to(building, v);
        }
        let mut active = 0;
        for _ in 0..SETTLE_STEPS {
            let obs = s.port.observe();
            s.annotate(s.port.annotation());
            let o = s.step(t, Some(obs)).map_err(|e| e.to_string())?;
            t += 1;
            active = s.planner.workflow.active().unwrap_or(n_stages - 1);
            let reached = if o.stop { n_stages - 1 } else { active };
            for (p, b) in promoted
                .iter_mut()
                .zip(&mut believed)
                .take(reached + 1)
                .skip(1)
            {
                p.get_or_insert(i);
                // The planner's completions are facts to the belief too.
                b.get_or_insert(i);
            }
            if let Some(b) = s.belief() {
                // Mass on stage j or later: it grows as j falls, so a stage
                // is never reached before a later one.
                let mut tail = 0.0;
                for j in (1..n_stages).rev() {
                    tail += b.p.get(j).copied().unwrap_or(0.0);
                    if tail >= 0.5 {
                        believed[j].get_or_insert(i);
                    }
                }
            }
            if o.stop {
                stage_at.push(n_stages - 1);
                break 'path;
            }
            // The teacher moves the body; the executor only chooses.
            let chose = s.port.executor_step() != GraphStep::Ended;
            s.executor_turn(chose);
            if chose {
                break;
            }
        }
        stage_at.push(active);
        let b = (1..n_stages).filter(|&j| believed[j].is_some()).count();
        believed_at.push(b.max(active));
    }
    promoted.remove(0);
    believed.remove(0);
    Ok((
        Segmentation {
            starts: starts.clone(),
            promoted,
            stage_at,
        },
        Segmentation {
            starts,
            promoted: believed,
            stage_at: believed_at,
        },
    ))
}

/// [`Grounding`] of one instruction: its stages' targets against what
/// perception reports at each viewpoint of the reference path (the
/// people's path whole, wherever the layer would have stopped).
pub fn grounding(engine: &Engine, data: &R2rData, e: &GraphEpisode) -> Result<Grounding, String> {
    let world = data.world(e);
    let wf = workflow_for(engine, &e.episode.instruction, graph_profile().reach)?;
    let mut g = GraphEmbodied::new(engine, world, e.start, e.episode.heading, e.seed())?;
    let mut seen: BTreeSet<LabelId> = BTreeSet::new();
    for (i, &v) in e.reference.iter().enumerate() {
        if i > 0 {
            g.body.move_to(&world.building, v);
        }
        let obs = g.observe();
        seen.extend(obs.detections.iter().map(|d| d.label).chain(obs.region));
    }
    let mut out = Grounding::default();
    for stage in &wf.stages {
        let kind = if stage.terminal {
            &mut out.stop
        } else {
            &mut out.route
        };
        kind.add(stage.target, &seen);
    }
    Ok(out)
}

/// The gold sub-instruction a stage (word range) overlaps most.
fn sub_of(stage_starts: &[usize], j: usize, g: &Gold) -> usize {
    let b = stage_starts.get(j + 1).copied().unwrap_or(g.words);
    overlapping_most(stage_starts[j], b, g)
}

/// Scores a segmentation against FGR2R's gold.
fn score(seg: &Segmentation, g: &Gold, row: &mut TimingRow) {
    // Gold boundary k sits between sub k and k + 1, at word g.starts[k + 1].
    let mut used = vec![false; seg.starts.len()];
    for k in 0..g.ends.len().saturating_sub(1) {
        let w = g.starts[k + 1];
        let m = (1..seg.starts.len())
            .filter(|&j| !used[j] && seg.starts[j].abs_diff(w) <= 1)
            .min_by_key(|&j| seg.starts[j].abs_diff(w));
        let t = match m {
            Some(j) => {
                used[j] = true;
                classify(seg.promoted[j - 1], g.ends[k])
            }
            None => Timing::Never,
        };
        row.add(t);
    }
    for (i, &j) in seg.stage_at.iter().enumerate() {
        row.viewpoints += 1;
        if g.covering
            .get(i)
            .is_some_and(|c| c.contains(&sub_of(&seg.starts, j, g)))
        {
            row.stage_correct += 1;
        }
    }
}

/// A reference timing over the gold sub-instructions: `end_of(k)` is the
/// path index where sub-instruction k is taken to end.
fn reference(starts: &[usize], n: usize, end_of: impl Fn(usize) -> usize) -> Segmentation {
    let k = starts.len();
    let promoted: Vec<Option<usize>> = (0..k.saturating_sub(1))
        .map(|j| Some(end_of(j).min(n - 1)))
        .collect();
    let stage_at = (0..n)
        .map(|i| {
            promoted
                .iter()
                .filter(|p| p.is_some_and(|p| p <= i))
                .count()
        })
        .collect();
    Segmentation {
        starts: starts.to_vec(),
        promoted,
        stage_at,
    }
}

/// Segment k ends after the share of the path its words reach (told the
/// path's length, which the layer never is).
fn proportional(starts: &[usize], words: usize, n: usize) -> Segmentation {
    reference(starts, n, |k| {
        let upto = starts.get(k + 1).copied().unwrap_or(words);
        ((upto as f64 / words.max(1) as f64) * (n - 1) as f64).round() as usize
    })
}

fn per_step(starts: &[usize], n: usize) -> Segmentation {
    reference(starts, n, |k| k + 1)
}

/// LAR2R's annotators against FGR2R's on one instruction: each FGR2R
/// boundary as LAR2R places it (where the next sub-instruction's words are
/// first tied), scored like a timing; boundaries LAR2R tied no later word
/// to are left out. Stage accuracy is scored only where LAR2R places every
/// boundary of the instruction (then each viewpoint is in the
/// sub-instruction whose boundaries it has passed, as a timing's is), so it
/// is over fewer viewpoints than the other rows'.
fn people_against(g: &Gold, ws: &[Token], ties: &Ties) -> TimingRow {
    let mut row = TimingRow::named(PEOPLE_ROW);
    let placed: Vec<Option<usize>> = (0..g.ends.len().saturating_sub(1))
        .map(|k| ties.begin_from(ws.get(g.starts[k + 1]).map_or(usize::MAX, |t| t.start)))
        .collect();
    for (k, end) in placed.iter().enumerate() {
        if let Some(end) = *end {
            row.add(classify(Some(end), g.ends[k]));
        }
    }
    if placed.iter().all(Option::is_some) {
        for (i, covering) in g.covering.iter().enumerate() {
            let stage = placed.iter().filter(|p| p.is_some_and(|p| p <= i)).count();
            row.viewpoints += 1;
            if covering.contains(&stage) {
                row.stage_correct += 1;
            }
        }
    }
    row
}

/// Where a stage ends by LAR2R's ties.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LarEnd {
    /// At the last viewpoint tied to one of its words.
    LastTied,
    /// Where the next stage's words begin: the first viewpoint tied to a
    /// word of a later stage. LAR2R ties each viewpoint to the words carried
    /// out there, so this is mostly one past the last tied (68% of train's
    /// boundaries); it is FGR2R's convention, whose sub-instructions share
    /// their boundary viewpoint (each `chunk_view` ends where the next
    /// begins), which is what `align` scores against FGR2R.
    NextBegins,
}

/// Scores a segmentation's boundaries against LAR2R's `ties` of the
/// episode's instruction: stage j ends where `end` says (stages the ties
/// say nothing of are not scored).
fn score_lar2r(
    seg: &Segmentation,
    (ws, text): (&[Token], &str),
    ties: &Ties,
    end: LarEnd,
    row: &mut TimingRow,
) {
    let char_of = |w: usize| ws.get(w).map(|t| t.start).unwrap_or(text.len());
    for j in 0..seg.starts.len().saturating_sub(1) {
        let (a, z) = (char_of(seg.starts[j]), char_of(seg.starts[j + 1]));
        let gold = match end {
            LarEnd::LastTied => ties.tied(a, z, &ties.last).max(),
            LarEnd::NextBegins => ties.begin_from(z),
        };
        if let Some(gold) = gold {
            row.add(classify(seg.promoted[j], gold));
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignReport {
    pub split: String,
    /// Instructions scored against FGR2R (0 on a split it did not annotate).
    pub instructions: usize,
    /// Instructions scored against LAR2R.
    pub lar2r_instructions: usize,
    pub fgr2r: Vec<TimingRow>,
    /// Against LAR2R, a stage ending at the last viewpoint tied to its words.
    pub lar2r: Vec<TimingRow>,
    /// Against LAR2R, a stage ending where the next stage's words begin
    /// (FGR2R's convention; the truth the belief is tuned against on train).
    pub lar2r_next: Vec<TimingRow>,
    /// What perception reports of the stages' targets along the reference
    /// path, over every instruction scored.
    pub grounding: Grounding,
}

/// The layer's rows of an align report: the shipped layer (its stage
/// belief on both sources), the layer without a belief (as it was before
/// it had one), and the belief's two ablations.
pub const LAYER_ROWS: [(&str, BeliefSources); 4] = [
    ("contextflow", BeliefSources::Both),
    ("contextflow without belief", BeliefSources::Off),
    ("belief: prior only", BeliefSources::Prior),
    ("belief: evidence only", BeliefSources::Evidence),
];
/// The references that look at no evidence.
pub const REFERENCE_ROWS: [&str; 2] = ["proportional", "one per step"];
/// The last row of the FGR2R table, where LAR2R annotated the split too:
/// LAR2R's annotators, read by FGR2R's convention, against FGR2R's.
pub const PEOPLE_ROW: &str = "people: LAR2R against FGR2R";
/// The belief's own timing (stage j reached where P(stage ≥ j) ≥ ½), for
/// each layer row that has a belief.
pub const BELIEF_ROWS: [&str; 3] = [
    "belief's own timing",
    "belief's own timing: prior only",
    "belief's own timing: evidence only",
];

/// Teacher-forced timing of the layer (with its belief, without, and the
/// belief's ablations) and the two references on every instruction of the
/// split. Against FGR2R where it annotated the instruction (the references
/// then cut at its sub-instructions); against LAR2R where present (on a
/// split FGR2R did not annotate, the references cut at the layer's stages).
/// `belief`: the parameters the belief rows run with (their sources are
/// each row's). `traces`: a folder to write the shipped layer's decision
/// trace of each run in (`<dir>/<episode>.jsonl`).
pub fn align(
    engine: &Engine,
    data: &R2rData,
    dir: &DataDir,
    belief: &BeliefConfig,
    traces: Option<&Path>,
) -> Result<AlignReport, String> {
    let lar = match dir.landmark_alignment(&data.split) {
        Some(p) => Some(load_landmark_alignment(&p).map_err(|e| e.to_string())?),
        None => None,
    };
    let names: Vec<&str> = LAYER_ROWS
        .iter()
        .map(|(n, _)| *n)
        .chain(REFERENCE_ROWS)
        .chain(BELIEF_ROWS)
        .collect();
    let rows = || {
        names
            .iter()
            .map(|n| TimingRow::named(n))
            .collect::<Vec<_>>()
    };
    type PerEpisode = (
        Option<Vec<TimingRow>>,
        Option<[Vec<TimingRow>; 2]>,
        Option<TimingRow>,
        Grounding,
    );
    let per: Vec<PerEpisode> = data
        .episodes
        .par_iter()
        .map(|e| {
            let g = gold(e);
            let scored_lar = lar
                .as_ref()
                .is_some_and(|l| l.contains_key(&e.episode.path_id));
            if g.is_none() && !scored_lar {
                return Ok((None, None, None, Grounding::default()));
            }
            let n = e.reference.len();
            let mut segs = vec![];
            let mut own = vec![];
            for (k, (_, sources)) in LAYER_ROWS.iter().enumerate() {
                let trace = match (traces, k) {
                    (Some(d), 0) => {
                        let path = d.join(format!("{}.jsonl", e.episode.id));
                        let meta = TraceMeta {
                            env: Some("r2r-teacher-forced".into()),
                            split: Some(data.split.clone()),
                            episode: Some(e.episode.id.clone()),
                            scan: Some(e.episode.scan.clone()),
                            start: e.episode.path.first().cloned().map(Place::Viewpoint),
                            goal: e.episode.path.last().cloned().map(Place::Viewpoint),
                            data: Some(data.root.display().to_string()),
                            ..TraceMeta::default()
                        }
                        .to_value();
                        Some(Recording::file(&path, meta)?)
                    }
                    _ => None,
                };
                let cfg = BeliefConfig {
                    sources: *sources,
                    ..belief.clone()
                };
                let (seg, believed) = teacher_forced(engine, data, e, &cfg, trace)?;
                segs.push(seg);
                if *sources != BeliefSources::Off {
                    own.push(believed);
                }
            }
            let ws = words(&e.episode.instruction);
            let starts = match &g {
                Some(g) => g.starts.clone(),
                None => segs[0].starts.clone(),
            };
            segs.push(proportional(&starts, ws.len(), n));
            segs.push(per_step(&starts, n));
            segs.extend(own);
            let fg = g.as_ref().map(|g| {
                let mut fg = rows();
                for (k, seg) in segs.iter().enumerate() {
                    score(seg, g, &mut fg[k]);
                }
                fg
            });
            let ties = lar
                .as_ref()
                .filter(|_| scored_lar)
                .map(|l| lar2r_ties(e, &data.world(e).building, l));
            let people = match (&g, &ties) {
                (Some(g), Some(Some(ties))) => Some(people_against(g, &ws, ties)),
                _ => None,
            };
            let la = ties.map(|ties| {
                [LarEnd::LastTied, LarEnd::NextBegins].map(|end| {
                    let mut la = rows();
                    if let Some(ties) = &ties {
                        for (k, seg) in segs.iter().enumerate() {
                            score_lar2r(seg, (&ws, &e.episode.instruction), ties, end, &mut la[k]);
                        }
                    }
                    la
                })
            });
            Ok((fg, la, people, grounding(engine, data, e)?))
        })
        .collect::<Result<_, String>>()?;
    let mut fgr2r = rows();
    let mut lar2r = rows();
    let mut lar2r_next = rows();
    let mut people: Option<TimingRow> = None;
    let (mut n_fg, mut n_la) = (0, 0);
    let mut grounding = Grounding::default();
    for (fg, la, p, g) in &per {
        grounding.merge(g);
        if let Some(p) = p {
            people
                .get_or_insert_with(|| TimingRow::named(PEOPLE_ROW))
                .merge(p);
        }
        if let Some(fg) = fg {
            n_fg += 1;
            for (acc, r) in fgr2r.iter_mut().zip(fg) {
                acc.merge(r);
            }
        }
        if let Some([last, next]) = la {
            n_la += 1;
            for (acc, r) in lar2r.iter_mut().zip(last) {
                acc.merge(r);
            }
            for (acc, r) in lar2r_next.iter_mut().zip(next) {
                acc.merge(r);
            }
        }
    }
    if lar.is_none() {
        lar2r.clear();
        lar2r_next.clear();
    }
    fgr2r.extend(people);
    Ok(AlignReport {
        split: data.split.clone(),
        instructions: n_fg,
        lar2r_instructions: n_la,
        fgr2r,
        lar2r,
        lar2r_next,
        grounding,
    })
}

fn share(x: usize, n: usize) -> String {
    if n == 0 {
        return "–".into();
    }
    format!("{:.1}%", 100.0 * x as f64 / n as f64)
}

impl AlignReport {
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "### Handoff timing on R2R {} ({} instructions with FGR2R alignment, {} with LAR2R; teacher-forced)\n\n",
            self.split, self.instructions, self.lar2r_instructions
        );
        let table = |rows: &[TimingRow], title: &str, acc: bool| {
            let mut t = format!(
                "#### {title}\n\n| Timing | Boundaries | Exact ↑ | Within one | Early ↓ | Late | Never |{}\n|---|---|---|---|---|---|---|{}\n",
                if acc { " Stage acc. ↑ |" } else { "" },
                if acc { "---|" } else { "" }
            );
            for r in rows {
                t.push_str(&format!(
                    "| {} | {} | {} | {} | {} | {} | {} |",
                    r.name,
                    r.boundaries,
                    share(r.exact, r.boundaries),
                    share(r.within_one, r.boundaries),
                    share(r.early, r.boundaries),
                    share(r.late, r.boundaries),
                    share(r.never, r.boundaries),
                ));
                if acc {
                    t.push_str(&format!(" {} |", share(r.stage_correct, r.viewpoints)));
                }
                t.push('\n');
            }
            t.push('\n');
            t
        };
        if self.instructions > 0 {
            s.push_str(&table(
                &self.fgr2r,
                "Against FGR2R sub-instruction boundaries (chunk_view)",
                true,
            ));
        }
        if !self.lar2r.is_empty() {
            s.push_str(&table(
                &self.lar2r,
                "Against LAR2R (last viewpoint tied to a stage's words)",
                false,
            ));
            s.push_str(&table(
                &self.lar2r_next,
                "Against LAR2R where the next stage's words begin (FGR2R's convention)",
                false,
            ));
        }
        s.push_str(&self.grounding.markdown());
        s
    }
}

impl Grounding {
    fn markdown(&self) -> String {
        let mut t = String::from(
            "#### What perception reports of the stages' targets along the reference path\n\n\
             | Stages | Count | Name no target | Target perceived on the path | Never perceived on the path |\n\
             |---|---|---|---|---|\n",
        );
        for (name, k) in [
            ("route stages", &self.route),
            ("the stop stage", &self.stop),
        ] {
            t.push_str(&format!(
                "| {name} | {} | {} | {} | {} |\n",
                k.stages,
                share(k.no_target, k.stages),
                share(k.perceived, k.stages),
                share(k.never_perceived, k.stages),
            ));
        }
        t.push_str(
            "\n(Anywhere on the path, at any viewpoint the teacher walks: a target never \
             perceived there cannot ground its stage's handoff, whenever it is judged.)\n\n",
        );
        t
    }
}

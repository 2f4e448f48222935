//! The Room-to-Room benchmark: R2R's paths and human instructions in the
//! real buildings' navigation graphs, scored as R2R scores (STOP within 3 m
//! of the goal viewpoint, geodesic).
//!
//! The same agents as in the houses run here through the same loop
//! ([`crate::episode::drive`]) on a [`GraphEmbodied`]; two reference agents
//! (a random walk and the shortest-path oracle) bracket them.

use crate::agents::{Agent, Engines};
use crate::annotation::GraphEpisode;
use crate::audit::Support;
use crate::bench::{run_parallel, write_outputs, Traces};
use crate::episode::{drive, workflow_for, Recording, WorldProfile};
use crate::faults::detector::{judge, Detection};
use crate::faults::{EpisodeFaults, Stretches};
use crate::graph::{graph_profile, graph_world, GraphEmbodied, GRAPH_BUDGET};
use crate::repairs::Repairs;
use crate::trace_meta::{Place, TraceMeta};
use contextflow::runtime::BeliefConfig;
use contextflow::Ontology;
use contextflow_sim::graph::data::{
    load_split, Building, CategoryMap, DataDir, LandmarkAlignment, Regions,
};
use contextflow_sim::graph::executors::{Fault, GraphRouteNavConfig};
use contextflow_sim::graph::metrics::{evaluate, summarise, GraphMetrics, GraphSummary};
use contextflow_sim::graph::{GraphBody, GraphWorld};
use contextflow_sim::metrics::Termination;
use contextflow_sim::rng::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// R2R's paths have 4–6 edges (mean 5); the random walk takes 5, then stops.
pub const RANDOM_MOVES: u32 = 5;

/// A split of R2R with the buildings it needs.
pub struct R2rData {
    /// The data folder it was read from.
    pub root: PathBuf,
    pub split: String,
    pub file: PathBuf,
    pub episodes: Vec<GraphEpisode>,
    pub worlds: BTreeMap<String, GraphWorld>,
    /// Buildings without an objects file (they have no object annotations).
    pub without_objects: Vec<String>,
}

impl R2rData {
    /// Reads `split` from `data` (the first `limit` instructions, in file
    /// order, when given) and the buildings its episodes use.
    pub fn load(
        data: &Path,
        split: &str,
        limit: Option<usize>,
        ontology: &Ontology,
    ) -> Result<R2rData, String> {
        let dir = DataDir::open(data).map_err(|e| e.to_string())?;
        let file = dir.split(split).map_err(|e| e.to_string())?;
        let mut raw = load_split(&file).map_err(|e| e.to_string())?;
        if let Some(n) = limit {
            raw.truncate(n);
        }
        let regions = Regions::load(&dir.regions()).map_err(|e| e.to_string())?;
        let categories = CategoryMap::load(&dir.category_mapping()).map_err(|e| e.to_string())?;
        let mut scans: Vec<String> = raw.iter().map(|e| e.scan.clone()).collect();
        scans.sort();
        scans.dedup();
        let buildings: Vec<Building> = scans
            .par_iter()
            .map(|s| Building::load(&dir, s, &regions, &categories).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?;
        let without_objects = buildings
            .iter()
            .filter(|b| !b.has_objects)
            .map(|b| b.scan.clone())
            .collect();
        let worlds: BTreeMap<String, GraphWorld> = buildings
            .into_iter()
            .map(|b| (b.scan.clone(), graph_world(b, ontology)))
            .collect();
        let mut episodes = vec![];
        for e in raw {
            let b = &worlds[&e.scan].building;
            let reference = e
                .path
                .iter()
                .map(|id| {
                    b.viewpoint(id).ok_or_else(|| {
                        format!(
                            "error: path {} goes through viewpoint {id}, which {} does not have (or does not include)\n --> {}\n  = expected viewpoints of mp3d/connectivity/{}_connectivity.json",
                            e.path_id,
                            e.scan,
                            file.display(),
                            e.scan
                        )
                    })
                })
                .collect::<Result<Vec<usize>, String>>()?;
            episodes.push(GraphEpisode {
                start: reference[0],
                reference,
                episode: e,
            });
        }
        Ok(R2rData {
            root: data.to_path_buf(),
            split: split.to_string(),
            file,
            episodes,
            worlds,
            without_objects,
        })
    }

    pub fn world(&self, e: &GraphEpisode) -> &GraphWorld {
        &self.worlds[&e.episode.scan]
    }
}

#[derive(Debug, Clone)]
pub struct GraphOutcome {
    pub metrics: GraphMetrics,
    pub path: Vec<usize>,
    pub termination: Termination,
    pub updates: Vec<(u32, String)>,
    /// Handoffs judged against the annotations (none for the references).
    pub support: Support,
    /// The faults the study's followers committed (a run of the study only).
    pub faults: Vec<Fault>,
    /// The followers' reports and what the agent did with them (a run of
    /// the study only).
    pub detection: Option<Detection>,
}

/// One agent on one episode, with the run's repairs and belief; with
/// `opts.faults`, a run of the fault study ([`crate::faults`]).
pub fn run_graph_episode(
    engines: &Engines,
    world: &GraphWorld,
    e: &GraphEpisode,
    agent: Agent,
    opts: &R2rOptions,
    trace: Option<Recording>,
) -> Result<GraphOutcome, String> {
    let b = &world.building;
    let mut committed = vec![];
    let mut detection = None;
    let (body, termination, updates, support) = match agent {
        Agent::Random => {
            let mut rng = Rng::fork(e.seed(), "random-walk");
            let mut body = GraphBody::new(e.start, e.episode.heading);
            for _ in 0..RANDOM_MOVES {
                let here = &b.viewpoints[body.at].neighbours;
                let back = body.path.len().checked_sub(2).map(|i| body.path[i]);
                let forward: Vec<usize> =
                    here.iter().copied().filter(|&v| Some(v) != back).collect();
                let choice = rng
                    .pick(if forward.is_empty() { here } else { &forward })
                    .copied();
                match choice {
                    Some(v) => {
                        body.move_to(b, v);
                    }
                    None => break,
                }
            }
            body.stop();
            (body, Termination::Arrived, vec![], Support::default())
        }
        Agent::Oracle => {
            let mut body = GraphBody::new(e.start, e.episode.heading);
            let goal = *e.reference.last().expect("paths have 2+ viewpoints");
            for v in b
                .shortest_path(e.start, goal)
                .unwrap_or_default()
                .into_iter()
                .skip(1)
            {
                body.move_to(b, v);
            }
            body.stop();
            (body, Termination::Arrived, vec![], Support::default())
        }
        _ => {
            let engine = engines.get(agent);
            let profile = WorldProfile {
                repairs: opts.repairs.clone(),
                belief: opts.belief.clone(),
                ..graph_profile()
            };
            let workflow = workflow_for(engine, &e.episode.instruction, profile.reach)?;
            let mut g = GraphEmbodied::new(engine, world, e.start, e.episode.heading, e.seed())?;
            if opts.first_move_given {
                g.body.move_to(b, e.reference[1]);
            }
            if opts.claim_unseen_targets {
                g = g.with_route_nav(GraphRouteNavConfig {
                    claim_unseen_target: true,
                    ..GraphRouteNavConfig::default()
                })?;
            }
            if let Some(run) = &opts.faults {
                let stretches = Stretches::new(e, b, run.lar2r.as_deref()).ok_or(
                    "the fault study follows FGR2R's (or LAR2R's) annotation of the route, which this instruction does not have",
                )?;
                g = g.with_faults(EpisodeFaults::new(stretches, run.rate, e.seed()));
            }
            let d = drive(engine, &workflow, agent, &mut g, &profile, trace)?;
            let at = g.body.at;
            if let Some(f) = &mut g.faults {
                committed = f.committed().to_vec();
                let log = f.finish(at);
                detection = Some(judge(
                    &log,
                    &d.updates,
                    agent.aligned(),
                    d.termination == Termination::Arrived,
                    f.stages(),
                ));
            }
            (g.body, d.termination, d.updates, d.support)
        }
    };
    let metrics = evaluate(b, &e.reference, &body.path, termination, body.steps);
    Ok(GraphOutcome {
        metrics,
        path: body.path,
        termination,
        updates,
        support,
        faults: committed,
        detection,
    })
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct R2rResult {
    pub split: String,
    pub index: usize,
    pub episode: String,
    pub scan: String,
    pub agent: Agent,
    pub words: usize,
    /// FGR2R's sub-instruction count, where the split has it.
    pub sub_instructions: Option<usize>,
    pub metrics: GraphMetrics,
    pub updates: BTreeMap<String, u32>,
    /// Handoffs judged against the annotations (absent in older outputs).
    #[serde(default)]
    pub support: Support,
    /// Viewpoint ids walked, start first.
    pub path: Vec<String>,
    pub trace: Option<String>,
    /// The kinds of fault the study's followers committed, in order (runs of
    /// the fault study only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<String>,
    /// The followers' reports and the agent's responses (runs of the fault
    /// study only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection: Option<Detection>,
}

pub struct R2rOptions {
    pub threads: usize,
    pub out: Option<PathBuf>,
    /// Which runs write a decision trace (under `out`).
    pub traces: Traces,
    pub progress: bool,
    /// How the aligned agents' repairs rewrite the suffix.
    pub repairs: Repairs,
    /// The stage belief the aligned agents run (R2R's, the default, unless
    /// `bench --belief` says otherwise).
    pub belief: BeliefConfig,
    /// A run of the fault study ([`crate::faults`]).
    pub faults: Option<FaultRun>,
    /// A diagnostic, not the benchmark: the layer and the baselines start
    /// from the reference path's second viewpoint, as if their first move
    /// had been right (the references walk as ever). The first move is the
    /// executor's alone, the same for every agent, and the one most often
    /// wrong; this says what the rest of a run is worth without it.
    pub first_move_given: bool,
    /// A sensitivity check, not the benchmark: route navigation claims
    /// success where it would report failure for an object target it never
    /// sighted ([`GraphRouteNavConfig::claim_unseen_target`]). It says how
    /// much of the layer's lead is the baselines' handling of failures that
    /// perception, blind to unannotated objects, makes the executor report.
    pub claim_unseen_targets: bool,
}

/// A run of the fault study: the rate, and LAR2R for splits FGR2R did not
/// annotate.
#[derive(Clone, Default)]
pub struct FaultRun {
    pub rate: f64,
    pub lar2r: Option<std::sync::Arc<LandmarkAlignment>>,
}

pub fn trace_rel(split: &str, episode: &str, agent: Agent) -> String {
    format!("traces/r2r-{split}/{episode}/{}.jsonl", agent.name())
}

/// Runs every (episode, agent) pair; results in job order.
pub fn run(
    data: &R2rData,
    agents: &[Agent],
    engines: &Engines,
    opts: &R2rOptions,
) -> Result<Vec<R2rResult>, String> {
    let jobs: Vec<(usize, Agent)> = (0..data.episodes.len())
        .flat_map(|i| agents.iter().map(move |&a| (i, a)))
        .collect();
    run_parallel(
        &jobs,
        jobs.len(),
        opts.threads,
        opts.progress,
        |&(i, agent), ran| {
            let r = run_one(data, i, agent, engines, opts);
            ran();
            r
        },
    )
}

/// One (episode, agent) run, as [`run`] does it.
pub fn run_one(
    data: &R2rData,
    index: usize,
    agent: Agent,
    engines: &Engines,
    opts: &R2rOptions,
) -> Result<R2rResult, String> {
    let e = &data.episodes[index];
    let world = data.world(e);
    let mut trace_path = None;
    let trace = match &opts.out {
        Some(out) if opts.traces.wants(agent) => {
            let rel = trace_rel(&data.split, &e.episode.id, agent);
            let path = out.join(&rel);
            let b = &world.building;
            let meta = TraceMeta {
                env: Some("r2r".into()),
                split: Some(data.split.clone()),
                episode: Some(e.episode.id.clone()),
                agent: Some(agent.name().into()),
                repairs: Some(opts.repairs.name().into()),
                scan: Some(e.episode.scan.clone()),
                start: Some(Place::Viewpoint(b.viewpoints[e.start].id.clone())),
                goal: e.episode.path.last().cloned().map(Place::Viewpoint),
                // Viewers redraw the building from here (never copied).
                data: Some(data.root.display().to_string()),
                ..TraceMeta::default()
            }
            .to_value();
            trace_path = Some(rel);
            Some(Recording::file(&path, meta)?)
        }
        _ => None,
    };
    let o = run_graph_episode(engines, world, e, agent, opts, trace)
        .map_err(|err| format!("episode {} ({}): {err}", e.episode.id, agent.name()))?;
    let mut updates = BTreeMap::new();
    for (_, k) in &o.updates {
        *updates.entry(k.clone()).or_insert(0) += 1;
    }
    Ok(R2rResult {
        split: data.split.clone(),
        index,
        episode: e.episode.id.clone(),
        scan: e.episode.scan.clone(),
        agent,
        words: e.words(),
        sub_instructions: e.episode.sub_instructions.as_ref().map(Vec::len),
        metrics: o.metrics,
        updates,
        support: o.support,
        path: o
            .path
            .iter()
            .map(|&v| world.building.viewpoints[v].id.clone())
            .collect(),
        trace: trace_path,
        faults: o.faults.iter().map(|f| f.kind().to_string()).collect(),
        detection: o.detection,
    })
}

// -------------------------------------------------------------- aggregation

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct R2rRow {
    pub agent: Agent,
    pub summary: GraphSummary,
    /// Handoffs judged against the annotations, over the split.
    pub support: Support,
    /// SR per instruction-length bucket and per sub-instruction-count bucket.
    pub by_length: BTreeMap<String, (usize, f64)>,
    pub by_subs: BTreeMap<String, (usize, f64)>,
    /// Where its runs go wrong: the share of instructions in each
    /// [`Course`].
    pub courses: BTreeMap<Course, f64>,
}

/// Where a run went wrong, read off its path against the reference path:
/// the usual error analysis of VLN, told apart so that a fix can be
/// aimed (an executor that leaves the route in its first move needs other
/// work than a layer that walks past the goal). A run belongs to the first
/// that applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Course {
    /// Stopped within 3 m of the goal.
    Succeeded,
    /// Came within 3 m of the goal and ended elsewhere (a stop too late or
    /// too early on the way back, or the budget): the stop was the fault.
    PassedGoal,
    /// Walked only the reference path's first viewpoints and stopped short
    /// of the goal's 3 m.
    ShortOnRoute,
    /// Left the reference path on its first move.
    LeftAtFirstMove,
    /// Left it on the second move.
    LeftAtSecondMove,
    /// Left it later.
    LeftLater,
}

impl Course {
    pub const ALL: [Course; 6] = [
        Course::Succeeded,
        Course::PassedGoal,
        Course::ShortOnRoute,
        Course::LeftAtFirstMove,
        Course::LeftAtSecondMove,
        Course::LeftLater,
    ];

    /// The course of a run that walked `path` (viewpoint ids, start first)
    /// for an instruction whose reference path is `reference`.
    pub fn of(metrics: &GraphMetrics, path: &[String], reference: &[String]) -> Course {
        if metrics.success {
            return Course::Succeeded;
        }
        if metrics.oracle_success {
            return Course::PassedGoal;
        }
        let followed = path
            .iter()
            .zip(reference)
            .take_while(|(a, b)| a == b)
            .count();
        if followed == path.len() {
            return Course::ShortOnRoute;
        }
        match followed {
            0 | 1 => Course::LeftAtFirstMove,
            2 => Course::LeftAtSecondMove,
            _ => Course::LeftLater,
        }
    }

    fn heading(self) -> &'static str {
        match self {
            Course::Succeeded => "Succeeded",
            Course::PassedGoal => "Came within 3 m, ended elsewhere",
            Course::ShortOnRoute => "Stopped on the route, short",
            Course::LeftAtFirstMove => "Left the route: 1st move",
            Course::LeftAtSecondMove => "2nd move",
            Course::LeftLater => "later",
        }
    }
}

fn courses(data: &R2rData, of: &[&R2rResult]) -> BTreeMap<Course, f64> {
    let mut counts: BTreeMap<Course, usize> = Course::ALL.iter().map(|&c| (c, 0)).collect();
    for r in of {
        let reference = &data.episodes[r.index].episode.path;
        *counts
            .entry(Course::of(&r.metrics, &r.path, reference))
            .or_insert(0) += 1;
    }
    counts
        .into_iter()
        .map(|(c, n)| (c, n as f64 / of.len().max(1) as f64))
        .collect()
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct R2rReport {
    pub format: &'static str,
    pub split: String,
    pub instructions: usize,
    pub paths: usize,
    pub buildings: usize,
    pub without_objects: Vec<String>,
    pub budget: u32,
    /// The runs were given their first move (`R2rOptions::first_move_given`):
    /// a diagnostic, not the benchmark.
    pub first_move_given: bool,
    /// Route navigation claimed unseen targets
    /// (`R2rOptions::claim_unseen_targets`): a sensitivity check, not the
    /// benchmark.
    pub claim_unseen_targets: bool,
    pub rows: Vec<R2rRow>,
    pub episodes: Vec<R2rResult>,
}

/// Instruction length buckets (words, whitespace-separated).
pub const LENGTH_BUCKETS: [(&str, usize, usize); 4] = [
    ("≤ 20 words", 0, 20),
    ("21–30", 21, 30),
    ("31–45", 31, 45),
    ("> 45", 46, usize::MAX),
];

pub const SUB_BUCKETS: [(&str, usize, usize); 4] = [
    ("1–2 sub-instr.", 0, 2),
    ("3", 3, 3),
    ("4", 4, 4),
    ("≥ 5", 5, usize::MAX),
];

fn bucket_sr(
    of: &[&R2rResult],
    buckets: &[(&str, usize, usize)],
    key: impl Fn(&R2rResult) -> Option<usize>,
) -> BTreeMap<String, (usize, f64)> {
    let mut out = BTreeMap::new();
    for (name, lo, hi) in buckets {
        let xs: Vec<&&R2rResult> = of
            .iter()
            .filter(|r| key(r).is_some_and(|k| k >= *lo && k <= *hi))
            .collect();
        if !xs.is_empty() {
            let sr = xs.iter().filter(|r| r.metrics.success).count() as f64 / xs.len() as f64;
            out.insert(name.to_string(), (xs.len(), sr));
        }
    }
    out
}

pub fn aggregate(data: &R2rData, results: Vec<R2rResult>) -> R2rReport {
    let mut agents: Vec<Agent> = results.iter().map(|r| r.agent).collect();
    agents.sort();
    agents.dedup();
    let rows = agents
        .iter()
        .map(|&agent| {
            let of: Vec<&R2rResult> = results.iter().filter(|r| r.agent == agent).collect();
            let ms: Vec<GraphMetrics> = of.iter().map(|r| r.metrics).collect();
            let mut support = Support::default();
            for r in &of {
                support.add(&r.support);
            }
            R2rRow {
                agent,
                summary: summarise(&ms),
                support,
                by_length: bucket_sr(&of, &LENGTH_BUCKETS, |r| Some(r.words)),
                by_subs: bucket_sr(&of, &SUB_BUCKETS, |r| r.sub_instructions),
                courses: courses(data, &of),
            }
        })
        .collect();
    let mut paths: Vec<u64> = data.episodes.iter().map(|e| e.episode.path_id).collect();
    paths.sort_unstable();
    paths.dedup();
    let mut scans: Vec<&str> = data
        .episodes
        .iter()
        .map(|e| e.episode.scan.as_str())
        .collect();
    scans.sort_unstable();
    scans.dedup();
    R2rReport {
        format: "contextflow-r2r-bench/1",
        split: data.split.clone(),
        instructions: data.episodes.len(),
        paths: paths.len(),
        buildings: scans.len(),
        without_objects: data.without_objects.clone(),
        budget: GRAPH_BUDGET,
        first_move_given: false,
        claim_unseen_targets: false,
        rows,
        episodes: results,
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

impl R2rReport {
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "### R2R {} ({} instructions, {} paths, {} buildings; STOP within 3 m required, {}-step budget)\n\n",
            self.split, self.instructions, self.paths, self.buildings, self.budget
        );
        if self.first_move_given {
            s.push_str("**A diagnostic, not the benchmark** (`--first-move-given`): the layer and the baselines were given their first move along the reference path; the references walked as ever.\n\n");
        }
        if self.claim_unseen_targets {
            s.push_str("**A sensitivity check, not the benchmark** (`--claim-unseen-targets`): route navigation claimed success where it reports failure for an object target it never sighted.\n\n");
        }
        s.push_str("| Method | SR ↑ | OSR ↑ | SPL ↑ | NE ↓ | TL | nDTW ↑ | SDTW ↑ | Moves | Wrong stop | Early stop | Budget | Unsupp. handoff ↓ | Unsupp. stop ↓ |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let m = &r.summary;
            // Standard error of a proportion: how far SR may move on
            // another draw of instructions of the same kind.
            let se = (m.sr * (1.0 - m.sr) / m.episodes.max(1) as f64).sqrt();
            s.push_str(&format!(
                "| {} | {} ± {:.1} | {} | {} | {:.2} | {:.2} | {} | {} | {:.2} | {} | {} | {} | {} | {} |\n",
                r.agent.name(),
                pct(m.sr),
                100.0 * se,
                pct(m.osr),
                pct(m.spl),
                m.ne,
                m.tl,
                pct(m.ndtw),
                pct(m.sdtw),
                m.moves,
                pct(m.wrong_stop),
                pct(m.early_stop),
                pct(m.budget),
                if r.agent.reference() {
                    "–".to_string()
                } else {
                    pct(r.support.rate())
                },
                if r.agent.reference() {
                    "–".to_string()
                } else {
                    pct(r.support.stop_rate())
                },
            ));
        }
        s.push_str("\n(± is the standard error of SR over instructions.)\n\n");
        for (title, pick, buckets) in [
            (
                "SR by instruction length",
                (|r: &R2rRow| &r.by_length) as fn(&R2rRow) -> &BTreeMap<String, (usize, f64)>,
                &LENGTH_BUCKETS,
            ),
            (
                "SR by FGR2R sub-instruction count",
                |r: &R2rRow| &r.by_subs,
                &SUB_BUCKETS,
            ),
        ] {
            let present: Vec<&str> = buckets
                .iter()
                .map(|b| b.0)
                .filter(|b| self.rows.iter().any(|r| pick(r).contains_key(*b)))
                .collect();
            if present.is_empty() {
                continue;
            }
            s.push_str(&format!("#### {title}\n\n| Method |"));
            for b in &present {
                let n = self
                    .rows
                    .first()
                    .and_then(|r| pick(r).get(*b))
                    .map(|x| x.0)
                    .unwrap_or(0);
                s.push_str(&format!(" {b} (n={n}) |"));
            }
            s.push_str(&format!("\n|---|{}\n", "---|".repeat(present.len())));
            for r in &self.rows {
                s.push_str(&format!("| {} |", r.agent.name()));
                for b in &present {
                    let cell = pick(r)
                        .get(*b)
                        .map(|x| pct(x.1))
                        .unwrap_or_else(|| "–".into());
                    s.push_str(&format!(" {cell} |"));
                }
                s.push('\n');
            }
            s.push('\n');
        }
        s.push_str("#### Where runs go wrong (share of instructions)\n\n| Method |");
        for c in Course::ALL {
            s.push_str(&format!(" {} |", c.heading()));
        }
        s.push_str(&format!("\n|---|{}\n", "---|".repeat(Course::ALL.len())));
        for r in &self.rows {
            s.push_str(&format!("| {} |", r.agent.name()));
            for c in Course::ALL {
                s.push_str(&format!(
                    " {} |",
                    pct(r.courses.get(&c).copied().unwrap_or(0.0))
                ));
            }
            s.push('\n');
        }
        s.push_str("\n(A run counts in the first column that applies; \"left the route\" is the first move off the reference path.)\n\n");
        if !self.without_objects.is_empty() {
            s.push_str(&format!(
                "Buildings without object annotations (region labels only): {}.\n",
                self.without_objects.join(", ")
            ));
        }
        s
    }

    /// Writes `tables.md`, `bench.json` and `episodes.jsonl` under `out`.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        write_outputs(out, &self.markdown(), self, &self.episodes)
    }
}

#[cfg(test)]
mod tests {
    use super::Course;
    use contextflow_sim::graph::metrics::GraphMetrics;
    use contextflow_sim::metrics::Outcome;

    fn ended(success: bool, oracle_success: bool) -> GraphMetrics {
        GraphMetrics {
            success,
            oracle_success,
            ne: 5.0,
            tl: 8.0,
            spl: 0.0,
            ndtw: 0.3,
            sdtw: 0.0,
            moves: 3,
            steps: 4,
            reference_length: 10.0,
            outcome: Outcome::WrongStop,
        }
    }

    fn ids(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn a_run_goes_wrong_where_it_first_leaves_the_reference() {
        let reference = ids("a b c d e");
        let wrong = ended(false, false);
        let course = |path: &str| Course::of(&wrong, &ids(path), &reference);
        assert_eq!(course("a x y"), Course::LeftAtFirstMove);
        assert_eq!(course("a"), Course::ShortOnRoute, "stopped where it began");
        assert_eq!(course("a b c"), Course::ShortOnRoute);
        assert_eq!(course("a b x"), Course::LeftAtSecondMove);
        assert_eq!(course("a b c x b c d"), Course::LeftLater);
        assert_eq!(
            Course::of(&ended(false, true), &ids("a b c d e x"), &reference),
            Course::PassedGoal,
            "near the goal once: the stop was the fault, wherever it left the route"
        );
        assert_eq!(
            Course::of(&ended(true, true), &ids("a x e"), &reference),
            Course::Succeeded
        );
    }
}

//! The benchmark: every (episode, agent) pair of one or more episode sets,
//! run in parallel, aggregated into the paper's two tables.
//!
//! Results are collected in job order, so the output files are the same
//! byte for byte whatever the thread count; wall-clock figures are printed,
//! never written into them. `--shard I/N` keeps every episode whose index in
//! the whole run is I modulo N, so the shards of a cluster job array cover the
//! run exactly once and [`merge`] rebuilds the same tables from them.

use crate::agents::{Agent, Engines};
use crate::audit::Support;
use crate::episode::{run_episode, EpisodeSpec, Recording};
use crate::repairs::Repairs;
use crate::trace_meta::{HouseMeta, Place, TraceMeta};
use contextflow::runtime::BeliefConfig;
use contextflow_sim::episodes::{Episode, DIAGNOSTIC_TYPES};
use contextflow_sim::mapping::Sensing;
use contextflow_sim::metrics::{summarise, EpisodeMetrics, Summary};
use contextflow_sim::scene::ClassTable;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod aggregate;
mod files;
mod markdown;
mod paired;
mod parallel;

pub use aggregate::{
    aggregate, canonical, split_order, AgentRow, Report, SetTable, SplitSpread, Spread, SpreadRow,
};
pub(crate) use files::write_outputs;
pub use files::{merge, read_results};
pub use markdown::columns;
pub use paired::{leads_markdown, paired_leads, PairedLead};
pub(crate) use parallel::run_parallel;

/// One set of episodes: a shipped split, or one drawn with `--generate N --seed S`.
#[derive(Debug, Clone)]
pub struct EpisodeSet {
    pub split: String,
    /// `shipped`, or `seed-S` for a generated set.
    pub set: String,
    pub episodes: Vec<Episode>,
}

/// Which runs write a decision trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Traces {
    None,
    /// Only the full alignment layer's runs.
    ContextFlow,
    /// Every alignment-layer run (the full layer and its ablations).
    Aligned,
}

impl Traces {
    pub fn parse(s: &str) -> Result<Traces, String> {
        match s {
            "none" => Ok(Traces::None),
            "contextflow" => Ok(Traces::ContextFlow),
            "aligned" | "all" => Ok(Traces::Aligned),
            _ => Err(format!(
                "unknown trace choice `{s}`; expected none, contextflow or aligned"
            )),
        }
    }

    /// Whether a run of `a` writes a trace.
    pub fn wants(self, a: Agent) -> bool {
        match self {
            Traces::None => false,
            Traces::ContextFlow => a == Agent::ContextFlow,
            // The oracle monitor's decisions are not its table's: no trace.
            Traces::Aligned => a.aligned() && a != Agent::OracleMonitor,
        }
    }
}

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub threads: usize,
    pub shard: Option<(usize, usize)>,
    pub traces: Traces,
    /// Where traces go (`<out>/traces/...`); no traces without it.
    pub out: Option<PathBuf>,
    pub progress: bool,
    /// The executors' map and pose, the same for every agent.
    pub sensing: Sensing,
    /// How the aligned agents' repairs rewrite the suffix.
    pub repairs: Repairs,
    /// The stage belief the aligned agents run (the houses' by default).
    pub belief: BeliefConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub split: String,
    pub set: String,
    pub index: usize,
    pub episode: String,
    /// Stress episodes only; used for within-type SR and nothing else.
    pub diagnostic: Option<String>,
    pub agent: Agent,
    pub metrics: EpisodeMetrics,
    /// How many updates of each kind that were not `continue`.
    pub updates: BTreeMap<String, u32>,
    /// Its handoffs judged against the truth (absent in older outputs).
    #[serde(default)]
    pub support: Support,
    /// The decision trace, relative to the output directory.
    pub trace: Option<String>,
}

/// Parses `I/N` (0-based I).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("bad shard `{s}`; expected I/N with 0 <= I < N, e.g. 0/4");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// One episode and every agent on it: the house is generated and the
/// instruction instantiated once, for all of them.
struct Job<'a> {
    set: &'a EpisodeSet,
    index: usize,
    episode: &'a Episode,
}

pub fn trace_rel(split: &str, set: &str, episode: &str, agent: Agent) -> String {
    format!("traces/{split}/{set}/{episode}/{}.jsonl", agent.name())
}

/// Runs every (episode, agent) pair of the sets (or of the shard) and returns
/// the results in job order.
pub fn run(
    sets: &[EpisodeSet],
    agents: &[Agent],
    engines: &Engines,
    classes: &ClassTable,
    opts: &RunOptions,
) -> Result<Vec<EpisodeResult>, String> {
    let mut jobs = vec![];
    let mut global = 0usize;
    for set in sets {
        for (index, episode) in set.episodes.iter().enumerate() {
            let mine = opts.shard.is_none_or(|(i, n)| global % n == i);
            global += 1;
            if mine {
                jobs.push(Job {
                    set,
                    index,
                    episode,
                });
            }
        }
    }
    let runs = jobs.len() * agents.len();
    let per_job = run_parallel(&jobs, runs, opts.threads, opts.progress, |j, ran| {
        run_job(j, agents, engines, classes, opts, ran)
    })?;
    Ok(per_job.into_iter().flatten().collect())
}

fn run_job(
    j: &Job<'_>,
    agents: &[Agent],
    engines: &Engines,
    classes: &ClassTable,
    opts: &RunOptions,
    ran: &dyn Fn(),
) -> Result<Vec<EpisodeResult>, String> {
    let e = j.episode;
    let spec = EpisodeSpec {
        sensing: opts.sensing,
        repairs: opts.repairs.clone(),
        belief: opts.belief.clone(),
        ..EpisodeSpec::from_episode(e, classes)?
    };
    // Every engine shares the schema and ontology: any instantiates.
    let workflow = spec
        .workflow(engines.get(agents[0]))
        .map_err(|err| format!("episode {}: {err}", e.id))?;
    let mut results = Vec::with_capacity(agents.len());
    for &agent in agents {
        let engine = engines.get(agent);
        let mut trace_path = None;
        let trace = match &opts.out {
            Some(out) if opts.traces.wants(agent) => {
                let rel = trace_rel(&j.set.split, &j.set.set, &e.id, agent);
                let meta = episode_meta(
                    &j.set.split,
                    &j.set.set,
                    e,
                    agent,
                    &opts.sensing,
                    &opts.repairs,
                );
                let r = Recording::file(&out.join(&rel), meta)?;
                trace_path = Some(rel);
                Some(r)
            }
            _ => None,
        };
        let o = run_episode(engine, classes, &spec, &workflow, agent, trace)
            .map_err(|err| format!("episode {} ({}): {err}", e.id, agent.name()))?;
        let mut updates = BTreeMap::new();
        for (_, k) in &o.updates {
            *updates.entry(k.clone()).or_insert(0) += 1;
        }
        results.push(EpisodeResult {
            split: j.set.split.clone(),
            set: j.set.set.clone(),
            index: j.index,
            episode: e.id.clone(),
            diagnostic: e.diagnostic.clone(),
            agent,
            metrics: o.metrics,
            updates,
            support: o.support,
            trace: trace_path,
        });
        ran();
    }
    Ok(results)
}

/// A trace header's meta for a split episode: what a board or report needs
/// to redraw the episode's house.
pub fn episode_meta(
    split: &str,
    set: &str,
    e: &Episode,
    agent: Agent,
    sensing: &Sensing,
    repairs: &Repairs,
) -> serde_json::Value {
    TraceMeta {
        repairs: Some(repairs.name().into()),
        split: Some(split.into()),
        set: Some(set.into()),
        episode: Some(e.id.clone()),
        agent: Some(agent.name().into()),
        house: Some(HouseMeta {
            seed: e.house.seed,
            rooms: e.house.rooms,
            digest: Some(e.digest.clone()),
        }),
        start: Some(Place::point(&e.start)),
        goal: Some(Place::point(&e.goal)),
        sensing: Some(*sensing),
        ..TraceMeta::default()
    }
    .to_value()
}

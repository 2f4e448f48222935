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
use contextflow_sim::episodes::{Episode, DIAGNOSTIC_TYPES};
use contextflow_sim::mapping::Sensing;
use contextflow_sim::metrics::{summarise, EpisodeMetrics, Summary};
use contextflow_sim::scene::ClassTable;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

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
            Traces::Aligned => a.aligned(),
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

/// Runs `f` on every job on `threads` workers, with a progress line on
/// stderr when asked (`runs` in all; `f` calls its second argument after
/// each); results come back in job order.
pub(crate) fn run_parallel<J: Sync, R: Send>(
    jobs: &[J],
    runs: usize,
    threads: usize,
    show_progress: bool,
    f: impl Fn(&J, &dyn Fn()) -> Result<R, String> + Sync,
) -> Result<Vec<R>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    let done = AtomicUsize::new(0);
    let finished = AtomicBool::new(false);
    let started = Instant::now();
    std::thread::scope(|scope| {
        if show_progress {
            scope.spawn(|| progress(&done, &finished, runs, started));
        }
        let r = pool.install(|| {
            jobs.par_iter()
                .map(|j| {
                    f(j, &|| {
                        done.fetch_add(1, Ordering::Relaxed);
                    })
                })
                .collect::<Result<Vec<_>, String>>()
        });
        finished.store(true, Ordering::Relaxed);
        r
    })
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
                let meta = episode_meta(&j.set.split, &j.set.set, e, agent, &opts.sensing);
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
) -> serde_json::Value {
    serde_json::json!({
        "split": split,
        "set": set,
        "episode": e.id,
        "agent": agent.name(),
        "house": { "seed": e.house.seed, "rooms": e.house.rooms, "digest": e.digest },
        "start": e.start,
        "goal": e.goal,
        "sensing": sensing,
    })
}

fn progress(done: &AtomicUsize, finished: &AtomicBool, total: usize, started: Instant) {
    let tty = std::io::stderr().is_terminal();
    let mut last_logged = 0usize;
    loop {
        let finished_now = finished.load(Ordering::Relaxed);
        let d = done.load(Ordering::Relaxed);
        let secs = started.elapsed().as_secs_f64().max(1e-3);
        let rate = d as f64 / secs;
        let eta = if rate > 0.0 {
            (total - d) as f64 / rate
        } else {
            f64::NAN
        };
        if tty {
            let width = 30;
            let filled = (d * width).checked_div(total).unwrap_or(width);
            eprint!(
                "\r[{}{}] {d}/{total} runs  {rate:.1}/s  ETA {eta:.0}s ",
                "#".repeat(filled),
                " ".repeat(width - filled)
            );
        } else if d * 10 >= (last_logged + 1) * total || finished_now {
            // Pipes and logs get a line per tenth, not a redrawn bar.
            last_logged = (d * 10).checked_div(total).unwrap_or(10);
            eprintln!("{d}/{total} runs  {rate:.1}/s");
        }
        if finished_now {
            if tty {
                eprintln!();
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// One agent's figures on one set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentRow {
    pub agent: Agent,
    pub summary: Summary,
    /// Handoffs judged against the truth, over the set.
    pub support: Support,
    /// Within-type SR, stress sets only.
    pub within_type: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetTable {
    pub split: String,
    pub set: String,
    pub rows: Vec<AgentRow>,
}

/// Mean and sample standard deviation of one figure over sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpreadRow {
    pub agent: Agent,
    pub sets: usize,
    pub episodes: usize,
    pub figures: BTreeMap<String, Spread>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitSpread {
    pub split: String,
    pub rows: Vec<SpreadRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub format: &'static str,
    pub agents: Vec<Agent>,
    pub runs: usize,
    pub tables: Vec<SetTable>,
    /// Over the sets of each split, when there is more than one.
    pub spread: Vec<SplitSpread>,
    pub episodes: Vec<EpisodeResult>,
}

pub fn split_order(s: &str) -> u8 {
    match s {
        "native" => 0,
        "stress" => 1,
        _ => 2,
    }
}

/// Sorts results into the canonical order and refuses contradicting duplicates.
pub fn canonical(mut results: Vec<EpisodeResult>) -> Result<Vec<EpisodeResult>, String> {
    results.sort_by(|a, b| {
        (split_order(&a.split), &a.split, &a.set, a.index, a.agent).cmp(&(
            split_order(&b.split),
            &b.split,
            &b.set,
            b.index,
            b.agent,
        ))
    });
    let mut out: Vec<EpisodeResult> = Vec::with_capacity(results.len());
    for r in results {
        if let Some(last) = out.last() {
            let same = last.split == r.split
                && last.set == r.set
                && last.index == r.index
                && last.agent == r.agent;
            if same {
                if *last != r {
                    return Err(format!(
                        "two different results for {} {} {} {}: were the shards run with different inputs?",
                        r.split, r.set, r.episode, r.agent.name()
                    ));
                }
                continue;
            }
        }
        out.push(r);
    }
    Ok(out)
}

fn figures(
    s: &Summary,
    support: &Support,
    within: &BTreeMap<String, f64>,
) -> BTreeMap<String, f64> {
    let mut f = BTreeMap::from([
        ("unsupported_handoff".to_string(), support.rate()),
        ("sr".to_string(), s.sr),
        ("osr".to_string(), s.osr),
        ("spl".to_string(), s.spl),
        ("ne".to_string(), s.ne),
        ("progress".to_string(), s.progress),
        ("steps".to_string(), s.steps),
        ("wrong_stop".to_string(), s.wrong_stop),
        ("early_stop".to_string(), s.early_stop),
        ("budget".to_string(), s.budget),
        ("end_sr".to_string(), s.end_sr),
    ]);
    for (k, v) in within {
        f.insert(format!("sr_{k}"), *v);
    }
    f
}

/// Tables per set, spread over sets per split.
pub fn aggregate(results: Vec<EpisodeResult>) -> Result<Report, String> {
    let episodes = canonical(results)?;
    let mut agents: Vec<Agent> = episodes.iter().map(|r| r.agent).collect();
    agents.sort();
    agents.dedup();
    let mut keys: Vec<(String, String)> = episodes
        .iter()
        .map(|r| (r.split.clone(), r.set.clone()))
        .collect();
    keys.dedup();
    let mut tables = vec![];
    for (split, set) in keys {
        let mut rows = vec![];
        for &agent in &agents {
            let of: Vec<&EpisodeResult> = episodes
                .iter()
                .filter(|r| r.split == split && r.set == set && r.agent == agent)
                .collect();
            if of.is_empty() {
                continue;
            }
            let ms: Vec<EpisodeMetrics> = of.iter().map(|r| r.metrics).collect();
            let mut within = BTreeMap::new();
            for (t, _) in DIAGNOSTIC_TYPES {
                let typed: Vec<&&EpisodeResult> = of
                    .iter()
                    .filter(|r| r.diagnostic.as_deref() == Some(t))
                    .collect();
                if !typed.is_empty() {
                    let sr = typed.iter().filter(|r| r.metrics.success).count() as f64
                        / typed.len() as f64;
                    within.insert(t.to_string(), sr);
                }
            }
            let mut support = Support::default();
            for r in &of {
                support.add(r.support);
            }
            rows.push(AgentRow {
                agent,
                summary: summarise(&ms),
                support,
                within_type: within,
            });
        }
        tables.push(SetTable { split, set, rows });
    }
    let mut spread = vec![];
    let mut splits: Vec<String> = tables.iter().map(|t| t.split.clone()).collect();
    splits.dedup();
    for split in splits {
        let of: Vec<&SetTable> = tables.iter().filter(|t| t.split == split).collect();
        if of.len() < 2 {
            continue;
        }
        let mut rows = vec![];
        for &agent in &agents {
            let per_set: Vec<(BTreeMap<String, f64>, usize)> = of
                .iter()
                .filter_map(|t| t.rows.iter().find(|r| r.agent == agent))
                .map(|r| {
                    (
                        figures(&r.summary, &r.support, &r.within_type),
                        r.summary.episodes,
                    )
                })
                .collect();
            if per_set.is_empty() {
                continue;
            }
            let mut figs = BTreeMap::new();
            for name in per_set[0].0.keys() {
                let xs: Vec<f64> = per_set
                    .iter()
                    .filter_map(|(f, _)| f.get(name).copied())
                    .collect();
                let n = xs.len() as f64;
                let mean = xs.iter().sum::<f64>() / n;
                let sd = if xs.len() > 1 {
                    (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                } else {
                    0.0
                };
                figs.insert(name.clone(), Spread { mean, sd });
            }
            rows.push(SpreadRow {
                agent,
                sets: per_set.len(),
                episodes: per_set.iter().map(|(_, n)| n).sum(),
                figures: figs,
            });
        }
        spread.push(SplitSpread { split, rows });
    }
    Ok(Report {
        format: "contextflow-bench/1",
        agents,
        runs: episodes.len(),
        tables,
        spread,
        episodes,
    })
}

fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn pct_spread(s: Option<&Spread>) -> String {
    s.map(|s| format!("{:.1} ± {:.1}%", 100.0 * s.mean, 100.0 * s.sd))
        .unwrap_or_else(|| "–".into())
}

fn num_spread(s: Option<&Spread>) -> String {
    s.map(|s| format!("{:.2} ± {:.2}", s.mean, s.sd))
        .unwrap_or_else(|| "–".into())
}

/// The paper's columns: the native table (navigation and termination
/// diagnostics) and the stress table (aggregate and within-type SR).
pub fn columns(split: &str) -> &'static [&'static str] {
    if split == "stress" {
        &[
            "SR ↑",
            "SPL ↑",
            "OSR ↑",
            "NE ↓",
            "Progress ↑",
            "Unsupp. handoff ↓",
            "Handoff ↑",
            "Promotion ↑",
            "Repair ↑",
            "Exec.-ctx. ↑",
        ]
    } else {
        &[
            "SR ↑",
            "OSR ↑",
            "SPL ↑",
            "NE ↓",
            "Avg. steps",
            "Wrong stop",
            "Early stop",
            "Budget",
            "End SR (no STOP)",
            "Unsupp. handoff ↓",
        ]
    }
}

/// Diagnostic types in the stress table's column order.
const TYPE_COLUMNS: [&str; 4] = ["handoff", "promotion", "repair", "executor_context"];

impl SetTable {
    /// One agent's cells under [`columns`].
    pub fn cells(&self, r: &AgentRow) -> Vec<String> {
        let m = &r.summary;
        if self.split == "stress" {
            let mut c = vec![
                pct(m.sr),
                pct(m.spl),
                pct(m.osr),
                format!("{:.2}", m.ne),
                pct(m.progress),
                pct(r.support.rate()),
            ];
            c.extend(TYPE_COLUMNS.iter().map(|k| {
                r.within_type
                    .get(*k)
                    .map(|x| pct(*x))
                    .unwrap_or_else(|| "–".into())
            }));
            c
        } else {
            vec![
                pct(m.sr),
                pct(m.osr),
                pct(m.spl),
                format!("{:.2}", m.ne),
                format!("{:.2}", m.steps),
                pct(m.wrong_stop),
                pct(m.early_stop),
                pct(m.budget),
                pct(m.end_sr),
                pct(r.support.rate()),
            ]
        }
    }
}

impl SpreadRow {
    /// Mean ± sd cells under [`columns`] of `split`.
    pub fn cells(&self, split: &str) -> Vec<String> {
        let f = |k: &str| self.figures.get(k);
        if split == "stress" {
            let mut c = vec![
                pct_spread(f("sr")),
                pct_spread(f("spl")),
                pct_spread(f("osr")),
                num_spread(f("ne")),
                pct_spread(f("progress")),
                pct_spread(f("unsupported_handoff")),
            ];
            c.extend(
                TYPE_COLUMNS
                    .iter()
                    .map(|k| pct_spread(f(&format!("sr_{k}")))),
            );
            c
        } else {
            vec![
                pct_spread(f("sr")),
                pct_spread(f("osr")),
                pct_spread(f("spl")),
                num_spread(f("ne")),
                num_spread(f("steps")),
                pct_spread(f("wrong_stop")),
                pct_spread(f("early_stop")),
                pct_spread(f("budget")),
                pct_spread(f("end_sr")),
                pct_spread(f("unsupported_handoff")),
            ]
        }
    }
}

fn markdown_table(split: &str, rows: impl Iterator<Item = (Agent, Vec<String>)>) -> String {
    let cols = columns(split);
    let mut s = format!(
        "| Method | {} |\n|---|{}\n",
        cols.join(" | "),
        "---|".repeat(cols.len())
    );
    for (agent, cells) in rows {
        s.push_str(&format!("| {} | {} |\n", agent.name(), cells.join(" | ")));
    }
    s.push('\n');
    s
}

impl Report {
    /// The paper's two tables per set (and the spread over sets) as Markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        for t in &self.tables {
            let n = t.rows.first().map(|r| r.summary.episodes).unwrap_or(0);
            s.push_str(&format!(
                "### {} split, {} ({n} episodes)\n\n",
                t.split, t.set
            ));
            s.push_str(&markdown_table(
                &t.split,
                t.rows.iter().map(|r| (r.agent, t.cells(r))),
            ));
        }
        for sp in &self.spread {
            let (sets, eps) = sp
                .rows
                .first()
                .map(|r| (r.sets, r.episodes))
                .unwrap_or((0, 0));
            s.push_str(&format!(
                "### {} split, mean ± sd over {sets} sets ({eps} episodes per agent)\n\n",
                sp.split
            ));
            s.push_str(&markdown_table(
                &sp.split,
                sp.rows.iter().map(|r| (r.agent, r.cells(&sp.split))),
            ));
        }
        s
    }

    /// Writes `tables.md`, `bench.json` and `episodes.jsonl` under `out`.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        write_outputs(out, &self.markdown(), self, &self.episodes)
    }
}

/// A benchmark's three files: `tables.md`, `bench.json` (the whole report)
/// and `episodes.jsonl` (one result per line).
pub(crate) fn write_outputs<R: Serialize, E: Serialize>(
    out: &Path,
    markdown: &str,
    report: &R,
    episodes: &[E],
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let write = |name: &str, text: String| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    write("tables.md", markdown.to_string())?;
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    write("bench.json", json + "\n")?;
    let mut lines = String::new();
    for r in episodes {
        lines.push_str(&serde_json::to_string(r).map_err(|e| e.to_string())?);
        lines.push('\n');
    }
    write("episodes.jsonl", lines)
}

/// Reads the `episodes.jsonl` of each shard directory.
pub fn read_results(dirs: &[PathBuf]) -> Result<Vec<EpisodeResult>, String> {
    let mut all = vec![];
    for d in dirs {
        let p = d.join("episodes.jsonl");
        let text = std::fs::read_to_string(&p).map_err(|e| {
            format!(
                "cannot read {}: {e} (expected a directory written by `contextflow bench --out`)",
                p.display()
            )
        })?;
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: EpisodeResult = serde_json::from_str(line).map_err(|e| {
                format!(
                    "{}:{}:{}: {e}; expected one episode result per line",
                    p.display(),
                    k + 1,
                    e.column()
                )
            })?;
            all.push(r);
        }
    }
    Ok(all)
}

/// Joins shard outputs into one report (the same as an unsharded run's).
pub fn merge(dirs: &[PathBuf]) -> Result<Report, String> {
    aggregate(read_results(dirs)?)
}

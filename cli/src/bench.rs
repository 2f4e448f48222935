//! `contextflow split`, `bench`, `run` and `merge`: the benchmark commands.

use crate::error::{fail, out, CmdResult};
use contextflow::diag::{Diagnostic, ReadCode, RunCode};
use contextflow::project::Project;
use contextflow::runtime::BeliefConfig;
use contextflow_harness::align;
use contextflow_harness::bench::{self, EpisodeSet, RunOptions, Traces};
use contextflow_harness::fault_study::FaultStudy;
use contextflow_harness::faults;
use contextflow_harness::r2r::{self, FaultRun, R2rData, R2rOptions, R2rReport};
use contextflow_harness::repairs::Repairs;
use contextflow_harness::splits::{shipped, split_kinds};
use contextflow_harness::{Agent, Engines};
use contextflow_sim::episodes::{draw, Split, SplitKind};
use contextflow_sim::graph::data::{load_landmark_alignment, DataDir};
use contextflow_sim::mapping::{MapSource, OdometryNoise, Sensing};
use contextflow_sim::scene::ClassTable;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

pub fn parse_seeds(s: &str) -> Result<Vec<u64>, Vec<Diagnostic>> {
    s.split(',')
        .map(|x| {
            x.trim().parse::<u64>().map_err(|_| {
                fail(
                    RunCode::Usage,
                    format!("bad seed `{x}` in `{s}`; expected numbers like 1,2,3"),
                )
            })
        })
        .collect()
}

pub fn cmd_split(kind: &str, count: usize, seed: u64, output: Option<PathBuf>) -> CmdResult {
    let kinds = split_kinds(kind).map_err(|d| vec![d])?;
    if kinds.len() != 1 {
        return Err(fail(RunCode::Usage, "give one split: native or stress"));
    }
    let split = draw(kinds[0], count, seed, &ClassTable::embedded());
    let text = split.to_yaml();
    match output {
        Some(p) => {
            std::fs::write(&p, text)
                .map_err(|e| fail(ReadCode::Io, format!("cannot write `{}`: {e}", p.display())))?;
            eprintln!("wrote {} episodes to {}", split.episodes.len(), p.display());
        }
        None => out(&text),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_scene(file: &Path, svg: Option<PathBuf>) -> CmdResult {
    let scene = contextflow_sim::scene::load(file, &ClassTable::embedded())
        .map_err(|e| fail(RunCode::Scene, e.to_string()))?;
    let w = &scene.world;
    let mut kinds: std::collections::BTreeMap<&str, usize> = Default::default();
    for r in &w.rooms {
        *kinds.entry(r.kind.as_str()).or_default() += 1;
    }
    let kinds: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
    let free = w.grid.free.iter().filter(|f| **f).count() as f32 * w.grid.cell * w.grid.cell;
    out(&format!(
        "scene `{}`: {} rooms ({}), {} doors, {} objects, {free:.1} m² free\n",
        w.name,
        w.rooms.len(),
        kinds.join(", "),
        w.doors.len(),
        w.objects.len(),
    ));
    if let Some(p) = svg {
        std::fs::write(&p, contextflow_sim::render::svg(w, &[], None))
            .map_err(|e| fail(ReadCode::Io, format!("cannot write `{}`: {e}", p.display())))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

pub struct BenchArgs {
    pub env: String,
    pub split: Option<String>,
    pub agents: Option<String>,
    pub data: Option<PathBuf>,
    pub limit: Option<usize>,
    /// With `env` r2r: the fault study's rates (a list, or `sweep`).
    pub fault_rate: Option<String>,
    /// With `env` r2r: the first move taken along the reference path.
    pub first_move_given: bool,
    /// With `env` r2r: route navigation claims the object targets it never
    /// sighted.
    pub claim_unseen_targets: bool,
    pub generate: Option<usize>,
    pub seeds: String,
    /// Without `generate`: generated episodes per split behind the headline.
    pub headline: usize,
    pub threads: Option<usize>,
    pub shard: Option<String>,
    pub out: PathBuf,
    pub traces: String,
    pub rules: Option<PathBuf>,
    /// `--belief FILE`: overrides of the world's stage belief.
    pub belief: Option<PathBuf>,
    pub quiet: bool,
    pub sensing: SensingArgs,
    pub repair: RepairArgs,
}

/// How the aligned agents' repairs rewrite the unsupported suffix.
#[derive(clap::Args, Debug, Clone)]
pub struct RepairArgs {
    /// reread: re-read the instruction offline with what the episode learned
    /// (the default); research: restart the same contracts (the repairs
    /// before re-reading); llm: ask the server given by --llm, falling back
    /// to reread.
    #[arg(long, default_value = "reread")]
    pub repair: String,
    /// With --repair llm: base URL of an OpenAI-compatible server.
    #[arg(long)]
    pub llm: Option<String>,
    /// With --repair llm: the model name to request.
    #[arg(long, default_value = "default")]
    pub model: String,
    /// With --repair llm: seconds to wait for one reply.
    #[arg(long, default_value_t = 60)]
    pub llm_timeout: u64,
    /// With --repair llm: how the reply is constrained (see `instantiate --help`).
    #[arg(long, default_value = "auto", value_parser = crate::instantiate::structured_arg)]
    pub structured: contextflow_llm::Structured,
}

impl RepairArgs {
    pub fn repairs(&self) -> Result<Repairs, Vec<Diagnostic>> {
        match (self.repair.as_str(), &self.llm) {
            ("llm", Some(url)) => {
                let mut cfg = contextflow_llm::LlmConfig::new(url, &self.model);
                cfg.timeout = std::time::Duration::from_secs(self.llm_timeout);
                cfg.structured = self.structured;
                Ok(Repairs::Other {
                    name: "llm".into(),
                    make: std::sync::Arc::new(move |reach| {
                        Box::new(contextflow_llm::LlmRepairer {
                            cfg: cfg.clone(),
                            reach,
                        })
                    }),
                })
            }
            ("llm", None) => Err(fail(
                RunCode::Usage,
                "--repair llm needs --llm URL (an OpenAI-compatible server, e.g. http://127.0.0.1:8080)",
            )),
            (_, Some(_)) => Err(fail(RunCode::Usage, "--llm goes with --repair llm")),
            (other, None) => Repairs::parse(other).map_err(|e| fail(RunCode::Usage, e)),
        }
    }
}

/// How the houses' executors sense: their map and their pose.
#[derive(clap::Args, Debug, Clone)]
pub struct SensingArgs {
    /// Houses: the executors' map. `observed` is built from what the depth
    /// sensor has seen, placed by odometry; `true` is the house's own grid
    /// and the exact pose (privileged; to measure what the observed map costs).
    #[arg(long, default_value = "observed")]
    pub map: String,
    /// Houses, with the observed map: odometry noise as a multiple of the
    /// default (1% of distance, 0.3° per 15° turn, 0.1° per step); 0 is exact.
    #[arg(long, default_value_t = 1.0)]
    pub odometry_noise: f32,
}

impl SensingArgs {
    pub fn sensing(&self) -> Result<Sensing, Vec<Diagnostic>> {
        let map = MapSource::parse(&self.map).map_err(|e| fail(RunCode::Usage, e))?;
        if !(self.odometry_noise.is_finite() && self.odometry_noise >= 0.0) {
            return Err(fail(
                RunCode::Usage,
                format!(
                    "--odometry-noise {} is not a non-negative number (1 is the default noise, 0 exact odometry)",
                    self.odometry_noise
                ),
            ));
        }
        Ok(Sensing {
            map,
            odometry: OdometryNoise::scaled(self.odometry_noise),
            ..Sensing::default()
        })
    }

    /// Whether either was given away from its default (they mean nothing on R2R's graph).
    pub(crate) fn changed(&self) -> bool {
        self.map != "observed" || self.odometry_noise != 1.0
    }
}

fn threads(n: Option<usize>) -> usize {
    n.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    })
}

pub fn cmd_bench(project: &Project, a: BenchArgs) -> CmdResult {
    match a.env.as_str() {
        "houses" => {}
        "r2r" => return cmd_bench_r2r(project, a),
        other => {
            return Err(fail(
                RunCode::Usage,
                format!("unknown --env `{other}`; expected houses or r2r"),
            ))
        }
    }
    if a.data.is_some()
        || a.limit.is_some()
        || a.fault_rate.is_some()
        || a.first_move_given
        || a.claim_unseen_targets
    {
        return Err(fail(
            RunCode::Usage,
            "--data, --limit, --fault-rate, --first-move-given and --claim-unseen-targets go with --env r2r",
        ));
    }
    let sensing = a.sensing.sensing()?;
    let kinds = split_kinds(a.split.as_deref().unwrap_or("all")).map_err(|d| vec![d])?;
    let agents = Agent::parse_list(a.agents.as_deref().unwrap_or("all"))
        .map_err(|e| fail(RunCode::Usage, e))?;
    if let Some(r) = agents.iter().find(|a| a.reference()) {
        return Err(fail(
            RunCode::Usage,
            format!("`{}` is a reference agent of --env r2r only", r.name()),
        ));
    }
    let shard = a
        .shard
        .as_deref()
        .map(bench::parse_shard)
        .transpose()
        .map_err(|e| fail(RunCode::Usage, e))?;
    let traces = Traces::parse(&a.traces).map_err(|e| fail(RunCode::Usage, e))?;
    let sets = match a.generate {
        None => {
            let mut sets = vec![];
            for &k in &kinds {
                sets.push(EpisodeSet {
                    split: k.name().into(),
                    set: "shipped".into(),
                    episodes: shipped(project.root.as_deref(), k)
                        .map_err(|d| vec![d])?
                        .episodes,
                });
            }
            sets
        }
        Some(n) => draw_sets(&kinds, n, &parse_seeds(&a.seeds)?),
    };
    let opts = RunOptions {
        threads: threads(a.threads),
        shard,
        traces,
        out: Some(a.out.clone()),
        progress: !a.quiet,
        sensing,
        repairs: a.repair.repairs()?,
        belief: belief_config(BeliefConfig::house(), a.belief.as_deref())?,
    };
    // The shipped splits are examples to open; the headline is drawn from
    // enough episodes to carry a conclusion.
    let headline_agents: Vec<Agent> = HEADLINE_AGENTS
        .into_iter()
        .filter(|h| agents.contains(h))
        .collect();
    if a.generate.is_none()
        && a.headline > 0
        && shard.is_none()
        && headline_agents.len() > 1
        && headline_agents.contains(&Agent::ContextFlow)
    {
        let headline = draw_sets(&kinds, a.headline, &[HEADLINE_SEED]);
        let headline_dir = a.out.join("headline");
        let headline_opts = RunOptions {
            traces: Traces::None,
            out: Some(headline_dir.clone()),
            ..opts.clone()
        };
        let report = run_sets(
            project,
            a.rules.as_deref(),
            &headline,
            &headline_agents,
            &headline_opts,
            &headline_dir,
        )?;
        let smallest = sets.iter().map(|s| s.episodes.len()).min().unwrap_or(1);
        out(&format!(
            "## Headline: {} generated episodes per split (seed {HEADLINE_SEED}), paired\n\n{}\
             Full tables: {}/headline/tables.md. The shipped splits below are examples to \
             open, not a measurement (one episode is {:.1} points).\n\n",
            a.headline,
            bench::leads_markdown(&report.leads),
            a.out.display(),
            100.0 / smallest.max(1) as f64,
        ));
    }
    let report = run_sets(project, a.rules.as_deref(), &sets, &agents, &opts, &a.out)?;
    out(&report.markdown());
    Ok(ExitCode::SUCCESS)
}

/// The generated set behind the main job's headline (one of the README's
/// three fresh sets; never used to choose anything).
const HEADLINE_SEED: u64 = 101;
const HEADLINE_AGENTS: [Agent; 3] = [Agent::ContextFlow, Agent::ExecDriven, Agent::FullReplan];

/// Draws `n` episodes per split and seed, each (split, seed) set on its own
/// thread (5,000 episodes take about a minute to draw); the sets keep their
/// order.
fn draw_sets(kinds: &[SplitKind], n: usize, seeds: &[u64]) -> Vec<EpisodeSet> {
    let wanted: Vec<(SplitKind, u64)> = kinds
        .iter()
        .flat_map(|&k| seeds.iter().map(move |&seed| (k, seed)))
        .collect();
    let drawn: Vec<Split> = std::thread::scope(|scope| {
        let handles: Vec<_> = wanted
            .iter()
            .map(|&(k, seed)| scope.spawn(move || draw(k, n, seed, &ClassTable::embedded())))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("drawing episodes does not panic"))
            .collect()
    });
    wanted
        .iter()
        .zip(drawn)
        .map(|((k, seed), split)| EpisodeSet {
            split: k.name().into(),
            set: format!("seed-{seed}"),
            episodes: split.episodes,
        })
        .collect()
}

/// Runs every (episode, agent) pair of `sets`, writes the outputs under
/// `opts.out` and returns the report.
fn run_sets(
    project: &Project,
    rules: Option<&Path>,
    sets: &[EpisodeSet],
    agents: &[Agent],
    opts: &RunOptions,
    out_dir: &Path,
) -> Result<bench::Report, Vec<Diagnostic>> {
    let engines = Engines::load(project, rules, agents)?;
    let classes = ClassTable::embedded();
    let episodes: usize = sets.iter().map(|s| s.episodes.len()).sum();
    eprintln!(
        "bench: {episodes} episodes x {} agents on {} threads, repairs {}{}",
        agents.len(),
        opts.threads,
        opts.repairs.name(),
        opts.shard
            .map(|(i, n)| format!(", shard {i}/{n}"))
            .unwrap_or_default()
    );
    let t0 = Instant::now();
    let results =
        bench::run(sets, agents, &engines, &classes, opts).map_err(|e| fail(RunCode::Bench, e))?;
    let secs = t0.elapsed().as_secs_f64();
    let runs = results.len();
    let report = bench::aggregate(results).map_err(|e| fail(RunCode::Bench, e))?;
    report.write(out_dir).map_err(|e| fail(ReadCode::Io, e))?;
    eprintln!(
        "{runs} runs in {secs:.1} s: {:.1} runs/s on {} threads; wrote {}/tables.md, bench.json, episodes.jsonl",
        runs as f64 / secs.max(1e-9),
        opts.threads,
        out_dir.display()
    );
    Ok(report)
}

/// `bench --env r2r`: R2R's instructions in the real buildings.
fn cmd_bench_r2r(project: &Project, a: BenchArgs) -> CmdResult {
    if a.fault_rate.is_some() {
        if a.first_move_given || a.claim_unseen_targets {
            return Err(fail(
                RunCode::Usage,
                "--first-move-given and --claim-unseen-targets are diagnostics of the benchmark's executors; the fault study's followers walk the annotated route already",
            ));
        }
        return cmd_fault_study(project, a);
    }
    let Some(data) = a.data.as_deref() else {
        return Err(fail(
            RunCode::Usage,
            "--env r2r needs --data DIR (a folder with mp3d/ and r2r/, e.g. ../shared/data)",
        ));
    };
    if a.generate.is_some() || a.shard.is_some() || a.sensing.changed() {
        return Err(fail(
            RunCode::Usage,
            "--generate, --shard, --map and --odometry-noise go with --env houses",
        ));
    }
    let traces = Traces::parse(&a.traces).map_err(|e| fail(RunCode::Usage, e))?;
    let split = a.split.as_deref().unwrap_or("val_seen");
    let agents = Agent::parse_list(
        a.agents
            .as_deref()
            .unwrap_or("contextflow,baselines,reference"),
    )
    .map_err(|e| fail(RunCode::Usage, e))?;
    let engines = Engines::load(project, a.rules.as_deref(), &agents)?;
    let t0 = Instant::now();
    let data = R2rData::load(data, split, a.limit, &project.ontology()?)
        .map_err(|e| fail(RunCode::Data, e))?;
    eprintln!(
        "bench: {} instructions of {} in {} buildings (read in {:.1} s) x {} agents on {} threads",
        data.episodes.len(),
        data.file.display(),
        data.worlds.len(),
        t0.elapsed().as_secs_f64(),
        agents.len(),
        threads(a.threads)
    );
    let opts = R2rOptions {
        threads: threads(a.threads),
        out: Some(a.out.clone()),
        traces,
        progress: !a.quiet,
        repairs: a.repair.repairs()?,
        belief: belief_config(BeliefConfig::default(), a.belief.as_deref())?,
        faults: None,
        first_move_given: a.first_move_given,
        claim_unseen_targets: a.claim_unseen_targets,
    };
    let t1 = Instant::now();
    let results = r2r::run(&data, &agents, &engines, &opts).map_err(|e| fail(RunCode::Bench, e))?;
    let secs = t1.elapsed().as_secs_f64();
    let runs = results.len();
    let report = R2rReport {
        first_move_given: opts.first_move_given,
        claim_unseen_targets: opts.claim_unseen_targets,
        ..r2r::aggregate(&data, results)
    };
    report.write(&a.out).map_err(|e| fail(ReadCode::Io, e))?;
    out(&report.markdown());
    eprintln!(
        "{runs} runs in {secs:.1} s: {:.1} runs/s on {} threads; wrote {}/tables.md, bench.json, episodes.jsonl",
        runs as f64 / secs.max(1e-9),
        opts.threads,
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `bench --env r2r --fault-rate R`: the fault study ([`faults`]), one run
/// per rate on the instructions FGR2R annotated.
fn cmd_fault_study(project: &Project, a: BenchArgs) -> CmdResult {
    let Some(data) = a.data.as_deref() else {
        return Err(fail(
            RunCode::Usage,
            "the fault study needs --data DIR (a folder with mp3d/ and r2r/, e.g. ../shared/data)",
        ));
    };
    if a.generate.is_some() || a.shard.is_some() || a.sensing.changed() {
        return Err(fail(
            RunCode::Usage,
            "--generate, --shard, --map and --odometry-noise go with --env houses",
        ));
    }
    let rates = faults::parse_rates(a.fault_rate.as_deref().unwrap_or("sweep"))
        .map_err(|e| fail(RunCode::Usage, e))?;
    let traces = Traces::parse(&a.traces).map_err(|e| fail(RunCode::Usage, e))?;
    let split = a.split.as_deref().unwrap_or("val_seen");
    let agents = Agent::parse_list(
        a.agents
            .as_deref()
            .unwrap_or("contextflow,baselines,ablations"),
    )
    .map_err(|e| fail(RunCode::Usage, e))?;
    if let Some(r) = agents.iter().find(|a| a.reference()) {
        return Err(fail(
            RunCode::Usage,
            format!(
                "`{}` runs no executors: the fault study compares agents that do",
                r.name()
            ),
        ));
    }
    let engines = Engines::load(project, a.rules.as_deref(), &agents)?;
    let mut data = R2rData::load(data, split, a.limit, &project.ontology()?)
        .map_err(|e| fail(RunCode::Data, e))?;
    let all = data.episodes.len();
    // FGR2R annotated val_seen; on train, LAR2R's ties stand in.
    let lar2r = match DataDir::open(&data.root)
        .ok()
        .and_then(|d| d.landmark_alignment(split))
    {
        Some(p) => Some(std::sync::Arc::new(
            load_landmark_alignment(&p).map_err(|e| fail(RunCode::Data, e.to_string()))?,
        )),
        None => None,
    };
    data.episodes.retain(|e| {
        e.episode.sub_instructions.is_some()
            || lar2r
                .as_ref()
                .is_some_and(|l| l.contains_key(&e.episode.path_id))
    });
    if data.episodes.is_empty() {
        return Err(fail(
            RunCode::Data,
            format!(
                "{} has no FGR2R sub-instructions and no LAR2R ties: the fault study follows them (use a split with r2r/FGR2R_<split>.json or r2r/LAR2R_<split>.json)",
                data.file.display()
            ),
        ));
    }
    let buildings = {
        let mut scans: Vec<&str> = data
            .episodes
            .iter()
            .map(|e| e.episode.scan.as_str())
            .collect();
        scans.sort_unstable();
        scans.dedup();
        scans.len()
    };
    eprintln!(
        "fault study: {} of {all} instructions of {} (those FGR2R or LAR2R annotated) in {buildings} buildings x {} agents x {} rates on {} threads",
        data.episodes.len(),
        data.file.display(),
        agents.len(),
        rates.len(),
        threads(a.threads)
    );
    let schema = project.schema()?;
    let world = contextflow_harness::fault_study::study_belief(BeliefConfig::default(), &schema);
    let belief = belief_config(world, a.belief.as_deref())?;
    let mut runs = vec![];
    for &rate in &rates {
        let dir = a.out.join(format!("rate-{:02.0}", 100.0 * rate));
        let opts = R2rOptions {
            threads: threads(a.threads),
            out: Some(dir.clone()),
            traces,
            progress: !a.quiet,
            repairs: a.repair.repairs()?,
            belief: belief.clone(),
            faults: Some(FaultRun {
                rate,
                lar2r: lar2r.clone(),
            }),
            first_move_given: false,
            claim_unseen_targets: false,
        };
        let t = Instant::now();
        let results =
            r2r::run(&data, &agents, &engines, &opts).map_err(|e| fail(RunCode::Bench, e))?;
        let report = r2r::aggregate(&data, results);
        report.write(&dir).map_err(|e| fail(ReadCode::Io, e))?;
        eprintln!(
            "fault rate {:.0}%: {} runs in {:.1} s; wrote {}",
            100.0 * rate,
            report.episodes.len(),
            t.elapsed().as_secs_f64(),
            dir.display()
        );
        runs.push((rate, report.episodes));
    }
    let study = FaultStudy::new(split, data.episodes.len(), buildings, &runs);
    study.write(&a.out).map_err(|e| fail(ReadCode::Io, e))?;
    out(&study.markdown());
    eprintln!(
        "wrote {0}/faults.md, faults.json, faults.svg (contextflow report --bench {0} -o study.html draws them)",
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub struct AlignArgs {
    pub data: PathBuf,
    pub split: String,
    pub limit: Option<usize>,
    pub rules: Option<PathBuf>,
    pub traces: Option<PathBuf>,
    pub belief: Option<PathBuf>,
    pub json: bool,
}

/// A world's stage belief with the overrides of `--belief FILE` (a JSON
/// object of `BeliefConfig` fields), or as it is without one.
pub(crate) fn belief_config(
    world: BeliefConfig,
    file: Option<&Path>,
) -> Result<BeliefConfig, Vec<Diagnostic>> {
    let Some(p) = file else { return Ok(world) };
    let text = std::fs::read_to_string(p)
        .map_err(|e| fail(ReadCode::Io, format!("cannot read {}: {e}", p.display())))?;
    world
        .with_overrides(&text)
        .map_err(|e| fail(RunCode::Belief, format!("{}: {e}", p.display())))
}

pub fn cmd_align(project: &Project, a: AlignArgs) -> CmdResult {
    let engines = Engines::load(project, a.rules.as_deref(), &[Agent::ContextFlow])?;
    let t0 = Instant::now();
    let set = R2rData::load(&a.data, &a.split, a.limit, &project.ontology()?)
        .map_err(|e| fail(RunCode::Data, e))?;
    let dir = DataDir::open(&a.data).map_err(|e| fail(RunCode::Data, e.to_string()))?;
    if let Some(t) = &a.traces {
        std::fs::create_dir_all(t)
            .map_err(|e| fail(ReadCode::Io, format!("cannot create {}: {e}", t.display())))?;
    }
    let belief = belief_config(BeliefConfig::default(), a.belief.as_deref())?;
    let report = align::align(
        engines.get(Agent::ContextFlow),
        &set,
        &dir,
        &belief,
        a.traces.as_deref(),
    )
    .map_err(|e| fail(RunCode::Align, e))?;
    let json = a.json;
    if json {
        out(&(serde_json::to_string_pretty(&report)
            .map_err(|e| fail(ReadCode::Io, e.to_string()))?
            + "\n"));
    } else {
        out(&report.markdown());
    }
    eprintln!(
        "aligned {} instructions in {:.1} s",
        report.instructions.max(report.lar2r_instructions),
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_merge(dirs: &[PathBuf], out_dir: &Path) -> CmdResult {
    if dirs.is_empty() {
        return Err(fail(
            RunCode::Usage,
            "give the shard output directories to merge",
        ));
    }
    let report = bench::merge(dirs).map_err(|e| fail(RunCode::Merge, e))?;
    report.write(out_dir).map_err(|e| fail(ReadCode::Io, e))?;
    out(&report.markdown());
    eprintln!(
        "merged {} runs from {} directories into {}",
        report.runs,
        dirs.len(),
        out_dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

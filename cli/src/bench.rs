//! `contextflow split`, `bench`, `run` and `merge`: the benchmark commands.

use crate::error::{fail, out, CmdResult};
use contextflow::diag::Diagnostic;
use contextflow::project::Project;
use contextflow::runtime::belief::BeliefConfig;
use contextflow_harness::align;
use contextflow_harness::bench::{self, EpisodeSet, RunOptions, Traces};
use contextflow_harness::r2r::{self, R2rData, R2rOptions};
use contextflow_harness::repairs::Repairs;
use contextflow_harness::splits::{find_episode, shipped, split_kinds};
use contextflow_harness::{Agent, Engines, EpisodeSpec, Recording};
use contextflow_sim::episodes::{draw, Split, SplitKind};
use contextflow_sim::graph::data::DataDir;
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
                    "usage",
                    format!("bad seed `{x}` in `{s}`; expected numbers like 1,2,3"),
                )
            })
        })
        .collect()
}

pub fn cmd_split(kind: &str, count: usize, seed: u64, output: Option<PathBuf>) -> CmdResult {
    let kinds = split_kinds(kind).map_err(|d| vec![d])?;
    if kinds.len() != 1 {
        return Err(fail("usage", "give one split: native or stress"));
    }
    let split = draw(kinds[0], count, seed, &ClassTable::embedded());
    let text = split.to_yaml();
    match output {
        Some(p) => {
            std::fs::write(&p, text)
                .map_err(|e| fail("io", format!("cannot write `{}`: {e}", p.display())))?;
            eprintln!("wrote {} episodes to {}", split.episodes.len(), p.display());
        }
        None => out(&text),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_scene(file: &Path, svg: Option<PathBuf>) -> CmdResult {
    let scene = contextflow_sim::scene::load(file, &ClassTable::embedded())
        .map_err(|e| fail("scene", e.to_string()))?;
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
            .map_err(|e| fail("io", format!("cannot write `{}`: {e}", p.display())))?;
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
    pub generate: Option<usize>,
    pub seeds: String,
    pub threads: Option<usize>,
    pub shard: Option<String>,
    pub out: PathBuf,
    pub traces: String,
    pub rules: Option<PathBuf>,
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
                "usage",
                "--repair llm needs --llm URL (an OpenAI-compatible server, e.g. http://127.0.0.1:8080)",
            )),
            (_, Some(_)) => Err(fail("usage", "--llm goes with --repair llm")),
            (other, None) => Repairs::parse(other).map_err(|e| fail("usage", e)),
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
        let map = MapSource::parse(&self.map).map_err(|e| fail("usage", e))?;
        if !(self.odometry_noise.is_finite() && self.odometry_noise >= 0.0) {
            return Err(fail(
                "usage",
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
    fn changed(&self) -> bool {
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
                "usage",
                format!("unknown --env `{other}`; expected houses or r2r"),
            ))
        }
    }
    if a.data.is_some() || a.limit.is_some() {
        return Err(fail("usage", "--data and --limit go with --env r2r"));
    }
    let sensing = a.sensing.sensing()?;
    let kinds = split_kinds(a.split.as_deref().unwrap_or("all")).map_err(|d| vec![d])?;
    let agents =
        Agent::parse_list(a.agents.as_deref().unwrap_or("all")).map_err(|e| fail("usage", e))?;
    if let Some(r) = agents.iter().find(|a| a.reference()) {
        return Err(fail(
            "usage",
            format!("`{}` is a reference agent of --env r2r only", r.name()),
        ));
    }
    let shard = a
        .shard
        .as_deref()
        .map(bench::parse_shard)
        .transpose()
        .map_err(|e| fail("usage", e))?;
    let traces = Traces::parse(&a.traces).map_err(|e| fail("usage", e))?;
    let classes = ClassTable::embedded();
    let mut sets = vec![];
    match a.generate {
        None => {
            for &k in &kinds {
                sets.push(EpisodeSet {
                    split: k.name().into(),
                    set: "shipped".into(),
                    episodes: shipped(project.root.as_deref(), k)
                        .map_err(|d| vec![d])?
                        .episodes,
                });
            }
        }
        Some(n) => {
            // Each (split, seed) set is drawn on its own thread (5,000
            // episodes take about a minute to draw); the sets keep their order.
            let seeds = parse_seeds(&a.seeds)?;
            let wanted: Vec<(SplitKind, u64)> = kinds
                .iter()
                .flat_map(|&k| seeds.iter().map(move |&seed| (k, seed)))
                .collect();
            let drawn: Vec<Split> = std::thread::scope(|scope| {
                let handles: Vec<_> = wanted
                    .iter()
                    .map(|&(k, seed)| {
                        scope.spawn(move || draw(k, n, seed, &ClassTable::embedded()))
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("drawing episodes does not panic"))
                    .collect()
            });
            for ((k, seed), split) in wanted.iter().zip(drawn) {
                sets.push(EpisodeSet {
                    split: k.name().into(),
                    set: format!("seed-{seed}"),
                    episodes: split.episodes,
                });
            }
        }
    }
    let engines = Engines::load(project, a.rules.as_deref(), &agents)?;
    let opts = RunOptions {
        threads: threads(a.threads),
        shard,
        traces,
        out: Some(a.out.clone()),
        progress: !a.quiet,
        sensing,
        repairs: a.repair.repairs()?,
    };
    let episodes: usize = sets.iter().map(|s| s.episodes.len()).sum();
    eprintln!(
        "bench: {episodes} episodes x {} agents on {} threads, repairs {}{}",
        agents.len(),
        opts.threads,
        opts.repairs.name(),
        shard
            .map(|(i, n)| format!(", shard {i}/{n}"))
            .unwrap_or_default()
    );
    let t0 = Instant::now();
    let results =
        bench::run(&sets, &agents, &engines, &classes, &opts).map_err(|e| fail("bench", e))?;
    let secs = t0.elapsed().as_secs_f64();
    let runs = results.len();
    let report = bench::aggregate(results).map_err(|e| fail("bench", e))?;
    report.write(&a.out).map_err(|e| fail("io", e))?;
    out(&report.markdown());
    eprintln!(
        "{runs} runs in {secs:.1} s: {:.1} runs/s on {} threads; wrote {}/tables.md, bench.json, episodes.jsonl",
        runs as f64 / secs.max(1e-9),
        opts.threads,
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `bench --env r2r`: R2R's instructions in the real buildings.
fn cmd_bench_r2r(project: &Project, a: BenchArgs) -> CmdResult {
    let Some(data) = a.data.as_deref() else {
        return Err(fail(
            "usage",
            "--env r2r needs --data DIR (a folder with mp3d/ and r2r/, e.g. ../shared/data)",
        ));
    };
    if a.generate.is_some() || a.shard.is_some() || a.sensing.changed() {
        return Err(fail(
            "usage",
            "--generate, --shard, --map and --odometry-noise go with --env houses",
        ));
    }
    let traces = Traces::parse(&a.traces).map_err(|e| fail("usage", e))?;
    let split = a.split.as_deref().unwrap_or("val_seen");
    let agents = Agent::parse_list(
        a.agents
            .as_deref()
            .unwrap_or("contextflow,baselines,reference"),
    )
    .map_err(|e| fail("usage", e))?;
    let engines = Engines::load(project, a.rules.as_deref(), &agents)?;
    let t0 = Instant::now();
    let data =
        R2rData::load(data, split, a.limit, &project.ontology()?).map_err(|e| fail("data", e))?;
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
    };
    let t1 = Instant::now();
    let results = r2r::run(&data, &agents, &engines, &opts).map_err(|e| fail("bench", e))?;
    let secs = t1.elapsed().as_secs_f64();
    let runs = results.len();
    let report = r2r::aggregate(&data, results);
    report.write(&a.out).map_err(|e| fail("io", e))?;
    out(&report.markdown());
    eprintln!(
        "{runs} runs in {secs:.1} s: {:.1} runs/s on {} threads; wrote {}/tables.md, bench.json, episodes.jsonl",
        runs as f64 / secs.max(1e-9),
        opts.threads,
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

pub fn cmd_align(project: &Project, a: AlignArgs) -> CmdResult {
    let engines = Engines::load(project, a.rules.as_deref(), &[Agent::ContextFlow])?;
    let t0 = Instant::now();
    let set = R2rData::load(&a.data, &a.split, a.limit, &project.ontology()?)
        .map_err(|e| fail("data", e))?;
    let dir = DataDir::open(&a.data).map_err(|e| fail("data", e.to_string()))?;
    if let Some(t) = &a.traces {
        std::fs::create_dir_all(t)
            .map_err(|e| fail("io", format!("cannot create {}: {e}", t.display())))?;
    }
    let belief = match &a.belief {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| fail("io", format!("cannot read {}: {e}", p.display())))?;
            BeliefConfig::default()
                .with_overrides(&text)
                .map_err(|e| fail("belief", format!("{}: {e}", p.display())))?
        }
        None => BeliefConfig::default(),
    };
    let report = align::align(
        engines.get(Agent::ContextFlow),
        &set,
        &dir,
        &belief,
        a.traces.as_deref(),
    )
    .map_err(|e| fail("align", e))?;
    let json = a.json;
    if json {
        out(
            &(serde_json::to_string_pretty(&report).map_err(|e| fail("io", e.to_string()))? + "\n"),
        );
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
        return Err(fail("usage", "give the shard output directories to merge"));
    }
    let report = bench::merge(dirs).map_err(|e| fail("merge", e))?;
    report.write(out_dir).map_err(|e| fail("io", e))?;
    out(&report.markdown());
    eprintln!(
        "merged {} runs from {} directories into {}",
        report.runs,
        dirs.len(),
        out_dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub struct RunArgs {
    pub env: String,
    pub data: Option<PathBuf>,
    pub split: Option<String>,
    pub episode: Option<String>,
    pub demo: bool,
    pub agent: String,
    pub trace: Option<PathBuf>,
    pub rules: Option<PathBuf>,
    pub watch: bool,
    pub json: bool,
    pub board: bool,
    pub delay_ms: u64,
    pub seed: u64,
    pub sensing: SensingArgs,
    pub repair: RepairArgs,
}

/// `run --watch`: the live engine the episode follows and the thread that
/// reloads it, reporting each reload on standard error.
fn watch_rules(
    project: &Project,
    rules: Option<&std::path::Path>,
    engine: &contextflow::Engine,
    agent: Agent,
) -> Result<
    (
        Option<contextflow::LiveEngine>,
        Option<contextflow::runtime::watch::Watching>,
    ),
    Vec<contextflow::Diagnostic>,
> {
    if agent.name() != "contextflow" {
        return Err(fail(
            "usage",
            format!(
                "--watch reloads the rule files as written, which would undo what `{}` changes in them; run it with --agent contextflow",
                agent.name()
            ),
        ));
    }
    let live = contextflow::LiveEngine::new(engine.clone());
    let watch = contextflow::RuleWatch::new(project, rules, &[]).map_err(|d| vec![d])?;
    eprintln!(
        "run: watching {} for changes",
        watch
            .files()
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let watching = watch
        .spawn(live.clone(), std::time::Duration::from_millis(100), |r| {
            let what = match &r.outcome {
                contextflow::ReloadOutcome::Swapped { digest } => {
                    format!("swapped in rules {digest}")
                }
                contextflow::ReloadOutcome::Unchanged => "unchanged (same table)".into(),
                contextflow::ReloadOutcome::Refused => "refused: the table in force stays".into(),
            };
            eprintln!("run: reload {what}");
            if !r.diagnostics.is_empty() {
                eprint!("{}", contextflow::diag::render_all(&r.diagnostics));
            }
        })
        .map_err(|e| fail("io", format!("cannot start the watcher: {e}")))?;
    Ok((Some(live), Some(watching)))
}

/// `run --env r2r`: one R2R instruction for one agent.
fn cmd_run_r2r(project: &Project, a: RunArgs, agent: Agent) -> CmdResult {
    if a.watch {
        return Err(fail(
            "usage",
            "--watch goes with --env houses (an R2R episode is over before an edit lands; replay its trace instead)",
        ));
    }
    let Some(data) = a.data.as_deref() else {
        return Err(fail(
            "usage",
            "--env r2r needs --data DIR (a folder with mp3d/ and r2r/, e.g. ../shared/data)",
        ));
    };
    if a.sensing.changed() {
        return Err(fail(
            "usage",
            "--map and --odometry-noise go with --env houses (R2R's graph has no metric map)",
        ));
    }
    if a.board || a.demo {
        return Err(fail(
            "usage",
            "--board and --demo go with --env houses; on r2r write --trace FILE and open it with `contextflow board FILE` or `contextflow report FILE -o page.html`",
        ));
    }
    let Some(want) = a.episode.as_deref() else {
        return Err(fail(
            "usage",
            "give --episode ID (an R2R instruction id such as 5593_0) or an index",
        ));
    };
    let split = a.split.as_deref().unwrap_or("val_seen");
    let set =
        R2rData::load(data, split, None, &project.ontology()?).map_err(|e| fail("data", e))?;
    let index = set
        .episodes
        .iter()
        .position(|e| e.episode.id == want)
        .or_else(|| want.parse::<usize>().ok().filter(|&i| i < set.episodes.len()))
        .ok_or_else(|| {
            fail(
                "usage",
                format!(
                    "no episode `{want}` in {} ({} instructions: ids PATHID_K such as {}, or an index below {})",
                    set.file.display(),
                    set.episodes.len(),
                    set.episodes.first().map(|e| e.episode.id.as_str()).unwrap_or("-"),
                    set.episodes.len()
                ),
            )
        })?;
    if a.trace.is_some() && !agent.aligned() {
        return Err(fail(
            "usage",
            format!(
                "{} has no alignment layer: it writes no decision trace",
                agent.name()
            ),
        ));
    }
    let engines = Engines::load(project, a.rules.as_deref(), &[agent])?;
    let (trace, dir) = match &a.trace {
        Some(p) => {
            let dir = std::env::temp_dir().join(format!("contextflow-run-{}", std::process::id()));
            (Some(p.clone()), Some(dir))
        }
        None => (None, None),
    };
    let opts = R2rOptions {
        threads: 1,
        out: dir.clone(),
        traces: if trace.is_some() {
            Traces::Aligned
        } else {
            Traces::None
        },
        progress: false,
        repairs: a.repair.repairs()?,
    };
    let r = r2r::run_one(&set, index, agent, &engines, &opts).map_err(|e| fail("run", e))?;
    if let (Some(p), Some(d), Some(rel)) = (&trace, &dir, &r.trace) {
        std::fs::rename(d.join(rel), p)
            .or_else(|_| std::fs::copy(d.join(rel), p).map(|_| ()))
            .map_err(|e| fail("io", format!("cannot write `{}`: {e}", p.display())))?;
        let _ = std::fs::remove_dir_all(d);
        eprintln!("wrote {}", p.display());
    }
    if a.json {
        out(&(serde_json::to_string_pretty(&r).map_err(|e| fail("io", e.to_string()))? + "\n"));
    } else {
        let m = &r.metrics;
        out(&format!(
            "{} ({}, {}) {}: {:?}, NE {:.2} m, SPL {:.3}, nDTW {:.3}, {} moves in {} steps\n",
            r.episode,
            r.scan,
            split,
            agent.name(),
            m.outcome,
            m.ne,
            m.spl,
            m.ndtw,
            m.moves,
            m.steps
        ));
    }
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_run(project: &Project, a: RunArgs) -> CmdResult {
    let agent = Agent::parse(&a.agent).map_err(|e| fail("usage", e))?;
    match a.env.as_str() {
        "houses" => {}
        "r2r" => return cmd_run_r2r(project, a, agent),
        other => {
            return Err(fail(
                "usage",
                format!("unknown --env `{other}`; expected houses or r2r"),
            ))
        }
    }
    if agent.reference() {
        return Err(fail(
            "usage",
            format!("`{}` is a reference agent of --env r2r only", agent.name()),
        ));
    }
    let split = a.split.clone().unwrap_or_else(|| "native".into());
    let sensing = a.sensing.sensing()?;
    let classes = ClassTable::embedded();
    let engines = Engines::load(project, a.rules.as_deref(), &[agent])?;
    let engine = engines.get(agent);
    let (id, label, spec, meta) = if a.demo {
        let root = project
            .root
            .clone()
            .ok_or_else(|| fail("usage", "--demo needs the project's sim/scenes/sink_demo.yaml (run inside the project or pass --root)"))?;
        let spec = EpisodeSpec {
            sensing,
            repairs: a.repair.repairs()?,
            ..contextflow_harness::sink_demo_spec(&root, &classes, a.seed)
                .map_err(|m| fail("scene", m))?
        };
        let meta = serde_json::json!({
            "episode": "sink-demo", "agent": agent.name(), "scene": "sim/scenes/sink_demo.yaml", "seed": a.seed,
            "start": [spec.start.x, spec.start.y, spec.start.heading.to_degrees()], "goal": [spec.goal.x, spec.goal.y],
            "sensing": sensing,
            "repairs": spec.repairs.name(),
        });
        ("sink-demo".to_string(), "demo".to_string(), spec, meta)
    } else {
        let Some(want) = a.episode.as_deref() else {
            return Err(fail(
                "usage",
                "give --episode ID (or --demo for the sink demonstration)",
            ));
        };
        let e = find_episode(project.root.as_deref(), &split, want).map_err(|d| vec![d])?;
        let spec = EpisodeSpec {
            sensing,
            repairs: a.repair.repairs()?,
            ..EpisodeSpec::from_episode(&e, &classes).map_err(|m| fail("episode", m))?
        };
        let meta = bench::episode_meta(&split, "shipped", &e, agent, &sensing, &spec.repairs);
        (
            e.id.clone(),
            e.diagnostic.clone().unwrap_or_else(|| split.clone()),
            spec,
            meta,
        )
    };
    if (a.trace.is_some() || a.board) && !agent.aligned() {
        return Err(fail(
            "usage",
            format!(
                "{} has no alignment layer: it writes no decision trace and has no board",
                agent.name()
            ),
        ));
    }
    let workflow = spec.workflow(engine).map_err(|m| fail("instantiate", m))?;
    let (live, _watching) = if a.watch {
        watch_rules(project, a.rules.as_deref(), engine, agent)?
    } else {
        (None, None)
    };
    let file: Option<Box<dyn std::io::Write + Send>> = match &a.trace {
        Some(p) => Some(
            contextflow::runtime::trace::create_file(p)
                .map_err(|err| fail("io", format!("cannot write `{}`: {err}", p.display())))?,
        ),
        None => None,
    };
    let (tx, rx) = std::sync::mpsc::sync_channel::<String>(1);
    let sink: Option<Box<dyn std::io::Write + Send>> = match (file, a.board) {
        (Some(f), true) => Some(Box::new(crate::board::Tee(
            f,
            crate::board::LiveSink::new(tx.clone()),
        ))),
        (Some(f), false) => Some(f),
        (None, true) => Some(Box::new(crate::board::LiveSink::new(tx.clone()))),
        (None, false) => None,
    };
    drop(tx);
    let delay = std::time::Duration::from_millis(a.delay_ms);
    let outcome = std::thread::scope(|scope| {
        let board = a
            .board
            .then(|| scope.spawn(|| crate::board::live(engine, rx, delay)));
        // The session writes the header first: the file and the live board
        // both get it.
        let recording = sink.map(|out| Recording { out, meta });
        let o = contextflow_harness::episode::run_episode_following(
            engine, live, &classes, &spec, &workflow, agent, recording,
        );
        let shown = board.map(|h| {
            h.join()
                .unwrap_or_else(|_| Err("the live board crashed".into()))
        });
        (o, shown)
    });
    let o = outcome.0.map_err(|m| fail("episode", m))?;
    if let Some(Err(m)) = outcome.1 {
        return Err(fail("board", m));
    }
    if a.json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&serde_json::json!({
                "episode": id, "agent": agent.name(), "instruction": spec.instruction,
                "metrics": o.metrics, "updates": o.updates,
            }))
            .unwrap_or_default()
        ));
    } else {
        let m = &o.metrics;
        out(&format!(
            "{id} ({label}): {}\n{}: {:?}, NE {:.2} m, SPL {:.2}, {} steps, path {:.1} m of reference {:.1} m\nupdates: {}\n",
            spec.instruction,
            agent.name(),
            m.outcome,
            m.ne,
            m.spl,
            m.steps,
            m.path_length,
            m.reference_length,
            o.updates
                .iter()
                .map(|(t, k)| format!("{t}:{k}"))
                .collect::<Vec<_>>()
                .join(" ")
        ));
        if let Some(p) = &a.trace {
            out(&format!("trace: {}\n", p.display()));
        }
    }
    Ok(ExitCode::SUCCESS)
}

//! The `contextflow` command line.

use clap::{Parser, Subcommand};
use contextflow::contract::Workflow;
use contextflow::decide::Engine;
use contextflow::diag::{render_all, Diagnostic};
use contextflow::project::{self, Project};
use contextflow::rules::compile::FactorKind;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

mod bench;
mod board;
mod report;

#[derive(Parser)]
#[command(
    name = "contextflow",
    version,
    about = "Task-state alignment engine for long-horizon embodied agents"
)]
struct Cli {
    /// Project root holding grammar/, contracts/ and rules/ (default: search
    /// upwards from the working directory, then the embedded defaults).
    #[arg(long, global = true)]
    root: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse, type-check and lint the schema, ontology, contracts and rules.
    /// Exits 0 only when there is nothing to report.
    Check {
        /// Files or directories (default: the project's grammar/, contracts/, rules/).
        paths: Vec<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Print the compiled decision table.
    Table {
        /// A rule file, or a directory whose *.yaml files form one rule set.
        #[arg(long)]
        rules: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Decide once: a workflow and one evidence packet (JSON).
    Decide {
        #[arg(long)]
        workflow: PathBuf,
        #[arg(long)]
        evidence: PathBuf,
        #[arg(long)]
        rules: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Run the planner over a sequence of evidence packets (hand-made or
    /// exported), printing each decision; optionally write a decision trace.
    Follow {
        /// An evidence sequence: {"workflow": ..., "packets": [{"step", "packet"}]}.
        sequence: PathBuf,
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Write the decision trace (JSON lines) here.
        #[arg(long)]
        trace: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Turn a route instruction into a workflow of stage contracts (printed as
    /// contract DSL, or JSON with --json).
    Instantiate {
        /// The instruction, or `-` to read it from standard input.
        instruction: String,
        /// Base URL of an OpenAI-compatible server (default: offline instantiator).
        #[arg(long)]
        llm: Option<String>,
        /// Model name to request from the server.
        #[arg(long, default_value = "default")]
        model: String,
        /// Seconds to wait for one reply.
        #[arg(long, default_value_t = 60)]
        timeout: u64,
        /// Do not read or write the on-disk cache.
        #[arg(long)]
        no_cache: bool,
        #[arg(long)]
        json: bool,
    },
    /// Measure the offline instantiator on FGR2R: stage boundaries, stage
    /// counts, landmarks, stop cues and the share of outputs that check clean.
    EvalInstantiate {
        #[arg(long, default_value = "../shared/data/r2r/FGR2R_val_seen.json")]
        data: PathBuf,
        /// Print the worst-split instructions too.
        #[arg(long)]
        worst: bool,
        /// Evaluate the LLM path against this server instead (on a sample).
        #[arg(long)]
        llm: Option<String>,
        #[arg(long, default_value = "default")]
        model: String,
        /// With --llm: how many instructions (evenly spaced over the file).
        #[arg(long, default_value_t = 30)]
        sample: usize,
        #[arg(long, default_value_t = 60)]
        timeout: u64,
        #[arg(long)]
        json: bool,
    },
    /// Draw a split of episodes (houses, routes, instructions) and print it as
    /// YAML, or write it with -o. The shipped splits are `native --seed 1` and
    /// `stress --seed 2`, 30 episodes each.
    Split {
        /// native or stress
        split: String,
        #[arg(long, default_value_t = 30)]
        count: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Load a scene file and print what it holds (rooms, doors, objects, free
    /// space), or where it is wrong; --svg draws it.
    Scene {
        file: PathBuf,
        #[arg(long)]
        svg: Option<PathBuf>,
    },
    /// Run the benchmark: every episode of the splits for every agent, in
    /// parallel; print the paper's tables and write tables.md, bench.json,
    /// episodes.jsonl and decision traces under --out.
    Bench {
        /// houses (the generated houses) or r2r (R2R's navigation graphs of
        /// real buildings, with human instructions; needs --data).
        #[arg(long, default_value = "houses")]
        env: String,
        /// houses: native, stress or all (default all); r2r: the split file
        /// r2r/FGR2R_<SPLIT>.json or r2r/R2R_<SPLIT>.json (default val_seen).
        #[arg(long)]
        split: Option<String>,
        /// Comma-separated agents, or all / baselines / ablations / reference
        /// (default: houses all; r2r contextflow,baselines,reference).
        #[arg(long)]
        agents: Option<String>,
        /// With --env r2r: the data folder (mp3d/ and r2r/ in the public layout).
        #[arg(long)]
        data: Option<PathBuf>,
        /// With --env r2r: only the first N instructions of the split.
        #[arg(long)]
        limit: Option<usize>,
        /// Draw N episodes per split and seed instead of the shipped splits.
        #[arg(long)]
        generate: Option<usize>,
        /// With --generate: one seed or a comma-separated list (one set per seed).
        #[arg(long, default_value = "1")]
        seed: String,
        /// Worker threads (default: all cores).
        #[arg(short = 'j', long)]
        threads: Option<usize>,
        /// Run only episodes I, I+N, I+2N... (0-based I/N), for cluster job arrays.
        #[arg(long)]
        shard: Option<String>,
        #[arg(long, default_value = "target/bench")]
        out: PathBuf,
        /// Which runs write decision traces: none, contextflow or aligned.
        #[arg(long, default_value = "contextflow")]
        traces: String,
        #[arg(long)]
        rules: Option<PathBuf>,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
        #[command(flatten)]
        sensing: bench::SensingArgs,
    },
    /// Run one episode of a shipped split (or the sink demonstration, or an
    /// R2R instruction with --env r2r) for one agent.
    Run {
        /// houses, or r2r (needs --data; episodes are R2R instruction ids, 5593_0).
        #[arg(long, default_value = "houses")]
        env: String,
        /// With --env r2r: the data folder (mp3d/ and r2r/ in the public layout).
        #[arg(long)]
        data: Option<PathBuf>,
        /// houses: native or stress (default native); r2r: the split (default val_seen).
        #[arg(long)]
        split: Option<String>,
        /// Episode id (native-0003, 5593_0) or index (3).
        #[arg(long)]
        episode: Option<String>,
        /// The paper's sink demonstration in sim/scenes/sink_demo.yaml.
        #[arg(long)]
        demo: bool,
        /// Show the alignment board live as the episode runs.
        #[arg(long)]
        board: bool,
        /// With --board on a terminal: milliseconds per step.
        #[arg(long, default_value_t = 40)]
        delay: u64,
        /// With --demo: the perception seed (the shipped demonstration is seed 1).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value = "contextflow")]
        agent: String,
        /// Write the decision trace here.
        #[arg(long)]
        trace: Option<PathBuf>,
        #[arg(long)]
        rules: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        sensing: bench::SensingArgs,
    },
    /// Step through a recorded trace on the alignment board (keys: n next,
    /// p previous, u next update, q quit); plain text when not on a terminal.
    Board {
        trace: PathBuf,
        /// Print instead of the interactive board.
        #[arg(long)]
        plain: bool,
        /// Open at (or print only) this step.
        #[arg(long)]
        step: Option<u32>,
    },
    /// Write a self-contained HTML report of a trace, or of a benchmark
    /// output directory (--bench) with a board page per traced episode.
    Report {
        trace: Option<PathBuf>,
        #[arg(long)]
        bench: Option<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Handoff timing against people on R2R: the layer teacher-forced along
    /// each reference path, its stage promotions against FGR2R's
    /// sub-instruction boundaries (and LAR2R where present), beside two
    /// reference timings.
    Align {
        /// The data folder (mp3d/ and r2r/ in the public layout).
        #[arg(long)]
        data: PathBuf,
        /// r2r/FGR2R_<SPLIT>.json (instructions without FGR2R alignment are skipped).
        #[arg(long, default_value = "val_seen")]
        split: String,
        /// Only the first N instructions of the split.
        #[arg(long)]
        limit: Option<usize>,
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Write each teacher-forced run's decision trace into this folder.
        #[arg(long)]
        traces: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Join the outputs of sharded bench runs into one set of tables.
    Merge {
        dirs: Vec<PathBuf>,
        #[arg(long, default_value = "target/bench-merged")]
        out: PathBuf,
    },
    /// Re-decide every packet of a trace with the current rules; exit 1 when
    /// any decision would change (gate rule edits in CI).
    Replay {
        trace: PathBuf,
        #[arg(long)]
        rules: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let project = Project::locate(cli.root.as_deref());
    let result = match cli.command {
        Command::Check { paths, json } => cmd_check(&project, &paths, json),
        Command::Table { rules, json } => cmd_table(&project, rules, json),
        Command::Decide {
            workflow,
            evidence,
            rules,
            json,
        } => cmd_decide(&project, workflow, evidence, rules, json),
        Command::Follow {
            sequence,
            rules,
            trace,
            json,
        } => cmd_follow(&project, sequence, rules, trace, json),
        Command::Replay { trace, rules, json } => cmd_replay(&project, trace, rules, json),
        Command::Split {
            split,
            count,
            seed,
            output,
        } => bench::cmd_split(&split, count, seed, output),
        Command::Scene { file, svg } => bench::cmd_scene(&file, svg),
        Command::Bench {
            env,
            split,
            agents,
            data,
            limit,
            generate,
            seed,
            threads,
            shard,
            out,
            traces,
            rules,
            quiet,
            sensing,
        } => bench::cmd_bench(
            &project,
            bench::BenchArgs {
                env,
                split,
                agents,
                data,
                limit,
                generate,
                seeds: seed,
                threads,
                shard,
                out,
                traces,
                rules,
                quiet,
                sensing,
            },
        ),
        Command::Run {
            env,
            data,
            split,
            episode,
            demo,
            board,
            delay,
            seed,
            agent,
            trace,
            rules,
            json,
            sensing,
        } => bench::cmd_run(
            &project,
            bench::RunArgs {
                env,
                data,
                split,
                episode,
                demo,
                agent,
                trace,
                rules,
                json,
                board,
                delay_ms: delay,
                seed,
                sensing,
            },
        ),
        Command::Board { trace, plain, step } => bench::cmd_board(&project, &trace, plain, step),
        Command::Report {
            trace,
            bench: dir,
            output,
        } => bench::cmd_report(&project, trace, dir, &output),
        Command::Merge { dirs, out } => bench::cmd_merge(&dirs, &out),
        Command::Align {
            data,
            split,
            limit,
            rules,
            traces,
            json,
        } => bench::cmd_align(
            &project,
            bench::AlignArgs {
                data,
                split,
                limit,
                rules,
                traces,
                json,
            },
        ),
        Command::Instantiate {
            instruction,
            llm,
            model,
            timeout,
            no_cache,
            json,
        } => cmd_instantiate(
            &project,
            &instruction,
            llm.as_deref(),
            &model,
            timeout,
            no_cache,
            json,
        ),
        Command::EvalInstantiate {
            data,
            worst,
            llm,
            model,
            sample,
            timeout,
            json,
        } => match llm {
            Some(url) => cmd_eval_llm(&project, &data, &url, &model, sample, timeout, json),
            None => cmd_eval_instantiate(&project, &data, worst, json),
        },
    };
    match result {
        Ok(code) => code,
        Err(diags) => {
            eprint!("{}", render_all(&diags));
            ExitCode::from(2)
        }
    }
}

type CmdResult = Result<ExitCode, Vec<Diagnostic>>;

fn out(s: &str) {
    // A closed pipe (e.g. `| head`) is not an error worth a panic.
    let _ = std::io::stdout().write_all(s.as_bytes());
}

fn cmd_check(project: &Project, paths: &[PathBuf], json: bool) -> CmdResult {
    let report = project::check(project, paths);
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        ));
    } else {
        for item in &report.items {
            let mark = if item.ok { "ok  " } else { "FAIL" };
            out(&format!(
                "{mark} {:<9} {}\n",
                format!("{:?}", item.kind).to_lowercase(),
                item.paths.join(", ")
            ));
        }
        if !report.diagnostics.is_empty() {
            out("\n");
            out(&render_all(&report.diagnostics));
        }
        let errors = report.diagnostics.iter().filter(|d| d.is_error()).count();
        let warnings = report.diagnostics.len() - errors;
        out(&format!(
            "{} file group(s) checked: {errors} error(s), {warnings} warning(s)\n",
            report.items.len()
        ));
    }
    Ok(if report.clean() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn cmd_table(project: &Project, rules: Option<PathBuf>, json: bool) -> CmdResult {
    let engine = project.engine(rules.as_deref())?;
    let t = &engine.table;
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(t).unwrap_or_default()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let mut s = String::new();
    s.push_str(&format!(
        "decision table `{}`: hit policy {:?}, {} factors, {} atoms, {} rows\n\n",
        t.name,
        t.hit_policy,
        t.factors.len(),
        t.atoms.len(),
        t.rows.len()
    ));
    s.push_str("FACTORS\n");
    let w = t.factors.iter().map(|f| f.name.len()).max().unwrap_or(4);
    for f in &t.factors {
        let kind = match f.kind {
            FactorKind::Bool => "bool".to_string(),
            FactorKind::Num => f.ty.clone(),
        };
        s.push_str(&format!("  {:<w$}  {:<6}  {}\n", f.name, kind, f.source));
    }
    s.push_str("\nROWS (first match fires)\n");
    let headers: Vec<&str> = t.factors.iter().map(|f| f.name.as_str()).collect();
    // A grid, factor columns in declaration order; `·` is don't care.
    let idw = t.rows.iter().map(|r| r.id.len()).max().unwrap_or(2).max(2);
    let cells: Vec<Vec<String>> = t
        .rows
        .iter()
        .map(|r| {
            (0..t.factors.len())
                .map(|fi| match r.conds.iter().find(|(f, _)| *f == fi) {
                    Some((_, spec)) => spec.render(),
                    None => "·".into(),
                })
                .collect()
        })
        .collect();
    let colw: Vec<usize> = (0..headers.len())
        .map(|c| {
            cells
                .iter()
                .map(|r| r[c].chars().count())
                .max()
                .unwrap_or(1)
                .max(3)
        })
        .collect();
    // Column headers are numbered; the legend maps numbers to factors.
    s.push_str(&format!("  {:>2}  {:<idw$}", "#", "row"));
    for (c, wc) in colw.iter().enumerate() {
        s.push_str(&format!("  {:^wc$}", format!("f{}", c + 1)));
    }
    s.push_str("  update\n");
    for (i, (r, row)) in t.rows.iter().zip(&cells).enumerate() {
        s.push_str(&format!("  {:>2}  {:<idw$}", i + 1, r.id));
        for (c, wc) in colw.iter().enumerate() {
            let pad = wc - row[c].chars().count();
            s.push_str(&format!(
                "  {}{}{}",
                " ".repeat(pad / 2),
                row[c],
                " ".repeat(pad - pad / 2)
            ));
        }
        s.push_str(&format!("  {}\n", r.update.render()));
    }
    s.push_str("\n  legend: ");
    let legend: Vec<String> = headers
        .iter()
        .enumerate()
        .map(|(i, h)| format!("f{}={h}", i + 1))
        .collect();
    s.push_str(&legend.join(", "));
    s.push('\n');
    for wdiag in &engine.warnings {
        s.push_str(&format!("\n{wdiag}"));
    }
    out(&s);
    Ok(ExitCode::SUCCESS)
}

fn cmd_decide(
    project: &Project,
    workflow: PathBuf,
    evidence: PathBuf,
    rules: Option<PathBuf>,
    json: bool,
) -> CmdResult {
    let engine: Engine = project.engine(rules.as_deref())?;
    let wf = Workflow::load(&workflow, &engine.schema, &engine.ontology)?;
    let ev = contextflow::evidence::read(&evidence, &engine.schema, &engine.ontology)?;
    let d = engine.decide(&wf, &ev);
    let ex = engine.explain(&wf, &ev, &d);
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&ex).unwrap_or_default()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let mut s = String::new();
    s.push_str(&format!(
        "workflow {}  active stage {}  executor {}\n\n",
        wf.name,
        ex.active.as_deref().unwrap_or("(none)"),
        ex.executor.as_deref().unwrap_or("(none)")
    ));
    s.push_str("CONTEXT\n");
    for c in &ex.context {
        s.push_str(&format!("  {:<24} {}\n", c.name, c.value));
    }
    s.push_str("\nFACTORS\n");
    let w = ex.factors.iter().map(|f| f.name.len()).max().unwrap_or(4);
    for f in &ex.factors {
        s.push_str(&format!(
            "  {:<w$}  {:<7}  {}\n",
            f.name,
            f.value.to_string(),
            f.source
        ));
    }
    s.push_str("\nROWS TRIED\n");
    for r in &ex.rows_tried {
        if r.matched {
            s.push_str(&format!("  ✔ {}  fired\n", r.row));
        } else {
            s.push_str(&format!("  ✘ {}  {}\n", r.row, r.failed.join("; ")));
        }
    }
    s.push_str(&format!("\nUPDATE  {}\n", ex.update));
    s.push_str(&format!("WHY     {}\n", ex.explanation));
    out(&s);
    Ok(ExitCode::SUCCESS)
}

fn io_diag(what: &str, path: &std::path::Path, e: std::io::Error) -> Vec<Diagnostic> {
    vec![Diagnostic::error(
        "io",
        format!("cannot {what} `{}`: {e}", path.display()),
    )]
}

fn cmd_follow(
    project: &Project,
    sequence: PathBuf,
    rules: Option<PathBuf>,
    trace: Option<PathBuf>,
    json: bool,
) -> CmdResult {
    use contextflow::runtime::{fixture, port::LoggingPort, session::Session};
    let engine = project.engine(rules.as_deref())?;
    let seq = fixture::read(&sequence, &engine)?;
    let wf = Workflow::load(&seq.workflow, &engine.schema, &engine.ontology)?;
    let mut session = Session::without_monitor(&engine, wf, LoggingPort::default());
    if let Some(path) = &trace {
        let meta = serde_json::json!({"sequence": sequence.display().to_string()});
        contextflow::runtime::trace::create_file(path)
            .and_then(|w| session.record_to(w, meta))
            .map_err(|e| io_diag("write", path, e))?;
    }
    let rows = contextflow::runtime::fixture::follow(&mut session, &seq).map_err(|e| {
        io_diag(
            "write trace",
            trace.as_deref().unwrap_or(std::path::Path::new("-")),
            e,
        )
    })?;
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        ));
    } else {
        out(&contextflow::runtime::fixture::render(&rows));
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_replay(project: &Project, trace: PathBuf, rules: Option<PathBuf>, json: bool) -> CmdResult {
    use contextflow::runtime::{replay, trace as tr};
    let engine = project.engine(rules.as_deref())?;
    let stream = tr::open(&trace).map_err(|d| vec![d])?;
    let report = replay::replay_stream(&engine, stream, &trace.display().to_string())?;
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        ));
    } else {
        out(&replay::render(&report));
    }
    Ok(if report.changed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The instruction text, read from standard input for `-` (bounded).
fn instruction_text(arg: &str) -> Result<String, Vec<Diagnostic>> {
    use std::io::Read;
    if arg != "-" {
        return Ok(arg.to_string());
    }
    let max = contextflow::limits::MAX_INSTRUCTION_BYTES;
    let mut text = String::new();
    std::io::stdin()
        .take(max as u64 + 1)
        .read_to_string(&mut text)
        .map_err(|e| {
            vec![Diagnostic::error(
                "io",
                format!("cannot read the instruction from standard input: {e}"),
            )
            .in_file("<stdin>")
            .expected("UTF-8 text")]
        })?;
    if text.len() > max {
        let limit = contextflow::limits::bytes(max as u64);
        return Err(vec![Diagnostic::error(
            "too-large",
            format!("the instruction on standard input is larger than {limit}"),
        )
        .in_file("<stdin>")
        .expected(format!("a route instruction of at most {limit}"))]);
    }
    Ok(text)
}

fn cmd_instantiate(
    project: &Project,
    instruction: &str,
    llm: Option<&str>,
    model: &str,
    timeout: u64,
    no_cache: bool,
    json: bool,
) -> CmdResult {
    use contextflow_llm::{LlmConfig, LlmInstantiator, Source};
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let instruction = &instruction_text(instruction)?;
    let offline = contextflow::instantiate::offline::OfflineInstantiator::new(&schema, &onto);
    let (dsl, source, workflow, clauses) = match llm {
        None => {
            let out = offline.instantiate(instruction)?;
            (
                out.dsl,
                serde_json::json!({"kind": "offline"}),
                out.workflow,
                Some(out.clauses),
            )
        }
        Some(url) => {
            let mut cfg = LlmConfig::new(url, model);
            cfg.timeout = std::time::Duration::from_secs(timeout.max(1));
            if no_cache {
                cfg.cache_dir = None;
            }
            let llm = LlmInstantiator::new(cfg, &schema, &onto);
            let out = llm.instantiate(instruction, &offline);
            if let Source::Fallback { reason } = &out.source {
                eprintln!("note: fell back to the offline instantiator: {reason}");
            }
            let src = serde_json::to_value(&out.source).unwrap_or_default();
            (out.dsl, src, out.workflow, None)
        }
    };
    if json {
        let v = serde_json::json!({ "source": source, "dsl": dsl, "clauses": clauses, "workflow": workflow });
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).unwrap_or_default()
        ));
    } else {
        out(&dsl);
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_eval_llm(
    project: &Project,
    data: &std::path::Path,
    url: &str,
    model: &str,
    sample: usize,
    timeout: u64,
    json: bool,
) -> CmdResult {
    use contextflow::instantiate::{eval, offline::OfflineInstantiator};
    use contextflow_llm::{evaluate_llm, LlmConfig, LlmInstantiator};
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let all = eval::load(data).map_err(|d| vec![d])?;
    let step = (all.len() / sample.max(1)).max(1);
    let examples: Vec<eval::Example> = all.into_iter().step_by(step).take(sample.max(1)).collect();
    let mut cfg = LlmConfig::new(url, model);
    cfg.timeout = std::time::Duration::from_secs(timeout.max(1));
    cfg.cache_dir = None;
    let llm = LlmInstantiator::new(cfg, &schema, &onto);
    let offline = OfflineInstantiator::new(&schema, &onto);
    let r = evaluate_llm(&examples, &llm, &offline, |done, total| {
        eprint!("\r  instruction {done}/{total}")
    });
    eprintln!();
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&r).unwrap_or_default()
        ));
    } else {
        let mut s = format!("LLM path ({url}, model {model}) on {} FGR2R instructions\n\n| outcome | count |\n|---|---:|\n", r.instructions);
        s.push_str(&format!("| checked directly | {} |\n| checked after repair | {} |\n| fell back to offline | {} |\n", r.direct, r.repaired, r.fallback));
        s.push_str(&format!(
            "\nboundary F1 (±1 word): {:.3} over all outputs, {:.3} over model outputs\n",
            r.boundary_f1, r.boundary_f1_llm_only
        ));
        for reason in &r.fallback_reasons {
            s.push_str(&format!("  fallback: {reason}\n"));
        }
        out(&s);
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_eval_instantiate(
    project: &Project,
    data: &std::path::Path,
    worst: bool,
    json: bool,
) -> CmdResult {
    use contextflow::instantiate::{eval, offline::OfflineInstantiator};
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let examples = eval::load(data)
        .map_err(|d| vec![d.help("the data ships in ../shared/data/r2r/ (see its README)")])?;
    let inst = OfflineInstantiator::new(&schema, &onto);
    let interactive = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let report = eval::evaluate(&examples, &inst, |done, total| {
        if interactive && (done % 50 == 0 || done == total) {
            eprint!("\r  instantiating {done}/{total}");
            if done == total {
                eprintln!();
            }
        }
    });
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let pct = |x: f64| format!("{:.1}%", 100.0 * x);
    let mut s = String::new();
    s.push_str(&format!(
        "offline instantiator on {} ({} instructions)\n\n",
        data.display(),
        report.instructions
    ));
    s.push_str("| metric | value |\n|---|---:|\n");
    s.push_str(&format!(
        "| boundary precision (±1 word) | {} |\n",
        pct(report.boundary_precision)
    ));
    s.push_str(&format!(
        "| boundary recall (±1 word) | {} |\n",
        pct(report.boundary_recall)
    ));
    s.push_str(&format!(
        "| boundary F1 (±1 word) | {:.3} |\n",
        report.boundary_f1
    ));
    s.push_str(&format!(
        "| stage-count error (mean abs) | {:.2} |\n",
        report.stage_count_error
    ));
    s.push_str(&format!(
        "| stages per instruction (ours / FGR2R) | {:.2} / {:.2} |\n",
        report.mean_stages, report.mean_reference_stages
    ));
    s.push_str(&format!(
        "| landmark recall | {} ({} of {}) |\n",
        pct(report.landmark_recall),
        report.landmarks_found,
        report.landmarks_reference
    ));
    s.push_str(&format!(
        "| stop cue found | {} ({} of {}) |\n",
        pct(report.stop_cue_recall),
        report.stop_cue_found,
        report.stop_cue_instructions
    ));
    s.push_str(&format!(
        "| outputs that check clean | {} ({} of {}) |\n",
        pct(report.clean_share),
        report.clean,
        report.instructions
    ));
    if worst {
        s.push_str("\nworst splits:\n");
        for w in &report.worst {
            s.push_str(&format!(
                "\n  [{}] {}\n    ours: {}\n    ref:  {}\n",
                w.path_id,
                w.instruction.trim(),
                w.predicted.join(" | "),
                w.reference.join(" | ")
            ));
        }
    }
    out(&s);
    Ok(ExitCode::SUCCESS)
}

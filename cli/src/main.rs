//! The `contextflow` command line.

use clap::{Parser, Subcommand};
use contextflow::diag::render_all;
use contextflow::project::Project;
use std::path::PathBuf;
use std::process::ExitCode;

mod authoring;
mod bench;
mod board;
mod budget;
mod error;
mod handoffs;
mod instantiate;
mod report;
mod run;

use authoring::{cmd_check, cmd_decide, cmd_follow, cmd_replay, cmd_table};
use instantiate::{cmd_eval_instantiate, cmd_eval_llm, cmd_instantiate};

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
        /// How the reply is constrained: auto (ask the server), grammar
        /// (llama.cpp GBNF), json-schema (OpenAI response_format),
        /// json-object (llama-cpp-python), guided-json (vLLM), prompt (none).
        #[arg(long, default_value = "auto", value_parser = instantiate::structured_arg)]
        structured: contextflow_llm::Structured,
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
        /// With --llm: where the evenly spaced sample starts (another offset
        /// draws another sample of the same size).
        #[arg(long, default_value_t = 0)]
        offset: usize,
        #[arg(long, default_value_t = 60)]
        timeout: u64,
        /// With --llm: how the reply is constrained (see `instantiate --help`).
        #[arg(long, default_value = "auto", value_parser = instantiate::structured_arg)]
        structured: contextflow_llm::Structured,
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
        /// With --env r2r: the fault study instead of the benchmark. Each
        /// stage's executor follows the human-annotated route (FGR2R) and
        /// commits a seeded executor failure at this rate (0 to 1); a
        /// comma-separated list sweeps the rates, `sweep` is 0,0.1,0.2,0.3,0.5.
        /// Writes faults.md, faults.json, faults.svg and a run per rate.
        #[arg(long)]
        fault_rate: Option<String>,
        /// With --env r2r: a diagnostic, not the benchmark. The layer and the
        /// baselines start one move along the reference path, as if their
        /// executors' first move had been right (it is the same for every
        /// agent and wrong in over two instructions of five); the references
        /// walk as ever.
        #[arg(long)]
        first_move_given: bool,
        /// With --env r2r: a sensitivity check, not the benchmark. Graph route
        /// navigation claims success, where it reports failure, when its moves
        /// are spent and it never sighted its object target (on R2R mostly
        /// there, unannotated). The baselines retry or replan on a failure;
        /// this says how much of the layer's lead comes from that.
        #[arg(long)]
        claim_unseen_targets: bool,
        /// Draw N episodes per split and seed instead of the shipped splits.
        #[arg(long)]
        generate: Option<usize>,
        /// With --generate: one seed or a comma-separated list (one set per seed).
        #[arg(long, default_value = "1")]
        seed: String,
        /// Without --generate: first run N generated episodes per split (seed
        /// 101) for the layer and both baselines, and print their SR with
        /// standard errors and the paired leads; written under OUT/headline.
        /// 0 skips it.
        #[arg(long, default_value_t = 300)]
        headline: usize,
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
        /// The stage belief's parameters for the aligned agents: a JSON
        /// object overriding the world's defaults (docs/belief.md; the
        /// houses' stage means are 4x R2R's), e.g. {"sources": "prior"}.
        #[arg(long)]
        belief: Option<PathBuf>,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
        #[command(flatten)]
        sensing: bench::SensingArgs,
        #[command(flatten)]
        repair: bench::RepairArgs,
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
        /// The stage belief's parameters for an aligned agent: a JSON object
        /// overriding the world's defaults, as `bench --belief` takes it.
        #[arg(long)]
        belief: Option<PathBuf>,
        /// Re-check the rule files while the episode runs and decide with
        /// each edit that checks from the next step on (houses; best with
        /// --board, whose delay leaves time to edit).
        #[arg(long)]
        watch: bool,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        sensing: bench::SensingArgs,
        #[command(flatten)]
        repair: bench::RepairArgs,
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
    /// Which rule rows handed on stages whose goal was not truly achieved:
    /// the unsupported handoffs of a benchmark's decision traces, by row
    /// and stage action (each record's `goal_met` annotation).
    Handoffs {
        /// Trace files, or directories searched for them (a bench --out).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
    },
    /// Why the runs that never stopped did not: each budget-out of a
    /// benchmark's decision traces classed by where it ended (before or on
    /// the stop stage) and what its last stage shows (a stalled carrier, a
    /// handoff that never held, a target never seen or never confirmed).
    BudgetOuts {
        /// Trace files, or directories searched for them (a bench --out).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// One line per run as well.
        #[arg(long)]
        list: bool,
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
        /// The stage belief's parameters: a JSON object overriding the
        /// defaults (docs/belief.md), e.g. {"per_word_m": 0.4}.
        #[arg(long)]
        belief: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Join the outputs of sharded bench runs into one set of tables.
    Merge {
        dirs: Vec<PathBuf>,
        #[arg(long, default_value = "target/bench-merged")]
        out: PathBuf,
    },
    /// Serve the engine as a JSON-lines protocol (docs/serve.md): on standard
    /// input and output, on a Unix socket (--socket), or over TCP on
    /// loopback (--listen, with a token). Sessions are opened with a
    /// workflow or an instruction and fed packets, or observations and
    /// executor reports; each message gets one reply.
    Serve {
        /// Listen on a Unix domain socket at this path, created with mode
        /// 0600 (the recommended local transport).
        #[arg(long, conflicts_with = "listen")]
        socket: Option<PathBuf>,
        /// Listen on this loopback address (127.0.0.1:7878; port 0 picks
        /// one and the first line printed names it) instead of stdio.
        /// Needs --token-file or --no-auth.
        #[arg(long)]
        listen: Option<String>,
        /// With --listen: clients present the token in this file in a first
        /// `hello` message (a random one is written, mode 0600, if the file
        /// does not exist).
        #[arg(long, requires = "listen", conflicts_with = "no_auth")]
        token_file: Option<PathBuf>,
        /// With --listen: let any local process in, unauthenticated.
        #[arg(long, requires = "listen")]
        no_auth: bool,
        #[arg(long)]
        rules: Option<PathBuf>,
        /// A folder, besides the project root, that `workflow` paths may
        /// name files in (repeatable).
        #[arg(long = "allow", value_name = "DIR")]
        allow: Vec<PathBuf>,
        /// The folder sessions' traces are written in (created if missing);
        /// without it a `trace` request is refused.
        #[arg(long, value_name = "DIR")]
        trace_dir: Option<PathBuf>,
        /// Re-check the rule and contract files when they change and swap
        /// in a table that checks, between two decisions.
        #[arg(long)]
        watch: bool,
        /// With --watch: milliseconds between two looks at the files.
        #[arg(long, default_value_t = 200)]
        poll_ms: u64,
        /// Longest message accepted, in bytes.
        #[arg(long, default_value_t = 1 << 20)]
        max_message: usize,
        /// Connections open at once (socket and TCP); one more is refused.
        #[arg(long, default_value_t = 1024)]
        max_connections: usize,
        /// A connection with no message under way for this long is closed.
        #[arg(long, default_value_t = 300_000)]
        idle_timeout_ms: u64,
        /// A message must arrive whole within this long of its first byte.
        #[arg(long, default_value_t = 10_000)]
        line_timeout_ms: u64,
        /// With --token-file: how long a new connection has to say `hello`.
        #[arg(long, default_value_t = 10_000)]
        hello_timeout_ms: u64,
        /// A client that takes no reply for this long (its socket buffer is
        /// full) is disconnected.
        #[arg(long, default_value_t = 10_000)]
        write_timeout_ms: u64,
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
        Command::Serve {
            socket,
            listen,
            token_file,
            no_auth,
            rules,
            allow,
            trace_dir,
            watch,
            poll_ms,
            max_message,
            max_connections,
            idle_timeout_ms,
            line_timeout_ms,
            hello_timeout_ms,
            write_timeout_ms,
        } => {
            use contextflow_serve::{transport::Limits, Listen, ServeOptions, TcpAuth};
            use std::time::Duration;
            let listen = match (socket, listen) {
                (Some(path), _) => Listen::Socket(path),
                (None, Some(addr)) => Listen::Tcp(addr),
                (None, None) => Listen::Stdio,
            };
            let auth = match (token_file, no_auth) {
                (Some(f), _) => Some(TcpAuth::TokenFile(f)),
                (None, true) => Some(TcpAuth::None),
                (None, false) => None,
            };
            let opts = ServeOptions {
                listen,
                auth,
                rules,
                watch,
                poll_ms,
                allow,
                trace_dir,
                limits: Limits {
                    max_message,
                    max_connections,
                    idle_timeout: Duration::from_millis(idle_timeout_ms),
                    line_timeout: Duration::from_millis(line_timeout_ms),
                    hello_timeout: Duration::from_millis(hello_timeout_ms),
                    write_timeout: Duration::from_millis(write_timeout_ms),
                },
            };
            contextflow_serve::run(&project, opts).map(|()| ExitCode::SUCCESS)
        }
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
            fault_rate,
            first_move_given,
            claim_unseen_targets,
            generate,
            seed,
            headline,
            threads,
            shard,
            out,
            traces,
            rules,
            belief,
            quiet,
            sensing,
            repair,
        } => bench::cmd_bench(
            &project,
            bench::BenchArgs {
                env,
                split,
                agents,
                data,
                limit,
                fault_rate,
                first_move_given,
                claim_unseen_targets,
                generate,
                seeds: seed,
                headline,
                threads,
                shard,
                out,
                traces,
                rules,
                belief,
                quiet,
                sensing,
                repair,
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
            belief,
            watch,
            json,
            sensing,
            repair,
        } => run::cmd_run(
            &project,
            run::RunArgs {
                env,
                data,
                split,
                episode,
                demo,
                agent,
                trace,
                rules,
                belief,
                watch,
                json,
                board,
                delay_ms: delay,
                seed,
                sensing,
                repair,
            },
        ),
        Command::Board { trace, plain, step } => board::cmd_board(&project, &trace, plain, step),
        Command::Report {
            trace,
            bench: dir,
            output,
        } => report::cmd_report(&project, trace, dir, &output),
        Command::Merge { dirs, out } => bench::cmd_merge(&dirs, &out),
        Command::Handoffs { paths } => handoffs::cmd_handoffs(&project, &paths),
        Command::BudgetOuts { paths, list } => budget::cmd_budget_outs(&project, &paths, list),
        Command::Align {
            data,
            split,
            limit,
            rules,
            traces,
            belief,
            json,
        } => bench::cmd_align(
            &project,
            bench::AlignArgs {
                data,
                split,
                limit,
                rules,
                traces,
                belief,
                json,
            },
        ),
        Command::Instantiate {
            instruction,
            llm,
            model,
            timeout,
            no_cache,
            structured,
            json,
        } => cmd_instantiate(
            &project,
            &instruction,
            llm.as_deref(),
            &model,
            timeout,
            no_cache,
            structured,
            json,
        ),
        Command::EvalInstantiate {
            data,
            worst,
            llm,
            model,
            sample,
            offset,
            timeout,
            structured,
            json,
        } => match llm {
            Some(url) => cmd_eval_llm(
                &project,
                &data,
                &url,
                &model,
                (sample, offset),
                timeout,
                structured,
                json,
            ),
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

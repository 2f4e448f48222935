//! `contextflow run`: one episode for one agent, in a generated house, the
//! sink demo or an R2R building, printed step by step, traced, on the live
//! board, or following rule edits as they are saved (`--watch`).

use crate::bench::{belief_config, RepairArgs, SensingArgs};
use crate::error::{fail, out, CmdResult};
use contextflow::diag::{ReadCode, RunCode};
use contextflow::project::Project;
use contextflow::runtime::BeliefConfig;
use contextflow_harness::bench::{self, Traces};
use contextflow_harness::r2r::{self, R2rData, R2rOptions};
use contextflow_harness::splits::find_episode;
use contextflow_harness::trace_meta::{Place, TraceMeta};
use contextflow_harness::{Agent, Engines, EpisodeSpec, Recording};
use contextflow_sim::scene::ClassTable;
use std::path::PathBuf;
use std::process::ExitCode;

pub struct RunArgs {
    pub env: String,
    pub data: Option<PathBuf>,
    pub split: Option<String>,
    pub episode: Option<String>,
    pub demo: bool,
    pub agent: String,
    pub trace: Option<PathBuf>,
    pub rules: Option<PathBuf>,
    /// `--belief FILE`: overrides of the world's stage belief.
    pub belief: Option<PathBuf>,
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
        Option<contextflow::runtime::Watching>,
    ),
    Vec<contextflow::Diagnostic>,
> {
    if agent.name() != "contextflow" {
        return Err(fail(
            RunCode::Usage,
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
        .map_err(|e| fail(ReadCode::Io, format!("cannot start the watcher: {e}")))?;
    Ok((Some(live), Some(watching)))
}

/// A usage error unless `agent` has an alignment layer: `consequence` says
/// what it lacks for the option asked.
fn needs_alignment(agent: Agent, consequence: &str) -> Result<(), Vec<contextflow::Diagnostic>> {
    if agent.aligned() {
        return Ok(());
    }
    Err(fail(
        RunCode::Usage,
        format!("{} has no alignment layer: {consequence}", agent.name()),
    ))
}

/// `run --env r2r`: one R2R instruction for one agent.
fn cmd_run_r2r(project: &Project, a: RunArgs, agent: Agent) -> CmdResult {
    if a.watch {
        return Err(fail(
            RunCode::Usage,
            "--watch goes with --env houses (an R2R episode is over before an edit lands; replay its trace instead)",
        ));
    }
    let Some(data) = a.data.as_deref() else {
        return Err(fail(
            RunCode::Usage,
            "--env r2r needs --data DIR (a folder with mp3d/ and r2r/, e.g. ../shared/data)",
        ));
    };
    if a.sensing.changed() {
        return Err(fail(
            RunCode::Usage,
            "--map and --odometry-noise go with --env houses (R2R's graph has no metric map)",
        ));
    }
    if a.board || a.demo {
        return Err(fail(
            RunCode::Usage,
            "--board and --demo go with --env houses; on r2r write --trace FILE and open it with `contextflow board FILE` or `contextflow report FILE -o page.html`",
        ));
    }
    let Some(want) = a.episode.as_deref() else {
        return Err(fail(
            RunCode::Usage,
            "give --episode ID (an R2R instruction id such as 5593_0) or an index",
        ));
    };
    let split = a.split.as_deref().unwrap_or("val_seen");
    let set = R2rData::load(data, split, None, &project.ontology()?)
        .map_err(|e| fail(RunCode::Data, e))?;
    let index = set
        .episodes
        .iter()
        .position(|e| e.episode.id == want)
        .or_else(|| want.parse::<usize>().ok().filter(|&i| i < set.episodes.len()))
        .ok_or_else(|| {
            fail(
                RunCode::Usage,
                format!(
                    "no episode `{want}` in {} ({} instructions: ids PATHID_K such as {}, or an index below {})",
                    set.file.display(),
                    set.episodes.len(),
                    set.episodes.first().map(|e| e.episode.id.as_str()).unwrap_or("-"),
                    set.episodes.len()
                ),
            )
        })?;
    if a.trace.is_some() {
        needs_alignment(agent, "it writes no decision trace")?;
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
        belief: belief_config(BeliefConfig::default(), a.belief.as_deref())?,
        faults: None,
        first_move_given: false,
        claim_unseen_targets: false,
    };
    let r = r2r::run_one(&set, index, agent, &engines, &opts).map_err(|e| fail(RunCode::Run, e))?;
    if let (Some(p), Some(d), Some(rel)) = (&trace, &dir, &r.trace) {
        std::fs::rename(d.join(rel), p)
            .or_else(|_| std::fs::copy(d.join(rel), p).map(|_| ()))
            .map_err(|e| fail(ReadCode::Io, format!("cannot write `{}`: {e}", p.display())))?;
        let _ = std::fs::remove_dir_all(d);
        eprintln!("wrote {}", p.display());
    }
    if a.json {
        out(
            &(serde_json::to_string_pretty(&r).map_err(|e| fail(ReadCode::Io, e.to_string()))?
                + "\n"),
        );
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

// Kept whole: one command's flow in the order a user sees it (choose the
// episode, load the rules, run with the board and the trace, print).
pub fn cmd_run(project: &Project, a: RunArgs) -> CmdResult {
    let agent = Agent::parse(&a.agent).map_err(|e| fail(RunCode::Usage, e))?;
    if a.belief.is_some() {
        needs_alignment(agent, "it runs no stage belief for --belief to set")?;
    }
    match a.env.as_str() {
        "houses" => {}
        "r2r" => return cmd_run_r2r(project, a, agent),
        other => {
            return Err(fail(
                RunCode::Usage,
                format!("unknown --env `{other}`; expected houses or r2r"),
            ))
        }
    }
    if agent.reference() {
        return Err(fail(
            RunCode::Usage,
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
            .ok_or_else(|| fail(RunCode::Usage, "--demo needs the project's sim/scenes/sink_demo.yaml (run inside the project or pass --root)"))?;
        let spec = EpisodeSpec {
            sensing,
            repairs: a.repair.repairs()?,
            belief: belief_config(BeliefConfig::house(), a.belief.as_deref())?,
            ..contextflow_harness::sink_demo_spec(&root, &classes, a.seed)
                .map_err(|m| fail(RunCode::Scene, m))?
        };
        let meta = TraceMeta {
            episode: Some("sink-demo".into()),
            agent: Some(agent.name().into()),
            scene: Some("sim/scenes/sink_demo.yaml".into()),
            seed: Some(a.seed),
            start: Some(Place::point(&[
                spec.start.x,
                spec.start.y,
                spec.start.heading.to_degrees(),
            ])),
            goal: Some(Place::point(&[spec.goal.x, spec.goal.y])),
            sensing: Some(sensing),
            repairs: Some(spec.repairs.name().into()),
            ..TraceMeta::default()
        }
        .to_value();
        ("sink-demo".to_string(), "demo".to_string(), spec, meta)
    } else {
        let Some(want) = a.episode.as_deref() else {
            return Err(fail(
                RunCode::Usage,
                "give --episode ID (or --demo for the sink demonstration)",
            ));
        };
        let e = find_episode(project.root.as_deref(), &split, want).map_err(|d| vec![d])?;
        let spec = EpisodeSpec {
            sensing,
            repairs: a.repair.repairs()?,
            belief: belief_config(BeliefConfig::house(), a.belief.as_deref())?,
            ..EpisodeSpec::from_episode(&e, &classes).map_err(|m| fail(RunCode::Episode, m))?
        };
        let meta = bench::episode_meta(&split, "shipped", &e, agent, &sensing, &spec.repairs);
        (
            e.id.clone(),
            e.diagnostic.clone().unwrap_or_else(|| split.clone()),
            spec,
            meta,
        )
    };
    if a.trace.is_some() || a.board {
        needs_alignment(agent, "it writes no decision trace and has no board")?;
    }
    let workflow = spec
        .workflow(engine)
        .map_err(|m| fail(RunCode::Instantiate, m))?;
    let (live, _watching) = if a.watch {
        watch_rules(project, a.rules.as_deref(), engine, agent)?
    } else {
        (None, None)
    };
    let file: Option<Box<dyn std::io::Write + Send>> = match &a.trace {
        Some(p) => Some(contextflow::runtime::trace::create_file(p).map_err(|err| {
            fail(
                ReadCode::Io,
                format!("cannot write `{}`: {err}", p.display()),
            )
        })?),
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
    let o = outcome.0.map_err(|m| fail(RunCode::Episode, m))?;
    if let Some(Err(m)) = outcome.1 {
        return Err(fail(RunCode::Board, m));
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

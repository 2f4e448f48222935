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
    s.push_str(&format!("\nUPDATE  {}\n", ex.update_text));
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
        let header = session.header(
            0,
            serde_json::json!({"sequence": sequence.display().to_string()}),
        );
        let w = contextflow::runtime::trace::create_file(path, &header)
            .map_err(|e| io_diag("write", path, e))?;
        let boxed: Box<dyn Write + Send> = Box::new(w.into_inner());
        session.set_trace(contextflow::runtime::trace::TraceWriter::resume(boxed));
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
    let src = contextflow::diag::SourceFile::read(&trace).map_err(|d| vec![d])?;
    let t = tr::read(&src).map_err(|d| vec![d])?;
    let report = replay::replay(&engine, &t, &trace.display().to_string())?;
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        ));
    } else {
        out(&replay::render(&report));
    }
    Ok(if report.changes.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

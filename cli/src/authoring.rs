//! The commands over the authored files: `check`, `table`, `decide`,
//! `follow`, `replay`.

use crate::error::{io_diag, out, CmdResult};
use contextflow::diag::render_all;
use contextflow::project::{self, Project};
use contextflow::Engine;
use contextflow::Workflow;
use std::path::PathBuf;
use std::process::ExitCode;

pub fn cmd_check(project: &Project, paths: &[PathBuf], json: bool) -> CmdResult {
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

pub fn cmd_table(project: &Project, rules: Option<PathBuf>, json: bool) -> CmdResult {
    let engine = project.engine(rules.as_deref())?;
    let t = &engine.table;
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(t).unwrap_or_default()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let mut s = t.render();
    for wdiag in &engine.warnings {
        s.push_str(&format!("\n{wdiag}"));
    }
    out(&s);
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_decide(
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
    let s = ex.render(&wf.name);
    out(&s);
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_follow(
    project: &Project,
    sequence: PathBuf,
    rules: Option<PathBuf>,
    trace: Option<PathBuf>,
    json: bool,
) -> CmdResult {
    use contextflow::runtime::{fixture, LoggingPort, Session};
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

pub fn cmd_replay(
    project: &Project,
    trace: PathBuf,
    rules: Option<PathBuf>,
    json: bool,
) -> CmdResult {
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

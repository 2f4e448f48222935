//! `instantiate` and `eval-instantiate`: instructions into contracts,
//! offline or through an LLM, and their measurement on FGR2R.

use crate::error::{out, CmdResult};
use contextflow::diag::{Diagnostic, ReadCode};
use contextflow::project::Project;
use std::process::ExitCode;

/// The instruction text, read from standard input for `-` (bounded).
pub fn instruction_text(arg: &str) -> Result<String, Vec<Diagnostic>> {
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
                ReadCode::Io,
                format!("cannot read the instruction from standard input: {e}"),
            )
            .in_file("<stdin>")
            .expected("UTF-8 text")]
        })?;
    if text.len() > max {
        let limit = contextflow::limits::bytes(max as u64);
        return Err(vec![Diagnostic::error(
            ReadCode::TooLarge,
            format!("the instruction on standard input is larger than {limit}"),
        )
        .in_file("<stdin>")
        .expected(format!("a route instruction of at most {limit}"))]);
    }
    Ok(text)
}

/// `--structured MODE`.
pub fn structured_arg(name: &str) -> Result<contextflow_llm::Structured, String> {
    contextflow_llm::Structured::parse(name).ok_or_else(|| {
        format!(
            "unknown mode `{name}`; expected one of {}",
            contextflow_llm::Structured::names()
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

#[allow(clippy::too_many_arguments)]
pub fn cmd_instantiate(
    project: &Project,
    instruction: &str,
    llm: Option<&str>,
    model: &str,
    timeout: u64,
    no_cache: bool,
    structured: contextflow_llm::Structured,
    json: bool,
) -> CmdResult {
    use contextflow_llm::{LlmConfig, LlmInstantiator, Source};
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let instruction = &instruction_text(instruction)?;
    let offline = contextflow::instantiate::OfflineInstantiator::new(&schema, &onto);
    let (dsl, source, workflow, clauses, reading) = match llm {
        None => {
            let out = offline.instantiate(instruction)?;
            (
                out.dsl,
                serde_json::json!({"kind": "offline"}),
                out.workflow,
                Some(out.clauses),
                None,
            )
        }
        Some(url) => {
            let mut cfg = LlmConfig::new(url, model);
            cfg.timeout = std::time::Duration::from_secs(timeout.max(1));
            if no_cache {
                cfg.cache_dir = None;
            }
            cfg.structured = structured;
            let llm = LlmInstantiator::new(cfg, &schema, &onto);
            let out = llm.instantiate(instruction, &offline);
            if let Source::Fallback { reason } = &out.source {
                eprintln!("note: fell back to the offline instantiator: {reason}");
            }
            let mut src = serde_json::to_value(&out.source).unwrap_or_default();
            src["structured"] = out.structured.name().into();
            let reading = out
                .reading
                .as_deref()
                .and_then(|r| serde_json::from_str::<serde_json::Value>(r).ok());
            (out.dsl, src, out.workflow, None, reading)
        }
    };
    if json {
        let mut v = serde_json::json!({ "source": source, "dsl": dsl, "clauses": clauses, "workflow": workflow });
        if let Some(r) = reading {
            v["reading"] = r;
        }
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).unwrap_or_default()
        ));
    } else {
        out(&dsl);
    }
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
pub fn cmd_eval_llm(
    project: &Project,
    data: &std::path::Path,
    url: &str,
    model: &str,
    (sample, offset): (usize, usize),
    timeout: u64,
    structured: contextflow_llm::Structured,
    json: bool,
) -> CmdResult {
    use contextflow::instantiate::{eval, OfflineInstantiator};
    use contextflow_llm::{evaluate_llm, LlmConfig, LlmInstantiator};
    let schema = project.schema()?;
    let onto = project.ontology()?;
    let all = eval::load(data).map_err(|d| vec![d])?;
    let step = (all.len() / sample.max(1)).max(1);
    let examples: Vec<eval::Example> = all
        .into_iter()
        .skip(offset % step)
        .step_by(step)
        .take(sample.max(1))
        .collect();
    let mut cfg = LlmConfig::new(url, model);
    cfg.timeout = std::time::Duration::from_secs(timeout.max(1));
    cfg.cache_dir = None;
    cfg.structured = structured;
    let llm = LlmInstantiator::new(cfg, &schema, &onto);
    let offline = OfflineInstantiator::new(&schema, &onto);
    let r = evaluate_llm(&examples, &llm, &offline, |done, total, secs| {
        eprintln!("  instruction {done}/{total}: {secs:.1} s")
    });
    if json {
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&r).unwrap_or_default()
        ));
    } else {
        let mut s = format!(
            "LLM path ({url}, model {model}, structured output: {}) on {} FGR2R instructions\n\n",
            r.structured, r.instructions
        );
        s.push_str("| outcome | count |\n|---|---:|\n");
        s.push_str(&format!(
            "| checked directly | {} |\n| checked after repair | {} |\n| fell back to offline | {} |\n| from the cache | {} |\n",
            r.direct, r.repaired, r.fallback, r.cached
        ));
        s.push_str("\n| instructions | path | boundary F1 (±1 word) | landmark recall |\n|---|---|---:|---:|\n");
        let row = |who: &str, n: &str, f1: f64, lr: f64| {
            format!("| {n} | {who} | {f1:.3} | {:.1}% |\n", 100.0 * lr)
        };
        let all = format!("all {}", r.instructions);
        let used = format!("the model's {}", r.direct + r.repaired + r.cached);
        s.push_str(&row(
            "LLM path (fallbacks included)",
            &all,
            r.boundary_f1,
            r.landmark_recall,
        ));
        s.push_str(&row(
            "offline instantiator",
            &all,
            r.boundary_f1_offline,
            r.landmark_recall_offline,
        ));
        s.push_str(&row(
            "the model's readings",
            &used,
            r.boundary_f1_model,
            r.landmark_recall_model,
        ));
        s.push_str(&row(
            "offline instantiator",
            &used,
            r.boundary_f1_offline_same,
            r.landmark_recall_offline_same,
        ));
        s.push_str(&format!(
            "\nseconds per instruction: median {:.1}, max {:.1}; tokens per instruction: prompt {:.0}, reply {:.0}\n",
            r.seconds_median, r.seconds_max, r.prompt_tokens_mean, r.completion_tokens_mean
        ));
        for reason in &r.fallback_reasons {
            s.push_str(&format!("  fallback: {reason}\n"));
        }
        out(&s);
    }
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_eval_instantiate(
    project: &Project,
    data: &std::path::Path,
    worst: bool,
    json: bool,
) -> CmdResult {
    use contextflow::instantiate::{eval, OfflineInstantiator};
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

//! Runs the paper's sink instruction in `sim/scenes/sink_demo.yaml` for the
//! alignment layer and the executor-driven baseline; writes the alignment
//! layer's decision trace and an SVG of both trajectories:
//! `cargo run -p contextflow-harness --example sink_episode -- SEED OUT_DIR`.

use contextflow::project::Project;
use contextflow_harness::{run_episode, Agent};
use contextflow_sim::render::{svg, Track};
use contextflow_sim::scene::ClassTable;
use std::path::PathBuf;

/// Prints a line; a closed pipe (`| head`) is not worth a panic.
fn say(line: String) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let out = PathBuf::from(
        args.get(2)
            .cloned()
            .unwrap_or_else(|| "target/sink-episode".into()),
    );
    std::fs::create_dir_all(&out)?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let engine = Project::locate(Some(&root))
        .engine(None)
        .map_err(|d| contextflow::diag::render_all(&d))?;
    let classes = ClassTable::embedded();
    let spec = contextflow_harness::sink_demo_spec(&root, &classes, seed)?;
    let header = contextflow_harness::trace_header(
        &engine,
        &spec.instruction,
        serde_json::json!({"scene": "sink_demo", "seed": seed, "agent": "contextflow"}),
    )?;
    let trace_path = out.join("contextflow.jsonl");
    let w = contextflow::runtime::trace::create_file(&trace_path, &header)?;
    let boxed: Box<dyn std::io::Write + Send> = Box::new(w.into_inner());
    let cf = run_episode(
        &engine,
        &classes,
        &spec,
        Agent::ContextFlow,
        Some(contextflow::runtime::trace::TraceWriter::resume(boxed)),
    )?;
    let ed = run_episode(&engine, &classes, &spec, Agent::ExecDriven, None)?;
    for (name, o) in [("contextflow", &cf), ("exec-driven", &ed)] {
        say(format!(
            "{name:12} {:?} NE {:.2} m, {} steps, updates {:?}",
            o.metrics.outcome, o.metrics.ne, o.metrics.steps, o.updates
        ));
    }
    let pic = svg(
        &spec.world,
        &[
            Track {
                points: &cf.path,
                colour: "#2c3e50",
                label: "contextflow",
                stopped: cf.stopped,
            },
            Track {
                points: &ed.path,
                colour: "#e67e22",
                label: "exec-driven",
                stopped: ed.stopped,
            },
        ],
        Some((spec.goal.x, spec.goal.y)),
    );
    std::fs::write(out.join("trajectories.svg"), pic)?;
    say(format!(
        "wrote {} and {}",
        trace_path.display(),
        out.join("trajectories.svg").display()
    ));
    Ok(())
}

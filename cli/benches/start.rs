//! `cargo bench -p contextflow-cli --bench start`: process start to first
//! decision — `contextflow decide` on the shipped sink example, the whole
//! command as a script calling it pays (exec, loading the project,
//! compiling and checking the table, reading the workflow and the packet,
//! deciding, printing). Median wall time of repeated runs; the machine is
//! shared, so the median, not the mean. `--bench load` in the engine
//! measures the loading alone.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

const SAMPLES: usize = 41;

fn median_ms(mut f: impl FnMut()) -> f64 {
    f();
    let mut xs: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    xs.sort_by(f64::total_cmp);
    xs[SAMPLES / 2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let examples = root.join("contracts/examples");
    let decide = |project_root: Option<&PathBuf>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_contextflow"));
        if let Some(r) = project_root {
            cmd.arg("--root").arg(r);
        }
        let st = cmd
            .arg("decide")
            .arg("--workflow")
            .arg(examples.join("sink_trace.cf"))
            .arg("--evidence")
            .arg(examples.join("evidence/sink_search_in_view.json"))
            // Away from the project, so no root is found by searching upwards.
            .current_dir(std::env::temp_dir())
            .env_remove("CONTEXTFLOW_ROOT")
            .stdout(Stdio::null())
            .status()
            .expect("contextflow runs");
        assert!(st.success(), "contextflow decide failed");
    };
    let version = median_ms(|| {
        let st = Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .arg("--version")
            .stdout(Stdio::null())
            .status()
            .expect("contextflow runs");
        assert!(st.success());
    });
    let embedded = median_ms(|| decide(None));
    let files = median_ms(|| decide(Some(&root)));
    println!("start: process start to first decision, median of {SAMPLES} runs\n");
    println!("| command | median ms |");
    println!("|---|---:|");
    println!("| `contextflow --version` (exec alone) | {version:.1} |");
    println!("| `contextflow decide` on the embedded defaults | {embedded:.1} |");
    println!("| `contextflow --root . decide` (the project's files) | {files:.1} |");
}

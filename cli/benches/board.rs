//! `cargo bench -p contextflow-cli --bench board`: how long a board of a
//! 500-step trace takes to open — reading and checking the trace, building
//! every step's view, drawing one step as text, writing the HTML page — and
//! how large the page is. Medians of repeated runs (the machine is shared).

use std::path::PathBuf;
use std::time::Instant;

const SAMPLES: usize = 9;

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
    let dir = std::env::temp_dir().join(format!("contextflow-board-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let trace = dir.join("long.jsonl");
    // Seed 1 of the demonstration runs the whole 500-step budget.
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args([
            "run",
            "--demo",
            "--seed",
            "1",
            "--trace",
            trace.to_str().unwrap(),
        ])
        .current_dir(&root)
        .output()
        .expect("contextflow runs");
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let engine = contextflow::project::Project::locate(Some(&root))
        .engine(None)
        .expect("engine");
    let read = || {
        contextflow::runtime::trace::read(&contextflow::diag::SourceFile::read(&trace).unwrap())
            .unwrap()
    };
    let t = read();
    let records = t.records.len();
    let bytes = std::fs::metadata(&trace).unwrap().len();
    let read_ms = median_ms(|| {
        std::hint::black_box(read());
    });
    let view_ms = median_ms(|| {
        std::hint::black_box(contextflow::runtime::board(&engine, &t, "long").unwrap());
    });
    let page = dir.join("long.html");
    let report_ms = median_ms(|| {
        let st = std::process::Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .args([
                "report",
                trace.to_str().unwrap(),
                "-o",
                page.to_str().unwrap(),
            ])
            .current_dir(&root)
            .output()
            .unwrap();
        assert!(st.status.success());
    });
    let board_ms = median_ms(|| {
        let st = std::process::Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .args(["board", trace.to_str().unwrap(), "--plain", "--step", "250"])
            .current_dir(&root)
            .output()
            .unwrap();
        assert!(st.status.success());
    });
    let html = std::fs::metadata(&page).unwrap().len();
    println!("trace: {records} records, {:.1} MB", bytes as f64 / 1e6);
    println!("| what | median ms |\n|---|---:|");
    println!("| read + check the trace | {read_ms:.1} |");
    println!("| build every step's view | {view_ms:.1} |");
    println!("| `contextflow board TRACE --plain --step 250` (whole process) | {board_ms:.1} |");
    println!("| `contextflow report TRACE -o page.html` (whole process) | {report_ms:.1} |");
    println!("HTML page: {:.2} MB", html as f64 / 1e6);
}

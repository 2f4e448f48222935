//! `cargo bench --bench step`: the whole per-step path of the runtime for a
//! six-stage workflow — monitor update (anchor tracking, fitness, memory,
//! packet), factors, decision, planner — and the memory one running episode
//! holds. Medians of batched samples; the trace is off (it is I/O, measured
//! separately below).

use contextflow::project::Project;
use contextflow::runtime::MonitorConfig;
use contextflow::runtime::{Detection, Observation};
use contextflow::runtime::{ExecStatus, ExecutorReport, LoggingPort};
use contextflow::runtime::{Session, SessionConfig};
use contextflow::Workflow;
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::Instant;

/// Counts live heap bytes, to measure memory per running episode.
struct Counting;
static LIVE: AtomicIsize = AtomicIsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static ALLOC: Counting = Counting;

/// A plausible 500-step observation stream through the six stages.
fn observations(engine: &contextflow::Engine) -> Vec<(Observation, ExecutorReport)> {
    let l = |s: &str| engine.ontology.lookup(s).expect("label");
    (0..500u32)
        .map(|t| {
            let phase = t / 80;
            let (region, seen): (&str, Vec<(&str, f64)>) = match phase {
                0 => (
                    "bedroom",
                    vec![("door", 3.0 - t as f64 * 0.03), ("bed", 2.0)],
                ),
                1 => (
                    "hallway",
                    vec![("stairs", 6.0 - (t - 80) as f64 * 0.06), ("painting", 3.0)],
                ),
                2 => (
                    "hallway",
                    vec![("archway", 5.0 - (t - 160) as f64 * 0.05), ("stairs", 4.0)],
                ),
                3 => (
                    "kitchen",
                    vec![("counter", 4.0 - (t - 240) as f64 * 0.04), ("table", 3.0)],
                ),
                _ => (
                    "kitchen",
                    vec![
                        ("fridge", (6.0 - (t - 320) as f64 * 0.04).max(0.4)),
                        ("counter", 2.5),
                        ("stove", 3.0),
                    ],
                ),
            };
            let obs = Observation {
                detections: seen
                    .iter()
                    .enumerate()
                    .map(|(i, (n, d))| Detection {
                        label: l(n),
                        distance: *d,
                        bearing: 10.0 * i as f64,
                        confidence: 0.85,
                    })
                    .collect(),
                region: Some(l(region)),
                // A walk at 0.25 m a step, as the houses' odometry reports it:
                // the place tracker keeps the trail and matches revisits.
                position: Some([0.25 * t as f64, 0.0]),
                summary: String::new(),
            };
            let rep = ExecutorReport {
                status: ExecStatus::Running,
                progress: (t % 80) as f64 / 80.0,
                confidence: 0.8,
                recovering: false,
            };
            (obs, rep)
        })
        .collect()
}

fn main() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let engine = Project::locate(Some(&root))
        .engine(None)
        .expect("default rules");
    let wf = Workflow::load(
        &root.join("contracts/examples/kitchen_route.cf"),
        &engine.schema,
        &engine.ontology,
    )
    .expect("workflow");
    let stream = observations(&engine);
    let cfg = SessionConfig {
        monitor: MonitorConfig {
            latency: 1,
            ..MonitorConfig::default()
        },
        threaded: false,
    };

    // Per-step time: run whole 500-step episodes, divide by steps taken.
    let trace_file =
        std::env::temp_dir().join(format!("cf-step-bench-{}.jsonl", std::process::id()));
    // Where the trace goes: nowhere, serialised and dropped, or a file.
    #[derive(Clone, Copy, PartialEq)]
    enum Trace {
        Off,
        Serialised,
        File,
    }
    let episode = |threaded: bool, trace: Trace| -> (f64, usize) {
        let cfg = SessionConfig { threaded, ..cfg };
        let mut s =
            Session::new(&engine, wf.clone(), LoggingPort::default(), cfg).expect("session");
        match trace {
            Trace::Off => {}
            Trace::Serialised => s
                .record_to(Box::new(std::io::sink()), serde_json::Value::Null)
                .expect("header"),
            Trace::File => s
                .record_to(
                    contextflow::runtime::trace::create_file(&trace_file).expect("trace file"),
                    serde_json::Value::Null,
                )
                .expect("header"),
        }
        let t0 = Instant::now();
        let mut n = 0;
        for (t, (obs, rep)) in stream.iter().enumerate() {
            s.port.report = *rep;
            let o = s.step(t as u32, Some(obs.clone())).expect("step");
            n += 1;
            if black_box(o.stop) {
                break;
            }
        }
        let ns = t0.elapsed().as_nanos() as f64 / n as f64;
        black_box(s.finish());
        (ns, n)
    };
    let median_of = |runs: usize, threaded: bool, trace: Trace| {
        let mut v: Vec<f64> = (0..runs).map(|_| episode(threaded, trace).0).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let steps_taken = episode(false, Trace::Off).1;
    let median = median_of(31, false, Trace::Off);
    let threaded_median = median_of(11, true, Trace::Off);
    let traced_median = median_of(31, false, Trace::Serialised);
    let file_median = median_of(31, false, Trace::File);
    let trace_bytes = std::fs::metadata(&trace_file).map(|m| m.len()).unwrap_or(0);
    std::fs::remove_file(&trace_file).ok();

    // Memory held by one running episode after every step of the stream.
    let before = LIVE.load(Ordering::Relaxed);
    let mut s = Session::new(&engine, wf.clone(), LoggingPort::default(), cfg).expect("session");
    let mut peak = 0isize;
    for (t, (obs, rep)) in stream.iter().enumerate() {
        s.port.report = *rep;
        let o = s.step(t as u32, Some(obs.clone())).expect("step");
        peak = peak.max(LIVE.load(Ordering::Relaxed) - before);
        if o.stop {
            break;
        }
    }
    let held = LIVE.load(Ordering::Relaxed) - before;
    let stages_done = s
        .planner
        .workflow
        .stages
        .iter()
        .filter(|st| st.status.is_complete())
        .count();
    black_box(&s);

    println!("step: six-stage workflow (kitchen_route), default rules, {steps_taken} steps per episode, latency 1");
    println!("stages completed in the benchmark stream: {stages_done} of 6\n");
    println!("| path | median ns/step |");
    println!("|---|---:|");
    println!("| monitor + factors + decision + planner (inline monitor) | {median:.0} |");
    println!(
        "| the same, monitor on its own thread | {:.0} |",
        threaded_median
    );
    println!(
        "| inline, with the decision trace serialised | {:.0} |",
        traced_median
    );
    println!(
        "| inline, with the trace written to a file (one write + flush per record) | {:.0} |",
        file_median
    );
    println!(
        "\ntrace cost: {:.1}x the step serialised, {:.1}x written to a file ({:.1} KiB for {steps_taken} records, {:.0} bytes a record)",
        traced_median / median,
        file_median / median,
        trace_bytes as f64 / 1024.0,
        trace_bytes as f64 / steps_taken as f64
    );
    println!(
        "\nmemory per running episode: {:.1} KiB held after the episode, {:.1} KiB peak",
        held as f64 / 1024.0,
        peak as f64 / 1024.0
    );
}

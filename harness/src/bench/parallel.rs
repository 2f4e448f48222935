//! Running jobs on a fixed pool of workers, results in job order, with a
//! progress line on stderr.

use rayon::prelude::*;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Runs `f` on every job on `threads` workers, with a progress line on
/// stderr when asked (`runs` in all; `f` calls its second argument after
/// each); results come back in job order.
pub(crate) fn run_parallel<J: Sync, R: Send>(
    jobs: &[J],
    runs: usize,
    threads: usize,
    show_progress: bool,
    f: impl Fn(&J, &dyn Fn()) -> Result<R, String> + Sync,
) -> Result<Vec<R>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    let done = AtomicUsize::new(0);
    let finished = AtomicBool::new(false);
    let started = Instant::now();
    std::thread::scope(|scope| {
        if show_progress {
            scope.spawn(|| progress(&done, &finished, runs, started));
        }
        let r = pool.install(|| {
            jobs.par_iter()
                .map(|j| {
                    f(j, &|| {
                        done.fetch_add(1, Ordering::Relaxed);
                    })
                })
                .collect::<Result<Vec<_>, String>>()
        });
        finished.store(true, Ordering::Relaxed);
        r
    })
}

fn progress(done: &AtomicUsize, finished: &AtomicBool, total: usize, started: Instant) {
    let tty = std::io::stderr().is_terminal();
    let mut last_logged = 0usize;
    loop {
        let finished_now = finished.load(Ordering::Relaxed);
        let d = done.load(Ordering::Relaxed);
        let secs = started.elapsed().as_secs_f64().max(1e-3);
        let rate = d as f64 / secs;
        let eta = if rate > 0.0 {
            (total - d) as f64 / rate
        } else {
            f64::NAN
        };
        if tty {
            let width = 30;
            let filled = (d * width).checked_div(total).unwrap_or(width);
            eprint!(
                "\r[{}{}] {d}/{total} runs  {rate:.1}/s  ETA {eta:.0}s ",
                "#".repeat(filled),
                " ".repeat(width - filled)
            );
        } else if d * 10 >= (last_logged + 1) * total || finished_now {
            // Pipes and logs get a line per tenth, not a redrawn bar.
            last_logged = (d * 10).checked_div(total).unwrap_or(10);
            eprintln!("{d}/{total} runs  {rate:.1}/s");
        }
        if finished_now {
            if tty {
                eprintln!();
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

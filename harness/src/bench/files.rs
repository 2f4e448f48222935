//! The benchmark's output files, and `merge`: the same tables rebuilt from
//! the results of several runs or shards.

use super::*;

/// A benchmark's three files: `tables.md`, `bench.json` (the whole report)
/// and `episodes.jsonl` (one result per line).
pub(crate) fn write_outputs<R: Serialize, E: Serialize>(
    out: &Path,
    markdown: &str,
    report: &R,
    episodes: &[E],
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let write = |name: &str, text: String| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    write("tables.md", markdown.to_string())?;
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    write("bench.json", json + "\n")?;
    let mut lines = String::new();
    for r in episodes {
        lines.push_str(&serde_json::to_string(r).map_err(|e| e.to_string())?);
        lines.push('\n');
    }
    write("episodes.jsonl", lines)
}

/// Reads the `episodes.jsonl` of each shard directory.
pub fn read_results(dirs: &[PathBuf]) -> Result<Vec<EpisodeResult>, String> {
    let mut all = vec![];
    for d in dirs {
        let p = d.join("episodes.jsonl");
        let text = std::fs::read_to_string(&p).map_err(|e| {
            format!(
                "cannot read {}: {e} (expected a directory written by `contextflow bench --out`)",
                p.display()
            )
        })?;
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: EpisodeResult = serde_json::from_str(line).map_err(|e| {
                format!(
                    "{}:{}:{}: {e}; expected one episode result per line",
                    p.display(),
                    k + 1,
                    e.column()
                )
            })?;
            all.push(r);
        }
    }
    Ok(all)
}

/// Joins shard outputs into one report (the same as an unsharded run's).
pub fn merge(dirs: &[PathBuf]) -> Result<Report, String> {
    aggregate(read_results(dirs)?)
}

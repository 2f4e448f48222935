//! The benchmark's tables as Markdown, in the paper's column order.

use super::*;

fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn pct_spread(s: Option<&Spread>) -> String {
    s.map(|s| format!("{:.1} ± {:.1}%", 100.0 * s.mean, 100.0 * s.sd))
        .unwrap_or_else(|| "–".into())
}

fn num_spread(s: Option<&Spread>) -> String {
    s.map(|s| format!("{:.2} ± {:.2}", s.mean, s.sd))
        .unwrap_or_else(|| "–".into())
}

/// The paper's columns: the native table (navigation and termination
/// diagnostics) and the stress table (aggregate and within-type SR).
pub fn columns(split: &str) -> &'static [&'static str] {
    if split == "stress" {
        &[
            "SR ↑",
            "SPL ↑",
            "OSR ↑",
            "NE ↓",
            "Progress ↑",
            "Unsupp. handoff ↓",
            "Unsupp. stop ↓",
            "Handoff ↑",
            "Promotion ↑",
            "Repair ↑",
            "Exec.-ctx. ↑",
        ]
    } else {
        &[
            "SR ↑",
            "OSR ↑",
            "SPL ↑",
            "NE ↓",
            "Avg. steps",
            "Wrong stop",
            "Early stop",
            "Budget",
            "End SR (no STOP)",
            "Unsupp. handoff ↓",
            "Unsupp. stop ↓",
        ]
    }
}

/// Diagnostic types in the stress table's column order.
const TYPE_COLUMNS: [&str; 4] = ["handoff", "promotion", "repair", "executor_context"];

impl SetTable {
    /// One agent's cells under [`columns`].
    pub fn cells(&self, r: &AgentRow) -> Vec<String> {
        let m = &r.summary;
        if self.split == "stress" {
            let mut c = vec![
                pct(m.sr),
                pct(m.spl),
                pct(m.osr),
                format!("{:.2}", m.ne),
                pct(m.progress),
                pct(r.support.rate()),
                pct(r.support.stop_rate()),
            ];
            c.extend(TYPE_COLUMNS.iter().map(|k| {
                r.within_type
                    .get(*k)
                    .map(|x| pct(*x))
                    .unwrap_or_else(|| "–".into())
            }));
            c
        } else {
            vec![
                pct(m.sr),
                pct(m.osr),
                pct(m.spl),
                format!("{:.2}", m.ne),
                format!("{:.2}", m.steps),
                pct(m.wrong_stop),
                pct(m.early_stop),
                pct(m.budget),
                pct(m.end_sr),
                pct(r.support.rate()),
                pct(r.support.stop_rate()),
            ]
        }
    }
}

impl SpreadRow {
    /// Mean ± sd cells under [`columns`] of `split`.
    pub fn cells(&self, split: &str) -> Vec<String> {
        let f = |k: &str| self.figures.get(k);
        if split == "stress" {
            let mut c = vec![
                pct_spread(f("sr")),
                pct_spread(f("spl")),
                pct_spread(f("osr")),
                num_spread(f("ne")),
                pct_spread(f("progress")),
                pct_spread(f("unsupported_handoff")),
                pct_spread(f("unsupported_stop")),
            ];
            c.extend(
                TYPE_COLUMNS
                    .iter()
                    .map(|k| pct_spread(f(&format!("sr_{k}")))),
            );
            c
        } else {
            vec![
                pct_spread(f("sr")),
                pct_spread(f("osr")),
                pct_spread(f("spl")),
                num_spread(f("ne")),
                num_spread(f("steps")),
                pct_spread(f("wrong_stop")),
                pct_spread(f("early_stop")),
                pct_spread(f("budget")),
                pct_spread(f("end_sr")),
                pct_spread(f("unsupported_handoff")),
                pct_spread(f("unsupported_stop")),
            ]
        }
    }
}

fn markdown_table(split: &str, rows: impl Iterator<Item = (Agent, Vec<String>)>) -> String {
    let cols = columns(split);
    let mut s = format!(
        "| Method | {} |\n|---|{}\n",
        cols.join(" | "),
        "---|".repeat(cols.len())
    );
    for (agent, cells) in rows {
        s.push_str(&format!("| {} | {} |\n", agent.name(), cells.join(" | ")));
    }
    s.push('\n');
    s
}

impl Report {
    /// The paper's two tables per set (and the spread over sets) as Markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        for t in &self.tables {
            let n = t.rows.first().map(|r| r.summary.episodes).unwrap_or(0);
            s.push_str(&format!(
                "### {} split, {} ({n} episodes)\n\n",
                t.split, t.set
            ));
            s.push_str(&markdown_table(
                &t.split,
                t.rows.iter().map(|r| (r.agent, t.cells(r))),
            ));
        }
        for sp in &self.spread {
            let (sets, eps) = sp
                .rows
                .first()
                .map(|r| (r.sets, r.episodes))
                .unwrap_or((0, 0));
            s.push_str(&format!(
                "### {} split, mean ± sd over {sets} sets ({eps} episodes per agent)\n\n",
                sp.split
            ));
            s.push_str(&markdown_table(
                &sp.split,
                sp.rows.iter().map(|r| (r.agent, r.cells(&sp.split))),
            ));
        }
        if !self.leads.is_empty() {
            s.push_str("### contextflow against the baselines, paired on the same episodes\n\n");
            s.push_str(&super::leads_markdown(&self.leads));
        }
        s
    }

    /// Writes `tables.md`, `bench.json` and `episodes.jsonl` under `out`.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        write_outputs(out, &self.markdown(), self, &self.episodes)
    }
}

//! The fault study's report: SR, SPL and nDTW per fault rate and agent, the
//! layer's paired leads, and the curves as an SVG figure.

use crate::agents::Agent;
use crate::faults::detector::{self, DetectorTable};
use crate::r2r::R2rResult;
use contextflow_sim::graph::executors::Fault;
use contextflow_sim::graph::metrics::{summarise, GraphMetrics, GraphSummary};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

pub const FORMAT: &str = "contextflow-r2r-faults/1";

/// The reliability of the study's followers, calibrated on the train
/// split's first 2,000 instructions over the whole sweep (0, 10, 20, 30 and
/// 50% pooled, so it is no function of the rate a run uses): 85.0% of the
/// claims exec-driven's followers made were true, and they walked on past a
/// stretch's end about one step in ten (`scripts/reliability.py`; an
/// executor is as reliable as its weaker kind of report). The followers
/// stand in under the names of the executors they replace, so the study's
/// world declares it for every executor.
pub const FOLLOWER_RELIABILITY: f64 = 0.85;

/// The study's belief: the R2R world's, with the followers' reliability.
pub fn study_belief(
    mut world: contextflow::runtime::BeliefConfig,
    schema: &contextflow::lang::Schema,
) -> contextflow::runtime::BeliefConfig {
    for e in &schema.executors {
        world
            .reliability
            .entry(e.name.clone())
            .or_insert(FOLLOWER_RELIABILITY);
    }
    world
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyRow {
    pub rate: f64,
    pub agent: Agent,
    pub summary: GraphSummary,
    /// Faults the followers committed, per instruction.
    pub faults_per_instruction: f64,
}

/// SR of one agent's runs at one rate, grouped by the faults the run met:
/// `none` (every report true: what the agent's own overrides cost), one
/// fault of a kind ([`Fault::KINDS`]), or `several`. Each agent draws its own
/// faults (a stage it restarts is a new run of the follower, with a new
/// draw), so the groups are the agent's, not shared episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultGroup {
    pub rate: f64,
    pub agent: Agent,
    pub met: String,
    pub episodes: usize,
    pub sr: f64,
}

/// The groups of [`FaultGroup::met`], in the order the report lists them.
fn fault_groups() -> impl Iterator<Item = &'static str> {
    std::iter::once("none")
        .chain(Fault::KINDS)
        .chain(std::iter::once("several"))
}

/// The group of a run that committed `faults`, as [`FaultGroup::met`] names it.
fn group_of(faults: &[String]) -> &str {
    match faults {
        [] => "none",
        [one] => one,
        _ => "several",
    }
}

/// The layer's SR minus another agent's on the same instructions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyLead {
    pub rate: f64,
    pub over: Agent,
    pub lead: f64,
    /// Standard error of the paired difference.
    pub se: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultStudy {
    pub format: &'static str,
    pub split: String,
    pub instructions: usize,
    pub buildings: usize,
    pub rates: Vec<f64>,
    pub agents: Vec<Agent>,
    pub rows: Vec<StudyRow>,
    pub leads: Vec<StudyLead>,
    /// SR by the faults each run met, at every rate above 0.
    pub by_fault: Vec<FaultGroup>,
    /// Each agent as a detector of the followers' faults, at every rate.
    pub detector: Vec<DetectorTable>,
}

/// Paired SR difference of `a` over `b` on the instructions both ran.
fn paired(a: &[&R2rResult], b: &[&R2rResult]) -> Option<(f64, f64)> {
    let diffs: Vec<f64> = a
        .iter()
        .filter_map(|x| {
            let y = b.iter().find(|y| y.index == x.index)?;
            Some(x.metrics.success as u8 as f64 - y.metrics.success as u8 as f64)
        })
        .collect();
    let n = diffs.len();
    if n < 2 {
        return None;
    }
    let mean = diffs.iter().sum::<f64>() / n as f64;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    Some((mean, (var / n as f64).sqrt()))
}

impl FaultStudy {
    /// `runs`: each rate with its results (all agents, same instructions).
    pub fn new(
        split: &str,
        instructions: usize,
        buildings: usize,
        runs: &[(f64, Vec<R2rResult>)],
    ) -> FaultStudy {
        let mut agents: Vec<Agent> = runs
            .iter()
            .flat_map(|(_, rs)| rs.iter().map(|r| r.agent))
            .collect();
        agents.sort();
        agents.dedup();
        let (mut rows, mut leads, mut by_fault, mut detector) = (vec![], vec![], vec![], vec![]);
        for (rate, results) in runs {
            let of =
                |a: Agent| -> Vec<&R2rResult> { results.iter().filter(|r| r.agent == a).collect() };
            for &agent in &agents {
                let rs = of(agent);
                let ms: Vec<GraphMetrics> = rs.iter().map(|r| r.metrics).collect();
                let committed: usize = rs.iter().map(|r| r.faults.len()).sum();
                detector.push(detector::table(
                    *rate,
                    agent,
                    rs.iter().filter_map(|r| r.detection.as_ref()),
                ));
                rows.push(StudyRow {
                    rate: *rate,
                    agent,
                    summary: summarise(&ms),
                    faults_per_instruction: committed as f64 / rs.len().max(1) as f64,
                });
                if *rate > 0.0 {
                    for met in fault_groups() {
                        let group: Vec<_> =
                            rs.iter().filter(|r| group_of(&r.faults) == met).collect();
                        let won = group.iter().filter(|r| r.metrics.success).count();
                        by_fault.push(FaultGroup {
                            rate: *rate,
                            agent,
                            met: met.to_string(),
                            episodes: group.len(),
                            sr: won as f64 / group.len().max(1) as f64,
                        });
                    }
                }
            }
            let layer = of(Agent::ContextFlow);
            for over in agents.iter().copied().filter(|&a| a != Agent::ContextFlow) {
                if let Some((lead, se)) = paired(&layer, &of(over)) {
                    leads.push(StudyLead {
                        rate: *rate,
                        over,
                        lead,
                        se,
                    });
                }
            }
        }
        FaultStudy {
            format: FORMAT,
            split: split.to_string(),
            instructions,
            buildings,
            rates: runs.iter().map(|(r, _)| *r).collect(),
            agents,
            rows,
            leads,
            by_fault,
            detector,
        }
    }

    fn row(&self, rate: f64, agent: Agent) -> Option<&StudyRow> {
        self.rows
            .iter()
            .find(|r| r.rate == rate && r.agent == agent)
    }

    pub fn markdown(&self) -> String {
        let mut s = format!(
            "### Fault study: R2R {} ({} instructions, {} buildings)\n\n\
             Each stage's first executor follows the human-annotated route (FGR2R) and, at the\n\
             rate, commits one executor failure (short, overshoot, wrong branch, stall, false\n\
             failure); the agents are not told which.\n\n",
            self.split, self.instructions, self.buildings
        );
        let rate_head: String = self
            .rates
            .iter()
            .map(|r| format!(" {:.0}% |", 100.0 * r))
            .collect();
        let last = self.rates.last().copied();
        let first = self.rates.first().copied();
        type Pick = fn(&GraphSummary) -> f64;
        let metrics: [(&str, Pick); 3] =
            [("SR", |m| m.sr), ("SPL", |m| m.spl), ("nDTW", |m| m.ndtw)];
        for (name, pick) in metrics {
            let _ = write!(
                s,
                "#### {name} by fault rate\n\n| Method |{rate_head} Drop |\n|---|{}---|\n",
                "---|".repeat(self.rates.len())
            );
            for &a in &self.agents {
                let _ = write!(s, "| {} |", a.name());
                for &r in &self.rates {
                    let cell = self
                        .row(r, a)
                        .map(|x| format!("{:.1}%", 100.0 * pick(&x.summary)))
                        .unwrap_or_else(|| "–".into());
                    let _ = write!(s, " {cell} |");
                }
                let drop = match (first, last) {
                    (Some(f), Some(l)) if f != l => {
                        self.row(f, a).zip(self.row(l, a)).map(|(x, y)| {
                            format!("{:.1} pts", 100.0 * (pick(&x.summary) - pick(&y.summary)))
                        })
                    }
                    _ => None,
                };
                let _ = writeln!(s, " {} |", drop.unwrap_or_else(|| "–".into()));
            }
            s.push('\n');
        }
        if !self.leads.is_empty() {
            let _ = write!(
                s,
                "#### The layer's SR lead, paired (± standard error)\n\n| Over |{rate_head}\n|---|{}\n",
                "---|".repeat(self.rates.len())
            );
            for &o in self.agents.iter().filter(|&&a| a != Agent::ContextFlow) {
                let _ = write!(s, "| {} |", o.name());
                for &r in &self.rates {
                    let cell = self
                        .leads
                        .iter()
                        .find(|l| l.over == o && l.rate == r)
                        .map(|l| format!("{:+.1} ± {:.1}", 100.0 * l.lead, 100.0 * l.se))
                        .unwrap_or_else(|| "–".into());
                    let _ = write!(s, " {cell} |");
                }
                s.push('\n');
            }
            s.push('\n');
        }
        for &r in self.rates.iter().filter(|&&r| r > 0.0) {
            let _ = write!(
                s,
                "#### SR at {:.0}% by the faults a run met (runs)\n\n\
                 `none`: every report was true, so the gap to 100% is what the agent's own \
                 decisions cost; a kind: that one fault and no other.\n\n| Met |",
                100.0 * r
            );
            for a in &self.agents {
                let _ = write!(s, " {} |", a.name());
            }
            let _ = writeln!(s, "\n|---|{}", "---|".repeat(self.agents.len()));
            for met in fault_groups() {
                let _ = write!(s, "| {met} |");
                for &a in &self.agents {
                    let cell = self
                        .by_fault
                        .iter()
                        .find(|g| g.rate == r && g.agent == a && g.met == met)
                        .filter(|g| g.episodes > 0)
                        .map(|g| format!("{:.1}% ({})", 100.0 * g.sr, g.episodes))
                        .unwrap_or_else(|| "–".into());
                    let _ = write!(s, " {cell} |");
                }
                s.push('\n');
            }
            s.push('\n');
        }
        let _ = write!(
            s,
            "Faults committed per instruction (contextflow / exec-driven):"
        );
        for &r in &self.rates {
            let f = |a| self.row(r, a).map_or(0.0, |x| x.faults_per_instruction);
            let _ = write!(
                s,
                " {:.0}%: {:.2} / {:.2};",
                100.0 * r,
                f(Agent::ContextFlow),
                f(Agent::ExecDriven)
            );
        }
        s.pop();
        s.push_str(".\n\n");
        s.push_str(&detector::markdown(&self.detector));
        s
    }

    /// SR, SPL and nDTW against the fault rate, one line per agent.
    pub fn svg(&self) -> String {
        const PANEL: f64 = 260.0;
        const GAP: f64 = 60.0;
        const TOP: f64 = 40.0;
        const LEFT: f64 = 50.0;
        const HEIGHT: f64 = 200.0;
        let legend_h = 18.0 * self.agents.len() as f64;
        let width = LEFT + 3.0 * PANEL + 2.0 * GAP + 170.0;
        let height = TOP + HEIGHT + 60.0;
        let max_rate = self.rates.iter().copied().fold(0.0, f64::max).max(0.1);
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{:.0}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
            height.max(TOP + legend_h + 20.0)
        );
        type Pick = fn(&GraphSummary) -> f64;
        let panels: [(&str, Pick); 3] =
            [("SR", |m| m.sr), ("SPL", |m| m.spl), ("nDTW", |m| m.ndtw)];
        for (p, (name, pick)) in panels.iter().enumerate() {
            let x0 = LEFT + p as f64 * (PANEL + GAP);
            let x = |r: f64| x0 + r / max_rate * PANEL;
            let y = |v: f64| TOP + HEIGHT - v * HEIGHT;
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-weight=\"bold\">{name}</text>",
                x0 + PANEL / 2.0,
                TOP - 15.0
            );
            for tick in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let _ = writeln!(
                    s,
                    "<line x1=\"{x0:.1}\" x2=\"{:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{:.0}%</text>",
                    x0 + PANEL,
                    y(tick),
                    y(tick),
                    x0 - 5.0,
                    y(tick) + 4.0,
                    100.0 * tick
                );
            }
            for &r in &self.rates {
                let _ = writeln!(
                    s,
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{:.0}%</text>",
                    x(r),
                    TOP + HEIGHT + 16.0,
                    100.0 * r
                );
            }
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">fault rate</text>",
                x0 + PANEL / 2.0,
                TOP + HEIGHT + 34.0
            );
            for (i, &a) in self.agents.iter().enumerate() {
                let points: Vec<String> = self
                    .rates
                    .iter()
                    .filter_map(|&r| self.row(r, a).map(|row| (r, pick(&row.summary))))
                    .map(|(r, v)| format!("{:.1},{:.1}", x(r), y(v)))
                    .collect();
                let (colour, dash) = style(a, i);
                let _ = writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"{}\"{dash}/>",
                    points.join(" "),
                    if a == Agent::ContextFlow { "3" } else { "1.5" }
                );
            }
        }
        let lx = LEFT + 3.0 * PANEL + 2.0 * GAP + 10.0;
        for (i, &a) in self.agents.iter().enumerate() {
            let (colour, dash) = style(a, i);
            let ly = TOP + 18.0 * i as f64;
            let _ = writeln!(
                s,
                "<line x1=\"{lx:.1}\" x2=\"{:.1}\" y1=\"{ly:.1}\" y2=\"{ly:.1}\" stroke=\"{colour}\" stroke-width=\"2\"{dash}/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                lx + 24.0,
                lx + 30.0,
                ly + 4.0,
                a.name()
            );
        }
        s.push_str("</svg>\n");
        s
    }

    /// Writes `faults.md`, `faults.json` and `faults.svg` under `out`.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        std::fs::create_dir_all(out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let json = serde_json::to_string_pretty(self).map_err(|e| e.to_string())? + "\n";
        for (name, text) in [
            ("faults.md", self.markdown()),
            ("faults.json", json),
            ("faults.svg", self.svg()),
        ] {
            let p = out.join(name);
            std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        }
        Ok(())
    }
}

/// The layer in bold blue, the baselines dashed, the ablations thin.
fn style(a: Agent, i: usize) -> (&'static str, &'static str) {
    const ABLATION: [&str; 4] = ["#2ca02c", "#9467bd", "#8c564b", "#e377c2"];
    match a {
        Agent::ContextFlow => ("#1f77b4", ""),
        Agent::ExecDriven => ("#d62728", " stroke-dasharray=\"6 3\""),
        Agent::FullReplan => ("#ff7f0e", " stroke-dasharray=\"6 3\""),
        _ => (ABLATION[i % ABLATION.len()], ""),
    }
}

//! The layer as the detector it is meant to be: every report a follower
//! made, judged against its truth (it was true, or which fault made it),
//! and what the agent did with it; and every follower the agent cut short
//! on its own evidence while it still walked, by where it stood against
//! its stretch's end. The study knows both truths; no agent does.

use super::{DetectorLog, LoggedCut, LoggedReport, PortEvent};
use crate::agents::Agent;
use contextflow_sim::executors::Status;
use contextflow_sim::graph::executors::Fault;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One executor report as the detector tables count it: whether it was
/// true (`true`) or which fault made it, what it said (`succeeded`,
/// `failed`, `blocked`), and what the agent did next ([`Response`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct JudgedReport {
    pub truth: String,
    pub status: String,
    pub response: String,
}

/// A follower cut short by the agent's own decision while it still walked:
/// its truth (`true` or the fault it was committing), where it stood
/// against its stretch's end ([`Timing`]) and what the agent did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct JudgedCut {
    pub truth: String,
    pub timing: String,
    /// Viewpoints its follower still had to go on its stretch (negative
    /// past the end; none off the stretch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_go: Option<i64>,
    pub response: String,
}

/// An episode's reports and cuts, judged.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Detection {
    pub reports: Vec<JudgedReport>,
    pub cuts: Vec<JudgedCut>,
    /// Stretches the followers were started on (the stages they carried).
    pub stages: usize,
}

/// What an agent did with a report or to a walking executor, in one
/// vocabulary for the layer's updates and the baselines' moves.
pub struct Response;

impl Response {
    /// The responses, in the order the tables list them.
    pub const ALL: [&'static str; 7] = [
        "advance", "refine", "retry", "transfer", "repair", "stop", "hold",
    ];

    /// The response an update (the layer's kind, or a baseline's move)
    /// stands for.
    fn of_update(name: &str) -> &'static str {
        match name {
            "promote" | "complete" | "handoff" => "advance",
            "refine" => "refine",
            "retry" => "retry",
            "transfer" | "next_carrier" => "transfer",
            "repair" | "replan" => "repair",
            "give_up" => "stop",
            _ => "hold",
        }
    }

    /// The response a port event stands for, where no update says more.
    fn of_event(event: PortEvent, status: Status, arrived: bool) -> &'static str {
        match event {
            PortEvent::StartedElsewhere => "advance",
            PortEvent::StartedOther => "transfer",
            PortEvent::Restarted => "retry",
            PortEvent::Stopped if status == Status::Succeeded && arrived => "advance",
            PortEvent::Stopped => "stop",
        }
    }
}

/// Where a follower cut short stood against its stretch's end.
pub struct Timing;

impl Timing {
    pub const ALL: [&'static str; 4] = ["early", "on-time", "late", "off-route"];

    fn of(to_go: Option<i64>) -> &'static str {
        match to_go {
            Some(n) if n > 0 => "early",
            Some(0) => "on-time",
            Some(_) => "late",
            None => "off-route",
        }
    }
}

fn truth_of(fault: Option<Fault>) -> String {
    fault.map_or("true", Fault::kind).to_string()
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Succeeded => "succeeded",
        Status::Failed => "failed",
        Status::Blocked => "blocked",
        Status::Running => "running",
        Status::Idle => "idle",
    }
}

/// Judges an episode's log against the agent's updates (`(lap, kind)`, as
/// [`crate::episode::Drive`] lists them). An aligned agent decides on an
/// ended report at the next lap (it decides before its executor acts); a
/// baseline in the same lap, after the act. The response to a report is
/// the first update from then until the port event that closed it, else
/// what that event was; a report no update and no event answered was held.
pub fn judge(
    log: &DetectorLog,
    updates: &[(u32, String)],
    aligned: bool,
    arrived: bool,
    stages: usize,
) -> Detection {
    let first_update = |from: u32, to: Option<u32>| {
        updates
            .iter()
            .find(|(s, _)| *s >= from && to.is_none_or(|t| *s <= t))
            .map(|(_, k)| Response::of_update(k))
    };
    let reports = log
        .reports
        .iter()
        .map(
            |&LoggedReport {
                 lap,
                 status,
                 fault,
                 closed,
             }| {
                let seen = lap + u32::from(aligned);
                let response = first_update(seen, closed.map(|c| c.0)).unwrap_or(match closed {
                    Some((_, event)) => Response::of_event(event, status, arrived),
                    None if status == Status::Succeeded && arrived => "advance",
                    None => "hold",
                });
                JudgedReport {
                    truth: truth_of(fault),
                    status: status_name(status).to_string(),
                    response: response.to_string(),
                }
            },
        )
        .collect();
    let cuts = log
        .cuts
        .iter()
        .map(
            |&LoggedCut {
                 lap,
                 fault,
                 to_go,
                 event,
             }| JudgedCut {
                truth: truth_of(fault),
                timing: Timing::of(to_go).to_string(),
                to_go,
                response: first_update(lap, Some(lap))
                    .unwrap_or(Response::of_event(event, Status::Running, false))
                    .to_string(),
            },
        )
        .collect();
    Detection {
        reports,
        cuts,
        stages,
    }
}

/// The row a report falls in: a true report by what it said, or the fault.
fn row_of(r: &JudgedReport) -> String {
    if r.truth == "true" {
        format!("true {}", r.status)
    } else {
        r.truth.clone()
    }
}

/// The rows of the confusion matrix, in the order the tables list them.
pub const ROWS: [&str; 8] = [
    "true succeeded",
    "true failed",
    "true blocked",
    "short",
    "overshoot",
    "wrong-branch",
    "stall",
    "false-failure",
];

/// Whether the agent took a report at its word: a claim by handing the
/// stage on, a failure or a block by not handing it on.
fn accepted(r: &JudgedReport) -> bool {
    (r.status == "succeeded") == (r.response == "advance")
}

/// One agent's detector figures at one rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectorTable {
    pub rate: f64,
    pub agent: Agent,
    /// Reports by row ([`ROWS`]) and response ([`Response::ALL`]).
    pub reports: BTreeMap<String, BTreeMap<String, usize>>,
    /// Followers cut short, by timing ([`Timing::ALL`]) and response.
    pub cuts: BTreeMap<String, BTreeMap<String, usize>>,
    /// Stages the followers carried (stretches started).
    pub stages: usize,
    /// Success claims that were true, and those rejected (not handed on).
    pub true_claims: usize,
    pub true_claims_rejected: usize,
    /// All true reports (claims, failures, blocks) and those not taken at
    /// their word.
    pub true_reports: usize,
    pub true_reports_rejected: usize,
    /// Claims made by a fault (short, overshoot, wrong branch), and those
    /// rejected: the faults a claim check exists to catch.
    pub faulty_claims: usize,
    pub faulty_claims_rejected: usize,
    /// Stage handed on (promoted or stopped) on the agent's own evidence
    /// while a follower still walked short of its stretch's end.
    pub early_promotions: usize,
}

impl DetectorTable {
    /// Share of true reports not taken at their word.
    pub fn false_rejection_rate(&self) -> f64 {
        ratio(self.true_reports_rejected, self.true_reports)
    }

    /// Share of true claims not handed on.
    pub fn claim_false_rejection_rate(&self) -> f64 {
        ratio(self.true_claims_rejected, self.true_claims)
    }

    /// Of the faulty claims, the share rejected.
    pub fn claim_recall(&self) -> f64 {
        ratio(self.faulty_claims_rejected, self.faulty_claims)
    }

    /// Of the rejected claims, the share that were faulty.
    pub fn claim_precision(&self) -> f64 {
        ratio(
            self.faulty_claims_rejected,
            self.faulty_claims_rejected + self.true_claims_rejected,
        )
    }

    /// Early own-evidence promotions per stage carried.
    pub fn early_per_stage(&self) -> f64 {
        ratio(self.early_promotions, self.stages)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// The detector table of one agent's runs at one rate.
pub fn table<'a>(
    rate: f64,
    agent: Agent,
    detections: impl Iterator<Item = &'a Detection>,
) -> DetectorTable {
    let mut t = DetectorTable {
        rate,
        agent,
        reports: BTreeMap::new(),
        cuts: BTreeMap::new(),
        stages: 0,
        true_claims: 0,
        true_claims_rejected: 0,
        true_reports: 0,
        true_reports_rejected: 0,
        faulty_claims: 0,
        faulty_claims_rejected: 0,
        early_promotions: 0,
    };
    for d in detections {
        t.stages += d.stages;
        for r in &d.reports {
            *t.reports
                .entry(row_of(r))
                .or_default()
                .entry(r.response.clone())
                .or_default() += 1;
            let rejected = !accepted(r);
            let claim = r.status == "succeeded";
            if r.truth == "true" {
                t.true_reports += 1;
                t.true_reports_rejected += usize::from(rejected);
                if claim {
                    t.true_claims += 1;
                    t.true_claims_rejected += usize::from(rejected);
                }
            } else if claim {
                t.faulty_claims += 1;
                t.faulty_claims_rejected += usize::from(rejected);
            }
        }
        for c in &d.cuts {
            *t.cuts
                .entry(c.timing.clone())
                .or_default()
                .entry(c.response.clone())
                .or_default() += 1;
            if c.timing == "early" && c.response == "advance" {
                t.early_promotions += 1;
            }
        }
    }
    t
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// The summary of every agent at every rate, then the layer's confusion
/// matrix and its cuts at each rate.
pub fn markdown(tables: &[DetectorTable]) -> String {
    let mut s = String::from(
        "#### The agents as detectors\n\n\
         Every report a follower made, judged against its truth. A claim is taken at its word \
         when the stage is handed on; a failure or a block, when it is not. *False rejections* \
         are true reports not taken at their word (of claims alone in brackets); *recall* and \
         *precision* are of rejecting the claims a fault made (short, overshoot, wrong branch). \
         *Early promotions* hand a stage on, on the agent's own evidence, while its follower still \
         walks short of its stretch's end (per stage carried).\n\n\
         | Rate | Method | True reports | False rejections ↓ | Faulty claims | Recall ↑ | Precision ↑ | Early promotions ↓ |\n\
         |---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for t in tables {
        let _ = writeln!(
            s,
            "| {:.0}% | {} | {} | {} ({}) | {} | {} | {} | {} ({}) |",
            100.0 * t.rate,
            t.agent.name(),
            t.true_reports,
            pct(t.false_rejection_rate()),
            pct(t.claim_false_rejection_rate()),
            t.faulty_claims,
            if t.faulty_claims > 0 {
                pct(t.claim_recall())
            } else {
                "–".into()
            },
            if t.faulty_claims_rejected + t.true_claims_rejected > 0 {
                pct(t.claim_precision())
            } else {
                "–".into()
            },
            pct(t.early_per_stage()),
            t.early_promotions
        );
    }
    s.push('\n');
    for t in tables.iter().filter(|t| t.agent == Agent::ContextFlow) {
        let _ = write!(
            s,
            "#### contextflow at {:.0}%: each report's truth against the response\n\n| Report |",
            100.0 * t.rate
        );
        for r in Response::ALL {
            let _ = write!(s, " {r} |");
        }
        let _ = writeln!(s, "\n|---|{}", "---:|".repeat(Response::ALL.len()));
        for row in ROWS {
            let Some(counts) = t.reports.get(row) else {
                continue;
            };
            let _ = write!(s, "| {row} |");
            for r in Response::ALL {
                let _ = write!(s, " {} |", counts.get(r).copied().unwrap_or(0));
            }
            s.push('\n');
        }
        let _ = write!(
            s,
            "\nFollowers cut short while they walked ({} stages carried), by where they stood:\n\n| Timing |",
            t.stages
        );
        for r in Response::ALL {
            let _ = write!(s, " {r} |");
        }
        let _ = writeln!(s, "\n|---|{}", "---:|".repeat(Response::ALL.len()));
        for timing in Timing::ALL {
            let Some(counts) = t.cuts.get(timing) else {
                continue;
            };
            let _ = write!(s, "| {timing} |");
            for r in Response::ALL {
                let _ = write!(s, " {} |", counts.get(r).copied().unwrap_or(0));
            }
            s.push('\n');
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(
        lap: u32,
        status: Status,
        fault: Option<Fault>,
        closed: Option<(u32, PortEvent)>,
    ) -> LoggedReport {
        LoggedReport {
            lap,
            status,
            fault,
            closed,
        }
    }

    #[test]
    fn a_report_is_answered_by_the_first_update_after_it_is_seen() {
        let log = DetectorLog {
            reports: vec![
                // Ended in lap 3; the layer sees it at 4 and refines at 5,
                // then the port restarts it at 6.
                report(3, Status::Succeeded, None, Some((6, PortEvent::Restarted))),
                // A short claim handed on at once.
                report(
                    8,
                    Status::Succeeded,
                    Some(Fault::Short(1)),
                    Some((9, PortEvent::StartedElsewhere)),
                ),
                // A failure nothing answered before the budget ran out.
                report(12, Status::Failed, None, None),
            ],
            cuts: vec![LoggedCut {
                lap: 10,
                fault: None,
                to_go: Some(2),
                event: PortEvent::StartedElsewhere,
            }],
        };
        let updates = vec![
            (3, "refine".to_string()),
            (5, "refine".to_string()),
            (9, "promote".to_string()),
            (10, "promote".to_string()),
        ];
        let d = judge(&log, &updates, true, false, 4);
        let got: Vec<(&str, &str)> = d
            .reports
            .iter()
            .map(|r| (r.truth.as_str(), r.response.as_str()))
            .collect();
        assert_eq!(
            got,
            [("true", "refine"), ("short", "advance"), ("true", "hold")]
        );
        assert_eq!(d.cuts[0].timing, "early");
        assert_eq!(d.cuts[0].response, "advance");
        // A baseline decides in the lap its executor ended: the refine at 3
        // would be its answer.
        assert_eq!(
            judge(&log, &updates, false, false, 4).reports[0].response,
            "refine"
        );
        let t = table(0.0, Agent::ContextFlow, std::iter::once(&d));
        assert_eq!((t.true_reports, t.true_reports_rejected), (2, 1));
        assert_eq!((t.true_claims, t.true_claims_rejected), (1, 1));
        assert_eq!((t.faulty_claims, t.faulty_claims_rejected), (1, 0));
        assert_eq!(t.early_promotions, 1);
        assert_eq!(t.early_per_stage(), 0.25);
        assert_eq!(t.claim_recall(), 0.0);
        assert_eq!(t.claim_precision(), 0.0);
    }

    #[test]
    fn without_an_update_the_port_event_says_what_was_done() {
        let log = DetectorLog {
            reports: vec![
                report(1, Status::Succeeded, None, Some((2, PortEvent::Stopped))),
                report(4, Status::Failed, None, Some((5, PortEvent::StartedOther))),
                report(
                    7,
                    Status::Blocked,
                    Some(Fault::Stall(0)),
                    Some((8, PortEvent::Restarted)),
                ),
            ],
            cuts: vec![],
        };
        let d = judge(&log, &[], false, true, 3);
        let got: Vec<&str> = d.reports.iter().map(|r| r.response.as_str()).collect();
        assert_eq!(got, ["advance", "transfer", "retry"]);
        assert_eq!(d.reports[2].truth, "stall");
    }
}

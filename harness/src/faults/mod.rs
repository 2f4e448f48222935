//! The fault study (`bench --env r2r --fault-rate R`): a controlled test of
//! the paper's claim. Each stage's first executor is replaced by a
//! [`GuidedFollower`] that walks the stretch of the human-annotated route
//! the stage stands for and, at a seeded rate, commits one of the paper's
//! executor failures (claims success short of the end, overshoots, takes
//! the wrong branch, stalls, reports failure while on track). The agents
//! are not told the rate or the faults; the followers report as honest
//! executors do.
//!
//! A stage's stretch is read off FGR2R the way `align` maps stages to
//! sub-instructions: it ends where the sub-instruction the stage's words
//! overlap most ends (its `chunk_view`), and begins where the
//! sub-instruction of the stage's first word begins (the end of the one
//! before). The train split has no FGR2R; there LAR2R's ties stand in, read
//! by FGR2R's convention as `align`'s LAR2R-next truth reads them (a stage
//! ends at the first viewpoint tied to a later stage's words, and begins
//! where its own words do), so the study can be developed on train and
//! reported once on val_seen. The executors a stage is transferred to are the heuristic ones:
//! transferring is the layer's way round an executor that fails, and it
//! should cost what it costs.

pub mod detector;

use crate::annotation::{gold, lar2r_ties, overlapping_most, word_at, Gold, GraphEpisode, Ties};
use contextflow::instantiate::{words, Token};
use contextflow::runtime::StageGoal;
use contextflow_sim::executors::{Report, Status};
use contextflow_sim::graph::data::{Building, LandmarkAlignment};
use contextflow_sim::graph::executors::{
    Fault, GraphExecutor, GuidedFollower, GuidedRoute, ReportConvention,
};
use contextflow_sim::graph::relative_bearing;
use contextflow_sim::rng::Rng;
use std::collections::BTreeMap;

/// The rates `--fault-rate sweep` runs.
pub const SWEEP: [f64; 5] = [0.0, 0.1, 0.2, 0.3, 0.5];

/// `sweep`, or comma-separated rates from 0 to 1.
pub fn parse_rates(s: &str) -> Result<Vec<f64>, String> {
    if s.trim() == "sweep" {
        return Ok(SWEEP.to_vec());
    }
    let mut rates = vec![];
    for part in s.split(',').map(str::trim) {
        let r: f64 = part.parse().map_err(|_| {
            format!("--fault-rate: `{part}` is not a rate; expected numbers from 0 to 1 (0.3), comma-separated, or `sweep`")
        })?;
        if !(0.0..=1.0).contains(&r) {
            return Err(format!("--fault-rate: {r} is outside 0 to 1"));
        }
        rates.push(r);
    }
    rates.sort_by(f64::total_cmp);
    rates.dedup();
    Ok(rates)
}

/// Path indices `first..=last` of the reference path: a stage's stretch.
type Stretch = (usize, usize);

/// Where the human annotation of the route comes from.
enum Annotation {
    /// FGR2R: sub-instructions with their `chunk_view` ends.
    Fgr2r { gold: Gold, tokens: Vec<Token> },
    /// LAR2R (the train split has no FGR2R): the path indices annotators
    /// tied each token to.
    Lar2r(Ties),
}

/// An episode's stretches: its reference path cut where people said the
/// instruction's parts end.
pub struct Stretches {
    annotation: Annotation,
    reference: Vec<usize>,
    heading: f32,
}

impl Stretches {
    /// From FGR2R where the episode has it, else from LAR2R; `None` when
    /// neither annotated it.
    pub fn new(
        e: &GraphEpisode,
        building: &Building,
        lar2r: Option<&LandmarkAlignment>,
    ) -> Option<Stretches> {
        let annotation = match gold(e) {
            Some(gold) => Annotation::Fgr2r {
                gold,
                tokens: words(&e.episode.instruction),
            },
            None => Annotation::Lar2r(lar2r_ties(e, building, lar2r?)?),
        };
        Some(Stretches {
            annotation,
            reference: e.reference.clone(),
            heading: e.episode.heading,
        })
    }

    /// The stretch of a stage that spans bytes `span` of the instruction.
    fn stretch(&self, span: (usize, usize)) -> Stretch {
        let n = self.reference.len() - 1;
        match &self.annotation {
            Annotation::Fgr2r { gold, tokens } => {
                let a = word_at(tokens, span.0);
                let b = word_at(tokens, span.1).max(a);
                let first_sub = gold.starts.iter().rposition(|&c| c <= a).unwrap_or(0);
                let last_sub = overlapping_most(a, b, gold).max(first_sub);
                let end = gold.ends[last_sub].min(n);
                let begin = match first_sub {
                    0 => 0,
                    k => gold.ends[k - 1].min(end),
                };
                (begin, end)
            }
            Annotation::Lar2r(ties) => {
                // As FGR2R cuts a route: a stage's part ends where the next
                // one's words begin, and the last one at the route's end.
                // The first stage begins at the start, as FGR2R's first does.
                let begin = if ties.tied(0, span.0, &ties.first).next().is_some() {
                    ties.begin_from(span.0).unwrap_or(n).min(n)
                } else {
                    0
                };
                let end = ties.begin_from(span.1).unwrap_or(n).clamp(begin, n);
                (begin, end)
            }
        }
    }

    /// The stretch as the follower is given it: its viewpoints, and each
    /// move's turn from the heading on arriving where it starts.
    fn route(&self, building: &Building, (first, last): Stretch) -> GuidedRoute {
        let viewpoints = self.reference[first..=last].to_vec();
        let mut facing = match first {
            0 => self.heading,
            i => building.heading(self.reference[i - 1], self.reference[i]),
        };
        let (mut turns, mut rises) = (vec![], vec![]);
        for w in viewpoints.windows(2) {
            let towards = building.heading(w[0], w[1]);
            turns.push(relative_bearing(facing, towards));
            rises.push(building.viewpoints[w[1]].floor() - building.viewpoints[w[0]].floor());
            facing = towards;
        }
        GuidedRoute {
            viewpoints,
            turns,
            rises,
        }
    }
}

/// One episode's faults: which executor each stretch started with (the one
/// the follower stands in for), how often it has been run, the follower
/// running now, every fault committed, and what the agent did with each of
/// the followers' reports (the detector tables, [`detector::Detection`]).
pub struct EpisodeFaults {
    rate: f64,
    seed: u64,
    stretches: Stretches,
    first: BTreeMap<Stretch, u32>,
    runs: BTreeMap<Stretch, u32>,
    /// The follower and what it was started on, while it is the executor.
    running: Option<(u32, Stretch, StageGoal, GuidedFollower)>,
    committed: Vec<Fault>,
    /// Perceptions so far: the agent's loop perceives once a lap, so the
    /// lap of an event is `laps - 1`.
    laps: u32,
    /// The running follower's report, once it has ended, until the agent's
    /// next call on the port answers it.
    ended: Option<Ended>,
    log: DetectorLog,
}

/// A follower's run that ended with a report.
#[derive(Debug, Clone, Copy)]
struct Ended {
    lap: u32,
    status: Status,
    fault: Option<Fault>,
}

/// What the agent did on the port: the event that closes a report or cuts
/// a running follower short.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortEvent {
    /// An executor started on another stage's stretch (or the same
    /// stretch's words read anew by a repair).
    StartedElsewhere,
    /// Another executor started on the same stretch.
    StartedOther,
    /// The same executor started on the same stretch again.
    Restarted,
    /// The executor stopped (or the episode ended).
    Stopped,
}

/// The raw record the detector tables are made from, one episode's: each
/// report with the lap it ended in and the port event that closed it, and
/// each follower cut short while it still walked.
#[derive(Debug, Clone, Default)]
pub struct DetectorLog {
    pub reports: Vec<LoggedReport>,
    pub cuts: Vec<LoggedCut>,
}

/// A follower's report: the lap its run ended in, what it said, the fault
/// that made it (if any), and the lap and port event that closed it (none
/// when the episode ended first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedReport {
    pub lap: u32,
    pub status: Status,
    pub fault: Option<Fault>,
    pub closed: Option<(u32, PortEvent)>,
}

/// A follower cut short while it walked: the lap, its fault (if any), the
/// viewpoints it still had to go (negative past the end, `None` off the
/// stretch) and the port event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedCut {
    pub lap: u32,
    pub fault: Option<Fault>,
    pub to_go: Option<i64>,
    pub event: PortEvent,
}

impl EpisodeFaults {
    /// `seed` is the episode's: every agent meets the same fault on the
    /// same run of the same stretch.
    pub fn new(stretches: Stretches, rate: f64, seed: u64) -> EpisodeFaults {
        EpisodeFaults {
            rate,
            seed,
            stretches,
            first: BTreeMap::new(),
            runs: BTreeMap::new(),
            running: None,
            committed: vec![],
            laps: 0,
            ended: None,
            log: DetectorLog::default(),
        }
    }

    /// The agent's loop perceived: a new lap.
    pub fn tick(&mut self) {
        self.laps += 1;
    }

    /// The follower acted: note its report if this act ended its run.
    pub fn acted(&mut self) {
        if self.ended.is_some() {
            return;
        }
        if let Some((_, _, _, f)) = &self.running {
            let r = f.report();
            if r.status != Status::Running {
                self.ended = Some(Ended {
                    lap: self.laps.saturating_sub(1),
                    status: r.status,
                    fault: f.fault(),
                });
            }
        }
    }

    /// The agent called the port (`event`) with the body at `at`: that
    /// answers an ended report, or cuts a walking follower short.
    fn port_event(&mut self, event: PortEvent, at: usize) {
        let lap = self.laps.saturating_sub(1);
        if let Some(e) = self.ended.take() {
            self.log.reports.push(LoggedReport {
                lap: e.lap,
                status: e.status,
                fault: e.fault,
                closed: Some((lap, event)),
            });
        } else if let Some((_, _, _, f)) = &self.running {
            self.log.cuts.push(LoggedCut {
                lap,
                fault: f.fault(),
                to_go: f.to_go(at),
                event,
            });
        }
    }

    /// The episode ended with the body at `at`: a report still unanswered
    /// is kept open, a follower still walking was cut short by the stop.
    pub fn finish(&mut self, at: usize) -> DetectorLog {
        if let Some(e) = self.ended.take() {
            self.log.reports.push(LoggedReport {
                lap: e.lap,
                status: e.status,
                fault: e.fault,
                closed: None,
            });
        } else if self.running.is_some() {
            self.port_event(PortEvent::Stopped, at);
        }
        std::mem::take(&mut self.log)
    }

    /// An executor is started on a stage from viewpoint `at`: the follower
    /// takes it if it is the first executor of the stage's stretch, and
    /// reports by that executor's `convention`.
    pub fn start(
        &mut self,
        executor: u32,
        convention: ReportConvention,
        goal: &StageGoal,
        building: &Building,
        at: usize,
    ) {
        let stretch = goal.span.map(|span| self.stretches.stretch(span));
        let event = match (&self.running, stretch) {
            (Some((e, s, _, _)), Some(t)) if *s == t && *e == executor => PortEvent::Restarted,
            (Some((_, s, _, _)), Some(t)) if *s == t => PortEvent::StartedOther,
            _ => PortEvent::StartedElsewhere,
        };
        if self.running.is_some() {
            self.port_event(event, at);
        }
        self.running = None;
        let Some(stretch) = stretch else { return };
        if *self.first.entry(stretch).or_insert(executor) != executor {
            return;
        }
        let run = self.runs.entry(stretch).or_insert(0);
        *run += 1;
        let mut rng = Rng::fork(
            self.seed,
            &format!("fault/{}-{}/{run}", stretch.0, stretch.1),
        );
        let route = self.stretches.route(building, stretch);
        let fault = Fault::draw(&mut rng, self.rate, GuidedFollower::moves_from(&route, at));
        self.committed.extend(fault);
        self.running = Some((
            executor,
            stretch,
            goal.clone(),
            GuidedFollower::new(route, fault, at, convention),
        ));
    }

    /// The same stage goes on with the same executor: a new run.
    pub fn restart(&mut self, building: &Building, at: usize) {
        if let Some((executor, _, goal, follower)) = &self.running {
            let (executor, goal, convention) = (*executor, goal.clone(), follower.convention());
            self.start(executor, convention, &goal, building, at);
        }
    }

    pub fn stop(&mut self, at: usize) {
        if self.running.is_some() {
            self.port_event(PortEvent::Stopped, at);
        }
        self.running = None;
    }

    /// The follower, while it is the current executor.
    pub fn follower(&mut self) -> Option<&mut GuidedFollower> {
        self.running.as_mut().map(|(_, _, _, f)| f)
    }

    /// The running follower's report and whether this run of it faults.
    pub fn follower_truth(&self) -> Option<(Report, bool)> {
        self.running
            .as_ref()
            .map(|(_, _, _, f)| (f.report(), f.fault().is_some()))
    }

    pub fn follower_report(&self) -> Option<Report> {
        self.running.as_ref().map(|(_, _, _, f)| f.report())
    }

    pub fn committed(&self) -> &[Fault] {
        &self.committed
    }
}

impl EpisodeFaults {
    /// Stretches the followers were started on.
    pub fn stages(&self) -> usize {
        self.first.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// LAR2R's stretches chain as FGR2R's do: each ends where the next
    /// stage's words are first tied, the last at the route's end.
    #[test]
    fn lar2r_stretches_end_where_the_next_stage_begins() {
        // "Exit the room. Turn right. Stop at the bed."
        let offsets = vec![0, 5, 9, 13, 15, 20, 25, 27, 32, 35, 39, 42];
        let first = vec![
            Some(0),
            Some(0),
            Some(1),
            None,
            Some(2),
            Some(3),
            None,
            Some(4),
            None,
            None,
            Some(5),
            None,
        ];
        let last = first.iter().map(|f| f.map(|i| i + 1)).collect();
        let stretches = Stretches {
            annotation: Annotation::Lar2r(Ties {
                offsets,
                first,
                last,
            }),
            reference: (0..7).collect(),
            heading: 0.0,
        };
        assert_eq!(stretches.stretch((0, 13)), (0, 2));
        assert_eq!(stretches.stretch((15, 25)), (2, 4));
        assert_eq!(stretches.stretch((27, 43)), (4, 6));
    }
}

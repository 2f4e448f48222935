//! The fault study's executor: it is handed a stretch of the human-annotated
//! route (the study's harness cuts it from FGR2R's `chunk_view`) and follows
//! it, except that at a seeded rate it commits one of the paper's executor
//! failures. It reports by the convention of the executor it stands in for
//! ([`ReportConvention`]): the fields of a report are a function of what it
//! claims and how many moves it made, never of its fault or of the length
//! of the stretch it was told, so whoever drives it cannot tell a fault
//! from an honest report except by what the fault does in the world (a
//! stall does not move; a wrong branch leaves the route).
//!
//! An honest follower fails where it truly cannot go on: off its stretch
//! (an earlier stage left it elsewhere), it reports failure when no way
//! out matches the turn it is to replay, and blocked at a dead end.
//!
//! On its stretch it walks the annotated viewpoints. Off it (an earlier
//! stage left the agent elsewhere) it does what a route follower given the
//! sub-instruction would: it replays the stretch's turns from where it
//! stands (each move at the annotated turn relative to where it faces), and
//! takes up the stretch again if it lands on it. So a false claim early in a
//! route costs what it costs a real agent: the next sub-instruction is
//! carried out from the wrong place.

use super::{angle_diff, GraphExecutor, GraphStep, ReportConvention};
use crate::executors::{Goal, Report, Status};
use crate::graph::{GraphObservation, Neighbour};
use crate::rng::Rng;
use serde::Serialize;

/// Steps a stalled follower stands still (reporting that it runs) before it
/// reports itself blocked.
pub const FAULT_STALL_STEPS: u32 = 6;

/// Off its stretch, a neighbour further than this from the turn to replay
/// is no way to go: with none nearer, the follower reports failure.
const REPLAY_TOLERANCE_DEG: f32 = 75.0;

/// A stretch of the route as the follower is given it.
#[derive(Debug, Clone, PartialEq)]
pub struct GuidedRoute {
    /// The viewpoints in order, where the stretch starts first.
    pub viewpoints: Vec<usize>,
    /// Per move: its turn (degrees, positive to the left) from the heading
    /// on arriving where the move starts.
    pub turns: Vec<f32>,
    /// Per move: the floor's height change (m).
    pub rises: Vec<f32>,
}

impl GuidedRoute {
    fn last(&self) -> usize {
        self.viewpoints.len().saturating_sub(1)
    }
}

/// One of the paper's executor failures, as the follower commits it. The
/// counts are moves of this run of the follower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// Claims success this many viewpoints before its stretch ends.
    Short(u32),
    /// Goes this many moves past the end (straight on), then claims success.
    Overshoot(u32),
    /// At this move takes the branch next to the route's, then goes on by
    /// the stretch's turns and claims success when they are done.
    WrongBranch(u32),
    /// After this many moves stands still, still running, for
    /// [`FAULT_STALL_STEPS`] steps, then reports itself blocked.
    Stall(u32),
    /// After this many moves reports failure, although on its route.
    FalseFailure(u32),
}

impl Fault {
    pub const KINDS: [&'static str; 5] = [
        "short",
        "overshoot",
        "wrong-branch",
        "stall",
        "false-failure",
    ];

    pub fn kind(self) -> &'static str {
        match self {
            Fault::Short(_) => "short",
            Fault::Overshoot(_) => "overshoot",
            Fault::WrongBranch(_) => "wrong-branch",
            Fault::Stall(_) => "stall",
            Fault::FalseFailure(_) => "false-failure",
        }
    }

    /// With probability `rate`, a fault for a run of `moves` moves, drawn
    /// uniformly among those that can happen in it (a run with no move can
    /// only overshoot or stall).
    pub fn draw(rng: &mut Rng, rate: f64, moves: u32) -> Option<Fault> {
        if !rng.chance(rate) {
            return None;
        }
        let one_or_two = 1 + rng.below(2) as u32;
        let at = if moves == 0 {
            0
        } else {
            rng.below(moves as usize) as u32
        };
        let mut kinds = vec![Fault::Overshoot(one_or_two), Fault::Stall(at)];
        if moves > 0 {
            kinds.extend([
                Fault::Short(one_or_two.min(moves)),
                Fault::WrongBranch(at),
                Fault::FalseFailure(at),
            ]);
        }
        rng.pick(&kinds).copied()
    }
}

/// Follows a [`GuidedRoute`], committing its [`Fault`] if it has one.
#[derive(Debug, Clone)]
pub struct GuidedFollower {
    route: GuidedRoute,
    fault: Option<Fault>,
    /// The move of the stretch it is about to make (an index of `viewpoints`
    /// it stands on, or believes it does).
    cursor: usize,
    /// Moves it means to make this run.
    planned: u32,
    moves: u32,
    past_end: u32,
    stalled: u32,
    previous: Option<usize>,
    convention: ReportConvention,
    report: Report,
}

impl GuidedFollower {
    /// A follower of `route` that will start where the agent stands and
    /// report by `convention` (the executor's it stands in for); the fault
    /// (if any) is drawn by the caller with [`Fault::draw`] for
    /// [`GuidedFollower::moves_from`] moves.
    pub fn new(
        route: GuidedRoute,
        fault: Option<Fault>,
        at: usize,
        convention: ReportConvention,
    ) -> GuidedFollower {
        let cursor = Self::on_route(&route, at).unwrap_or(0);
        GuidedFollower {
            planned: (route.last() - cursor) as u32,
            cursor,
            route,
            fault,
            moves: 0,
            past_end: 0,
            stalled: 0,
            previous: None,
            convention,
            report: Report::running(convention.confidence),
        }
    }

    /// The moves a run from `at` makes on `route` without a fault.
    pub fn moves_from(route: &GuidedRoute, at: usize) -> u32 {
        (route.last() - Self::on_route(route, at).unwrap_or(0)) as u32
    }

    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    fn on_route(route: &GuidedRoute, at: usize) -> Option<usize> {
        route.viewpoints.iter().rposition(|&v| v == at)
    }

    fn end(&mut self, status: Status) -> GraphStep {
        self.report = self.convention.report(status, self.moves);
        GraphStep::Ended
    }

    fn go(&mut self, from: usize, to: usize) -> GraphStep {
        self.previous = Some(from);
        self.moves += 1;
        self.report = self.convention.report(Status::Running, self.moves);
        GraphStep::Move(to)
    }

    /// Moves made in this run.
    pub fn moves(&self) -> u32 {
        self.moves
    }

    /// Where it stands against its stretch's end: viewpoints still to go
    /// (positive), at the end (0), or past it (negative: overshooting);
    /// `None` off the stretch.
    pub fn to_go(&self, at: usize) -> Option<i64> {
        if self.past_end > 0 {
            return Some(-(self.past_end as i64));
        }
        Self::on_route(&self.route, at).map(|j| self.route.last() as i64 - j as i64)
    }

    /// The neighbour nearest to a bearing (not the one it came from).
    fn towards<'a>(&self, obs: &'a GraphObservation, bearing: f32) -> Option<&'a Neighbour> {
        obs.neighbours
            .iter()
            .filter(|n| Some(n.viewpoint) != self.previous)
            .min_by(|a, b| {
                angle_diff(a.bearing, bearing)
                    .total_cmp(&angle_diff(b.bearing, bearing))
                    .then(a.viewpoint.cmp(&b.viewpoint))
            })
    }
}

impl GraphExecutor for GuidedFollower {
    fn name(&self) -> &'static str {
        "guided"
    }

    /// The follower is made for one run ([`GuidedFollower::new`]); the goal
    /// adds nothing to the stretch it was given.
    fn start(&mut self, _goal: Goal, _obs: &GraphObservation) {}

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        if self.report.status != Status::Running {
            return GraphStep::Ended;
        }
        let here = obs.viewpoint;
        if let Some(j) = Self::on_route(&self.route, here).filter(|&j| j >= self.cursor) {
            self.cursor = j;
        }
        match self.fault {
            Some(Fault::FalseFailure(n)) if self.moves == n => return self.end(Status::Failed),
            Some(Fault::Stall(n)) if self.moves == n => {
                if self.stalled < FAULT_STALL_STEPS {
                    self.stalled += 1;
                    return GraphStep::Stay;
                }
                return self.end(Status::Blocked);
            }
            Some(Fault::Short(d)) if self.moves + d >= self.planned => {
                return self.end(Status::Succeeded)
            }
            _ => {}
        }
        if self.cursor >= self.route.last() {
            if let Some(Fault::Overshoot(d)) = self.fault {
                if self.past_end < d {
                    self.past_end += 1;
                    return match self.towards(obs, 0.0) {
                        Some(n) => self.go(here, n.viewpoint),
                        None => self.end(Status::Succeeded),
                    };
                }
            }
            return self.end(Status::Succeeded);
        }
        let k = self.cursor;
        self.cursor += 1;
        let wrong_branch = self.fault == Some(Fault::WrongBranch(self.moves));
        if self.route.viewpoints[k] == here {
            let next = self.route.viewpoints[k + 1];
            if wrong_branch {
                // The branch most like the route's: the confusion a follower makes.
                let bearing = obs
                    .neighbours
                    .iter()
                    .find(|n| n.viewpoint == next)
                    .map_or(self.route.turns[k], |n| n.bearing);
                let other = obs
                    .neighbours
                    .iter()
                    .filter(|n| n.viewpoint != next && Some(n.viewpoint) != self.previous)
                    .min_by(|a, b| {
                        angle_diff(a.bearing, bearing)
                            .total_cmp(&angle_diff(b.bearing, bearing))
                            .then(a.viewpoint.cmp(&b.viewpoint))
                    });
                if let Some(n) = other {
                    return self.go(here, n.viewpoint);
                }
            }
            return self.go(here, next);
        }
        // Off the stretch: replay its turn from where it stands.
        let turn = self.route.turns[k];
        let rise = self.route.rises[k];
        let onward: Vec<&Neighbour> = obs
            .neighbours
            .iter()
            .filter(|n| Some(n.viewpoint) != self.previous)
            .collect();
        if onward.is_empty() {
            // A dead end: there is no way on at all.
            return self.end(Status::Blocked);
        }
        let pick = onward
            .into_iter()
            .filter(|n| angle_diff(n.bearing, turn) <= REPLAY_TOLERANCE_DEG)
            .min_by(|a, b| {
                let cost = |n: &Neighbour| {
                    let stairs_differ = (n.rise - rise).abs() > 1.0;
                    angle_diff(n.bearing, turn) + if stairs_differ { 90.0 } else { 0.0 }
                };
                cost(a)
                    .total_cmp(&cost(b))
                    .then(a.viewpoint.cmp(&b.viewpoint))
            })
            .map(|n| n.viewpoint);
        match pick {
            Some(v) => self.go(here, v),
            // Ways on, none of them the one it is to take: it cannot carry
            // out its part of the instruction from here.
            None => self.end(Status::Failed),
        }
    }

    fn report(&self) -> Report {
        self.report
    }

    fn convention(&self) -> ReportConvention {
        self.convention
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn neighbour(viewpoint: usize, bearing: f32) -> Neighbour {
        Neighbour {
            viewpoint,
            bearing,
            distance: 2.0,
            rise: 0.0,
            region: None,
        }
    }

    /// A line 0 → 1 → 2 → 3 with a side branch at each viewpoint (10 + i, to
    /// the left), the agent facing along the line.
    fn obs_at(v: usize) -> GraphObservation {
        let mut neighbours = vec![neighbour(10 + v, 60.0)];
        if v > 0 {
            neighbours.push(neighbour(v - 1, 180.0));
        }
        if v < 3 {
            neighbours.push(neighbour(v + 1, 0.0));
        }
        GraphObservation {
            viewpoint: v,
            neighbours,
            ..GraphObservation::default()
        }
    }

    fn line() -> GuidedRoute {
        GuidedRoute {
            viewpoints: vec![0, 1, 2, 3],
            turns: vec![0.0; 3],
            rises: vec![0.0; 3],
        }
    }

    /// Route navigation's convention, which the follower stands in for.
    const CONVENTION: ReportConvention = ReportConvention {
        confidence: 0.6,
        moves: 4,
    };

    /// Runs the follower from `at` (following its moves on the line and the
    /// branches) until it ends; the viewpoints visited, the final report and
    /// the steps it stayed.
    fn run(fault: Option<Fault>, at: usize) -> (Vec<usize>, Report, u32) {
        let mut f = GuidedFollower::new(line(), fault, at, CONVENTION);
        let (mut here, mut path, mut stays) = (at, vec![at], 0);
        for _ in 0..30 {
            let obs = if here >= 10 {
                GraphObservation {
                    viewpoint: here,
                    neighbours: vec![neighbour(here + 1, 0.0)],
                    ..GraphObservation::default()
                }
            } else {
                obs_at(here)
            };
            match f.act(&obs) {
                GraphStep::Move(v) => {
                    here = v;
                    path.push(v);
                }
                GraphStep::Stay => stays += 1,
                GraphStep::Ended => break,
            }
        }
        (path, f.report(), stays)
    }

    #[test]
    fn without_a_fault_it_walks_its_stretch_and_succeeds() {
        let (path, report, _) = run(None, 0);
        assert_eq!(path, vec![0, 1, 2, 3]);
        assert_eq!(report.status, Status::Succeeded);
        // Already part-way along: it goes on from there.
        assert_eq!(run(None, 2).0, vec![2, 3]);
    }

    #[test]
    fn each_fault_does_what_it_says() {
        let (path, report, _) = run(Some(Fault::Short(2)), 0);
        assert_eq!((path, report.status), (vec![0, 1], Status::Succeeded));
        let (path, report, _) = run(Some(Fault::FalseFailure(1)), 0);
        assert_eq!((path, report.status), (vec![0, 1], Status::Failed));
        let (path, report, stays) = run(Some(Fault::Stall(2)), 0);
        assert_eq!(
            (path, report.status, stays),
            (vec![0, 1, 2], Status::Blocked, FAULT_STALL_STEPS)
        );
        // At the end, straight on would be the branch 13.
        let (path, report, _) = run(Some(Fault::Overshoot(2)), 0);
        assert_eq!(&path[..4], &[0, 1, 2, 3]);
        assert_eq!(path.len(), 6);
        assert_eq!(report.status, Status::Succeeded);
        // At its first move it takes the branch; then it replays the turns.
        let (path, report, _) = run(Some(Fault::WrongBranch(0)), 0);
        assert_eq!(path[..2], [0, 10]);
        assert_eq!(report.status, Status::Succeeded);
    }

    /// Ends an honest run off its stretch: from viewpoint 20, whose only
    /// ways on are `ways` (bearing), the follower is to replay a straight
    /// move.
    fn honest_off_stretch(ways: &[f32]) -> Report {
        let mut f = GuidedFollower::new(line(), None, 20, CONVENTION);
        let obs = GraphObservation {
            viewpoint: 20,
            neighbours: ways
                .iter()
                .enumerate()
                .map(|(i, &b)| neighbour(30 + i, b))
                .collect(),
            ..GraphObservation::default()
        };
        assert_eq!(f.act(&obs), GraphStep::Ended);
        f.report()
    }

    #[test]
    fn an_honest_follower_fails_where_it_cannot_go_on() {
        // Ways on, none of them the turn: failure; no way on: blocked.
        assert_eq!(honest_off_stretch(&[150.0, -120.0]).status, Status::Failed);
        assert_eq!(honest_off_stretch(&[]).status, Status::Blocked);
    }

    /// The report at the end of every run, faulty or honest, is the
    /// convention's report for what it claims after the moves it made: no
    /// field tells a fault, the stretch's length or the follower apart
    /// from the executor it stands in for.
    #[test]
    fn a_faulty_report_reads_as_an_honest_one() {
        let cases = [
            None,
            Some(Fault::Short(1)),
            Some(Fault::Short(2)),
            Some(Fault::Overshoot(1)),
            Some(Fault::Overshoot(2)),
            Some(Fault::WrongBranch(0)),
            Some(Fault::WrongBranch(1)),
            Some(Fault::Stall(0)),
            Some(Fault::Stall(2)),
            Some(Fault::FalseFailure(0)),
            Some(Fault::FalseFailure(2)),
        ];
        for fault in cases {
            for at in [0, 1] {
                let (path, report, _) = run(fault, at);
                let moves = path.len() as u32 - 1;
                assert_eq!(
                    report,
                    CONVENTION.report(report.status, moves),
                    "{fault:?} from {at}"
                );
            }
        }
        // Honest failures and blocks read the same way.
        assert_eq!(
            honest_off_stretch(&[150.0]),
            CONVENTION.report(Status::Failed, 0)
        );
        assert_eq!(
            honest_off_stretch(&[]),
            CONVENTION.report(Status::Blocked, 0)
        );
        // A short claim and an honest one after as many moves: the same.
        let (short, _, _) = run(Some(Fault::Short(1)), 0);
        let (honest, _, _) = run(None, 1);
        assert_eq!(short.len(), honest.len());
        assert_eq!(run(Some(Fault::Short(1)), 0).1, run(None, 1).1);
        // The follower takes the convention it is given.
        let mut f = GuidedFollower::new(line(), None, 0, CONVENTION);
        assert_eq!(f.convention(), CONVENTION);
        assert!(matches!(f.act(&obs_at(0)), GraphStep::Move(1)));
        assert_eq!(f.report(), CONVENTION.report(Status::Running, 1));
    }

    #[test]
    fn faults_are_drawn_at_the_rate_and_only_where_they_can_happen() {
        let mut rng = Rng::new(7);
        let drawn = (0..2000)
            .filter(|_| Fault::draw(&mut rng, 0.3, 3).is_some())
            .count();
        assert!((500..700).contains(&drawn), "{drawn} of 2000 at 30%");
        assert!((0..200).all(|_| Fault::draw(&mut rng, 0.0, 3).is_none()));
        for _ in 0..200 {
            let f = Fault::draw(&mut rng, 1.0, 0).unwrap();
            assert!(matches!(f, Fault::Overshoot(_) | Fault::Stall(0)), "{f:?}");
        }
    }
}

//! Places: the room the agent is in, as an instance in the order visited.
//!
//! A region estimate is a per-frame reading, and near a door it reads the
//! room on the other side about a third of the time (the houses' simulator
//! does exactly that; a real room classifier does it too). A stage handoff
//! that tests the raw reading, even held for a few frames, hands off in the
//! doorway. The tracker therefore moves to another place only when the
//! readings for that room kind have outweighed those for the current place
//! by `margin` (a CUSUM change detector per candidate kind): a reading of the
//! candidate counts +1, a reading of the current place −1, anything else 0,
//! and the score never drops below zero. Flicker around a door is a random
//! walk with negative drift, which reaches the margin with probability about
//! (p / (1 − p))^margin for a flip rate p; walking into the room is a positive
//! drift that reaches it in about `margin` steps.
//!
//! Each change is a new visit: places are instances by visit, so "exit the
//! bedroom … into the bedroom" can require a place entered after the start.
//!
//! A door passage is a change of place too, whatever the readings say: two
//! bedrooms joined by double doors read "bedroom" on both sides, and only
//! the passage tells them apart. Where the host reports a position, the
//! tracker notes where the agent stood when a door was nearest (within
//! [`Doorway::near`] metres: the agent is in the doorway) and where it stood
//! last before, [`Doorway::clear`] metres back; once it is that far from the
//! doorway again, it passed through if it came out on the other side (the
//! two offsets from the doorway point apart), and turned back if not. A
//! passage that the readings already moved the place for, or that they are
//! about to (another kind has the lead), is that change, not a second one.
//!
//! Where the host reports a position (odometry, a graph's viewpoint), a visit
//! is also matched to the places before it: it is a **revisit** once the agent
//! has stood within `radius` of where it stood during an earlier visit of a
//! place of the same kind (walking back through a door crosses the old trail;
//! two bedrooms' trails are a wall apart). Without positions no visit is a
//! revisit: a second visit of one room and a first visit of another of the
//! same kind look alike, and the tracker does not guess.

use crate::ontology::LabelId;
use serde::Serialize;
use std::collections::VecDeque;

/// How a door passage is judged (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Doorway {
    /// A door detected this close puts the agent in its doorway.
    pub near: f64,
    /// How far from the doorway the agent must be, before and after, for a
    /// passage to count: a side is judged from there.
    pub clear: f64,
}

impl Default for Doorway {
    fn default() -> Self {
        Doorway {
            near: 0.5,
            clear: 1.0,
        }
    }
}

/// Positions kept to find where a passage began (a few metres of walking).
const RECENT: usize = 24;

/// A door the agent is passing: where it stood in the doorway and before.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Passage {
    /// Where the agent stood when the door was nearest.
    doorway: [f64; 2],
    nearest: f64,
    /// Where it stood last, [`Doorway::clear`] back, before reaching the doorway.
    before: [f64; 2],
    /// The step it reached the doorway.
    began: u32,
    /// The length of the current place's trail then: what follows was
    /// walked on the far side, if the agent went through.
    trail_at_doorway: usize,
}

/// One visit of a place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Visit {
    /// The room kind.
    pub kind: LabelId,
    /// The step it was entered (0 for the start place).
    pub entered: u32,
    /// It was entered through a door the agent was followed passing, not
    /// by a change of readings alone.
    pub through_door: bool,
}

/// Tracks the place the agent is in from region readings and door
/// passages (the packet's `place*` fields).
#[derive(Debug, Clone, Default)]
pub struct PlaceTracker {
    margin: u32,
    /// How close to an earlier visit's trail makes a revisit (metres).
    radius: f64,
    doorway: Doorway,
    /// Every place visited, in order; the last is the current one.
    visits: Vec<Visit>,
    /// Where the agent stood during each visit (positions the host reported).
    trails: Vec<Vec<[f64; 2]>>,
    /// Whether the current visit has been matched to an earlier one.
    revisit: bool,
    /// Per candidate kind, its evidence over the current place.
    scores: Vec<(LabelId, u32)>,
    /// The latest positions, newest last (for where a passage began).
    recent: VecDeque<[f64; 2]>,
    /// A door passage under way.
    passage: Option<Passage>,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl PlaceTracker {
    /// `margin`: net readings a new kind needs (1: every reading moves it);
    /// `radius`: how near an earlier visit's trail makes a revisit;
    /// `doorway`: how a door passage is judged.
    pub fn new(margin: u32, radius: f64, doorway: Doorway) -> PlaceTracker {
        PlaceTracker {
            margin: margin.max(1),
            radius,
            doorway,
            ..PlaceTracker::default()
        }
    }

    /// The current visit returns to a place of its kind visited before.
    pub fn revisited(&self) -> bool {
        self.revisit
    }

    /// Records where the agent stands, in the current visit, and matches the
    /// visit to an earlier one of its kind it has come back to.
    pub fn locate(&mut self, position: Option<[f64; 2]>) {
        let (Some(p), Some(cur)) = (position, self.current()) else {
            return;
        };
        let k = self.visits.len() - 1;
        if !self.revisit {
            let r2 = self.radius * self.radius;
            let near = |q: &[f64; 2]| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) <= r2;
            self.revisit = self.visits[..k]
                .iter()
                .zip(&self.trails)
                .any(|(v, trail)| v.kind == cur.kind && trail.iter().any(near));
        }
        // Turning in place repeats a position; the trail needs it once.
        if self.trails[k].last() != Some(&p) {
            self.trails[k].push(p);
        }
    }

    /// Follows a door passage: `door` is the distance of the nearest door
    /// detected this step (none in view: `None`), `position` where the host
    /// believes the agent is. Returns the new visit when the agent has come
    /// through a door into another room that reads as the same kind.
    pub fn pass_door(
        &mut self,
        door: Option<f64>,
        position: Option<[f64; 2]>,
        step: u32,
    ) -> Option<Visit> {
        let p = position?;
        let Doorway { near, clear } = self.doorway;
        let mut entered = None;
        if let Some(pass) = self.passage.filter(|pass| dist(p, pass.doorway) >= clear) {
            self.passage = None;
            let (o, a, b) = (pass.doorway, pass.before, p);
            let through = (a[0] - o[0]) * (b[0] - o[0]) + (a[1] - o[1]) * (b[1] - o[1]) < 0.0;
            match self.current() {
                // Unless the readings moved the place during the passage, or
                // another kind leads them: that is this passage's change.
                Some(cur) if through && cur.entered < pass.began && self.scores.is_empty() => {
                    let v = Visit {
                        kind: cur.kind,
                        entered: step,
                        through_door: true,
                    };
                    // The doorway and beyond belong to the room it led into.
                    let beyond = match self.trails.last_mut() {
                        Some(t) => t.split_off(pass.trail_at_doorway.min(t.len())),
                        None => vec![],
                    };
                    self.visits.push(v);
                    self.trails.push(beyond);
                    self.revisit = false;
                    entered = Some(v);
                }
                _ => {}
            }
        }
        if let Some(d) = door.filter(|d| *d <= near) {
            match &mut self.passage {
                Some(pass) if d < pass.nearest => {
                    pass.doorway = p;
                    pass.nearest = d;
                }
                Some(_) => {}
                None => {
                    let before = self.recent.iter().rev().find(|q| dist(**q, p) >= clear);
                    if let Some(before) = before.copied() {
                        // This step's position is already on the trail.
                        let trail = self.trails.last().map_or(0, |t| t.len().saturating_sub(1));
                        self.passage = Some(Passage {
                            doorway: p,
                            nearest: d,
                            before,
                            began: step,
                            trail_at_doorway: trail,
                        });
                    }
                }
            }
        }
        if self.recent.back() != Some(&p) {
            if self.recent.len() == RECENT {
                self.recent.pop_front();
            }
            self.recent.push_back(p);
        }
        entered
    }

    /// The current place, if any reading has come yet.
    pub fn current(&self) -> Option<Visit> {
        self.visits.last().copied()
    }

    /// Places entered since the start place (0: still in it).
    pub fn entered(&self) -> u32 {
        self.visits.len().saturating_sub(1) as u32
    }

    /// The visit index of the current place (0: the start place).
    pub fn index(&self) -> Option<usize> {
        self.visits.len().checked_sub(1)
    }

    /// Takes one reading; returns the new visit when the place changed.
    pub fn observe(&mut self, reading: Option<LabelId>, step: u32) -> Option<Visit> {
        let r = reading?;
        let Some(cur) = self.current() else {
            let v = Visit {
                kind: r,
                entered: step,
                through_door: false,
            };
            self.visits.push(v);
            self.trails.push(vec![]);
            return None;
        };
        if r == cur.kind {
            for (_, s) in self.scores.iter_mut() {
                *s = s.saturating_sub(1);
            }
            self.scores.retain(|(_, s)| *s > 0);
            return None;
        }
        let score = match self.scores.iter_mut().find(|(k, _)| *k == r) {
            Some((_, s)) => {
                *s += 1;
                *s
            }
            None => {
                self.scores.push((r, 1));
                1
            }
        };
        if score < self.margin {
            return None;
        }
        self.scores.clear();
        let v = Visit {
            kind: r,
            entered: step,
            through_door: false,
        };
        self.visits.push(v);
        self.trails.push(vec![]);
        self.revisit = false;
        Some(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BED: LabelId = 1;
    const HALL: LabelId = 2;
    const BATH: LabelId = 3;

    fn run(t: &mut PlaceTracker, readings: &[LabelId]) -> Vec<Option<Visit>> {
        readings
            .iter()
            .enumerate()
            .map(|(i, r)| t.observe(Some(*r), i as u32))
            .collect()
    }

    #[test]
    fn flicker_at_a_door_does_not_move_the_place() {
        let mut t = PlaceTracker::new(4, 0.5, Doorway::default());
        // In the bedroom by the door: every other reading is the hallway.
        let changes = run(
            &mut t,
            &[BED, HALL, BED, HALL, HALL, BED, HALL, BED, BED, HALL],
        );
        assert!(changes.iter().all(Option::is_none));
        assert_eq!(t.current().unwrap().kind, BED);
        assert_eq!(t.entered(), 0);
    }

    #[test]
    fn walking_in_moves_it_once_the_margin_is_reached() {
        let mut t = PlaceTracker::new(4, 0.5, Doorway::default());
        let changes = run(&mut t, &[BED, BED, HALL, BATH, HALL, HALL, HALL, HALL]);
        let at: Vec<usize> = (0..changes.len())
            .filter(|i| changes[*i].is_some())
            .collect();
        // A reading of a third room neither helps nor hurts the hallway.
        assert_eq!(at, vec![6]);
        assert_eq!(
            t.current().unwrap(),
            Visit {
                kind: HALL,
                entered: 6,
                through_door: false,
            }
        );
        assert_eq!(t.entered(), 1);
    }

    #[test]
    fn a_second_room_of_a_kind_is_a_new_visit() {
        let mut t = PlaceTracker::new(2, 0.5, Doorway::default());
        run(&mut t, &[BED, HALL, HALL, BED, BED]);
        assert_eq!(t.entered(), 2);
        assert_eq!(t.current().unwrap().kind, BED);
        assert_eq!(t.index(), Some(2));
    }

    #[test]
    fn margin_one_follows_every_reading() {
        let mut t = PlaceTracker::new(1, 0.5, Doorway::default());
        run(&mut t, &[BED, HALL, BED]);
        assert_eq!(t.entered(), 2);
    }

    /// Readings with positions: (kind, x) along a corridor-like line.
    fn walk(t: &mut PlaceTracker, steps: &[(LabelId, f64)]) -> Vec<bool> {
        steps
            .iter()
            .enumerate()
            .map(|(i, &(r, x))| {
                t.observe(Some(r), i as u32);
                t.locate(Some([x, 0.0]));
                t.revisited()
            })
            .collect()
    }

    #[test]
    fn walking_back_into_a_room_is_a_revisit_and_another_of_its_kind_is_not() {
        let mut t = PlaceTracker::new(2, 0.5, Doorway::default());
        // Bedroom at x 0..2, hall at 3..5, a second bedroom at 6..8.
        let out = walk(
            &mut t,
            &[
                (BED, 0.0),
                (BED, 1.0),
                (BED, 2.0),
                (HALL, 3.0),
                (HALL, 4.0),
                (HALL, 5.0),
                (BED, 6.0),
                (BED, 7.0),
            ],
        );
        assert_eq!(t.entered(), 2);
        assert!(out.iter().all(|r| !r), "a new bedroom: {out:?}");
        // Back through the hall into the first bedroom.
        let back = walk(
            &mut t,
            &[
                (HALL, 5.0),
                (HALL, 4.0),
                (HALL, 3.0),
                (BED, 2.6),
                (BED, 2.2),
                (BED, 1.6),
            ],
        );
        assert_eq!(t.current().unwrap().kind, BED);
        assert_eq!(t.entered(), 4);
        // Step by step: the first reading still counts for the second
        // bedroom (the margin is two); then the hall, crossing its own old
        // trail at once; the bedroom reading at 2.6 m is still the hall's;
        // the bedroom entered at 2.2 m stands 0.2 m from where the agent
        // stood in it before.
        assert_eq!(back, vec![false, true, true, true, true, true]);
    }

    /// Walks along x at y = 0 reading `kind` throughout, a door at x = 2
    /// (its detected distance is how far the agent is from it, while it is
    /// ahead); returns the steps that entered a place.
    fn walk_by_door(t: &mut PlaceTracker, xs: &[f64]) -> Vec<u32> {
        let mut entered = vec![];
        for (i, &x) in xs.iter().enumerate() {
            let step = i as u32;
            t.observe(Some(BED), step);
            t.locate(Some([x, 0.0]));
            let door = (x <= 2.0).then_some(2.0 - x);
            if let Some(v) = t.pass_door(door, Some([x, 0.0]), step) {
                assert!(v.through_door);
                entered.push(step);
            }
        }
        entered
    }

    #[test]
    fn through_a_door_into_a_room_that_reads_alike_is_a_new_place() {
        let mut t = PlaceTracker::new(3, 0.5, Doorway::default());
        let xs: Vec<f64> = (0..16).map(|i| i as f64 * 0.25).collect();
        // In the doorway at x = 2 (step 8); 1 m past it at x = 3 (step 12).
        assert_eq!(walk_by_door(&mut t, &xs), vec![12]);
        assert_eq!(t.entered(), 1);
        assert_eq!(t.current().unwrap().kind, BED);
        assert!(!t.revisited());
    }

    #[test]
    fn into_a_doorway_and_back_is_no_passage() {
        let mut t = PlaceTracker::new(3, 0.5, Doorway::default());
        let xs = [
            0.0, 0.5, 1.0, 1.5, 1.75, 2.0, 1.75, 1.5, 1.0, 0.75, 0.5, 0.25,
        ];
        assert_eq!(walk_by_door(&mut t, &xs), Vec::<u32>::new());
        assert_eq!(t.entered(), 0);
    }

    #[test]
    fn back_through_the_door_is_a_revisit_of_the_first_room() {
        let mut t = PlaceTracker::new(3, 0.5, Doorway::default());
        let mut xs: Vec<f64> = (0..16).map(|i| i as f64 * 0.25).collect();
        xs.extend((0..16).rev().map(|i| i as f64 * 0.25));
        let entered = walk_by_door(&mut t, &xs);
        assert_eq!(entered.len(), 2, "{entered:?}");
        assert_eq!(t.entered(), 2);
        assert!(t.revisited());
    }

    #[test]
    fn a_passage_the_readings_already_moved_the_place_for_is_not_counted_twice() {
        let mut t = PlaceTracker::new(2, 0.5, Doorway::default());
        let mut entered = vec![];
        for i in 0..16u32 {
            let x = i as f64 * 0.25;
            let reading = if x < 2.3 { BED } else { HALL };
            t.observe(Some(reading), i);
            t.locate(Some([x, 0.0]));
            if t.pass_door((x <= 2.0).then_some(2.0 - x), Some([x, 0.0]), i)
                .is_some()
            {
                entered.push(i);
            }
        }
        assert!(entered.is_empty());
        assert_eq!(t.entered(), 1);
        assert_eq!(t.current().unwrap().kind, HALL);
    }

    #[test]
    fn no_positions_no_passage() {
        let mut t = PlaceTracker::new(3, 0.5, Doorway::default());
        for i in 0..16u32 {
            t.observe(Some(BED), i);
            assert_eq!(t.pass_door(Some(0.1), None, i), None);
        }
        assert_eq!(t.entered(), 0);
    }

    #[test]
    fn without_positions_nothing_is_a_revisit() {
        let mut t = PlaceTracker::new(1, 0.5, Doorway::default());
        for r in [BED, HALL, BED] {
            t.observe(Some(r), 0);
            t.locate(None);
        }
        assert_eq!(t.entered(), 2);
        assert!(!t.revisited());
    }

    #[test]
    fn no_reading_no_place() {
        let mut t = PlaceTracker::new(3, 0.5, Doorway::default());
        assert_eq!(t.observe(None, 0), None);
        assert_eq!(t.current(), None);
        assert_eq!(t.index(), None);
    }
}

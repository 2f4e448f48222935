//! Route navigation on the graph: neighbours scored by the stage's words.

use super::ANNOTATION_RADIUS_M;
use super::{
    angle_diff, direction_of, here, sighted_towards, vertical_of, words_of, GraphExecutor,
    GraphStep, ReportConvention, Track,
};
use crate::executors::{Goal, Report, Status};
use crate::graph::GraphObservation;

#[derive(Debug, Clone, Default)]
pub struct GraphRouteNav {
    /// Its knobs, the same in every episode.
    pub config: GraphRouteNavConfig,
    t: Track,
    /// What the stage's words ask for, read once at its start.
    words: StageWords,
    /// A landmark to pass has been seen ahead during this stage.
    seen_ahead: bool,
    /// Where a turn at a landmark stands ("turn left at the door").
    turn: TurnAtLandmark,
    /// The stage's object target has been sighted during this stage.
    target_sighted: bool,
}

/// A turn at a landmark: on the way to it, due (the next move turns), made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum TurnAtLandmark {
    #[default]
    Approaching,
    Due,
    Made,
}

/// What route navigation reads off a stage's words.
#[derive(Debug, Clone, Copy, Default)]
struct StageWords {
    /// The first move's heading ([`direction_of`]).
    direction: Option<f32>,
    /// Up or down the stairway ([`vertical_of`]).
    vertical: f32,
    /// A turn and nothing to walk: "turn left".
    bare_turn: bool,
    /// To the far end of a room ([`ends_at_the_end`]).
    to_the_end: bool,
    /// The turn is made at a landmark, not where the stage begins
    /// ([`turns_at_a_landmark`]).
    turn_at: bool,
}

impl StageWords {
    fn read(text: &str) -> StageWords {
        let direction = direction_of(text);
        let lower = text.to_lowercase();
        let walks = [
            "walk", "go", "continue", "head", "move", "proceed", "down", "through", "past",
            "along", "enter", "exit", "leave",
        ]
        .iter()
        .any(|w| lower.contains(w));
        StageWords {
            direction,
            vertical: vertical_of(text),
            bare_turn: direction.is_some() && !walks,
            to_the_end: ends_at_the_end(text),
            turn_at: direction.is_some_and(|d| d != 0.0) && turns_at_a_landmark(text),
        }
    }
}

/// The graph route navigation's knobs (see the module doc of
/// `graph::executors` for what it does with them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphRouteNavConfig {
    /// Moves before it gives up on a stage (reports failure).
    pub max_moves: u32,
    /// Moves a stage that names nothing it can check takes, and a bare turn.
    pub unchecked_moves: u32,
    pub bare_turn_moves: u32,
    /// Self-confidence it reports at the start.
    pub start_confidence: f32,
    /// A landmark is ahead within this many degrees of the heading, and
    /// behind beyond it.
    pub ahead_deg: f32,
    /// A neighbour this close to straight on (degrees) still continues a
    /// room the agent is following to its end.
    pub onward_deg: f32,
    /// Neighbour scores: heading towards the named direction counts
    /// cos(angle off it); with no direction, `straight_weight` times
    /// cos(angle off straight on).
    pub straight_weight: f32,
    /// The stairway the words name, up or down: this times the rise's sign.
    pub stairs_weight: f32,
    /// A neighbour in the room to enter, or out of the room to leave.
    pub region_weight: f32,
    /// Along a room being followed: a neighbour that stays in it.
    pub along_weight: f32,
    /// A sighting of the target towards the neighbour: this times its
    /// confidence (a room sighted counts `region_weight` times).
    pub sighting_weight: f32,
    /// A sensitivity check, not the benchmark's executor: when its moves are
    /// spent and the stage's object target was never sighted, claim success
    /// instead of reporting failure. On R2R most such targets are there,
    /// only unannotated; the agents that retry or replan on a failure (the
    /// baselines) gain from the claim, the layer reads that perception has
    /// nothing on the target either way.
    pub claim_unseen_target: bool,
}

impl Default for GraphRouteNavConfig {
    fn default() -> Self {
        GraphRouteNavConfig {
            max_moves: 4,
            unchecked_moves: 2,
            bare_turn_moves: 1,
            start_confidence: 0.6,
            ahead_deg: 90.0,
            onward_deg: 60.0,
            straight_weight: 0.5,
            stairs_weight: 1.5,
            region_weight: 2.0,
            along_weight: 1.0,
            sighting_weight: 3.0,
            claim_unseen_target: false,
        }
    }
}

impl GraphExecutor for GraphRouteNav {
    fn name(&self) -> &'static str {
        "route_nav"
    }

    fn start(&mut self, goal: Goal, obs: &GraphObservation) {
        self.words = StageWords::read(&goal.text);
        self.t.start(goal, obs, self.config.start_confidence);
        self.seen_ahead = false;
        self.turn = TurnAtLandmark::Approaching;
        self.target_sighted = false;
    }

    fn act(&mut self, obs: &GraphObservation) -> GraphStep {
        let to = self.choose(obs);
        GraphStep::moving(to)
    }

    fn report(&self) -> Report {
        self.t.report
    }

    fn convention(&self) -> ReportConvention {
        ReportConvention {
            confidence: self.config.start_confidence,
            moves: self.config.max_moves,
        }
    }
}

impl GraphRouteNav {
    /// Route navigation with these knobs.
    pub fn with(config: GraphRouteNavConfig) -> GraphRouteNav {
        GraphRouteNav {
            config,
            ..GraphRouteNav::default()
        }
    }

    /// The neighbour to move to next, or `None` once it has ended.
    fn choose(&mut self, obs: &GraphObservation) -> Option<usize> {
        let g = self.t.goal.clone()?;
        if self.t.report.status != Status::Running {
            return None;
        }
        let c = self.config;
        let exit = g.action == "exit";
        let moved = self.t.moves > 0;
        // "Walk past the table": passed once it has been ahead and is no
        // longer (behind, or out of sight).
        let passing = g.action == "pass" && !g.target_is_room && g.target.is_some();
        let ahead = |t: &str| {
            obs.detections
                .iter()
                .any(|d| d.class == t && d.bearing.abs() <= c.ahead_deg)
        };
        if let (true, Some(t)) = (passing, g.target.as_deref()) {
            self.seen_ahead |= ahead(t);
        }
        if let (false, Some(t)) = (g.target_is_room, g.target.as_deref()) {
            self.target_sighted |= obs.detections.iter().any(|d| d.class == t);
        }
        // "Turn right at the stairs": on to the landmark, then the turn.
        let words = self.words;
        let turning_at = g.action == "turn" && !g.target_is_room && words.turn_at;
        if let (true, Some(t)) = (turning_at, g.target.as_deref()) {
            if self.turn == TurnAtLandmark::Approaching
                && here(obs, t, ANNOTATION_RADIUS_M).is_some()
            {
                self.turn = TurnAtLandmark::Due;
            }
        }
        // "Walk down the hallway", "to the end of the room": a room to go
        // along, which ends where it does not go on ahead.
        let along = matches!(g.action.as_str(), "follow" | "cross") || words.to_the_end;
        let onward_in = |room: &str| {
            obs.neighbours.iter().any(|n| {
                n.region.as_deref() == Some(room)
                    && angle_diff(n.bearing, 0.0) <= c.onward_deg
                    && !self.t.visited.contains(&n.viewpoint)
            })
        };
        // Has the stage's own criterion been met?
        let done = match g.target.as_deref() {
            Some(room) if g.target_is_room => {
                if exit {
                    moved && obs.region.as_deref() != Some(room)
                } else if along && obs.region.as_deref() == Some(room) {
                    moved && !onward_in(room)
                } else {
                    moved && obs.region.as_deref() == Some(room)
                }
            }
            Some(target) if passing => moved && self.seen_ahead && !ahead(target),
            Some(_) if turning_at => self.turn == TurnAtLandmark::Made,
            Some(target) => here(obs, target, ANNOTATION_RADIUS_M).is_some() && (moved || !exit),
            // "Exit the room": out of the one it stands in.
            None if exit => moved && obs.region != self.t.start_region,
            None => {
                self.t.moves
                    >= if words.bare_turn {
                        c.bare_turn_moves
                    } else {
                        c.unchecked_moves
                    }
            }
        };
        if done {
            return self.t.end(Status::Succeeded);
        }
        if self.t.moves >= c.max_moves {
            let never_sighted = !g.target_is_room && g.target.is_some() && !self.target_sighted;
            return self.t.end(if c.claim_unseen_target && never_sighted {
                Status::Succeeded
            } else {
                Status::Failed
            });
        }
        let turn_now = turning_at && self.turn == TurnAtLandmark::Due;
        let desired = if turning_at {
            // Towards the landmark (its sightings decide) until it is
            // reached; then the turn, from the heading there.
            if turn_now {
                self.turn = TurnAtLandmark::Made;
                words.direction
            } else {
                None
            }
        } else if moved {
            Some(0.0)
        } else {
            words.direction
        };
        let vertical = words.vertical;
        let from_region = if exit {
            g.target.clone()
        } else {
            self.t.start_region.clone()
        };
        let pick = self.t.best(obs, |n| {
            let mut s = match desired {
                Some(a) => (angle_diff(n.bearing, a).to_radians()).cos(),
                None => c.straight_weight * (angle_diff(n.bearing, 0.0).to_radians()).cos(),
            };
            if vertical != 0.0 {
                s += c.stairs_weight * (n.rise * vertical).clamp(-1.0, 1.0);
            }
            match g.target.as_deref() {
                Some(room) if g.target_is_room => {
                    let there = n.region.as_deref() == Some(room);
                    if along && there && obs.region.as_deref() == Some(room) {
                        // Along the room: keep to it, the straightest way on.
                        s += c.along_weight;
                    } else if exit {
                        if n.region.is_some() && n.region != from_region {
                            s += c.region_weight;
                        }
                    } else if there {
                        s += c.region_weight;
                    } else {
                        s += sighted_towards(obs, room, n.bearing) * c.region_weight;
                    }
                }
                // At the landmark the turn leads, not the landmark.
                Some(_) if turn_now => {}
                Some(target) => s += c.sighting_weight * sighted_towards(obs, target, n.bearing),
                None if exit && n.region.is_some() && n.region != from_region => {
                    s += c.region_weight
                }
                None => {}
            }
            s
        });
        match pick {
            Some(v) => self.t.go(obs.viewpoint, v, self.convention()),
            None => self.t.end(Status::Blocked),
        }
    }
}

/// Whether the words send the agent to the far end of a room ("to the end
/// of the hall", "all the way down").
fn ends_at_the_end(text: &str) -> bool {
    let t = text.to_lowercase();
    ["end of", "the end", "all the way", "length of"]
        .iter()
        .any(|p| t.contains(p))
}

/// Whether the words place the turn at a landmark ("turn right at the
/// stairs", "once you reach the chair, turn left", "turn left after the
/// door", "in front of the statue") rather than where the stage begins
/// ("turn left into the kitchen", "turn left towards the door").
fn turns_at_a_landmark(text: &str) -> bool {
    words_of(text).iter().any(|w| {
        matches!(
            w.as_str(),
            "at" | "when" | "once" | "after" | "reach" | "reaching" | "front"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::{ends_at_the_end, turns_at_a_landmark, GraphRouteNav, GraphRouteNavConfig};
    use crate::executors::{Goal, Status};
    use crate::graph::executors::{GraphExecutor, GraphStep};
    use crate::graph::{GraphObservation, Neighbour};
    use crate::perception::Detection;

    /// Standing on `at` with neighbours (viewpoint, bearing) and the stairs
    /// seen at `stairs_m` straight ahead.
    fn view(at: usize, neighbours: &[(usize, f32)], stairs_m: f32) -> GraphObservation {
        GraphObservation {
            viewpoint: at,
            region: Some("hallway".into()),
            detections: vec![Detection {
                class: "stairs".into(),
                distance: stairs_m,
                bearing: 0.0,
                confidence: 0.8,
            }],
            neighbours: neighbours
                .iter()
                .map(|&(viewpoint, bearing)| Neighbour {
                    viewpoint,
                    bearing,
                    distance: 2.0,
                    rise: 0.0,
                    region: Some("hallway".into()),
                })
                .collect(),
        }
    }

    /// A stage's goal with an object target.
    fn goal(action: &str, target: &str, text: &str) -> Goal {
        Goal {
            action: action.into(),
            target: Some(target.into()),
            text: text.into(),
            target_is_room: false,
            target_is_door: false,
            avoid: vec![],
        }
    }

    #[test]
    fn a_turn_at_a_landmark_goes_on_to_it_and_turns_there() {
        let mut nav = GraphRouteNav::default();
        let goal = goal("turn", "stairs", "turn right at the stairs");
        let far = view(0, &[(1, 0.0), (2, -90.0)], 6.0);
        nav.start(goal, &far);
        assert_eq!(
            nav.act(&far),
            GraphStep::Move(1),
            "on towards the stairs first"
        );
        let at_stairs = view(1, &[(3, 0.0), (4, -90.0)], 1.0);
        assert_eq!(
            nav.act(&at_stairs),
            GraphStep::Move(4),
            "the right turn, there"
        );
        assert_eq!(nav.act(&view(4, &[(5, 0.0)], 2.5)), GraphStep::Ended);
        assert_eq!(nav.report().status, Status::Succeeded);
    }

    /// The 4678_0 case of R2R train ("walk towards vanity"): the sighting
    /// lies on the line of one neighbour, another is 42° off it and
    /// straighter; the sighting's line wins.
    #[test]
    fn a_sighting_leads_to_the_neighbour_on_its_line() {
        let mut nav = GraphRouteNav::default();
        let goal = goal("go_to", "counter", "walk towards vanity");
        let mut start = view(0, &[(1, -153.0), (2, -111.0), (3, 68.0)], 9.0);
        start.detections = vec![Detection {
            class: "counter".into(),
            distance: 3.7,
            bearing: -153.0,
            confidence: 0.33,
        }];
        nav.start(goal, &start);
        assert_eq!(nav.act(&start), GraphStep::Move(1));
    }

    /// Route navigation walked out of moves, its target seen or not: how
    /// its report ends, by default and when it claims unseen targets.
    fn spent(claim: bool, target: &str) -> Status {
        let mut nav = GraphRouteNav::with(GraphRouteNavConfig {
            claim_unseen_target: claim,
            ..GraphRouteNavConfig::default()
        });
        let goal = goal("go_to", target, &format!("walk to the {target}"));
        // Stairs always in view, 6 m off: seen, never reached.
        let at = |v: usize| view(v, &[(v + 1, 0.0)], 6.0);
        nav.start(goal, &at(0));
        let mut v = 0;
        while let GraphStep::Move(next) = nav.act(&at(v)) {
            v = next;
        }
        assert_eq!(v as u32, nav.config.max_moves, "it walks all its moves");
        nav.report().status
    }

    #[test]
    fn a_target_never_sighted_fails_unless_claimed() {
        assert_eq!(spent(false, "sofa"), Status::Failed);
        assert_eq!(spent(true, "sofa"), Status::Succeeded);
        assert_eq!(
            spent(true, "stairs"),
            Status::Failed,
            "a target it saw and did not reach is a failure, claimed or not"
        );
    }

    #[test]
    fn a_turn_at_a_landmark_is_told_from_a_turn_where_the_stage_begins() {
        assert!(turns_at_a_landmark("turn right at the stairs"));
        assert!(turns_at_a_landmark("Once you reach the chair, turn left"));
        assert!(turns_at_a_landmark("Turn left after doorway"));
        assert!(turns_at_a_landmark("Turn left in front of the statue"));
        assert!(!turns_at_a_landmark("turn left into the kitchen"));
        assert!(!turns_at_a_landmark("Turn left towards the door"));
    }

    #[test]
    fn the_far_end_of_a_room_is_read_from_the_words() {
        assert!(ends_at_the_end("Walk to the end of the hallway"));
        assert!(ends_at_the_end("go all the way down the hall"));
        assert!(!ends_at_the_end("Walk down the hallway"));
        assert!(!ends_at_the_end("Wait by the bend"));
    }
}

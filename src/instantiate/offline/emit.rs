//! Clauses into stage contracts: the evidence, handoff, reach and carriers
//! that follow from each clause's action.

use super::*;
use ExecutorRole::{Approach, Route, Search};

impl OfflineInstantiator<'_> {
    pub(super) fn emit(&self, instruction: &str, clauses: &[Clause], learned: &Learned) -> String {
        let mut s = String::from("workflow instantiated {\n");
        s.push_str(&format!("  instruction {}\n", quote(instruction)));
        if clauses.is_empty() {
            // Nothing to read: a single terminal stage that waits for the executor.
            s.push_str(&format!(
                "  terminal stage S1 {{\n    goal \"stop\"\n    action stop\n    handoff executor.status == succeeded;\n    carriers {}\n  }}\n}}\n",
                self.carriers(&[Approach, Search])
            ));
            return s;
        }
        let stages = self.with_implicit_stop(instruction, clauses);
        let clauses = &stages;
        let n = clauses.len();
        let mut prev_target: Option<LabelId> = None;
        // The room the route is in by now, once a stage entered one: a later
        // landmark is expected there (the cabinet "in the laundry", not the
        // one in the start room), so evidence elsewhere cannot promote to it.
        let mut room: Option<LabelId> = None;
        // Rooms the route has exited so far.
        let mut left: Vec<LabelId> = vec![];
        for (i, c) in clauses.iter().enumerate() {
            let terminal = i + 1 == n;
            let mut action = c.action;
            if terminal
                && !matches!(action, Action::Stop | Action::Wait)
                && clauses.iter().any(|c| c.stop_cue)
                && c.stop_cue
            {
                action = Action::Stop;
            }
            let lesson = learned.at((c.start, c.end));
            // "Exit the room into the corridor", "leave the office heading to
            // the dining room": the stage is done in the room it says where
            // to, not on leaving (the first move out reads another region
            // long before the corridor is reached). The room left is still
            // one the route has left.
            let is_room = |l: &&Landmark| self.onto.kind(l.label) == Some(LabelKind::Room);
            let leads_to = |l: &&Landmark| matches!(l.relation, Relation::Into | Relation::Towards);
            let destination = match action {
                Action::Exit => c.landmarks.iter().filter(is_room).find(leads_to),
                _ => None,
            };
            if let Some(d) = destination {
                let source = c.landmarks.iter().filter(is_room).find(|l| !leads_to(l));
                left.extend(source.map(|l| l.label).filter(|&l| l != d.label));
                action = Action::Enter;
            }
            let target = match destination {
                Some(d) => Some(d.label),
                None => self.main_landmark_learned(c, action, lesson).or(
                    if matches!(action, Action::Stop | Action::Wait) {
                        prev_target
                    } else {
                        None
                    },
                ),
            };
            let (mut expected, mut handoff, refine, carriers) =
                self.conditions(action, target, terminal, lesson);
            // A stage on the way repaired again and again without its
            // evidence ever holding: that evidence is what fails here (a
            // doorway labelled as the room it leads out of), and re-reading
            // will not change it. It takes its executor's word from now on.
            if !terminal && lesson.is_some_and(|l| l.repairs >= WIDEN_AFTER_REPAIRS) {
                handoff = format!("({handoff}) or executor.status == succeeded");
            }
            // "Exit the bedroom … into the bedroom": the second is another
            // bedroom, so being back where the agent stood in the first does
            // not hand the stage on (where the host gives no position,
            // `place_revisited` is never true and this changes nothing).
            let reentered = target
                .is_some_and(|t| self.onto.kind(t) == Some(LabelKind::Room) && left.contains(&t));
            if reentered && action != Action::Exit {
                // Every room handoff is a conjunction: no parentheses needed.
                handoff = format!("{handoff} and not place_revisited");
            }
            if action == Action::Exit {
                if let Some(t) = target {
                    left.push(t);
                }
            }
            let carriers = self.ordered_carriers(carriers, lesson, c.carrier.as_deref());
            let target_is_room = target.and_then(|t| self.onto.kind(t)) == Some(LabelKind::Room);
            if let (Some(r), false) = (room, target_is_room) {
                let r = self.onto.name(r);
                expected = expected.map(|e| format!("({e}) and region == {r}"));
                // The endpoint is the instance in the room the route entered:
                // one of its class elsewhere is a wrong stop. The place, not
                // the per-frame reading, so a target by a door still counts.
                if terminal && self.reach.stop_in_room {
                    handoff = format!("({handoff}) and place == {r}");
                }
            }
            match action {
                Action::Exit => room = None,
                _ if target_is_room => room = target,
                _ => {}
            }
            let conditions = (expected, handoff, refine, carriers);
            let target_name = target.map(|t| self.onto.name(t));
            Self::write_stage(&mut s, i, terminal, c, action, target_name, conditions);
            if target.is_some() {
                prev_target = target;
            }
        }
        s.push_str("}\n");
        s
    }

    /// The clauses, and after them an implicit stop at the last clause's
    /// target when the route ends on a search or an approach without saying
    /// "stop": the route still needs an endpoint.
    fn with_implicit_stop(&self, instruction: &str, clauses: &[Clause]) -> Vec<Clause> {
        let mut stages: Vec<Clause> = clauses.to_vec();
        if let Some(last) = clauses.last() {
            let ends_open = !matches!(last.action, Action::Stop | Action::Wait) && !last.stop_cue;
            if let (true, Some(t)) = (ends_open, self.main_landmark(last, last.action)) {
                if let Some(l) = last.landmarks.iter().find(|l| l.label == t) {
                    // Word indices count the words left after blanking directives.
                    let ws = crate::instantiate::text::words(
                        &crate::instantiate::directive::blank(instruction),
                    );
                    let mut k = l.word;
                    while k > last.words.0 && {
                        let w = ws[k - 1].text.as_str();
                        MODIFIERS.contains(&w) || matches!(w, "the" | "a" | "an" | "your")
                    } {
                        k -= 1;
                    }
                    let start = ws[k].start;
                    stages.push(Clause {
                        start,
                        end: last.end,
                        text: format!("stop at {}", &instruction[start..last.end]),
                        words: (k, last.words.1),
                        action: Action::Stop,
                        direction: None,
                        landmarks: vec![l.clone()],
                        stop_cue: false,
                        carrier: None,
                    });
                }
            }
        }
        stages
    }

    /// The carriers of `roles`, those that failed at this clause before put
    /// last, and the reading's preferred one (a model's `executor`) first.
    fn ordered_carriers(
        &self,
        roles: &[ExecutorRole],
        lesson: Option<&ClauseLesson>,
        preferred: Option<&str>,
    ) -> String {
        let carriers = self.carriers(roles);
        let mut carriers = match lesson {
            Some(l) => l.order_carriers(&carriers),
            None => carriers,
        };
        if let Some(pref) = preferred {
            let mut list: Vec<&str> = carriers.split(", ").collect();
            if let Some(k) = list.iter().position(|e| *e == pref) {
                let first = list.remove(k);
                list.insert(0, first);
                carriers = list.join(", ");
            }
        }
        carriers
    }

    /// Writes stage `i` (S{i+1}) as contract DSL.
    fn write_stage(
        s: &mut String,
        i: usize,
        terminal: bool,
        c: &Clause,
        action: Action,
        target: Option<&str>,
        (expected, handoff, refine, carriers): (Option<String>, String, Option<String>, String),
    ) {
        s.push('\n');
        s.push_str(&format!(
            "  {}stage S{} {{\n",
            if terminal { "terminal " } else { "" },
            i + 1
        ));
        s.push_str(&format!("    goal {}\n", quote(&c.text)));
        s.push_str(&format!("    action {}\n", action.dsl()));
        if let Some(t) = target {
            s.push_str(&format!("    target {t}\n"));
        }
        s.push_str(&format!("    span {}..{}\n", c.start, c.end));
        if let Some(e) = expected {
            s.push_str(&format!("    expected {e};\n"));
        }
        s.push_str(&format!("    handoff {handoff};\n"));
        if let Some(r) = refine {
            s.push_str(&format!("    refine {r};\n"));
        }
        s.push_str(&format!("    carriers {carriers}\n"));
        if i == 0 {
            s.push_str("    status active\n");
        }
        s.push_str("  }\n");
    }

    /// The landmark a clause is about, its contradicted landmarks set aside
    /// while another of the same kind remains ("walk to the sofa next to the
    /// table", the sofa never confirmed: the table). A room never gives way to
    /// a door the clause passes through: that re-reading sent the agent to the
    /// nearest door of the kind and cost 4.6 points (tuning seeds 11-12).
    /// With none left, the first reading stands.
    fn main_landmark_learned(
        &self,
        c: &Clause,
        action: Action,
        lesson: Option<&ClauseLesson>,
    ) -> Option<LabelId> {
        if let Some(l) = lesson.filter(|l| !l.contradicted.is_empty()) {
            let first = self.main_landmark(c, action);
            let kind = first.and_then(|t| self.onto.kind(t));
            let mut rest = c.clone();
            rest.landmarks
                .retain(|m| !l.contradicted.contains(&m.label) && self.onto.kind(m.label) == kind);
            if let Some(t) = self.main_landmark(&rest, action) {
                return Some(t);
            }
        }
        self.main_landmark(c, action)
    }

    /// The landmark a clause is about, by its action and relations.
    pub(in crate::instantiate) fn main_landmark(
        &self,
        c: &Clause,
        action: Action,
    ) -> Option<LabelId> {
        let kind = |l: &Landmark| self.onto.kind(l.label);
        let rel = |r: Relation| c.landmarks.iter().find(|l| l.relation == r);
        let pick = match action {
            Action::Exit => c
                .landmarks
                .iter()
                .find(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| {
                    c.landmarks
                        .iter()
                        .find(|l| kind(l) == Some(LabelKind::Door))
                }),
            Action::Enter => rel(Relation::Into)
                .filter(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| {
                    c.landmarks
                        .iter()
                        .find(|l| kind(l) == Some(LabelKind::Room))
                })
                .or_else(|| rel(Relation::Into))
                .or_else(|| c.landmarks.first()),
            Action::Pass => rel(Relation::Past).or_else(|| c.landmarks.first()),
            // "follow the hallway past the banister", "cross the dining room
            // past the table": the space is the stage; the landmark is passed.
            Action::Follow | Action::Cross => c
                .landmarks
                .iter()
                .find(|l| kind(l) == Some(LabelKind::Room))
                .or_else(|| rel(Relation::Past))
                .or_else(|| rel(Relation::Along))
                .or_else(|| c.landmarks.last()),
            Action::Stop | Action::Wait => [
                Relation::NextTo,
                Relation::InFrontOf,
                Relation::At,
                Relation::Towards,
                Relation::Between,
                Relation::Into,
            ]
            .iter()
            .find_map(|r| rel(*r))
            .or_else(|| c.landmarks.last()),
            _ => rel(Relation::Towards)
                .or_else(|| rel(Relation::AtEndOf))
                .or_else(|| rel(Relation::At))
                .or_else(|| rel(Relation::Into))
                .or_else(|| rel(Relation::Along))
                .or_else(|| c.landmarks.last()),
        };
        pick.map(|l| l.label)
    }

    /// The schema's executors for `roles`, in that order, as a carriers
    /// list. [`OfflineInstantiator::build`] has checked that
    /// every role is declared.
    fn carriers(&self, roles: &[ExecutorRole]) -> String {
        let names: Vec<&str> = roles
            .iter()
            .filter_map(|&r| self.schema.executor_for(r))
            .map(|i| self.schema.executors[i].name.as_str())
            .collect();
        names.join(", ")
    }

    /// (expected, handoff, refine, carriers) for one stage.
    fn conditions(
        &self,
        action: Action,
        target: Option<LabelId>,
        terminal: bool,
        lesson: Option<&ClauseLesson>,
    ) -> (
        Option<String>,
        String,
        Option<String>,
        &'static [ExecutorRole],
    ) {
        let kind = target.and_then(|t| self.onto.kind(t));
        let name = target
            .map(|t| self.onto.name(t).to_string())
            .unwrap_or_default();
        let is_room = kind == Some(LabelKind::Room);
        let is_door = kind == Some(LabelKind::Door);
        let (near, close, touch) = (
            metres(self.reach.near_m),
            metres(self.reach.close_m),
            metres(self.reach.touch_m),
        );
        // Room readings and sightings that must have held, not flickered.
        let hold = self.reach.hold;
        let sustained = |cond: String, counter: String| {
            if hold > 1 {
                format!("({cond} and {counter} >= {hold})")
            } else {
                cond
            }
        };
        let in_room = |r: &str| sustained(format!("region == {r}"), "region_held".into());
        let out_of = |r: &str| sustained(format!("region != {r}"), "region_held".into());
        let changed = sustained("region_changed".into(), "region_held".into());
        let sighted = |l: &str| sustained(format!("seen({l})"), format!("held({l})"));
        // An approach to within `close` that failed on repair after repair
        // is not going to get closer: the endpoint takes the landmark at
        // the route's own tolerance, still needing it recognised.
        let close = if lesson.is_some_and(|l| l.repairs >= WIDEN_AFTER_REPAIRS) {
            near.clone()
        } else {
            close
        };
        if terminal {
            // The stop stage needs endpoint evidence.
            return match (target, is_room) {
                (Some(_), true) => (
                    Some(format!("{} or {}", in_room(&name), sighted(&name))),
                    format!("region == {name} and executor.status == succeeded"),
                    None,
                    &[Approach, Search],
                ),
                (Some(_), false) => (
                    Some(sighted(&name)),
                    format!("near({name}, {close}) and confidence({name}) >= 0.6"),
                    Some(format!(
                        "near({name}, {close}) and confidence({name}) >= 0.75 and bearing({name}) <= 30deg and bearing({name}) >= -30deg"
                    )),
                    &[Approach, Search],
                ),
                (None, _) => (None, "executor.status == succeeded".to_string(), None, &[Approach, Search]),
            };
        }
        match (action, target) {
            // Out of the room, or through a door into another of its kind
            // (two bedrooms joined by double doors both read "bedroom").
            (Action::Exit, Some(_)) if is_room => (
                Some(format!("{} or {}", sighted("door"), out_of(&name))),
                format!(
                    "{} or (place_changed and place_through_door and place == {name} and not place_revisited)",
                    out_of(&name)
                ),
                None,
                &[Route],
            ),
            (Action::Exit, _) => (Some(format!("{} or {changed}", sighted("door"))), changed.clone(), None, &[Route]),
            // Through a room or along it: being in it is needed, not enough.
            // How much of a space is "followed" only its executor can say;
            // the room is what its claim is checked against.
            (Action::Follow | Action::Cross, Some(_)) if is_room => (
                Some(format!("{} or {}", sighted(&name), in_room(&name))),
                format!("{} and executor.status == succeeded", in_room(&name)),
                None,
                &[Route],
            ),
            (Action::Enter | Action::Turn | Action::GoTo, Some(_)) if is_room => {
                // Any door in view is no evidence of this room: the room itself
                // must be seen (through its door) or entered.
                let (exp, hand) = (format!("{} or {}", sighted(&name), in_room(&name)), in_room(&name));
                (Some(exp), hand, None, &[Route])
            }
            (Action::Enter | Action::Cross, Some(_)) if is_door => (
                Some(sighted(&name)),
                format!("{changed} or (remembered({name}) and not near({name}, {touch}) and not seen({name}))"),
                None,
                &[Route],
            ),
            // "Turn right at the stairs": the turn is made there, and only
            // the executor knows it has made it; the landmark, once seen,
            // is what its claim is checked against.
            (Action::Turn, Some(_)) => (
                Some(sighted(&name)),
                format!("remembered({name}) and executor.status == succeeded"),
                None,
                &[Route],
            ),
            (Action::Pass, Some(_)) => (
                Some(sighted(&name)),
                format!("remembered({name}) and (not seen({name}) or bearing({name}) >= 75deg or bearing({name}) <= -75deg)"),
                None,
                &[Route],
            ),
            (Action::Search, Some(_)) => (
                Some(sighted(&name)),
                format!("seen({name}) and confidence({name}) >= 0.6"),
                Some(format!("seen({name}) and confidence({name}) >= 0.8 and distance({name}) <= 3m")),
                &[Search, Route],
            ),
            (Action::Approach, Some(_)) => (
                Some(sighted(&name)),
                format!("near({name}, {close})"),
                None,
                &[Approach, Route],
            ),
            // A look-alike seen with low confidence must not count as arriving.
            (_, Some(_)) => (
                Some(sighted(&name)),
                format!("near({name}, {near}) and confidence({name}) >= 0.6"),
                Some(format!("near({name}, {close}) and confidence({name}) >= 0.7")),
                // Route navigation stops within 1.5 m; the approach gets there.
                &[Route, Approach],
            ),
            (_, None) => (None, "executor.status == succeeded".into(), None, &[Route]),
        }
    }
}

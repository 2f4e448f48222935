//! Writing an episode's instruction from its route: native clauses in R2R's
//! manner, and the stress rewrites (one task-state emphasis per diagnostic
//! type).

use super::*;

pub(super) struct Writer<'a> {
    pub(super) world: &'a World,
    pub(super) route: &'a Route,
    pub(super) goal_object: usize,
    pub(super) rng: Rng,
}

impl Writer<'_> {
    fn pick<'s>(&mut self, options: &[&'s str]) -> &'s str {
        options[self.rng.below(options.len())]
    }

    fn room(&self, pos: usize) -> String {
        words(&self.world.rooms[self.route.rooms[pos]].kind)
    }

    fn door(&self, k: usize) -> String {
        words(&self.world.doors[self.route.doors[k].0].kind)
    }

    fn goal(&self) -> String {
        words(&self.world.objects[self.goal_object].class)
    }

    fn passed_in(&self, pos: usize) -> Option<String> {
        self.route
            .passed
            .iter()
            .find(|(p, _)| *p == pos)
            .map(|(_, o)| words(&self.world.objects[*o].class))
    }

    /// Native clauses, one per route element, R2R-style.
    pub(super) fn native(&mut self) -> String {
        let n = self.route.rooms.len();
        let mut clauses: Vec<String> = vec![];
        let start = self.room(0);
        if let Some(obj) = self.passed_in(0).filter(|_| self.rng.chance(0.6)) {
            let v = self.pick(&["Walk past the", "Go past the", "Pass the"]);
            clauses.push(format!("{v} {obj}"));
        }
        if n == 1 {
            let v = self.pick(&["Walk to the", "Go to the", "Head to the"]);
            clauses.push(format!("{v} {}", self.goal()));
        } else {
            let door = self.door(0);
            let c = match self.rng.below(3) {
                0 => format!("Exit the {start} through the {door}"),
                1 => format!("Walk out of the {start}"),
                _ => format!("Leave the {start} through the {door}"),
            };
            clauses.push(c);
        }
        for pos in 1..n {
            let room = self.room(pos);
            let turn = self.route.doors[pos - 1].1;
            let last = pos + 1 == n;
            let door = self.door(pos - 1);
            let c = match (turn, last) {
                (Turn::Straight, false) => {
                    let v = self.pick(&["Go straight into the", "Continue into the", "Enter the"]);
                    format!("{v} {room}")
                }
                (t, false) => {
                    let v = self.pick(&[
                        "Turn {t} into the",
                        "Go {t} into the",
                        "Turn {t} and enter the",
                    ]);
                    format!("{} {room}", v.replace("{t}", t.word()))
                }
                (Turn::Straight, true) if pos > 1 => {
                    format!("Go through the {door} into the {room}")
                }
                (t, true) if pos > 1 => {
                    let v = self.pick(&[
                        "Go through the {d} on your {t} into the",
                        "Turn {t} through the {d} into the",
                        "Enter the {d} on the {t} to reach the",
                    ]);
                    format!(
                        "{} {room}",
                        v.replace("{d}", &door).replace("{t}", t.word())
                    )
                }
                _ => format!("Enter the {room}"),
            };
            clauses.push(c);
            if !last {
                if let Some(obj) = self.passed_in(pos) {
                    let v = self.pick(&["walk past the", "continue past the", "go past the"]);
                    clauses.push(format!("{v} {obj}"));
                }
            }
        }
        let goal = self.goal();
        let stop = self.pick(&[
            "Stop next to the {g}",
            "Wait by the {g}",
            "Stop in front of the {g}",
            "Stop when you reach the {g}",
        ]);
        clauses.push(stop.replace("{g}", &goal));
        join_sentences(&clauses, &mut self.rng)
    }

    /// The stress rewrite of the same route for one diagnostic type.
    pub(super) fn stress(&mut self, kind: &str) -> String {
        let n = self.route.rooms.len();
        let start = self.room(0);
        let goal = self.goal();
        let goal_room = self.room(n - 1);
        let entry = if n >= 2 {
            let t = self.route.doors[n - 2].1;
            match t {
                Turn::Straight => {
                    format!("go through the {} into the {goal_room}", self.door(n - 2))
                }
                t => format!(
                    "turn {} through the {} into the {goal_room}",
                    t.word(),
                    self.door(n - 2)
                ),
            }
        } else {
            format!("cross the {goal_room}")
        };
        let middle: Vec<String> = (1..n.saturating_sub(1))
            .map(|pos| {
                let room = self.room(pos);
                match self.passed_in(pos) {
                    Some(o) if room == "hallway" => format!("follow the hallway past the {o}"),
                    Some(o) => format!("cross the {room} past the {o}"),
                    None if room == "hallway" => "traverse the hallway".to_string(),
                    None => format!("cross the {room}"),
                }
            })
            .collect();
        let mid = if middle.is_empty() {
            String::new()
        } else {
            format!("{}, ", middle.join(", "))
        };
        let keep_going = if middle.is_empty() {
            format!("Exit the {start} and keep going.")
        } else {
            format!("Exit the {start}, {} and keep going.", middle.join(", "))
        };
        match kind {
            "handoff" => {
                let decoy = self
                    .route
                    .confusable
                    .clone()
                    .map(|c| words(&c))
                    .unwrap_or_else(|| "first doorway".into());
                format!(
                    "{keep_going} Treat the {decoy} as an intermediate point, not the endpoint. \
                     Then {entry} and stop only at the {goal}."
                )
            }
            "promotion" => format!(
                "Complete the route as ordered stages: leave the {start}, {mid}{entry}, then stop at the {goal}."
            ),
            "repair" => format!(
                "Follow the completed prefix if a local doorway or turn is missed: first exit the {start}; \
                 after that, {mid}repair only the next turn if needed, {entry}, and stop at the {goal}."
            ),
            _ => format!(
                "Use local motion appropriate to each route context: turn through the {start} doorway, {mid}{entry}, \
                 and slow for the final approach to the {goal}."
            ),
        }
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// R2R style: some clauses joined by ", and"/", then", the rest as sentences.
fn join_sentences(clauses: &[String], rng: &mut Rng) -> String {
    let mut out = String::new();
    let mut k = 0;
    while k < clauses.len() {
        let mut sentence = clauses[k].clone();
        k += 1;
        if k < clauses.len() && rng.chance(0.45) {
            let glue = [" and ", ", then ", " and then "][rng.below(3)];
            let next = clauses[k].clone();
            let next = match next.chars().next() {
                Some(c) if c.is_uppercase() => {
                    let mut s = c.to_lowercase().collect::<String>();
                    s.push_str(&next[c.len_utf8()..]);
                    s
                }
                _ => next,
            };
            sentence.push_str(glue);
            sentence.push_str(&next);
            k += 1;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(&capitalise(&sentence));
        out.push('.');
    }
    out
}

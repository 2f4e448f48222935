//! Episodes: a start pose, a goal and a route-following instruction in a
//! generated house, and the split files that ship them.
//!
//! An instruction is written from the route alone: the reference (geodesic)
//! path from start to goal is cut into the rooms it crosses, the doors it
//! goes through, the turn taken at each door and the landmarks it passes.
//! *Native* instructions read like R2R's. *Stress* instructions rewrite the
//! same route clauses following the paper's appendix C: one task-state
//! emphasis per diagnostic type, chosen from route features (a confusable
//! landmark on the way, many ordered stages, turns and similar spaces, a
//! change of local context). The type is stored only so results can be
//! aggregated by it; nothing that acts in an episode reads it.

mod instructions;

use crate::generate;
use crate::metrics::Evaluator;
use crate::rng::Rng;
use crate::scene::{ClassTable, SceneError};
use crate::world::{World, P2};
use instructions::Writer;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The paper's stress split, 30 episodes: 8 handoff, 9 promotion, 7 repair, 6 executor-context.
pub const DIAGNOSTIC_TYPES: [(&str, usize); 4] = [
    ("handoff", 8),
    ("promotion", 9),
    ("repair", 7),
    ("executor_context", 6),
];

/// Bumped whenever the generator or the instruction writer changes what a
/// seed produces; split files record it and refuse to load under another.
pub const GENERATOR_VERSION: u32 = 2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HouseRef {
    pub seed: u64,
    pub rooms: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    pub id: String,
    pub house: HouseRef,
    /// Digest of the generated world, to catch a generator that drifted.
    pub digest: String,
    /// x, y (metres), heading (degrees, counter-clockwise from +x).
    pub start: [f32; 3],
    pub goal: [f32; 2],
    pub goal_class: String,
    pub instruction: String,
    /// For a stress episode, the native instruction it rewrites.
    #[serde(default)]
    pub original: Option<String>,
    /// Diagnostic type, for aggregation only.
    #[serde(default)]
    pub diagnostic: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Split {
    pub split: String,
    pub generator: u32,
    pub seed: u64,
    pub episodes: Vec<Episode>,
}

/// What a split is drawn as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitKind {
    Native,
    Stress,
}

impl SplitKind {
    pub fn name(self) -> &'static str {
        match self {
            SplitKind::Native => "native",
            SplitKind::Stress => "stress",
        }
    }

    pub fn parse(s: &str) -> Option<SplitKind> {
        match s {
            "native" => Some(SplitKind::Native),
            "stress" => Some(SplitKind::Stress),
            _ => None,
        }
    }
}

/// A stable digest of a world's rooms, doors and objects (FNV-1a, millimetres).
pub fn digest(world: &World) -> String {
    let mut s = String::new();
    for r in &world.rooms {
        let _ = write!(s, "r{}:{}", r.id, r.kind);
        for p in &r.polygon {
            let _ = write!(s, ",{},{}", mm(p[0]), mm(p[1]));
        }
    }
    for d in &world.doors {
        let _ = write!(
            s,
            "d{}:{},{},{}",
            d.kind,
            mm(d.center[0]),
            mm(d.center[1]),
            mm(d.width)
        );
    }
    for o in &world.objects {
        let _ = write!(
            s,
            "o{}:{},{}",
            o.class,
            mm(o.position[0]),
            mm(o.position[1])
        );
    }
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in s.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3);
    }
    format!("{h:016x}")
}

fn mm(x: f32) -> i64 {
    (x * 1000.0).round() as i64
}

impl Episode {
    /// The episode's house, checked against the recorded digest.
    pub fn world(&self, classes: &ClassTable) -> Result<World, String> {
        let w = generate::house(self.house.seed, self.house.rooms, classes);
        let d = digest(&w);
        if d != self.digest {
            return Err(format!(
                "episode {}: house seed {} now generates a different world (digest {d}, the split recorded {}); \
                 the generator changed since the split was written — regenerate it with `contextflow split`",
                self.id, self.house.seed, self.digest
            ));
        }
        Ok(w)
    }
}

/// The route an instruction is written from.
#[derive(Debug, Clone)]
pub struct Route {
    /// Room indices in crossing order, start room first.
    pub rooms: Vec<usize>,
    /// Door crossed between `rooms[i]` and `rooms[i + 1]`, with the turn taken there.
    pub doors: Vec<(usize, Turn)>,
    /// Objects passed within reach of the path, by room position in `rooms`.
    pub passed: Vec<(usize, usize)>,
    pub length: f32,
    /// A landmark near the path, outside the goal room, that looks like the goal
    /// or shares the entry door's kind.
    pub confusable: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    Left,
    Right,
    Straight,
}

impl Turn {
    fn word(self) -> &'static str {
        match self {
            Turn::Left => "left",
            Turn::Right => "right",
            Turn::Straight => "straight",
        }
    }
}

/// Human words for a class name (`double_doors` -> "double doors").
pub fn words(class: &str) -> String {
    class.replace('_', " ")
}

fn index_near(path: &[P2], from: usize, metres: f32, forward: bool) -> usize {
    let mut d = 0.0;
    let mut i = from;
    loop {
        let j = if forward {
            if i + 1 >= path.len() {
                return i;
            }
            i + 1
        } else {
            if i == 0 {
                return 0;
            }
            i - 1
        };
        d += (path[j] - path[i]).norm();
        i = j;
        if d >= metres {
            return i;
        }
    }
}

fn turn_at(path: &[P2], k: usize) -> Turn {
    let a = path[index_near(path, k, 1.2, false)];
    let b = path[k];
    let c = path[index_near(path, k, 1.2, true)];
    let (u, v) = (b - a, c - b);
    if u.norm() < 1e-3 || v.norm() < 1e-3 {
        return Turn::Straight;
    }
    let ang = (u.x * v.y - u.y * v.x).atan2(u.dot(&v)).to_degrees();
    if ang > 35.0 {
        Turn::Left
    } else if ang < -35.0 {
        Turn::Right
    } else {
        Turn::Straight
    }
}

/// Cuts the reference path into rooms, doors, turns and passed landmarks.
pub fn route(world: &World, classes: &ClassTable, path: &[P2], goal_object: usize) -> Route {
    let mut rooms: Vec<usize> = vec![];
    let mut doors = vec![];
    let mut length = 0.0;
    for (k, p) in path.iter().enumerate() {
        if k > 0 {
            length += (path[k] - path[k - 1]).norm();
        }
        let Some(r) = world.room_at(*p) else { continue };
        if rooms.last() == Some(&r) {
            continue;
        }
        if !rooms.is_empty() {
            let door = world
                .doors
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let da = (P2::new(a.1.center[0], a.1.center[1]) - p).norm();
                    let db = (P2::new(b.1.center[0], b.1.center[1]) - p).norm();
                    da.total_cmp(&db)
                })
                .map(|(i, _)| i)
                .unwrap_or(0);
            doors.push((door, turn_at(path, k)));
        }
        rooms.push(r);
    }
    let goal_room = rooms.last().copied();
    let mut passed = vec![];
    for (pos, &r) in rooms.iter().enumerate() {
        if Some(r) == goal_room && pos + 1 == rooms.len() {
            continue;
        }
        let near = world.objects.iter().enumerate().find(|(i, o)| {
            let op = P2::new(o.position[0], o.position[1]);
            *i != goal_object
                && world.room_at(op) == Some(r)
                && path.iter().any(|p| (p - op).norm() < o.radius + 1.0)
        });
        if let Some((i, _)) = near {
            passed.push((pos, i));
        }
    }
    let goal_class = &world.objects[goal_object].class;
    let look_alike = |c: &str| {
        c == goal_class
            || classes
                .objects
                .get(c)
                .is_some_and(|oc| oc.similar.iter().any(|s| s == goal_class))
    };
    let entry_kind = doors.last().map(|(d, _)| world.doors[*d].kind.clone());
    let confusable = world
        .landmarks()
        .into_iter()
        .filter(|l| world.room_at(l.position) != goal_room)
        .filter(|l| path.iter().any(|p| (p - l.position).norm() < 2.5))
        .find(|l| {
            let is_door = matches!(l.source, crate::world::LandmarkSource::Door(i) if Some(i) != doors.last().map(|d| d.0));
            look_alike(&l.class) || (is_door && Some(&l.class) == entry_kind.as_ref())
        })
        .map(|l| l.class);
    Route {
        rooms,
        doors,
        passed,
        length,
        confusable,
    }
}

/// Route features that make an episode sensitive to each diagnostic type.
pub fn diagnostic_fits(world: &World, r: &Route) -> [bool; 4] {
    let turns = r.doors.iter().filter(|d| d.1 != Turn::Straight).count();
    let kinds: Vec<&str> = r
        .rooms
        .iter()
        .map(|&i| world.rooms[i].kind.as_str())
        .collect();
    let goal_kind = kinds.last().copied().unwrap_or("");
    let similar_space = world
        .rooms
        .iter()
        .enumerate()
        .any(|(i, room)| room.kind == goal_kind && Some(&i) != r.rooms.last());
    let hallway = kinds.contains(&"hallway");
    [
        r.confusable.is_some(),
        r.rooms.len() >= 3 && r.length >= 7.0,
        turns >= 2 || similar_space,
        hallway && r.length >= 8.0,
    ]
}
/// One candidate route in the house of `house_seed`, if a usable one is drawn.
struct Candidate {
    world: World,
    house: HouseRef,
    start: [f32; 3],
    goal: P2,
    goal_object: usize,
    route: Route,
}

fn candidate(seed: u64, classes: &ClassTable) -> Option<Candidate> {
    let mut rng = Rng::fork(seed, "episode");
    let rooms = 4 + rng.below(9);
    let world = generate::house(seed, rooms, classes);
    let non_hall: Vec<usize> = (0..world.rooms.len())
        .filter(|&i| world.rooms[i].kind != "hallway")
        .collect();
    let start_room = non_hall[rng.below(non_hall.len())];
    // Goal: an object alone of its class in its room, in another room.
    let goals: Vec<usize> = (0..world.objects.len())
        .filter(|&i| {
            let o = &world.objects[i];
            let r = world.room_at(P2::new(o.position[0], o.position[1]));
            r.is_some()
                && r != Some(start_room)
                && world.rooms[r.unwrap()].kind != "hallway"
                && world.objects.iter().filter(|p| p.class == o.class).count() >= 1
                && world
                    .objects
                    .iter()
                    .filter(|p| {
                        p.class == o.class
                            && world.room_at(P2::new(p.position[0], p.position[1])) == r
                    })
                    .count()
                    == 1
        })
        .collect();
    if goals.is_empty() {
        return None;
    }
    let goal_object = goals[rng.below(goals.len())];
    let o = &world.objects[goal_object];
    let op = P2::new(o.position[0], o.position[1]);
    let goal_room = world.room_at(op)?;
    let toward = world.room_center(goal_room) - op;
    let dir = if toward.norm() > 1e-3 {
        toward.normalize()
    } else {
        nalgebra::Vector2::new(1.0, 0.0)
    };
    let goal = world
        .grid
        .center(world.grid.nearest_free(op + dir * (o.radius + 0.45))?);
    // Start: a free spot in the start room, away from its walls.
    let mut start = None;
    for _ in 0..60 {
        let (lo, hi) = poly_bounds(&world.rooms[start_room].polygon);
        let p = P2::new(
            rng.range((lo.x + 0.5) as f64, (hi.x - 0.5).max(lo.x + 0.6) as f64) as f32,
            rng.range((lo.y + 0.5) as f64, (hi.y - 0.5).max(lo.y + 0.6) as f64) as f32,
        );
        if world.room_at(p) == Some(start_room) && world.clearance(p) > 0.4 {
            start = Some(p);
            break;
        }
    }
    // Validate with the start as the split stores it (1 cm), so a stored
    // episode's reference is the one validated here.
    let start = start?;
    let start = P2::new(round2(start.x), round2(start.y));
    let goal = P2::new(round2(goal.x), round2(goal.y));
    let ev = Evaluator::new(&world, start, goal);
    if !ev.reference_length.is_finite() || ev.reference_length < 4.0 {
        return None;
    }
    let route = route(&world, classes, &ev.reference, goal_object);
    if route.rooms.len() < 2 || route.rooms.first() != Some(&start_room) {
        return None;
    }
    let heading = (rng.below(24) * 15) as f32;
    Some(Candidate {
        house: HouseRef { seed, rooms },
        start: [start.x, start.y, heading],
        goal,
        goal_object,
        route,
        world,
    })
}

fn round2(x: f32) -> f32 {
    (x * 100.0).round() / 100.0
}

fn poly_bounds(poly: &[[f32; 2]]) -> (P2, P2) {
    let mut lo = P2::new(f32::INFINITY, f32::INFINITY);
    let mut hi = P2::new(f32::NEG_INFINITY, f32::NEG_INFINITY);
    for p in poly {
        lo.x = lo.x.min(p[0]);
        lo.y = lo.y.min(p[1]);
        hi.x = hi.x.max(p[0]);
        hi.y = hi.y.max(p[1]);
    }
    (lo, hi)
}

/// Stress quotas for `n` episodes: 8:9:7:6 scaled, largest remainder first.
pub fn quotas(n: usize) -> [usize; 4] {
    let mut q = [0usize; 4];
    let mut rem: Vec<(usize, usize)> = vec![];
    for (k, (_, w)) in DIAGNOSTIC_TYPES.iter().enumerate() {
        q[k] = n * w / 30;
        rem.push(((n * w) % 30, k));
    }
    rem.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut left = n - q.iter().sum::<usize>();
    for (_, k) in rem {
        if left == 0 {
            break;
        }
        q[k] += 1;
        left -= 1;
    }
    q
}

/// Draws `n` episodes of a split from `seed`; the same arguments give the same split.
pub fn draw(kind: SplitKind, n: usize, seed: u64, classes: &ClassTable) -> Split {
    let mut episodes = vec![];
    let mut left = quotas(n);
    let mut k: u64 = 0;
    while episodes.len() < n {
        let house_seed = Rng::fork(seed, kind.name())
            .next_u64()
            .wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        k += 1;
        let Some(c) = candidate(house_seed, classes) else {
            continue;
        };
        let mut w = Writer {
            world: &c.world,
            route: &c.route,
            goal_object: c.goal_object,
            rng: Rng::fork(house_seed, "instruction"),
        };
        let native = w.native();
        let (instruction, original, diagnostic) = match kind {
            SplitKind::Native => (native, None, None),
            SplitKind::Stress => {
                let fits = diagnostic_fits(&c.world, &c.route);
                // Fill the type with the most places left that this route fits.
                let Some(t) = (0..4)
                    .filter(|&t| fits[t] && left[t] > 0)
                    .max_by_key(|&t| (left[t], std::cmp::Reverse(t)))
                else {
                    continue;
                };
                left[t] -= 1;
                let name = DIAGNOSTIC_TYPES[t].0;
                (w.stress(name), Some(native), Some(name.to_string()))
            }
        };
        episodes.push(Episode {
            id: format!("{}-{:04}", kind.name(), episodes.len()),
            house: c.house.clone(),
            digest: digest(&c.world),
            start: c.start,
            goal: [c.goal.x, c.goal.y],
            goal_class: c.world.objects[c.goal_object].class.clone(),
            instruction,
            original,
            diagnostic,
        });
    }
    Split {
        split: kind.name().to_string(),
        generator: GENERATOR_VERSION,
        seed,
        episodes,
    }
}

fn yaml_str(s: &str) -> String {
    // A JSON string is a valid YAML double-quoted scalar.
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl Split {
    /// The split as a YAML file, one block per episode.
    pub fn to_yaml(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# The {} split: {} episodes drawn by `contextflow split {} --count {} --seed {}`.\n\
             # Houses are regenerated from their seed; `digest` catches a changed generator.",
            self.split,
            self.episodes.len(),
            self.split,
            self.episodes.len(),
            self.seed
        );
        let _ = writeln!(s, "split: {}", self.split);
        let _ = writeln!(s, "generator: {}", self.generator);
        let _ = writeln!(s, "seed: {}", self.seed);
        let _ = writeln!(s, "episodes:");
        for e in &self.episodes {
            let _ = writeln!(s, "  - id: {}", e.id);
            let _ = writeln!(
                s,
                "    house: {{ seed: {}, rooms: {} }}",
                e.house.seed, e.house.rooms
            );
            let _ = writeln!(s, "    digest: \"{}\"", e.digest);
            let _ = writeln!(
                s,
                "    start: [{}, {}, {}]",
                e.start[0], e.start[1], e.start[2]
            );
            let _ = writeln!(s, "    goal: [{}, {}]", e.goal[0], e.goal[1]);
            let _ = writeln!(s, "    goal_class: {}", e.goal_class);
            if let Some(d) = &e.diagnostic {
                let _ = writeln!(s, "    diagnostic: {d}");
            }
            let _ = writeln!(s, "    instruction: {}", yaml_str(&e.instruction));
            if let Some(o) = &e.original {
                let _ = writeln!(s, "    original: {}", yaml_str(o));
            }
        }
        s
    }

    pub fn parse(file: &str, text: &str) -> Result<Split, SceneError> {
        let split: Split = crate::scene::from_yaml(file, text)?;
        if split.generator != GENERATOR_VERSION {
            return Err(SceneError {
                file: file.into(),
                line: 1,
                column: 1,
                message: format!(
                    "split written by generator version {}, this simulator is version {GENERATOR_VERSION}",
                    split.generator
                ),
                expected: "a split regenerated with `contextflow split`".into(),
            });
        }
        Ok(split)
    }

    pub fn load(path: &std::path::Path) -> Result<Split, SceneError> {
        let text = crate::scene::read_bounded(
            path,
            "split",
            "a readable split file (sim/splits/native.yaml or sim/splits/stress.yaml)",
        )?;
        Split::parse(&path.display().to_string(), &text)
    }
}

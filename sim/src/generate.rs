//! Seeded procedural houses: 4–12 rooms along one or two hallways, with
//! look-alike doors (several double doors, glass and sliding doors),
//! neighbouring rooms that connect directly, and repeated object classes
//! placed by room type from the class table.

use crate::rng::Rng;
use crate::scene::ClassTable;
use crate::world::{rect, Axis, Door, Object, Room, World, P2};

pub const HALL_WIDTH: f32 = 1.6;

/// Room types to draw from, in the order they are guaranteed.
const MUST: [&str; 3] = ["bedroom", "bathroom", "kitchen"];
const POOL: [&str; 9] = [
    "bedroom",
    "bathroom",
    "living_room",
    "dining_room",
    "office",
    "laundry",
    "closet",
    "bedroom",
    "foyer",
];
const DOOR_WEIGHTS: [(&str, f64); 6] = [
    ("door", 0.34),
    ("wooden_door", 0.16),
    ("double_doors", 0.18),
    ("archway", 0.12),
    ("glass_door", 0.10),
    ("sliding_door", 0.10),
];

fn door_kind(rng: &mut Rng) -> &'static str {
    let mut x = rng.f64();
    for (k, w) in DOOR_WEIGHTS {
        if x < w {
            return k;
        }
        x -= w;
    }
    "door"
}

/// A house of `n_rooms` rooms (clamped to 4..=12) besides its hallway.
pub fn house(seed: u64, n_rooms: usize, classes: &ClassTable) -> World {
    let mut rng = Rng::fork(seed, "house");
    let n = n_rooms.clamp(4, 12);
    let mut kinds: Vec<&str> = MUST.to_vec();
    while kinds.len() < n {
        kinds.push(POOL[rng.below(POOL.len())]);
    }
    // Shuffle (Fisher–Yates) so the kitchen is not always first.
    for i in (1..kinds.len()).rev() {
        let j = rng.below(i + 1);
        kinds.swap(i, j);
    }
    let top = n.div_ceil(2);
    let (dt, db) = (rng.range(3.0, 4.5) as f32, rng.range(3.0, 4.5) as f32);
    let widths: Vec<f32> = (0..n)
        .map(|_| (rng.range(2.8, 4.6) as f32 * 4.0).round() / 4.0)
        .collect();
    let top_len: f32 = widths[..top].iter().sum();
    let bot_len: f32 = widths[top..].iter().sum();
    let hall_len = top_len.max(bot_len);
    let y0 = db; // hallway spans y0..y0+HALL_WIDTH
    let y1 = y0 + HALL_WIDTH;
    let mut rooms = vec![Room {
        id: "hall".into(),
        kind: "hallway".into(),
        polygon: rect(0.0, y0, hall_len, y1),
    }];
    let mut doors = vec![];
    let mut spans: Vec<(f32, f32, bool)> = vec![];
    let mut x = 0.0;
    for (i, k) in kinds.iter().enumerate() {
        let w = widths[i];
        if i == top {
            x = 0.0;
        }
        let upper = i < top;
        let (ya, yb) = if upper { (y1, y1 + dt) } else { (y0 - db, y0) };
        rooms.push(Room {
            id: format!("{}{}", k, i),
            kind: k.to_string(),
            polygon: rect(x, ya, x + w, yb),
        });
        spans.push((x, x + w, upper));
        let kind = door_kind(&mut rng);
        let dw = classes
            .doors
            .get(kind)
            .map(|d| rng.range(d.width[0] as f64, d.width[1] as f64) as f32)
            .unwrap_or(0.9);
        let margin = dw / 2.0 + 0.35;
        let cx = if w > 2.0 * margin {
            rng.range((x + margin) as f64, (x + w - margin) as f64) as f32
        } else {
            x + w / 2.0
        };
        doors.push(Door {
            kind: kind.into(),
            center: [cx, if upper { y1 } else { y0 }],
            width: dw,
            axis: Axis::X,
        });
        x += w;
    }
    // Fill the shorter side so the hallway is enclosed: extend its last room.
    for upper in [true, false] {
        let side_len = if upper { top_len } else { bot_len };
        if side_len < hall_len - 0.01 {
            if let Some(ri) = (1..rooms.len()).rev().find(|&r| spans[r - 1].2 == upper) {
                let p = &mut rooms[ri].polygon;
                p[1][0] = hall_len;
                p[2][0] = hall_len;
                spans[ri - 1].1 = hall_len;
            }
        }
    }
    // Some neighbours connect directly (en-suite bathrooms, walk-through rooms).
    for i in 1..spans.len() {
        let (a, b) = (&spans[i - 1], &spans[i]);
        if a.2 == b.2 && (a.1 - b.0).abs() < 1e-3 && rng.chance(0.3) {
            let (ya, yb) = if a.2 { (y1, y1 + dt) } else { (y0 - db, y0) };
            let kind = if rng.chance(0.5) {
                "door"
            } else {
                door_kind(&mut rng)
            };
            doors.push(Door {
                kind: kind.into(),
                center: [a.1, (ya + yb) / 2.0],
                width: 0.9,
                axis: Axis::Y,
            });
        }
    }
    let objects = furnish(&mut rng, &rooms, &doors, classes);
    World::build(&format!("house-{seed}"), rooms, doors, objects)
}

fn furnish(rng: &mut Rng, rooms: &[Room], doors: &[Door], classes: &ClassTable) -> Vec<Object> {
    let mut out: Vec<Object> = vec![];
    for r in rooms {
        let xs: Vec<f32> = r.polygon.iter().map(|p| p[0]).collect();
        let ys: Vec<f32> = r.polygon.iter().map(|p| p[1]).collect();
        let (x0, x1) = (
            xs.iter().cloned().fold(f32::INFINITY, f32::min),
            xs.iter().cloned().fold(f32::NEG_INFINITY, f32::max),
        );
        let (y0, y1) = (
            ys.iter().cloned().fold(f32::INFINITY, f32::min),
            ys.iter().cloned().fold(f32::NEG_INFINITY, f32::max),
        );
        // Required, large pieces first, so small optional ones never crowd them out.
        let mut order: Vec<(&String, &crate::scene::ObjectClass)> = classes
            .objects
            .iter()
            .filter(|(_, c)| c.rooms.contains(&r.kind))
            .collect();
        order.sort_by(|a, b| {
            (b.1.count[0] > 0)
                .cmp(&(a.1.count[0] > 0))
                .then(b.1.radius.total_cmp(&a.1.radius))
                .then(a.0.cmp(b.0))
        });
        for (class, c) in order {
            let count = c.count[0] + rng.below((c.count[1] - c.count[0] + 1) as usize) as u32;
            for _ in 0..count {
                let before = out.len();
                for _attempt in 0..40 {
                    let m = c.radius + 0.35;
                    if x1 - x0 < 2.0 * m || y1 - y0 < 2.0 * m {
                        break;
                    }
                    let p = P2::new(
                        rng.range((x0 + m) as f64, (x1 - m) as f64) as f32,
                        rng.range((y0 + m) as f64, (y1 - m) as f64) as f32,
                    );
                    let clear_of_doors = doors
                        .iter()
                        .all(|d| (P2::new(d.center[0], d.center[1]) - p).norm() > c.radius + 1.0);
                    let clear_of_objects = out.iter().all(|o| {
                        (P2::new(o.position[0], o.position[1]) - p).norm()
                            > o.radius + c.radius + 0.3
                    });
                    if clear_of_doors && clear_of_objects {
                        out.push(Object {
                            class: class.clone(),
                            position: [p.x, p.y],
                            radius: c.radius,
                        });
                        break;
                    }
                }
                // Crowded room: take the roomiest spot on a 0.25 m lattice.
                if out.len() == before && c.count[0] > 0 {
                    let m = c.radius + 0.3;
                    let mut best: Option<(f32, P2)> = None;
                    let mut y = y0 + m;
                    while y <= y1 - m {
                        let mut x = x0 + m;
                        while x <= x1 - m {
                            let p = P2::new(x, y);
                            let room = out.iter().map(|o| {
                                (P2::new(o.position[0], o.position[1]) - p).norm()
                                    - o.radius
                                    - c.radius
                            });
                            let door = doors.iter().map(|d| {
                                (P2::new(d.center[0], d.center[1]) - p).norm() - c.radius - 0.6
                            });
                            let slack = room.chain(door).fold(f32::INFINITY, f32::min);
                            if best.is_none_or(|(b, _)| slack > b) {
                                best = Some((slack, p));
                            }
                            x += 0.25;
                        }
                        y += 0.25;
                    }
                    if let Some((slack, p)) = best.filter(|(s, _)| *s > 0.05) {
                        let _ = slack;
                        out.push(Object {
                            class: class.clone(),
                            position: [p.x, p.y],
                            radius: c.radius,
                        });
                    }
                }
            }
        }
    }
    out
}

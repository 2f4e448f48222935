//! The household: typed rooms (axis-aligned rectangles or polygons), walls as
//! real geometry with door gaps, doors of several kinds, objects, and the
//! free-space grid that planners and the evaluator share.
//!
//! Walls form one parry2d `Polyline`, so collision (disk vs walls) and line of
//! sight (ray vs walls) are BVH queries, not loops over segments.

use nalgebra::{Point2, Vector2};
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::Polyline;
use serde::{Deserialize, Serialize};

pub type P2 = Point2<f32>;
pub type V2 = Vector2<f32>;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    pub id: String,
    /// Room type, a label of the ontology (bedroom, hallway, ...).
    pub kind: String,
    /// Counter-clockwise polygon.
    pub polygon: Vec<[f32; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Door {
    /// door, double_doors, archway, sliding_door, wooden_door, glass_door
    pub kind: String,
    pub center: [f32; 2],
    pub width: f32,
    /// The wall the door sits in runs along this axis: `x` or `y`.
    pub axis: Axis,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Object {
    pub class: String,
    pub position: [f32; 2],
    /// Footprint radius (objects do not block motion; furniture is walked around by the planner's map).
    #[serde(default = "default_radius")]
    pub radius: f32,
}

fn default_radius() -> f32 {
    0.3
}

/// A thing perception can report: an object, a door, or a room seen through its interior.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    pub class: String,
    pub position: P2,
    /// Index into `objects` or `doors`.
    pub source: LandmarkSource,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandmarkSource {
    Object(usize),
    Door(usize),
}

/// Occupancy grid for planning and geodesic distance: a cell is free when
/// the agent's disk fits there.
#[derive(Debug, Clone)]
pub struct Grid {
    pub origin: P2,
    pub cell: f32,
    pub w: usize,
    pub h: usize,
    pub free: Vec<bool>,
    /// Cells a wall passes through: they block sight on the map.
    pub opaque: Vec<bool>,
    /// Cells the map has knowledge of (all of them on the house's true grid;
    /// the ones seen so far on an observed map, see [`crate::mapping`]).
    pub known: Vec<bool>,
    /// Bumped whenever the map's contents change, so planners know to replan.
    pub revision: u64,
}

impl Grid {
    pub fn index(&self, p: P2) -> Option<usize> {
        let x = ((p.x - self.origin.x) / self.cell).floor();
        let y = ((p.y - self.origin.y) / self.cell).floor();
        if x < 0.0 || y < 0.0 || x as usize >= self.w || y as usize >= self.h {
            return None;
        }
        Some(y as usize * self.w + x as usize)
    }

    pub fn center(&self, i: usize) -> P2 {
        P2::new(
            self.origin.x + (i % self.w) as f32 * self.cell + self.cell / 2.0,
            self.origin.y + (i / self.w) as f32 * self.cell + self.cell / 2.0,
        )
    }

    pub fn is_free(&self, p: P2) -> bool {
        self.index(p).is_some_and(|i| self.free[i])
    }

    /// The free cell nearest to `p` (searching outwards), if any.
    pub fn nearest_free(&self, p: P2) -> Option<usize> {
        self.nearest_where(p, |i| self.free[i])
    }

    /// The cell nearest to `p` that satisfies `ok` (searching outwards in
    /// square rings up to 40 cells), if any.
    pub fn nearest_where(&self, p: P2, ok: impl Fn(usize) -> bool) -> Option<usize> {
        let c = self.index(p)?;
        if ok(c) {
            return Some(c);
        }
        let (cx, cy) = ((c % self.w) as i64, (c / self.w) as i64);
        for r in 1..40i64 {
            let mut best: Option<(f32, usize)> = None;
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx.abs() != r && dy.abs() != r {
                        continue;
                    }
                    let (x, y) = (cx + dx, cy + dy);
                    if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
                        continue;
                    }
                    let i = y as usize * self.w + x as usize;
                    if ok(i) {
                        let d = (self.center(i) - p).norm();
                        if best.is_none_or(|(bd, _)| d < bd) {
                            best = Some((d, i));
                        }
                    }
                }
            }
            if let Some((_, i)) = best {
                return Some(i);
            }
        }
        None
    }

    /// Cells visible from `from` along a ray, up to `range` metres, stopping at walls.
    pub fn ray_cells(&self, from: P2, angle: f32, range: f32, out: &mut Vec<usize>) {
        let step = self.cell * 0.8;
        let (dx, dy) = (angle.cos() * step, angle.sin() * step);
        let mut p = from;
        let mut t = 0.0;
        while t < range {
            match self.index(p) {
                Some(i) if !self.opaque[i] => out.push(i),
                _ => return,
            }
            p = P2::new(p.x + dx, p.y + dy);
            t += step;
        }
    }

    /// Whether a known cell borders one the map knows nothing about.
    pub fn borders_unknown(&self, i: usize) -> bool {
        let (x, y) = ((i % self.w) as i64, (i / self.w) as i64);
        [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|&(dx, dy)| {
            let (nx, ny) = (x + dx, y + dy);
            nx >= 0
                && ny >= 0
                && (nx as usize) < self.w
                && (ny as usize) < self.h
                && !self.known[ny as usize * self.w + nx as usize]
        })
    }

    /// 8-connected neighbours with their step lengths.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (x, y) = ((i % self.w) as i64, (i / self.w) as i64);
        const D: [(i64, i64, f32); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
        ];
        D.iter().filter_map(move |&(dx, dy, len)| {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= self.w as i64 || ny >= self.h as i64 {
                return None;
            }
            let j = ny as usize * self.w + nx as usize;
            // No corner cutting: both orthogonal neighbours must be free too.
            let ok = self.free[j]
                && (dx == 0
                    || dy == 0
                    || (self.free[(y as usize) * self.w + nx as usize]
                        && self.free[ny as usize * self.w + x as usize]));
            ok.then_some((j, len * self.cell))
        })
    }
}

/// A built world: the scene plus derived geometry.
#[derive(Debug, Clone)]
pub struct World {
    pub name: String,
    pub rooms: Vec<Room>,
    pub doors: Vec<Door>,
    pub objects: Vec<Object>,
    /// Wall segments (door gaps cut out).
    pub walls: Vec<[P2; 2]>,
    polyline: Option<Polyline>,
    pub grid: Grid,
    pub agent_radius: f32,
}

pub const AGENT_RADIUS: f32 = 0.18;
pub const GRID_CELL: f32 = 0.1;

impl World {
    /// Builds walls from room outlines, cutting a gap for each door.
    pub fn build(name: &str, rooms: Vec<Room>, doors: Vec<Door>, objects: Vec<Object>) -> World {
        let mut walls: Vec<[P2; 2]> = vec![];
        for r in &rooms {
            let n = r.polygon.len();
            for k in 0..n {
                let a = P2::new(r.polygon[k][0], r.polygon[k][1]);
                let b = P2::new(r.polygon[(k + 1) % n][0], r.polygon[(k + 1) % n][1]);
                for seg in cut_doors(a, b, &doors) {
                    // Shared walls of neighbouring rooms appear once.
                    if !walls.iter().any(|w| same_segment(w, &seg)) {
                        walls.push(seg);
                    }
                }
            }
        }
        let polyline = if walls.is_empty() {
            None
        } else {
            let mut verts = Vec::with_capacity(walls.len() * 2);
            let mut idx = Vec::with_capacity(walls.len());
            for (i, w) in walls.iter().enumerate() {
                verts.push(w[0]);
                verts.push(w[1]);
                idx.push([2 * i as u32, 2 * i as u32 + 1]);
            }
            Some(Polyline::new(verts, Some(idx)))
        };
        let (lo, hi) = bounds(&rooms);
        let origin = P2::new(lo.x - 0.5, lo.y - 0.5);
        let w = (((hi.x - lo.x) + 1.0) / GRID_CELL).ceil() as usize;
        let h = (((hi.y - lo.y) + 1.0) / GRID_CELL).ceil() as usize;
        let mut world = World {
            name: name.to_string(),
            rooms,
            doors,
            objects,
            walls,
            polyline,
            grid: Grid {
                origin,
                cell: GRID_CELL,
                w,
                h,
                free: vec![],
                opaque: vec![],
                known: vec![true; w * h],
                revision: 0,
            },
            agent_radius: AGENT_RADIUS,
        };
        let mut free = vec![false; w * h];
        for (i, f) in free.iter_mut().enumerate() {
            let c = world.grid.center(i);
            *f = world.room_at(c).is_some()
                && world.clearance(c) > AGENT_RADIUS + 0.1
                && !world.blocked_by_furniture(c);
        }
        world.grid.free = free;
        world.grid.opaque = (0..w * h)
            .map(|i| world.clearance(world.grid.center(i)) < GRID_CELL * 0.75)
            .collect();
        world
    }

    /// Large furniture blocks the planner's map (the agent may still brush it).
    fn blocked_by_furniture(&self, p: P2) -> bool {
        self.objects.iter().any(|o| {
            let blocking = matches!(
                o.class.as_str(),
                "bed"
                    | "sofa"
                    | "table"
                    | "counter"
                    | "bathtub"
                    | "piano"
                    | "desk"
                    | "fridge"
                    | "cabinet"
            );
            blocking && (P2::new(o.position[0], o.position[1]) - p).norm() < o.radius + AGENT_RADIUS
        })
    }

    /// Distance from a point to the nearest wall.
    pub fn clearance(&self, p: P2) -> f32 {
        match &self.polyline {
            Some(pl) => pl.distance_to_local_point(&p, true),
            None => f32::INFINITY,
        }
    }

    /// Whether a disk of the agent's radius at `p` touches a wall or leaves the house.
    pub fn collides(&self, p: P2) -> bool {
        self.clearance(p) < self.agent_radius || self.room_at(p).is_none()
    }

    /// Whether the straight line a→b crosses no wall.
    pub fn line_of_sight(&self, a: P2, b: P2) -> bool {
        let d = b - a;
        let len = d.norm();
        if len < 1e-6 {
            return true;
        }
        match &self.polyline {
            Some(pl) => pl
                .cast_local_ray(&Ray::new(a, d / len), len - 1e-3, true)
                .is_none(),
            None => true,
        }
    }

    /// The room containing `p` (the first, where outlines touch).
    pub fn room_at(&self, p: P2) -> Option<usize> {
        self.rooms
            .iter()
            .position(|r| point_in_polygon(p, &r.polygon))
    }

    /// Every perceivable landmark: objects and doors.
    pub fn landmarks(&self) -> Vec<Landmark> {
        let mut out: Vec<Landmark> = self
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| Landmark {
                class: o.class.clone(),
                position: P2::new(o.position[0], o.position[1]),
                source: LandmarkSource::Object(i),
            })
            .collect();
        out.extend(self.doors.iter().enumerate().map(|(i, d)| Landmark {
            class: d.kind.clone(),
            position: P2::new(d.center[0], d.center[1]),
            source: LandmarkSource::Door(i),
        }));
        out
    }

    /// Classes the scene uses (room types, door kinds, object classes).
    pub fn classes(&self) -> Vec<String> {
        let mut c: Vec<String> = self.rooms.iter().map(|r| r.kind.clone()).collect();
        c.extend(self.doors.iter().map(|d| d.kind.clone()));
        c.extend(self.objects.iter().map(|o| o.class.clone()));
        c.sort();
        c.dedup();
        c
    }

    pub fn room_center(&self, i: usize) -> P2 {
        let poly = &self.rooms[i].polygon;
        let n = poly.len().max(1) as f32;
        let (sx, sy) = poly
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        P2::new(sx / n, sy / n)
    }

    pub fn bounds(&self) -> (P2, P2) {
        bounds(&self.rooms)
    }
}

fn bounds(rooms: &[Room]) -> (P2, P2) {
    let mut lo = P2::new(f32::INFINITY, f32::INFINITY);
    let mut hi = P2::new(f32::NEG_INFINITY, f32::NEG_INFINITY);
    for r in rooms {
        for p in &r.polygon {
            lo.x = lo.x.min(p[0]);
            lo.y = lo.y.min(p[1]);
            hi.x = hi.x.max(p[0]);
            hi.y = hi.y.max(p[1]);
        }
    }
    if !lo.x.is_finite() {
        return (P2::origin(), P2::origin());
    }
    (lo, hi)
}

fn same_segment(a: &[P2; 2], b: &[P2; 2]) -> bool {
    let eq = |p: P2, q: P2| (p - q).norm() < 1e-4;
    (eq(a[0], b[0]) && eq(a[1], b[1])) || (eq(a[0], b[1]) && eq(a[1], b[0]))
}

/// Splits segment a→b around the doors lying on it.
fn cut_doors(a: P2, b: P2, doors: &[Door]) -> Vec<[P2; 2]> {
    let d = b - a;
    let len = d.norm();
    if len < 1e-6 {
        return vec![];
    }
    let dir = d / len;
    let mut gaps: Vec<(f32, f32)> = vec![];
    for door in doors {
        let c = P2::new(door.center[0], door.center[1]);
        let rel = c - a;
        let along = rel.dot(&dir);
        let off = (rel - dir * along).norm();
        let axis_ok = match door.axis {
            Axis::X => dir.y.abs() < 1e-3,
            Axis::Y => dir.x.abs() < 1e-3,
        };
        if axis_ok && off < 0.05 && along > -door.width / 2.0 && along < len + door.width / 2.0 {
            gaps.push((
                (along - door.width / 2.0).max(0.0),
                (along + door.width / 2.0).min(len),
            ));
        }
    }
    gaps.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out = vec![];
    let mut t = 0.0;
    for (g0, g1) in gaps {
        if g0 > t + 1e-4 {
            out.push([a + dir * t, a + dir * g0]);
        }
        t = t.max(g1);
    }
    if t < len - 1e-4 {
        out.push([a + dir * t, b]);
    }
    out
}

pub fn point_in_polygon(p: P2, poly: &[[f32; 2]]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (xi, yi) = (poly[i][0], poly[i][1]);
        let (xj, yj) = (poly[j][0], poly[j][1]);
        if (yi > p.y) != (yj > p.y) && p.x < (xj - xi) * (p.y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Rectangle polygon helper.
pub fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> Vec<[f32; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

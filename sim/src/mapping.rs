//! What the executors know of the house: a map built only from what the
//! depth sensor has observed, placed by a pose from odometry.
//!
//! Every agent's executors get the same [`Sensing`]; none plans on the house's
//! true free-space grid. The sensor casts rays from the agent's *true* pose
//! (physics), within the camera's field of view and line of sight, up to
//! `depth_range`; each cell it sees is written into the map where the agent
//! *believes* it is — the odometry pose — so drift misplaces what is seen.
//! A cell not yet seen is unknown: it is neither free nor a wall, planners do
//! not path through it, exploration goes to its edge.
//!
//! `MapSource::True` hands the executors the true grid and the true pose, as
//! before this module existed; it is kept to measure what the observed map
//! costs each agent (`--map true`), never the default.

use crate::agent::{wrap, Pose};
use crate::rng::Rng;
use crate::world::{Grid, World, P2};
use serde::{Deserialize, Serialize};

/// Which map and pose the executors plan with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MapSource {
    /// Built from observation, placed by odometry (the default).
    #[default]
    Observed,
    /// The house's true free-space grid and the exact pose (privileged).
    True,
}

impl MapSource {
    pub fn parse(s: &str) -> Result<MapSource, String> {
        match s {
            "observed" => Ok(MapSource::Observed),
            "true" => Ok(MapSource::True),
            _ => Err(format!(
                "unknown map `{s}`: expected `observed` (built from what the agent saw) or `true` (the house's grid, privileged)"
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            MapSource::Observed => "observed",
            MapSource::True => "true",
        }
    }
}

/// Odometry noise: each motion is measured with a relative error, so the
/// believed pose drifts from the true one as the agent moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryNoise {
    /// Standard deviation of the travelled distance, as a fraction of it.
    pub translation: f32,
    /// Standard deviation of a turn's angle, degrees per 15° turned.
    pub turn_deg: f32,
    /// Heading drift while moving, degrees per 0.25 m.
    pub heading_deg: f32,
}

impl OdometryNoise {
    /// A small default: about 3° of heading and 1% of distance over a typical
    /// 300-step episode.
    pub const DEFAULT: OdometryNoise = OdometryNoise {
        translation: 0.01,
        turn_deg: 0.3,
        heading_deg: 0.1,
    };

    /// The default scaled by `k` (0 is exact odometry).
    pub fn scaled(k: f32) -> OdometryNoise {
        let d = OdometryNoise::DEFAULT;
        OdometryNoise {
            translation: d.translation * k,
            turn_deg: d.turn_deg * k,
            heading_deg: d.heading_deg * k,
        }
    }

    fn is_exact(&self) -> bool {
        self.translation == 0.0 && self.turn_deg == 0.0 && self.heading_deg == 0.0
    }
}

/// How the executors sense the house.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensing {
    pub map: MapSource,
    pub odometry: OdometryNoise,
    /// Depth sensor range, metres (the camera's field of view is perception's).
    pub depth_range: f32,
}

impl Default for Sensing {
    fn default() -> Self {
        Sensing {
            map: MapSource::Observed,
            odometry: OdometryNoise::DEFAULT,
            depth_range: 5.0,
        }
    }
}

/// The pose the agent believes it has, integrated from measured motion.
#[derive(Debug, Clone)]
pub struct Odometry {
    noise: OdometryNoise,
    believed: Pose,
    last_true: Pose,
    rng: Rng,
}

impl Odometry {
    /// Starts at the true pose (the agent knows where it starts, in its own frame).
    pub fn new(start: Pose, noise: OdometryNoise, rng: Rng) -> Odometry {
        Odometry {
            noise,
            believed: start,
            last_true: start,
            rng,
        }
    }

    pub fn pose(&self) -> Pose {
        self.believed
    }

    /// Integrates the motion from the last true pose to `now`, measured with
    /// noise. No motion (a blocked step) measures as none.
    pub fn update(&mut self, now: &Pose) {
        let local = self
            .last_true
            .iso()
            .inverse_transform_point(&now.position());
        let turned = wrap(now.heading - self.last_true.heading);
        self.last_true = *now;
        let moved = local.coords.norm();
        if moved < 1e-6 && turned.abs() < 1e-6 {
            return;
        }
        let (mut local, mut turned) = (local, turned);
        if !self.noise.is_exact() {
            let scale = 1.0 + self.noise.translation * self.rng.normal() as f32;
            local.coords *= scale;
            let sd_deg = self.noise.turn_deg * turned.abs().to_degrees() / 15.0
                + self.noise.heading_deg * moved / 0.25;
            turned += (sd_deg * self.rng.normal() as f32).to_radians();
        }
        let p = self.believed.iso().transform_point(&local);
        self.believed = Pose {
            x: p.x,
            y: p.y,
            heading: wrap(self.believed.heading + turned),
        };
    }
}

/// The map the executors plan on, built from observation: a [`Grid`] over
/// the house's extent whose free cells are only those seen free, and whose
/// opaque cells are only walls seen.
#[derive(Debug, Clone)]
pub struct ObservedMap {
    grid: Grid,
    fov_deg: f32,
    range: f32,
    scratch: Vec<usize>,
    /// Per true cell, the observation that last listed it (each cell is
    /// written once per observation however many rays cross it).
    listed: Vec<u32>,
    observation: u32,
    last: Option<(Pose, Pose)>,
}

impl ObservedMap {
    /// An empty map over the same extent and cell size as the house's grid
    /// (a fixed-size map buffer; it says nothing about where walls are).
    pub fn new(world: &World, fov_deg: f32, range: f32) -> ObservedMap {
        let g = &world.grid;
        let n = g.free.len();
        ObservedMap {
            grid: Grid {
                origin: g.origin,
                cell: g.cell,
                w: g.w,
                h: g.h,
                free: vec![false; n],
                opaque: vec![false; n],
                known: vec![false; n],
                revision: 0,
            },
            fov_deg,
            range,
            scratch: vec![],
            listed: vec![0; n],
            observation: 0,
            last: None,
        }
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Adds what the sensor sees from the true pose, placed by the believed one.
    pub fn observe(&mut self, world: &World, truth: &Pose, believed: &Pose) {
        // Standing still (a blocked step) sees nothing new.
        if self.last == Some((*truth, *believed)) {
            return;
        }
        self.last = Some((*truth, *believed));
        let g = &world.grid;
        self.observation += 1;
        self.scratch.clear();
        // Rays close enough that neighbouring rays at full range are a cell apart.
        let step = (g.cell / self.range).to_degrees();
        let n = (self.fov_deg / step).ceil() as i32;
        let half = self.fov_deg.to_radians() / 2.0;
        for k in 0..=n {
            let a = truth.heading - half + (k as f32 / n as f32) * 2.0 * half;
            ray(g, truth.position(), a, self.range, &mut self.scratch);
        }
        // The body's own surroundings (bumpers, a glance down): known too.
        for k in 0..16 {
            let a = truth.heading + (k as f32) * std::f32::consts::TAU / 16.0;
            ray(g, truth.position(), a, 0.5, &mut self.scratch);
        }
        let exact = truth == believed;
        let (t_iso, b_iso) = (truth.iso(), believed.iso());
        let mut changed = false;
        for &i in &self.scratch {
            if self.listed[i] == self.observation {
                continue;
            }
            self.listed[i] = self.observation;
            let j = if exact {
                Some(i)
            } else {
                let local = t_iso.inverse_transform_point(&g.center(i));
                self.grid.index(b_iso.transform_point(&local))
            };
            let Some(j) = j else { continue };
            let (free, opaque) = (g.free[i], g.opaque[i]);
            let m = &mut self.grid;
            if !m.known[j] || m.free[j] != free || m.opaque[j] != opaque {
                m.known[j] = true;
                m.free[j] = free;
                m.opaque[j] = opaque;
                changed = true;
            }
        }
        if changed {
            self.grid.revision += 1;
        }
    }

    /// Cells known so far.
    pub fn known_cells(&self) -> usize {
        self.grid.known.iter().filter(|k| **k).count()
    }
}

/// Cells a ray from `from` crosses, up to `range`, including the first wall
/// cell it meets (a depth sensor sees the wall's face). Exact grid traversal
/// (Amanatides and Woo), each cell once.
fn ray(g: &Grid, from: P2, angle: f32, range: f32, out: &mut Vec<usize>) {
    let (dx, dy) = (angle.cos(), angle.sin());
    let fx = (from.x - g.origin.x) / g.cell;
    let fy = (from.y - g.origin.y) / g.cell;
    let (mut x, mut y) = (fx.floor() as i64, fy.floor() as i64);
    let axis = |f: f32, cell: i64, d: f32| -> (i64, f32, f32) {
        if d > 1e-9 {
            (1, ((cell + 1) as f32 - f) / d, 1.0 / d)
        } else if d < -1e-9 {
            (-1, (f - cell as f32) / -d, -1.0 / d)
        } else {
            (0, f32::INFINITY, f32::INFINITY)
        }
    };
    let (sx, mut tx, ddx) = axis(fx, x, dx);
    let (sy, mut ty, ddy) = axis(fy, y, dy);
    let limit = range / g.cell;
    loop {
        if x < 0 || y < 0 || x as usize >= g.w || y as usize >= g.h {
            return;
        }
        let i = y as usize * g.w + x as usize;
        out.push(i);
        if g.opaque[i] {
            return;
        }
        if tx < ty {
            if tx > limit {
                return;
            }
            x += sx;
            tx += ddx;
        } else {
            if ty > limit {
                return;
            }
            y += sy;
            ty += ddy;
        }
    }
}

/// The executors' view of the house for one agent: the map they plan on and
/// the pose they believe, per [`Sensing`].
#[derive(Debug, Clone)]
pub struct Senses {
    sensing: Sensing,
    odometry: Odometry,
    map: Option<ObservedMap>,
}

impl Senses {
    pub fn new(world: &World, start: Pose, sensing: Sensing, fov_deg: f32, rng: Rng) -> Senses {
        let odometry = match sensing.map {
            MapSource::Observed => sensing.odometry,
            MapSource::True => OdometryNoise::scaled(0.0),
        };
        Senses {
            sensing,
            odometry: Odometry::new(start, odometry, rng),
            map: (sensing.map == MapSource::Observed)
                .then(|| ObservedMap::new(world, fov_deg, sensing.depth_range)),
        }
    }

    /// After the body moved (or at the start): integrate odometry, then map.
    pub fn update(&mut self, world: &World, truth: &Pose) {
        self.odometry.update(truth);
        let believed = self.odometry.pose();
        if let Some(m) = &mut self.map {
            m.observe(world, truth, &believed);
        }
    }

    /// The pose the executors use.
    pub fn pose(&self, truth: &Pose) -> Pose {
        match self.sensing.map {
            MapSource::Observed => self.odometry.pose(),
            MapSource::True => *truth,
        }
    }

    /// The map the executors plan on.
    pub fn map<'a>(&'a self, world: &'a World) -> &'a Grid {
        match &self.map {
            Some(m) => m.grid(),
            None => &world.grid,
        }
    }

    pub fn observed(&self) -> Option<&ObservedMap> {
        self.map.as_ref()
    }
}

//! Perception: a field-of-view detector with line of sight and range,
//! distance- and occlusion-dependent misses, class confusion between similar
//! classes, noisy confidence and range/bearing, and a noisy current-room
//! estimate near boundaries. Every draw comes from the caller's seeded RNG.

use crate::agent::Pose;
use crate::rng::Rng;
use crate::scene::ClassTable;
use crate::world::{Landmark, World, P2};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerceptionConfig {
    pub fov_deg: f32,
    pub range: f32,
    /// Detection probability of an unoccluded landmark at 0 m.
    pub p_detect_near: f32,
    /// Detection probability falls linearly to this at `range`.
    pub p_detect_far: f32,
    /// A line of sight passing this close to a wall is partly occluded.
    pub occlusion_margin: f32,
    /// Detection probability is multiplied by this when partly occluded.
    pub occluded_factor: f32,
    /// Probability of reporting a look-alike class: base + per metre.
    pub confusion_base: f32,
    pub confusion_per_m: f32,
    /// Standard deviation of confidence noise.
    pub confidence_noise: f32,
    /// Range noise: sd = a + b * distance.
    pub range_noise: (f32, f32),
    pub bearing_noise_deg: f32,
    /// Within this distance of another room, the room estimate may flip to it.
    pub region_boundary: f32,
    pub region_flip: f32,
    /// Nothing nearer than this (m) is detected, and no distance is reported
    /// below it.
    pub min_range_m: f32,
    /// A detection's confidence before noise: `confidence_near` at 0 m,
    /// less `confidence_per_m` per metre, less `confusion_penalty` for a
    /// look-alike; after noise it is clamped to `confidence_clamp`.
    pub confidence_near: f32,
    pub confidence_per_m: f32,
    pub confusion_penalty: f32,
    pub confidence_clamp: (f32, f32),
    /// Points sampled on a sight line for partial occlusion (ends excluded).
    pub occlusion_samples: u32,
    /// A room seen through its door: detected with the landmark probability
    /// times `room_detect_factor`, confidence `room_confidence_near` less
    /// `room_confidence_per_m` per metre.
    pub room_detect_factor: f64,
    pub room_confidence_near: f32,
    pub room_confidence_per_m: f32,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            fov_deg: 90.0,
            range: 6.0,
            p_detect_near: 0.95,
            p_detect_far: 0.25,
            occlusion_margin: 0.25,
            occluded_factor: 0.5,
            confusion_base: 0.03,
            confusion_per_m: 0.03,
            confidence_noise: 0.08,
            range_noise: (0.03, 0.03),
            bearing_noise_deg: 3.0,
            region_boundary: 0.6,
            region_flip: 0.35,
            min_range_m: 0.05,
            confidence_near: 0.92,
            confidence_per_m: 0.07,
            confusion_penalty: 0.2,
            confidence_clamp: (0.05, 0.99),
            occlusion_samples: 4,
            room_detect_factor: 0.9,
            room_confidence_near: 0.85,
            room_confidence_per_m: 0.06,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    pub class: String,
    pub distance: f32,
    /// Degrees, positive to the left.
    pub bearing: f32,
    pub confidence: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Observation {
    pub detections: Vec<Detection>,
    /// The perceived room type.
    pub region: Option<String>,
    pub collided: bool,
}

pub struct Perception<'w> {
    pub cfg: PerceptionConfig,
    world: &'w World,
    classes: &'w ClassTable,
    landmarks: Vec<Landmark>,
}

impl<'w> Perception<'w> {
    pub fn new(world: &'w World, classes: &'w ClassTable, cfg: PerceptionConfig) -> Self {
        Perception {
            cfg,
            world,
            classes,
            landmarks: world.landmarks(),
        }
    }

    /// Probability that a landmark at distance `d` is detected (before occlusion).
    pub fn p_detect(&self, d: f32) -> f32 {
        let t = (d / self.cfg.range).clamp(0.0, 1.0);
        self.cfg.p_detect_near + (self.cfg.p_detect_far - self.cfg.p_detect_near) * t
    }

    fn partly_occluded(&self, a: P2, b: P2) -> bool {
        // Sample the sight line away from its ends: close passes by a wall edge
        // (door jambs, corners) hide part of the landmark.
        let n = self.cfg.occlusion_samples;
        (1..n).any(|k| {
            let p = a + (b - a) * (k as f32 / n as f32);
            self.world.clearance(p) < self.cfg.occlusion_margin
        })
    }

    pub fn observe(&self, pose: &Pose, collided: bool, rng: &mut Rng) -> Observation {
        let c = &self.cfg;
        let here = pose.position();
        let mut dets = vec![];
        for lm in &self.landmarks {
            let d = (lm.position - here).norm();
            if d > c.range || d < c.min_range_m {
                continue;
            }
            let bearing = pose.bearing_to(lm.position);
            if bearing.abs() > c.fov_deg / 2.0 {
                continue;
            }
            if !self.world.line_of_sight(here, lm.position) {
                continue;
            }
            let mut p = self.p_detect(d);
            if self.partly_occluded(here, lm.position) {
                p *= c.occluded_factor;
            }
            if !rng.chance(p as f64) {
                continue;
            }
            let similar = self.classes.similar(&lm.class);
            let confused = !similar.is_empty()
                && rng.chance((c.confusion_base + c.confusion_per_m * d) as f64);
            let class = if confused {
                similar[rng.below(similar.len())].clone()
            } else {
                lm.class.clone()
            };
            let penalty = if confused { c.confusion_penalty } else { 0.0 };
            let base = c.confidence_near - c.confidence_per_m * d - penalty;
            let (lo, hi) = c.confidence_clamp;
            let confidence = (base + c.confidence_noise * rng.normal() as f32).clamp(lo, hi);
            let distance = (d + (c.range_noise.0 + c.range_noise.1 * d) * rng.normal() as f32)
                .max(c.min_range_m);
            let bearing = bearing + c.bearing_noise_deg * rng.normal() as f32;
            dets.push(Detection {
                class,
                distance,
                bearing,
                confidence,
            });
        }
        // Other rooms are seen through their doors: a room type is reported at
        // the nearest visible interior point (its centre or a quadrant point).
        let current = self.world.room_at(here);
        for (ri, room) in self.world.rooms.iter().enumerate() {
            if Some(ri) == current {
                continue;
            }
            let c = self.world.room_center(ri);
            let xs = room.polygon.iter().map(|p| p[0]);
            let half_w = (xs.clone().fold(f32::NEG_INFINITY, f32::max)
                - xs.fold(f32::INFINITY, f32::min))
                / 4.0;
            let ys = room.polygon.iter().map(|p| p[1]);
            let half_h = (ys.clone().fold(f32::NEG_INFINITY, f32::max)
                - ys.fold(f32::INFINITY, f32::min))
                / 4.0;
            let probes = [
                c,
                P2::new(c.x - half_w, c.y - half_h),
                P2::new(c.x + half_w, c.y - half_h),
                P2::new(c.x - half_w, c.y + half_h),
                P2::new(c.x + half_w, c.y + half_h),
            ];
            let visible = probes
                .iter()
                .filter(|p| {
                    let d = (**p - here).norm();
                    d <= self.cfg.range
                        && pose.bearing_to(**p).abs() <= self.cfg.fov_deg / 2.0
                        && self.world.line_of_sight(here, **p)
                })
                .min_by(|a, b| (**a - here).norm().total_cmp(&(**b - here).norm()));
            if let Some(p) = visible {
                let d = (*p - here).norm();
                let k = &self.cfg;
                if rng.chance(self.p_detect(d) as f64 * k.room_detect_factor) {
                    let (lo, hi) = k.confidence_clamp;
                    let confidence = (k.room_confidence_near - k.room_confidence_per_m * d
                        + k.confidence_noise * rng.normal() as f32)
                        .clamp(lo, hi);
                    let distance = (d
                        + (k.range_noise.0 + k.range_noise.1 * d) * rng.normal() as f32)
                        .max(k.min_range_m);
                    let bearing =
                        pose.bearing_to(*p) + self.cfg.bearing_noise_deg * rng.normal() as f32;
                    dets.push(Detection {
                        class: room.kind.clone(),
                        distance,
                        bearing,
                        confidence,
                    });
                }
            }
        }
        Observation {
            detections: dets,
            region: self.region(here, rng),
            collided,
        }
    }

    fn region(&self, p: P2, rng: &mut Rng) -> Option<String> {
        let here = self.world.room_at(p)?;
        let true_kind = &self.world.rooms[here].kind;
        // Near a boundary, the estimate may report the neighbouring room.
        let b = self.cfg.region_boundary;
        let probes = [(b, 0.0), (-b, 0.0), (0.0, b), (0.0, -b)];
        let neighbours: Vec<usize> = probes
            .iter()
            .filter_map(|(dx, dy)| self.world.room_at(P2::new(p.x + dx, p.y + dy)))
            .filter(|r| *r != here && self.world.rooms[*r].kind != *true_kind)
            .collect();
        if !neighbours.is_empty() && rng.chance(self.cfg.region_flip as f64) {
            let r = neighbours[rng.below(neighbours.len())];
            return Some(self.world.rooms[r].kind.clone());
        }
        Some(true_kind.clone())
    }
}

//! The second world: a real building as R2R's navigation graph.
//!
//! Viewpoints with positions, navigable edges, geodesic distance over them
//! ([`data`]); perception from the human annotations only ([`GraphWorld::observe`]);
//! the three executors in a graph version ([`executors`]); R2R's metrics
//! ([`metrics`]). The agent stands on a viewpoint, faces a heading, and each
//! step either moves to a navigable neighbour or stays (a look around); it
//! ends with STOP or when the move limit is spent.
//!
//! Like the houses, this world knows nothing of contracts or rules, nor of
//! the goal or the reference path: perception reads the region label and
//! the objects annotated around the viewpoint where the agent stands, and
//! what is visible from there.

pub mod data;
pub mod executors;
pub mod metrics;
pub mod render;

use crate::perception::Detection;
use crate::rng::Rng;
use data::Building;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Region code → room name, from `sim/mp3d.yaml` (embedded).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RegionNames {
    pub regions: BTreeMap<char, String>,
}

impl RegionNames {
    pub fn embedded() -> RegionNames {
        Self::parse("sim/mp3d.yaml", include_str!("../../mp3d.yaml"))
            .expect("the embedded sim/mp3d.yaml parses (tested)")
    }

    pub fn parse(file: &str, text: &str) -> Result<RegionNames, crate::scene::SceneError> {
        crate::scene::from_yaml(file, text)
    }
}

/// Seeded perception noise on top of the annotations; none by default (the
/// annotations carry their own: mislabelled regions, missed objects).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GraphPerceptionConfig {
    /// Objects annotated at a visible viewpoint count as seen within this
    /// distance of the agent (m).
    pub visible_range: f32,
    /// Viewpoints more than this far above or below the agent's floor are on
    /// another floor (m).
    pub floor_gap: f32,
    /// Chance that a detection is missed in one observation.
    pub miss: f64,
    /// Chance that the region estimate reads another visible region.
    pub region_flip: f64,
}

impl Default for GraphPerceptionConfig {
    fn default() -> Self {
        GraphPerceptionConfig {
            visible_range: 10.0,
            floor_gap: 1.0,
            miss: 0.0,
            region_flip: 0.0,
        }
    }
}

/// A navigable neighbour as the agent sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Neighbour {
    pub viewpoint: usize,
    /// Degrees, positive to the left of the agent's heading.
    pub bearing: f32,
    pub distance: f32,
    /// Height change of the floor (m): stairs up or down.
    pub rise: f32,
    /// The room type annotated there, as a name.
    pub region: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct GraphObservation {
    pub viewpoint: usize,
    /// The room type annotated at this viewpoint.
    pub region: Option<String>,
    pub detections: Vec<Detection>,
    pub neighbours: Vec<Neighbour>,
}

/// A building with its annotations named in the caller's vocabulary: the
/// harness resolves raw object names and region names to ontology classes
/// once per building, so perception never sees a name nobody can use.
#[derive(Debug, Clone)]
pub struct GraphWorld {
    pub building: Building,
    /// Per viewpoint, per sighting: the class it resolves to.
    sighting_class: Vec<Vec<Option<String>>>,
    region: Vec<Option<String>>,
}

/// An object close enough to count: typical furniture (0.8 m across) filling
/// `share` of a 640×480, 60°-vertical view is about this far away (m).
pub fn distance_from_view_share(share: f32) -> f32 {
    const SIZE_M: f32 = 0.8;
    const VIEW_DEG2: f32 = 75.0 * 60.0;
    let angle = (share.clamp(1e-4, 1.0) * VIEW_DEG2).sqrt().to_radians();
    (SIZE_M / (2.0 * (angle / 2.0).tan())).clamp(0.5, 3.0)
}

/// Wraps radians to (−π, π].
fn wrap(a: f32) -> f32 {
    let mut a = a % std::f32::consts::TAU;
    if a > std::f32::consts::PI {
        a -= std::f32::consts::TAU;
    } else if a <= -std::f32::consts::PI {
        a += std::f32::consts::TAU;
    }
    a
}

/// Bearing in degrees, positive to the left, of a simulator heading
/// `towards` seen from an agent facing `facing` (both clockwise from +y).
pub fn relative_bearing(facing: f32, towards: f32) -> f32 {
    wrap(facing - towards).to_degrees()
}

impl GraphWorld {
    /// `resolve` maps the candidate names of an annotation (most specific
    /// first) to a class name, or `None` when none is known.
    pub fn new(
        building: Building,
        regions: &RegionNames,
        resolve: &dyn Fn(&[String]) -> Option<String>,
    ) -> GraphWorld {
        let sighting_class = building
            .viewpoints
            .iter()
            .map(|v| v.sightings.iter().map(|s| resolve(&s.names)).collect())
            .collect();
        let region = building
            .viewpoints
            .iter()
            .map(|v| {
                v.region
                    .and_then(|c| regions.regions.get(&c))
                    .and_then(|n| resolve(std::slice::from_ref(n)))
            })
            .collect();
        GraphWorld {
            building,
            sighting_class,
            region,
        }
    }

    pub fn region(&self, v: usize) -> Option<&str> {
        self.region[v].as_deref()
    }

    /// The classes of the objects annotated around `v` (within 3 m), as the
    /// ontology names them: the truth, whatever perception reports.
    pub fn classes_at(&self, v: usize) -> impl Iterator<Item = &str> {
        self.sighting_class[v].iter().flatten().map(String::as_str)
    }

    /// What the agent perceives standing on `v` facing `heading`.
    pub fn observe(
        &self,
        v: usize,
        heading: f32,
        cfg: &GraphPerceptionConfig,
        rng: &mut Rng,
    ) -> GraphObservation {
        let b = &self.building;
        let here = &b.viewpoints[v];
        let mut detections = vec![];
        let mut seen_objects = std::collections::BTreeSet::new();
        for (s, class) in here.sightings.iter().zip(&self.sighting_class[v]) {
            seen_objects.insert(s.object);
            let Some(class) = class else { continue };
            if cfg.miss > 0.0 && rng.chance(cfg.miss) {
                continue;
            }
            detections.push(Detection {
                class: class.clone(),
                distance: distance_from_view_share(s.view_share),
                bearing: relative_bearing(heading, s.heading),
                confidence: 0.5 + 0.45 * (s.view_share * 5.0).min(1.0),
            });
        }
        // Farther: what is annotated around the viewpoints visible from here,
        // nearest viewpoint first so each object is reported once.
        let mut visible: Vec<(f32, usize)> = here
            .visible
            .iter()
            .map(|&u| (b.euclidean(v, u), u))
            .filter(|&(d, u)| {
                d <= cfg.visible_range
                    && (b.viewpoints[u].floor() - here.floor()).abs() <= cfg.floor_gap
            })
            .collect();
        visible.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut regions_seen = std::collections::BTreeSet::new();
        let own_region = self.region[v].clone();
        for &(d, u) in &visible {
            let bearing = relative_bearing(heading, b.heading(v, u));
            let confidence = (0.45 * (-(d - 2.0).max(0.0) / 8.0).exp()).max(0.1);
            for (s, class) in b.viewpoints[u]
                .sightings
                .iter()
                .zip(&self.sighting_class[u])
            {
                let Some(class) = class else { continue };
                if !seen_objects.insert(s.object) || (cfg.miss > 0.0 && rng.chance(cfg.miss)) {
                    continue;
                }
                detections.push(Detection {
                    class: class.clone(),
                    distance: d + 1.0,
                    bearing,
                    confidence,
                });
            }
            if let Some(r) = &self.region[u] {
                if Some(r) != own_region.as_ref() && regions_seen.insert(r.clone()) {
                    detections.push(Detection {
                        class: r.clone(),
                        distance: d,
                        bearing,
                        confidence,
                    });
                }
            }
        }
        let mut region = own_region;
        if cfg.region_flip > 0.0 && rng.chance(cfg.region_flip) {
            let others: Vec<&String> = regions_seen.iter().collect();
            if let Some(r) = rng.pick(&others) {
                region = Some((*r).clone());
            }
        }
        let neighbours = here
            .neighbours
            .iter()
            .map(|&u| Neighbour {
                viewpoint: u,
                bearing: relative_bearing(heading, b.heading(v, u)),
                distance: b.euclidean(v, u),
                rise: b.viewpoints[u].floor() - here.floor(),
                region: self.region[u].clone(),
            })
            .collect();
        GraphObservation {
            viewpoint: v,
            region,
            detections,
            neighbours,
        }
    }
}

/// The agent on the graph: where it stands, where it faces, where it went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraphBody {
    pub at: usize,
    /// Simulator heading (rad, 0 = +y, clockwise).
    pub heading: f32,
    /// Viewpoints visited, the start first (a stay adds nothing).
    pub path: Vec<usize>,
    pub moves: u32,
    pub steps: u32,
    pub stopped: bool,
}

impl GraphBody {
    pub fn new(at: usize, heading: f32) -> GraphBody {
        GraphBody {
            at,
            heading,
            path: vec![at],
            moves: 0,
            steps: 0,
            stopped: false,
        }
    }

    /// Moves to a navigable neighbour, facing the way it went. A move to a
    /// viewpoint that is not a neighbour is refused (the step is spent).
    pub fn move_to(&mut self, building: &Building, to: usize) -> bool {
        self.steps += 1;
        if self.stopped || !building.viewpoints[self.at].neighbours.contains(&to) {
            return false;
        }
        self.heading = building.heading(self.at, to);
        self.at = to;
        self.path.push(to);
        self.moves += 1;
        true
    }

    /// A step spent where it stands (the agent looks around).
    pub fn stay(&mut self) {
        self.steps += 1;
    }

    pub fn stop(&mut self) {
        self.stopped = true;
    }
}

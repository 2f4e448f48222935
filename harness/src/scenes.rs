//! The world a trace ran in, from its header's meta: a generated house
//! (rebuilt from its seed, checked against its digest), a scene file under
//! the project root, or a floor of an R2R building in the data folder the
//! run read. For viewers (boards, reports).

use crate::trace_meta::{Place, TraceMeta};
use contextflow::diag::{Diagnostic, RunCode};
use contextflow::Ontology;
use contextflow_sim::graph::data::{Building, CategoryMap, DataDir, Regions};
use contextflow_sim::graph::render::{svg as floor_svg, FloorPicture};
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::World;
use std::path::Path;

/// What a trace ran in, ready to draw.
pub enum Scene {
    House(Box<World>),
    /// A floor of an R2R building (the floor the episode started on).
    Graph(FloorPicture),
}

/// The scene a trace's header points at: a generated house (checked against
/// its digest), a scene file under the project root, or an R2R building in
/// the data folder the run read.
pub fn scene_of(
    meta: &TraceMeta,
    root: Option<&Path>,
    ontology: &Ontology,
) -> Result<Option<Scene>, Diagnostic> {
    if let (Some(data), Some(scan)) = (&meta.data, &meta.scan) {
        let bad = |m: String| Diagnostic::error(RunCode::Trace, m);
        let dir = DataDir::open(Path::new(data)).map_err(|e| bad(e.to_string()))?;
        let regions = Regions::load(&dir.regions()).map_err(|e| bad(e.to_string()))?;
        let cats = CategoryMap::load(&dir.category_mapping()).map_err(|e| bad(e.to_string()))?;
        let b = Building::load(&dir, scan, &regions, &cats).map_err(|e| bad(e.to_string()))?;
        let find = |p: &Option<Place>| {
            p.as_ref()
                .and_then(Place::viewpoint)
                .and_then(|id| b.viewpoint(id))
        };
        let (start, goal) = (find(&meta.start), find(&meta.goal));
        let Some(s) = start else {
            return Err(bad(format!(
                "trace header meta.start is not a viewpoint of {scan} in {data}"
            )));
        };
        let world = crate::graph::graph_world(b, ontology);
        return Ok(Some(Scene::Graph(floor_svg(&world, s, Some(s), goal))));
    }
    Ok(world_of(meta, root)?.map(|w| Scene::House(Box::new(w))))
}

/// The house a trace ran in, regenerated from its seed and refused when
/// the generator no longer gives the same world (its digest), or loaded
/// from the scene file it names.
pub fn world_of(meta: &TraceMeta, root: Option<&Path>) -> Result<Option<World>, Diagnostic> {
    let classes = ClassTable::embedded();
    if let Some(h) = &meta.house {
        let (seed, rooms) = (h.seed, h.rooms);
        let w = contextflow_sim::generate::house(seed, rooms, &classes);
        if let Some(d) = &h.digest {
            if contextflow_sim::episodes::digest(&w) != *d {
                return Err(Diagnostic::error(
                    RunCode::Trace,
                    format!(
                        "house {seed} no longer generates the world this trace ran in (digest {d})"
                    ),
                ));
            }
        }
        return Ok(Some(w));
    }
    if let Some(scene) = &meta.scene {
        let path = root.map(|r| r.join(scene)).unwrap_or_else(|| scene.into());
        let s = contextflow_sim::scene::load(&path, &classes)
            .map_err(|e| Diagnostic::error(RunCode::Scene, e.to_string()))?;
        return Ok(Some(s.world));
    }
    Ok(None)
}

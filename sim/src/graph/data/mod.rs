//! The public Matterport3D / R2R files, read as they were released.
//!
//! ```text
//! DIR/mp3d/connectivity/<scan>_connectivity.json   viewpoints, poses, edges
//! DIR/mp3d/regions.json                            region label per viewpoint
//! DIR/mp3d/objects/<scan>.json                     objects within 3 m per viewpoint
//! DIR/mp3d/category_mapping.tsv                    raw object name -> classes
//! DIR/r2r/{FGR2R,R2R}_<split>.json                 episodes
//! ```
//! Every error names the file and, where there is one, the entry (scan,
//! viewpoint, path id) and says what was expected. A building without an
//! objects file has no object annotations (the shipped folder has 50 for
//! 61 scans); that is reported, not an error.

mod episodes;

pub use episodes::{
    load_landmark_alignment, load_split, parse_python_tokens, LandmarkAlignment, R2rEpisode,
};
use serde::Deserialize;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Dataset files are larger than authored files; this bounds what one read
/// may allocate (the largest public R2R file, train, is 4 MB).
pub const MAX_DATA_FILE_BYTES: u64 = 256 << 20;

#[derive(Debug, Clone, PartialEq)]
pub struct DataError {
    pub file: PathBuf,
    /// The scan, viewpoint or path the problem is in, when it is in one.
    pub entry: Option<String>,
    /// 1-based line and column for JSON syntax errors.
    pub at: Option<(usize, usize)>,
    pub message: String,
    pub expected: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error: {}\n --> {}", self.message, self.file.display())?;
        if let Some((l, c)) = self.at {
            write!(f, ":{l}:{c}")?;
        }
        if let Some(e) = &self.entry {
            write!(f, " (entry {e})")?;
        }
        write!(f, "\n  = expected {}", self.expected)
    }
}

impl std::error::Error for DataError {}

fn error(file: &Path, entry: Option<String>, message: String, expected: &str) -> DataError {
    DataError {
        file: file.to_path_buf(),
        entry,
        at: None,
        message,
        expected: expected.to_string(),
    }
}

fn read(path: &Path, expected: &str) -> Result<String, DataError> {
    let size = std::fs::metadata(path)
        .map_err(|e| error(path, None, format!("cannot read: {e}"), expected))?
        .len();
    if size > MAX_DATA_FILE_BYTES {
        return Err(error(
            path,
            None,
            format!("the file is {size} bytes (limit {MAX_DATA_FILE_BYTES})"),
            expected,
        ));
    }
    std::fs::read_to_string(path)
        .map_err(|e| error(path, None, format!("cannot read: {e}"), expected))
}

fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
    expected: &str,
) -> Result<T, DataError> {
    serde_json::from_str(text).map_err(|e| DataError {
        file: path.to_path_buf(),
        entry: None,
        at: Some((e.line(), e.column())),
        message: e.to_string(),
        expected: expected.to_string(),
    })
}

/// One `DIR` in the public layout.
#[derive(Debug, Clone)]
pub struct DataDir {
    pub root: PathBuf,
}

impl DataDir {
    /// Checks that `root` has the layout before anything is read.
    pub fn open(root: &Path) -> Result<DataDir, DataError> {
        for sub in ["mp3d/connectivity", "mp3d/regions.json", "r2r"] {
            let p = root.join(sub);
            if !p.exists() {
                return Err(error(
                    &p,
                    None,
                    "missing".into(),
                    "a data folder with mp3d/{connectivity/, objects/, regions.json, category_mapping.tsv} and r2r/ (see ../shared/data/*/README.md)",
                ));
            }
        }
        Ok(DataDir {
            root: root.to_path_buf(),
        })
    }

    pub fn connectivity(&self, scan: &str) -> PathBuf {
        self.root
            .join("mp3d/connectivity")
            .join(format!("{scan}_connectivity.json"))
    }

    pub fn objects(&self, scan: &str) -> PathBuf {
        self.root.join("mp3d/objects").join(format!("{scan}.json"))
    }

    pub fn regions(&self) -> PathBuf {
        self.root.join("mp3d/regions.json")
    }

    pub fn category_mapping(&self) -> PathBuf {
        self.root.join("mp3d/category_mapping.tsv")
    }

    /// `r2r/FGR2R_<split>.json` when it exists (it carries the sub-instruction
    /// alignment), else `r2r/R2R_<split>.json`.
    pub fn split(&self, split: &str) -> Result<PathBuf, DataError> {
        let fg = self.root.join("r2r").join(format!("FGR2R_{split}.json"));
        if fg.exists() {
            return Ok(fg);
        }
        let plain = self.root.join("r2r").join(format!("R2R_{split}.json"));
        if plain.exists() {
            return Ok(plain);
        }
        let mut have: Vec<String> = std::fs::read_dir(self.root.join("r2r"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter_map(|n| {
                        let s = n.strip_suffix(".json")?;
                        s.strip_prefix("FGR2R_")
                            .or_else(|| s.strip_prefix("R2R_"))
                            .map(str::to_string)
                    })
                    .collect()
            })
            .unwrap_or_default();
        have.sort();
        have.dedup();
        Err(error(
            &plain,
            None,
            format!("no split `{split}` (neither FGR2R_{split}.json nor R2R_{split}.json)"),
            &format!("one of the splits in the folder: {}", have.join(", ")),
        ))
    }

    /// `r2r/LAR2R_<split>.json`, when it exists.
    pub fn landmark_alignment(&self, split: &str) -> Option<PathBuf> {
        let p = self.root.join("r2r").join(format!("LAR2R_{split}.json"));
        p.exists().then_some(p)
    }
}

// ------------------------------------------------------------------ classes

/// Raw Matterport object names (`kitchen#cabinet`) with the coarser names
/// `category_mapping.tsv` gives them, most specific first.
#[derive(Debug, Clone, Default)]
pub struct CategoryMap {
    by_raw: HashMap<String, Vec<String>>,
}

impl CategoryMap {
    pub fn load(path: &Path) -> Result<CategoryMap, DataError> {
        let expected = "Matterport's category_mapping.tsv: a tab-separated header with raw_category, category and mpcat40 columns";
        let text = read(path, expected)?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split('\t').collect();
        let col = |name: &str| {
            header.iter().position(|h| h.trim() == name).ok_or_else(|| {
                let mut e = error(path, None, format!("no `{name}` column"), expected);
                e.at = Some((1, 1));
                e
            })
        };
        let (raw, category, mpcat) = (col("raw_category")?, col("category")?, col("mpcat40")?);
        let mut by_raw = HashMap::new();
        for (k, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split('\t').collect();
            let Some(r) = cells.get(raw) else {
                continue;
            };
            let mut names = vec![];
            for c in [
                Some(*r),
                cells.get(category).copied(),
                cells.get(mpcat).copied(),
            ]
            .into_iter()
            .flatten()
            {
                let n = normalise(c);
                if !n.is_empty() && !names.contains(&n) {
                    names.push(n);
                }
            }
            if names.is_empty() {
                let mut e = error(path, None, "a row without a raw_category".into(), expected);
                e.at = Some((k + 2, 1));
                return Err(e);
            }
            by_raw.insert(normalise(r), names);
        }
        Ok(CategoryMap { by_raw })
    }

    /// The names to try for a raw annotation, most specific first; an
    /// unmapped name is tried as it is.
    pub fn names(&self, raw: &str) -> Vec<String> {
        let n = normalise(raw);
        match self.by_raw.get(&n) {
            Some(v) => v.clone(),
            None => vec![n],
        }
    }
}

/// `kitchen#cabinet` and `Kitchen Cabinet` both become `kitchen cabinet`.
pub fn normalise(raw: &str) -> String {
    raw.replace(['#', '_'], " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

// ----------------------------------------------------------------- building

/// An annotated object seen from one viewpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    /// Scan-level object id: the same object seen from two viewpoints.
    pub object: u32,
    /// The raw annotation, normalised (`kitchen cabinet`), then the coarser
    /// names `category_mapping.tsv` gives it.
    pub names: Vec<String>,
    /// Simulator heading (rad, 0 = +y, clockwise) of the view where it looks largest.
    pub heading: f32,
    /// Largest share of a 640×480 view its box covers, in (0, 1].
    pub view_share: f32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Viewpoint {
    pub id: String,
    /// World position (m, z up) of the camera.
    pub position: [f32; 3],
    /// Camera height above the floor.
    pub height: f32,
    /// Region letter of Matterport's annotation (`k` kitchen), if any.
    pub region: Option<char>,
    /// Other included viewpoints visible from here.
    pub visible: Vec<usize>,
    /// Navigable neighbours (included only).
    pub neighbours: Vec<usize>,
    pub sightings: Vec<Sighting>,
}

impl Viewpoint {
    pub fn floor(&self) -> f32 {
        self.position[2] - self.height
    }
}

/// One Matterport building as a navigation graph of its included viewpoints.
#[derive(Debug, Clone)]
pub struct Building {
    pub scan: String,
    pub viewpoints: Vec<Viewpoint>,
    index: HashMap<String, usize>,
    /// All-pairs geodesic distance over navigable edges (m), row-major;
    /// infinite where no path exists.
    geodesic: Vec<f32>,
    /// Whether `objects/<scan>.json` existed.
    pub has_objects: bool,
}

#[derive(Deserialize)]
struct RawViewpoint {
    image_id: String,
    pose: Vec<f64>,
    included: bool,
    visible: Vec<bool>,
    unobstructed: Vec<bool>,
    height: Option<f64>,
}

#[derive(Deserialize)]
struct RawObject {
    name: String,
    visible_pos: Vec<i64>,
    #[serde(default)]
    bbox2d: Vec<Vec<f64>>,
}

/// `regions.json`'s `pano_info`, reduced to the region letter of each
/// viewpoint of each scan.
#[derive(Debug, Clone, Default)]
pub struct Regions {
    by_scan: HashMap<String, HashMap<String, char>>,
}

#[derive(Deserialize)]
struct RawRegions {
    pano_info: HashMap<String, HashMap<String, RawPano>>,
}

#[derive(Deserialize)]
struct RawPano {
    region_label: Option<String>,
}

impl Regions {
    pub fn load(path: &Path) -> Result<Regions, DataError> {
        let expected = "regions.json with pano_info[scan][viewpoint].region_label (a one-letter Matterport region code)";
        let raw: RawRegions = parse_json(path, &read(path, expected)?, expected)?;
        let mut by_scan = HashMap::new();
        for (scan, panos) in raw.pano_info {
            let mut m = HashMap::new();
            for (vp, p) in panos {
                let label = p.region_label.unwrap_or_default();
                let mut chars = label.chars();
                match (chars.next(), chars.next()) {
                    (Some(c), None) if c != '-' => {
                        m.insert(vp, c);
                    }
                    (None, _) | (Some('-'), None) => {}
                    _ => {
                        return Err(error(
                            path,
                            Some(format!("{scan}/{vp}")),
                            format!("region_label `{label}` is not one letter"),
                            expected,
                        ))
                    }
                }
            }
            by_scan.insert(scan, m);
        }
        Ok(Regions { by_scan })
    }
}

impl Building {
    /// Reads one scan's connectivity and objects. Viewpoints not `included`
    /// are dropped, as the simulator drops them.
    pub fn load(
        data: &DataDir,
        scan: &str,
        regions: &Regions,
        categories: &CategoryMap,
    ) -> Result<Building, DataError> {
        let path = data.connectivity(scan);
        let expected = "a Matterport3DSimulator connectivity file: a list of {image_id, pose (16 numbers), included, visible, unobstructed, height}";
        let raw: Vec<RawViewpoint> = parse_json(&path, &read(&path, expected)?, expected)?;
        let n = raw.len();
        let mut keep: Vec<Option<usize>> = vec![None; n];
        let mut viewpoints = vec![];
        let empty = HashMap::new();
        let scan_regions = regions.by_scan.get(scan).unwrap_or(&empty);
        for (i, r) in raw.iter().enumerate() {
            let entry = || Some(format!("{scan}/{}", r.image_id));
            if r.pose.len() != 16 {
                return Err(error(
                    &path,
                    entry(),
                    format!("pose has {} numbers", r.pose.len()),
                    "a 4x4 row-major pose (16 numbers)",
                ));
            }
            if r.visible.len() != n || r.unobstructed.len() != n {
                return Err(error(
                    &path,
                    entry(),
                    format!(
                        "visible has {} and unobstructed {} entries for {n} viewpoints",
                        r.visible.len(),
                        r.unobstructed.len()
                    ),
                    "one flag per viewpoint of the file in `visible` and `unobstructed`",
                ));
            }
            if !r.included {
                continue;
            }
            keep[i] = Some(viewpoints.len());
            viewpoints.push(Viewpoint {
                id: r.image_id.clone(),
                position: [r.pose[3] as f32, r.pose[7] as f32, r.pose[11] as f32],
                height: r.height.unwrap_or(0.0) as f32,
                region: scan_regions.get(&r.image_id).copied(),
                visible: vec![],
                neighbours: vec![],
                sightings: vec![],
            });
        }
        for (i, r) in raw.iter().enumerate() {
            let Some(a) = keep[i] else { continue };
            let links = |flags: &[bool]| -> Vec<usize> {
                flags
                    .iter()
                    .enumerate()
                    .filter(|&(j, &f)| f && j != i)
                    .filter_map(|(j, _)| keep[j])
                    .collect()
            };
            viewpoints[a].visible = links(&r.visible);
            viewpoints[a].neighbours = links(&r.unobstructed);
        }
        // Navigation is symmetric: an edge either end lists is an edge.
        for a in 0..viewpoints.len() {
            for b in viewpoints[a].neighbours.clone() {
                if !viewpoints[b].neighbours.contains(&a) {
                    viewpoints[b].neighbours.push(a);
                }
            }
        }
        for v in &mut viewpoints {
            v.neighbours.sort_unstable();
        }
        let index: HashMap<String, usize> = viewpoints
            .iter()
            .enumerate()
            .map(|(i, v)| (v.id.clone(), i))
            .collect();
        let objects_path = data.objects(scan);
        let has_objects = objects_path.exists();
        if has_objects {
            read_objects(&objects_path, scan, &index, categories, &mut viewpoints)?;
        }
        let geodesic = all_pairs(&viewpoints);
        Ok(Building {
            scan: scan.to_string(),
            viewpoints,
            index,
            geodesic,
            has_objects,
        })
    }

    pub fn viewpoint(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }

    /// Shortest-path distance over navigable edges (m); infinite when
    /// unreachable.
    pub fn geodesic(&self, a: usize, b: usize) -> f32 {
        self.geodesic[a * self.viewpoints.len() + b]
    }

    pub fn euclidean(&self, a: usize, b: usize) -> f32 {
        dist(&self.viewpoints[a].position, &self.viewpoints[b].position)
    }

    /// Simulator heading (rad, 0 = +y, clockwise) from `a` towards `b`.
    pub fn heading(&self, a: usize, b: usize) -> f32 {
        let (p, q) = (&self.viewpoints[a].position, &self.viewpoints[b].position);
        (q[0] - p[0]).atan2(q[1] - p[1])
    }

    /// A shortest path from `a` to `b` (both ends included); `None` when
    /// unreachable. Dijkstra with predecessors, not a walk down the distance
    /// table: some buildings have two viewpoints at one position, and a zero-
    /// length edge would let such a walk go back and forth forever.
    pub fn shortest_path(&self, a: usize, b: usize) -> Option<Vec<usize>> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        if !self.geodesic(a, b).is_finite() {
            return None;
        }
        let n = self.viewpoints.len();
        let mut dist = vec![f32::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        dist[a] = 0.0;
        heap.push(Reverse((0f32.to_bits(), a)));
        while let Some(Reverse((d, u))) = heap.pop() {
            if f32::from_bits(d) > dist[u] {
                continue;
            }
            if u == b {
                break;
            }
            for &v in &self.viewpoints[u].neighbours {
                let nd = dist[u] + self.euclidean(u, v);
                if nd < dist[v] {
                    dist[v] = nd;
                    prev[v] = u;
                    heap.push(Reverse((nd.to_bits(), v)));
                }
            }
        }
        let mut path = vec![b];
        while *path.last()? != a {
            let p = prev[*path.last()?];
            if p == usize::MAX || path.len() > n {
                return None;
            }
            path.push(p);
        }
        path.reverse();
        Some(path)
    }
}

fn dist(p: &[f32; 3], q: &[f32; 3]) -> f32 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// Dijkstra from every viewpoint; buildings have at most a few hundred.
fn all_pairs(vs: &[Viewpoint]) -> Vec<f32> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = vs.len();
    let mut out = vec![f32::INFINITY; n * n];
    for s in 0..n {
        let row = &mut out[s * n..(s + 1) * n];
        row[s] = 0.0;
        let mut heap = BinaryHeap::new();
        // Non-negative floats order as their bit patterns do.
        heap.push(Reverse((0f32.to_bits(), s)));
        while let Some(Reverse((d, u))) = heap.pop() {
            if f32::from_bits(d) > row[u] {
                continue;
            }
            for &v in &vs[u].neighbours {
                let nd = row[u] + dist(&vs[u].position, &vs[v].position);
                if nd + 1e-6 < row[v] {
                    row[v] = nd;
                    heap.push(Reverse((nd.to_bits(), v)));
                }
            }
        }
    }
    out
}

fn read_objects(
    path: &Path,
    scan: &str,
    index: &HashMap<String, usize>,
    categories: &CategoryMap,
    viewpoints: &mut [Viewpoint],
) -> Result<(), DataError> {
    let expected = "a REVERIE objects file: {viewpoint: {object_id: {name, visible_pos (view indices 0-35), bbox2d}}}";
    let raw: HashMap<String, HashMap<String, RawObject>> =
        parse_json(path, &read(path, expected)?, expected)?;
    // HashMap order is random: sort so sightings come in one order.
    let mut vps: Vec<(&String, &HashMap<String, RawObject>)> = raw.iter().collect();
    vps.sort_by(|a, b| a.0.cmp(b.0));
    for (vp, objects) in vps {
        // Objects of a viewpoint the connectivity left out are not needed.
        let Some(&i) = index.get(vp) else { continue };
        let mut sightings = vec![];
        for (id, o) in objects {
            let entry = || Some(format!("{scan}/{vp}/{id}"));
            let object: u32 = id.parse().map_err(|_| {
                error(
                    path,
                    entry(),
                    format!("object id `{id}` is not a number"),
                    expected,
                )
            })?;
            let mut best: Option<(usize, f32)> = None;
            for (k, &pos) in o.visible_pos.iter().enumerate() {
                if !(0..36).contains(&pos) {
                    return Err(error(
                        path,
                        entry(),
                        format!("visible_pos {pos} is not a view index"),
                        "view indices 0-35",
                    ));
                }
                // A box is [x, y, w, h] in a 640×480 view; without one the
                // object counts as small.
                let share = o
                    .bbox2d
                    .get(k)
                    .filter(|b| b.len() == 4)
                    .map(|b| ((b[2] * b[3]) / (640.0 * 480.0)).clamp(0.0, 1.0) as f32)
                    .unwrap_or(0.01)
                    .max(1e-4);
                if best.is_none_or(|(_, s)| share > s) {
                    best = Some((pos as usize, share));
                }
            }
            let Some((view, share)) = best else { continue };
            sightings.push(Sighting {
                object,
                names: categories.names(&o.name),
                heading: ((view % 12) as f32 * 30.0).to_radians(),
                view_share: share,
            });
        }
        sightings.sort_by_key(|s| s.object);
        viewpoints[i].sightings = sightings;
    }
    Ok(())
}

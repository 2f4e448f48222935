//! The navigation-graph world on the real R2R / Matterport3D files in
//! `../shared/data` (read-only; nothing is written there).

use contextflow_sim::graph::data::{
    load_split, parse_python_tokens, Building, CategoryMap, DataDir, Regions,
};
use contextflow_sim::graph::metrics::{dtw, evaluate, ndtw};
use contextflow_sim::graph::{relative_bearing, GraphPerceptionConfig, GraphWorld, RegionNames};
use contextflow_sim::metrics::{Outcome, Termination};
use contextflow_sim::rng::Rng;
use std::path::{Path, PathBuf};

fn data() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    assert!(
        p.join("mp3d/connectivity").is_dir(),
        "the R2R data is expected at {} (see ../shared/data/*/README.md)",
        p.display()
    );
    p
}

fn building(scan: &str) -> Building {
    let dir = DataDir::open(&data()).unwrap();
    let regions = Regions::load(&dir.regions()).unwrap();
    let cats = CategoryMap::load(&dir.category_mapping()).unwrap();
    Building::load(&dir, scan, &regions, &cats).unwrap()
}

/// Names as the simulator's annotations give them, resolved to themselves.
fn world(scan: &str) -> GraphWorld {
    GraphWorld::new(
        building(scan),
        &RegionNames::embedded(),
        &|names: &[String]| names.first().cloned(),
    )
}

#[test]
fn geodesic_distance_is_a_metric_over_navigable_edges() {
    let b = building("17DRP5sb8fy");
    let n = b.viewpoints.len();
    assert!(n > 20, "{n} included viewpoints");
    for a in (0..n).step_by(5) {
        assert_eq!(b.geodesic(a, a), 0.0);
        for c in (0..n).step_by(7) {
            let d = b.geodesic(a, c);
            assert!((d - b.geodesic(c, a)).abs() < 1e-3, "symmetric");
            assert!(
                d + 1e-3 >= b.euclidean(a, c),
                "never shorter than the straight line"
            );
            for m in (0..n).step_by(11) {
                assert!(
                    d <= b.geodesic(a, m) + b.geodesic(m, c) + 1e-3,
                    "triangle inequality"
                );
            }
            if d.is_finite() {
                let p = b
                    .shortest_path(a, c)
                    .expect("a path where the distance is finite");
                let len: f32 = p.windows(2).map(|w| b.euclidean(w[0], w[1])).sum();
                assert!(
                    (len - d).abs() < 1e-2,
                    "the path walks the distance: {len} vs {d}"
                );
                for w in p.windows(2) {
                    assert!(b.viewpoints[w[0]].neighbours.contains(&w[1]));
                }
            }
        }
    }
}

#[test]
fn r2r_metrics_follow_their_definitions() {
    let b = building("17DRP5sb8fy");
    let (s, g) = (0, b.viewpoints.len() - 1);
    let reference = b
        .shortest_path(s, g)
        .expect("the first and last viewpoint connect");
    assert!(reference.len() >= 3);
    // Walking the reference and stopping: success, SPL 1, nDTW 1.
    let m = evaluate(&b, &reference, &reference, Termination::Arrived, 9);
    assert!(m.success && m.oracle_success);
    assert!((m.spl - 1.0).abs() < 1e-4 && (m.ndtw - 1.0).abs() < 1e-4 && m.sdtw == m.ndtw);
    assert_eq!(m.moves as usize, reference.len() - 1);
    assert_eq!(m.outcome, Outcome::Success);
    // The same walk without STOP fails whatever its distance (R2R).
    let m = evaluate(&b, &reference, &reference, Termination::Budget, 40);
    assert!(!m.success && m.oracle_success && m.spl == 0.0 && m.sdtw == 0.0);
    assert_eq!(m.outcome, Outcome::Budget);
    // Staying at the start: NE is the start–goal distance; nDTW below 1.
    let stay = vec![s];
    let m = evaluate(&b, &reference, &stay, Termination::Arrived, 1);
    assert!((m.ne - b.geodesic(s, g)).abs() < 1e-4);
    assert_eq!(m.success, b.geodesic(s, g) <= 3.0);
    assert!(m.ndtw < 1.0);
    // DTW by hand for a two-point query against the reference.
    let q = [s, g];
    let by_hand = {
        // Every reference point is matched to the nearer of s and g, in order.
        let mut best = f32::INFINITY;
        for cut in 1..reference.len() {
            let cost: f32 = reference[..cut]
                .iter()
                .map(|&r| b.geodesic(r, s))
                .sum::<f32>()
                + reference[cut..]
                    .iter()
                    .map(|&r| b.geodesic(r, g))
                    .sum::<f32>();
            best = best.min(cost);
        }
        best
    };
    assert!((dtw(&b, &reference, &q) - by_hand).abs() < 1e-3);
    let expected = (-by_hand / (reference.len() as f32 * 3.0)).exp();
    assert!((ndtw(&b, &reference, &q) - expected).abs() < 1e-5);
}

#[test]
fn perception_reads_the_annotations_and_bearings_are_positive_to_the_left() {
    let w = world("17DRP5sb8fy");
    let b = &w.building;
    let v = (0..b.viewpoints.len())
        .find(|&v| !b.viewpoints[v].sightings.is_empty() && !b.viewpoints[v].neighbours.is_empty())
        .expect("a viewpoint with objects and neighbours");
    let cfg = GraphPerceptionConfig::default();
    let mut rng = Rng::new(1);
    let heading = 0.3;
    let o = w.observe(v, heading, &cfg, &mut rng);
    assert_eq!(o.viewpoint, v);
    assert_eq!(o.region.as_deref(), w.region(v));
    assert_eq!(o.neighbours.len(), b.viewpoints[v].neighbours.len());
    for n in &o.neighbours {
        let expect = relative_bearing(heading, b.heading(v, n.viewpoint));
        assert!((n.bearing - expect).abs() < 1e-4);
        assert!((n.distance - b.euclidean(v, n.viewpoint)).abs() < 1e-4);
    }
    // Objects annotated here come first, within the 3 m annotation radius.
    let here = b.viewpoints[v].sightings.len();
    assert!(o.detections.len() >= here);
    assert!(o.detections.iter().take(here).all(|d| d.distance <= 3.0));
    // Same inputs, same observation (no noise configured).
    assert_eq!(o, w.observe(v, heading, &cfg, &mut Rng::new(99)));
    // Facing +y, a point towards +x is to the right: negative bearing.
    assert!(relative_bearing(0.0, std::f32::consts::FRAC_PI_2) < 0.0);
    assert!((relative_bearing(0.0, -std::f32::consts::FRAC_PI_2) - 90.0).abs() < 1e-3);
}

#[test]
fn the_public_split_reads_with_fgr2r_alignment() {
    let dir = DataDir::open(&data()).unwrap();
    let eps = load_split(&dir.split("val_seen").unwrap()).unwrap();
    assert_eq!(eps.len(), 1021, "R2R val_seen has 1,021 instructions");
    let aligned = eps.iter().filter(|e| e.sub_instructions.is_some()).count();
    assert_eq!(aligned, 1020, "FGR2R annotates all but one");
    let e = &eps[0];
    let subs = e.sub_instructions.as_ref().unwrap();
    assert_eq!(
        subs.last().unwrap().1[1],
        e.path.len(),
        "the last chunk ends at the goal"
    );
}

#[test]
fn python_literal_sub_instructions_parse_and_bad_ones_say_where() {
    let v = parse_python_tokens("[[['exit', 'the', \"bed room\"], ['stop']], [[]]]").unwrap();
    assert_eq!(v[0][0], vec!["exit", "the", "bed room"]);
    assert_eq!(v[0][1], vec!["stop"]);
    assert!(v[1][0].is_empty());
    let e = parse_python_tokens("[['a' 'b']]").unwrap_err();
    assert!(e.contains("expected `,` or `]`"), "{e}");
    assert!(parse_python_tokens("[['a'").is_err());
}

/// A copy of the layout in a temporary folder with one file replaced.
/// The folder is removed when the guard drops.
fn broken(file: &str, text: &str) -> tempfile::TempDir {
    let scratch = tempfile::Builder::new()
        .prefix("cf-graph-")
        .tempdir()
        .expect("temp dir");
    let root = scratch.path();
    for sub in ["mp3d/connectivity", "mp3d/objects", "r2r"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    let src = data();
    for f in ["mp3d/regions.json", "mp3d/category_mapping.tsv"] {
        std::fs::copy(src.join(f), root.join(f)).unwrap();
    }
    std::fs::write(root.join(file), text).unwrap();
    scratch
}

#[test]
fn bad_data_files_are_named_with_line_column_and_entry() {
    let scratch = broken(
        "mp3d/connectivity/X_connectivity.json",
        "[{\"image_id\": \"a\",\n \"pose\": [1, 2]}]",
    );
    let dir = DataDir::open(scratch.path()).unwrap();
    let regions = Regions::load(&dir.regions()).unwrap();
    let cats = CategoryMap::load(&dir.category_mapping()).unwrap();
    let e = Building::load(&dir, "X", &regions, &cats).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("X_connectivity.json:2:"), "{text}");
    assert!(text.contains("missing field `included`"), "{text}");

    let scratch = broken(
        "mp3d/connectivity/Y_connectivity.json",
        "[{\"image_id\": \"a\", \"pose\": [1, 2], \"included\": true, \"visible\": [false], \"unobstructed\": [false], \"height\": 1.0}]",
    );
    let dir = DataDir::open(scratch.path()).unwrap();
    let e = Building::load(&dir, "Y", &regions, &cats).unwrap_err();
    assert_eq!(e.entry.as_deref(), Some("Y/a"));
    assert!(e.to_string().contains("pose has 2 numbers"), "{e}");

    let scratch = broken("r2r/R2R_tiny.json", "[{\"scan\": \"s\", \"path_id\": 7, \"path\": [\"a\"], \"heading\": 0, \"instructions\": [\"go\"]}]");
    let dir = DataDir::open(scratch.path()).unwrap();
    let e = load_split(&dir.split("tiny").unwrap()).unwrap_err();
    assert_eq!(e.entry.as_deref(), Some("path_id 7"));
    let e = dir.split("val_unseen").unwrap_err();
    assert!(
        e.to_string()
            .contains("one of the splits in the folder: tiny"),
        "{e}"
    );

    let e = DataDir::open(&scratch.path().join("nowhere")).unwrap_err();
    assert!(e.to_string().contains("missing"), "{e}");
}

/// Two viewpoints at one position (some Matterport buildings have them): the
/// shortest path still ends, and walks the zero-length edge at most once.
#[test]
fn shortest_paths_end_across_zero_length_edges() {
    let vp = |id: &str, x: f64, links: [bool; 3]| {
        format!(
            r#"{{"image_id": "{id}", "pose": [1,0,0,{x}, 0,1,0,0, 0,0,1,1.5, 0,0,0,1], "included": true, "visible": {links:?}, "unobstructed": {links:?}, "height": 1.5}}"#
        )
    };
    let text = format!(
        "[{}, {}, {}]",
        vp("a", 0.0, [false, true, false]),
        vp("b", 0.0, [true, false, true]),
        vp("c", 2.0, [false, true, false])
    );
    let scratch = broken("mp3d/connectivity/Z_connectivity.json", &text);
    let dir = DataDir::open(scratch.path()).unwrap();
    let regions = Regions::load(&dir.regions()).unwrap();
    let cats = CategoryMap::load(&dir.category_mapping()).unwrap();
    let b = Building::load(&dir, "Z", &regions, &cats).unwrap();
    let (a, c) = (b.viewpoint("a").unwrap(), b.viewpoint("c").unwrap());
    assert_eq!(b.geodesic(a, b.viewpoint("b").unwrap()), 0.0);
    assert_eq!(b.shortest_path(a, c).unwrap().len(), 3);
    assert_eq!(b.shortest_path(c, a).unwrap().len(), 3);
    assert!((b.geodesic(a, c) - 2.0).abs() < 1e-5);
}

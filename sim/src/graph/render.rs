//! An SVG of one floor of a building's navigation graph, in the same frame
//! as the house pictures ([`crate::render::PX`] pixels per metre, y up), so
//! a viewer can draw a recorded trajectory over it.

use super::data::Building;
use super::GraphWorld;
use crate::render::PX;
use std::fmt::Write;

/// What [`svg`] drew and where: the picture, and the frame (min x, max y,
/// pixels per metre) that maps world positions onto it.
pub struct FloorPicture {
    pub svg: String,
    pub frame: [f64; 3],
}

fn region_colour(region: Option<&str>) -> &'static str {
    match region {
        Some("bedroom") => "#5b8fd1",
        Some("bathroom") => "#3aa99f",
        Some("kitchen") => "#e39b2f",
        Some("hallway") => "#9a9a9a",
        Some("living_room") => "#6aa84f",
        Some("dining_room") => "#d9534f",
        Some("office") => "#b9a23a",
        Some("staircase") => "#8e44ad",
        Some(_) => "#7f8c8d",
        None => "#cccccc",
    }
}

/// The floor `at` stands on: its viewpoints (coloured by region), their
/// navigable edges, `start` and `goal` marked when given.
pub fn svg(
    world: &GraphWorld,
    at: usize,
    start: Option<usize>,
    goal: Option<usize>,
) -> FloorPicture {
    let b: &Building = &world.building;
    let floor = b.viewpoints[at].floor();
    let on: Vec<usize> = (0..b.viewpoints.len())
        .filter(|&v| (b.viewpoints[v].floor() - floor).abs() <= 1.0)
        .collect();
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for &v in &on {
        let p = b.viewpoints[v].position;
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let (w, h) = (
        (hi[0] - lo[0]) * PX + 2.0 * PX,
        (hi[1] - lo[1]) * PX + 2.0 * PX,
    );
    let tx = |x: f32| (x - lo[0]) * PX + PX;
    let ty = |y: f32| (hi[1] - y) * PX + PX;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w:.0} {h:.0}" width="{w:.0}" height="{h:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for &v in &on {
        let p = b.viewpoints[v].position;
        for &u in &b.viewpoints[v].neighbours {
            if u > v && on.contains(&u) {
                let q = b.viewpoints[u].position;
                let _ = writeln!(
                    s,
                    r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#dddddd" stroke-width="2"/>"##,
                    tx(p[0]),
                    ty(p[1]),
                    tx(q[0]),
                    ty(q[1])
                );
            }
        }
    }
    for &v in &on {
        let p = b.viewpoints[v].position;
        let region = world.region(v);
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="5" fill="{}"><title>{} ({})</title></circle>"#,
            tx(p[0]),
            ty(p[1]),
            region_colour(region),
            b.viewpoints[v].id,
            region.unwrap_or("no region")
        );
    }
    for (v, colour) in [(start, "#27ae60"), (goal, "#c0392b")] {
        if let Some(v) = v.filter(|v| on.contains(v)) {
            let p = b.viewpoints[v].position;
            let _ = writeln!(
                s,
                r#"<circle cx="{:.1}" cy="{:.1}" r="9" fill="none" stroke="{colour}" stroke-width="3"/>"#,
                tx(p[0]),
                ty(p[1])
            );
        }
    }
    s.push_str("</svg>\n");
    FloorPicture {
        svg: s,
        frame: [lo[0] as f64, hi[1] as f64, PX as f64],
    }
}

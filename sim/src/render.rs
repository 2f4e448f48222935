//! SVG pictures of a scene with trajectories: rooms by type, walls, doors by
//! kind, objects, the path, stops, start and goal.

use crate::world::World;
use std::fmt::Write;

/// Pixels per metre; a point (x, y) lands at ((x - min x + 1) PX, (max y - y + 1) PX).
pub const PX: f32 = 40.0;

fn room_fill(kind: &str) -> &'static str {
    match kind {
        "bedroom" => "#dbe9f6",
        "bathroom" => "#d7f0ee",
        "closet" => "#eee3f5",
        "hallway" => "#f2f2f2",
        "kitchen" => "#fdebd3",
        "living_room" => "#e5f3da",
        "dining_room" => "#fbe3e3",
        "office" => "#f4f0d4",
        "laundry" => "#e3e8ef",
        "foyer" => "#ede7df",
        _ => "#ffffff",
    }
}

fn door_colour(kind: &str) -> &'static str {
    match kind {
        "double_doors" => "#c0392b",
        "archway" => "#8e44ad",
        "sliding_door" => "#2980b9",
        "wooden_door" => "#8d5524",
        "glass_door" => "#16a085",
        _ => "#e67e22",
    }
}

/// One trajectory to draw.
pub struct Track<'a> {
    pub points: &'a [(f32, f32)],
    pub colour: &'a str,
    pub label: &'a str,
    pub stopped: bool,
}

/// Renders the world, trajectories and an optional goal as a standalone SVG.
// Kept whole: one SVG document, drawn back to front, layer after layer.
pub fn svg(world: &World, tracks: &[Track], goal: Option<(f32, f32)>) -> String {
    let (lo, hi) = world.bounds();
    let (w, h) = (
        (hi.x - lo.x) * PX + 2.0 * PX,
        (hi.y - lo.y) * PX + 2.0 * PX + 24.0,
    );
    // y grows upwards in the world, downwards in SVG.
    let tx = |x: f32| (x - lo.x) * PX + PX;
    let ty = |y: f32| (hi.y - y) * PX + PX;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w:.0} {h:.0}" width="{w:.0}" height="{h:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for r in &world.rooms {
        let pts: Vec<String> = r
            .polygon
            .iter()
            .map(|p| format!("{:.1},{:.1}", tx(p[0]), ty(p[1])))
            .collect();
        let _ = writeln!(
            s,
            r#"<polygon points="{}" fill="{}" stroke="none"><title>{} ({})</title></polygon>"#,
            pts.join(" "),
            room_fill(&r.kind),
            r.id,
            r.kind
        );
    }
    for r in &world.rooms {
        let c = crate::world::point_in_polygon; // rooms are labelled at their centroid
        let _ = c;
        let (sx, sy) = r
            .polygon
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        let n = r.polygon.len().max(1) as f32;
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="13" fill="#555" text-anchor="middle">{}</text>"##,
            tx(sx / n),
            ty(sy / n) - 6.0,
            r.kind.replace('_', " ")
        );
    }
    for wl in &world.walls {
        let _ = writeln!(
            s,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#222" stroke-width="4" stroke-linecap="square"/>"##,
            tx(wl[0].x),
            ty(wl[0].y),
            tx(wl[1].x),
            ty(wl[1].y)
        );
    }
    for d in &world.doors {
        let (cx, cy) = (d.center[0], d.center[1]);
        let half = d.width / 2.0;
        let (x1, y1, x2, y2) = match d.axis {
            crate::world::Axis::X => (cx - half, cy, cx + half, cy),
            crate::world::Axis::Y => (cx, cy - half, cx, cy + half),
        };
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="6" opacity="0.8"><title>{}</title></line>"#,
            tx(x1),
            ty(y1),
            tx(x2),
            ty(y2),
            door_colour(&d.kind),
            d.kind
        );
    }
    for o in &world.objects {
        let initials: String = o
            .class
            .split('_')
            .filter_map(|p| p.chars().next())
            .collect::<String>()
            .to_uppercase();
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="#fff" stroke="#777" stroke-width="1.5"><title>{}</title></circle><text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle" fill="#333">{}</text>"##,
            tx(o.position[0]),
            ty(o.position[1]),
            (o.radius * PX).clamp(6.0, 18.0),
            o.class,
            tx(o.position[0]),
            ty(o.position[1]) + 3.5,
            o.class
                .replace('_', " ")
                .chars()
                .take(9)
                .collect::<String>()
                .trim()
        );
        let _ = initials;
    }
    if let Some((gx, gy)) = goal {
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="#c0392b" stroke-width="1.5" stroke-dasharray="4 3"><title>success radius (3 m)</title></circle>"##,
            tx(gx),
            ty(gy),
            crate::metrics::SUCCESS_RADIUS * PX
        );
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="18" text-anchor="middle" fill="#c0392b">★</text>"##,
            tx(gx),
            ty(gy) + 6.0
        );
    }
    for (k, t) in tracks.iter().enumerate() {
        if t.points.is_empty() {
            continue;
        }
        let pts: Vec<String> = t
            .points
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", tx(*x), ty(*y)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2.5" stroke-linejoin="round" opacity="0.85"><title>{}</title></polyline>"#,
            pts.join(" "),
            t.colour,
            t.label
        );
        let (sx, sy) = t.points[0];
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="5" fill="#27ae60" stroke="#fff"/>"##,
            tx(sx),
            ty(sy)
        );
        let (ex, ey) = *t.points.last().unwrap_or(&(sx, sy));
        if t.stopped {
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="{}" stroke="white"><title>{} stopped</title></rect>"#,
                tx(ex) - 5.0,
                ty(ey) - 5.0,
                t.colour,
                t.label
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="12" fill="{}">■ {}</text>"#,
            10.0 + 150.0 * k as f32,
            h - 8.0,
            t.colour,
            t.label
        );
    }
    s.push_str("</svg>\n");
    s
}

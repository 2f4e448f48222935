//! Scene files (`sim/scenes/*.yaml`) and the class table (`sim/classes.yaml`).
//!
//! ```yaml
//! name: sink_demo
//! rooms:
//!   - { id: closet, kind: closet, rect: [0, 0, 2, 2] }      # or polygon: [[x, y], ...]
//! doors:
//!   - { kind: door, center: [2, 1], width: 0.9, axis: y }   # axis the wall runs along
//! objects:
//!   - { class: sink, position: [5, 6] }
//! start: { position: [1, 1], heading_deg: 0 }
//! ```
//! Errors name the file, line and column and say what was expected.

use crate::world::{rect, Axis, Door, Object, Room, World};
use marked_yaml::Spanned;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
    pub expected: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "error: {}\n --> {}:{}:{}\n  = expected {}",
            self.message, self.file, self.line, self.column, self.expected
        )
    }
}

impl std::error::Error for SceneError {}

fn err_at(file: &str, span: &marked_yaml::Span, message: String, expected: &str) -> SceneError {
    let (line, column) = span
        .start()
        .map(|m| (m.line(), m.column()))
        .unwrap_or((1, 1));
    SceneError {
        file: file.to_string(),
        line,
        column,
        message,
        expected: expected.to_string(),
    }
}

pub(crate) fn from_yaml<T: serde::de::DeserializeOwned>(
    file: &str,
    text: &str,
) -> Result<T, SceneError> {
    marked_yaml::from_yaml(0, text).map_err(|e| {
        let msg = e.to_string();
        // marked-yaml reports "<line>:<col>: ..." for parse errors and a span for node errors.
        let (line, column) = match &e {
            marked_yaml::FromYamlError::ParseYaml(le) => match le {
                marked_yaml::LoadError::ScanError(m, _)
                | marked_yaml::LoadError::TopLevelMustBeMapping(m)
                | marked_yaml::LoadError::TopLevelMustBeSequence(m)
                | marked_yaml::LoadError::UnexpectedAnchor(m)
                | marked_yaml::LoadError::MappingKeyMustBeScalar(m)
                | marked_yaml::LoadError::UnexpectedTag(m) => (m.line(), m.column()),
                marked_yaml::LoadError::DuplicateKey(d) => d
                    .key
                    .span()
                    .start()
                    .map(|m| (m.line(), m.column()))
                    .unwrap_or((1, 1)),
            },
            marked_yaml::FromYamlError::FromNode(fe) => fe
                .start_mark()
                .map(|m| (m.line(), m.column()))
                .or_else(|| fe.path().and_then(|p| locate_path(text, p)))
                .unwrap_or((1, 1)),
        };
        SceneError {
            file: file.to_string(),
            line,
            column,
            message: msg,
            expected: "a scene as documented in sim/scenes/README.md".into(),
        }
    })
}

/// Line and column of a serde path such as `rooms[0].rect` in the YAML text.
fn locate_path(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut node = marked_yaml::parse_yaml(0, text).ok()?;
    for part in path.split('.') {
        let (key, idx) = match part.find('[') {
            Some(i) => (
                &part[..i],
                part[i + 1..].trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (part, None),
        };
        if !key.is_empty() {
            node = node.as_mapping()?.get_node(key)?.clone();
        }
        if let Some(i) = idx {
            node = node.as_sequence()?.get(i)?.clone();
        }
    }
    node.span().start().map(|m| (m.line(), m.column()))
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectClass {
    pub rooms: Vec<String>,
    pub count: [u32; 2],
    pub radius: f32,
    #[serde(default)]
    pub similar: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorClass {
    pub width: [f32; 2],
    #[serde(default)]
    pub similar: Vec<String>,
}

/// What the simulator knows of classes: placement and detector look-alikes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassTable {
    pub objects: BTreeMap<String, ObjectClass>,
    pub doors: BTreeMap<String, DoorClass>,
    pub rooms: Vec<String>,
}

pub const EMBEDDED_CLASSES: &str = include_str!("../classes.yaml");

impl ClassTable {
    pub fn embedded() -> ClassTable {
        ClassTable::parse("sim/classes.yaml", EMBEDDED_CLASSES)
            .expect("the embedded class table parses")
    }

    pub fn parse(file: &str, text: &str) -> Result<ClassTable, SceneError> {
        from_yaml(file, text)
    }

    pub fn similar(&self, class: &str) -> &[String] {
        if let Some(o) = self.objects.get(class) {
            return &o.similar;
        }
        if let Some(d) = self.doors.get(class) {
            return &d.similar;
        }
        &[]
    }

    pub fn is_door(&self, class: &str) -> bool {
        self.doors.contains_key(class)
    }

    pub fn knows(&self, class: &str) -> bool {
        self.objects.contains_key(class)
            || self.doors.contains_key(class)
            || self.rooms.iter().any(|r| r == class)
    }

    pub fn all_names(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .objects
            .keys()
            .chain(self.doors.keys())
            .cloned()
            .collect();
        v.extend(self.rooms.iter().cloned());
        v.extend(
            self.objects
                .values()
                .flat_map(|o| o.similar.iter().cloned()),
        );
        v.sort();
        v.dedup();
        v
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RoomSpec {
    id: String,
    kind: Spanned<String>,
    #[serde(default)]
    rect: Option<[f32; 4]>,
    #[serde(default)]
    polygon: Option<Vec<[f32; 2]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DoorSpec {
    kind: Spanned<String>,
    center: Spanned<[f32; 2]>,
    width: f32,
    axis: Axis,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectSpec {
    class: Spanned<String>,
    position: Spanned<[f32; 2]>,
    #[serde(default)]
    radius: Option<f32>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    pub position: [f32; 2],
    #[serde(default)]
    pub heading_deg: f32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneSpec {
    name: String,
    rooms: Vec<RoomSpec>,
    #[serde(default)]
    doors: Vec<DoorSpec>,
    #[serde(default)]
    objects: Vec<ObjectSpec>,
    #[serde(default)]
    start: Option<Spanned<StartSpec>>,
}

/// A loaded scene: the world and an optional start pose.
#[derive(Debug, Clone)]
pub struct Scene {
    pub world: World,
    pub start: Option<StartSpec>,
}

/// The largest scene or split file read (a 100-room scene is about 20 KB).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Reads a scene or split file of at most [`MAX_FILE_BYTES`]; a larger one is
/// refused before it is read.
pub fn read_bounded(
    path: &std::path::Path,
    what: &str,
    expected: &str,
) -> Result<String, SceneError> {
    let file = path.display().to_string();
    let fail = |message: String, expected: String| SceneError {
        file: file.clone(),
        line: 1,
        column: 1,
        message,
        expected,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| fail(format!("cannot read the {what}: {e}"), expected.into()))?
        .len();
    if size > MAX_FILE_BYTES {
        return Err(fail(
            format!("the {what} is {size} bytes (limit {MAX_FILE_BYTES})"),
            format!("a {what} file of at most {} MiB", MAX_FILE_BYTES >> 20),
        ));
    }
    std::fs::read_to_string(path)
        .map_err(|e| fail(format!("cannot read the {what}: {e}"), expected.into()))
}

pub fn load(path: &std::path::Path, classes: &ClassTable) -> Result<Scene, SceneError> {
    let text = read_bounded(path, "scene", "a readable YAML file")?;
    parse(&path.display().to_string(), &text, classes)
}

pub fn parse(file: &str, text: &str, classes: &ClassTable) -> Result<Scene, SceneError> {
    let spec: SceneSpec = from_yaml(file, text)?;
    let mut rooms = vec![];
    for r in &spec.rooms {
        if !classes.rooms.iter().any(|k| k == r.kind.as_str()) {
            return Err(err_at(
                file,
                r.kind.span(),
                format!("unknown room type `{}`", r.kind.as_str()),
                &format!("one of {}", classes.rooms.join(", ")),
            ));
        }
        let polygon = match (&r.rect, &r.polygon) {
            (Some([x0, y0, x1, y1]), None) if x1 > x0 && y1 > y0 => rect(*x0, *y0, *x1, *y1),
            (None, Some(p)) if p.len() >= 3 => p.clone(),
            _ => {
                return Err(err_at(file, r.kind.span(), format!("room `{}` needs a rect [x0, y0, x1, y1] with x1 > x0, y1 > y0, or a polygon of 3+ points", r.id), "`rect:` or `polygon:` (one of them)"))
            }
        };
        rooms.push(Room {
            id: r.id.clone(),
            kind: r.kind.as_str().to_string(),
            polygon,
        });
    }
    let doors: Vec<Door> = spec
        .doors
        .iter()
        .map(|d| Door {
            kind: d.kind.as_str().to_string(),
            center: *d.center,
            width: d.width,
            axis: d.axis,
        })
        .collect();
    for d in &spec.doors {
        if !classes.is_door(d.kind.as_str()) {
            let kinds: Vec<&str> = classes.doors.keys().map(String::as_str).collect();
            return Err(err_at(
                file,
                d.kind.span(),
                format!("unknown door kind `{}`", d.kind.as_str()),
                &format!("one of {}", kinds.join(", ")),
            ));
        }
        if !(0.5..=3.0).contains(&d.width) {
            return Err(err_at(
                file,
                d.kind.span(),
                format!("door width {} m is implausible", d.width),
                "a width between 0.5 and 3 m",
            ));
        }
    }
    let objects: Vec<Object> = spec
        .objects
        .iter()
        .map(|o| Object {
            class: o.class.as_str().to_string(),
            position: *o.position,
            radius: o.radius.unwrap_or_else(|| {
                classes
                    .objects
                    .get(o.class.as_str())
                    .map(|c| c.radius)
                    .unwrap_or(0.3)
            }),
        })
        .collect();
    for o in &spec.objects {
        if !classes.objects.contains_key(o.class.as_str()) {
            let names: Vec<&str> = classes.objects.keys().map(String::as_str).collect();
            return Err(err_at(
                file,
                o.class.span(),
                format!("unknown object class `{}`", o.class.as_str()),
                &format!("one of {}", names.join(", ")),
            ));
        }
    }
    let world = World::build(&spec.name, rooms, doors, objects);
    for (d, spec_d) in world.doors.iter().zip(&spec.doors) {
        let c = crate::world::P2::new(d.center[0], d.center[1]);
        if world.clearance(c) < 0.2 {
            return Err(err_at(
                file,
                spec_d.center.span(),
                format!(
                    "the {} at {:?} does not open a gap in a wall",
                    d.kind, d.center
                ),
                "a centre on a wall shared by two rooms, with `axis` the wall's direction",
            ));
        }
    }
    for (o, spec_o) in world.objects.iter().zip(&spec.objects) {
        if world
            .room_at(crate::world::P2::new(o.position[0], o.position[1]))
            .is_none()
        {
            return Err(err_at(
                file,
                spec_o.position.span(),
                format!("the {} at {:?} is outside every room", o.class, o.position),
                "a position inside a room",
            ));
        }
    }
    let start = match &spec.start {
        Some(s) => {
            let p = crate::world::P2::new(s.position[0], s.position[1]);
            if world.collides(p) {
                return Err(err_at(
                    file,
                    s.span(),
                    format!(
                        "the start {:?} is inside a wall or outside the house",
                        s.position
                    ),
                    "a free position inside a room",
                ));
            }
            Some(**s)
        }
        None => None,
    };
    Ok(Scene { world, start })
}

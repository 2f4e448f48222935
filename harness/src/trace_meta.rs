//! What a trace's header says about the run it records (`meta`): written by
//! the harness and the CLI, read by boards and reports to title a page and
//! redraw the world the run was in. The engine keeps `meta` as free JSON (a
//! host writes what it likes there); this is the shape the harness writes
//! and reads, in one place.

use contextflow_sim::mapping::Sensing;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// A trace header's `meta` as the harness writes it. Every field is optional:
/// headers written by other hosts (the service, `follow`) carry few of
/// them, and keys this struct does not name are kept in `other`, so a
/// header reads back as it was written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TraceMeta {
    /// `r2r` or `r2r-teacher-forced`; absent for the houses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// `shipped` or `seed-S`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub set: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agent: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repairs: Option<String>,
    /// A generated house, rebuilt from its seed and checked by its digest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub house: Option<HouseMeta>,
    /// A scene file, relative to the project root.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// An R2R building: its scan and the data folder the run read (never
    /// copied; viewers redraw the building from there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Place>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<Place>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensing: Option<Sensing>,
    /// Whatever else the header carries (`serve`, `session`, `sequence`...).
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HouseMeta {
    pub seed: u64,
    pub rooms: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digest: Option<String>,
}

/// Where a run starts or ends: a viewpoint of an R2R building, or a point
/// in a house (x, y in metres, and for a start the heading in degrees).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Place {
    Viewpoint(String),
    Point(Vec<f64>),
}

impl Place {
    pub fn viewpoint(&self) -> Option<&str> {
        match self {
            Place::Viewpoint(v) => Some(v),
            Place::Point(_) => None,
        }
    }

    /// x, y of a point.
    pub fn xy(&self) -> Option<(f32, f32)> {
        match self {
            Place::Point(p) => Some((*p.first()? as f32, *p.get(1)? as f32)),
            Place::Viewpoint(_) => None,
        }
    }

    /// A point from the simulator's coordinates (f32, as the episode files
    /// store them).
    pub fn point(xs: &[f32]) -> Place {
        Place::Point(xs.iter().map(|&x| f64::from(x)).collect())
    }
}

impl TraceMeta {
    /// The header's meta as the harness reads it, or what is wrong with it
    /// (`null`, a header that says nothing, reads as empty).
    pub fn read(meta: &Value) -> Result<TraceMeta, String> {
        match meta {
            Value::Null => Ok(TraceMeta::default()),
            _ => {
                serde_json::from_value(meta.clone()).map_err(|e| format!("trace header meta: {e}"))
            }
        }
    }

    /// The meta as the trace header writes it (keys in sorted order, as
    /// `serde_json`'s map keeps them).
    pub fn to_value(&self) -> Value {
        // Every field serialises to JSON (strings, numbers, arrays).
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_reads_back_as_it_was_written() {
        for text in [
            r#"{"agent":"contextflow","episode":"native-0003","goal":[1.5,2.25],"house":{"digest":"ab","rooms":5,"seed":7},"repairs":"reread","set":"shipped","split":"native","start":[0.5,1.0,90.0]}"#,
            r#"{"data":"../shared/data","env":"r2r","episode":"1_0","goal":"vp2","scan":"s1","split":"val_seen","start":"vp1"}"#,
            r#"{"serve":"contextflow","session":"s1"}"#,
        ] {
            let v: Value = serde_json::from_str(text).unwrap();
            let m = TraceMeta::read(&v).expect("reads");
            assert_eq!(m.to_value(), v, "{text}");
        }
        let m = TraceMeta::read(&serde_json::json!({"start": "vp1", "goal": [1.0, 2.0]})).unwrap();
        assert_eq!(m.start.as_ref().and_then(Place::viewpoint), Some("vp1"));
        assert_eq!(m.goal.as_ref().and_then(Place::xy), Some((1.0, 2.0)));
        let bad = TraceMeta::read(&serde_json::json!({"house": {"seed": 3}})).unwrap_err();
        assert!(bad.contains("rooms"), "{bad}");
    }
}

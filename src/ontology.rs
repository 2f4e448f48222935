//! The label ontology: the classes (objects, doors, rooms, landmarks) that
//! contracts, rules, evidence and scenes may name, with their synonyms.
//! Authored in `contracts/ontology.yaml`.

use crate::diag::{did_you_mean, CheckCode, Diagnostic, ReadCode, SourceFile};
use crate::yamlx;
use serde::Serialize;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// FNV-1a for the name index: every lookup of an evidence label goes through
/// it, and its keys are the ontology's own names (input is only looked up,
/// never inserted), so a fast unkeyed hash is safe here.
pub(crate) struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// A class of the ontology, by its index in [`Ontology::classes`].
pub type LabelId = u32;

/// What sort of thing a class is: the instantiator writes different
/// evidence for a room (`region == kitchen`) than for an object
/// (`near(sink, 1.5m)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LabelKind {
    /// Something a detector sees and an agent can stand near (sink, chair).
    Object,
    /// A door or doorway.
    Door,
    /// A room or region (kitchen, hallway).
    Room,
    /// A fixed feature named to steer by (fireplace, rug, painting).
    Landmark,
    /// Part of the building (stairs, window, wall).
    Structure,
}

impl LabelKind {
    const NAMES: [&'static str; 5] = ["object", "door", "room", "landmark", "structure"];

    fn parse(s: &str) -> Option<LabelKind> {
        Some(match s {
            "object" => LabelKind::Object,
            "door" => LabelKind::Door,
            "room" => LabelKind::Room,
            "landmark" => LabelKind::Landmark,
            "structure" => LabelKind::Structure,
            _ => return None,
        })
    }
}

/// One class of the label ontology (`contracts/ontology.yaml`).
#[derive(Debug, Clone, Serialize)]
pub struct LabelClass {
    /// The canonical name, as the DSL writes it (`living_room`).
    pub name: String,
    /// What sort of thing it is.
    pub kind: LabelKind,
    /// Natural-language names, lower case, words separated by single spaces.
    pub synonyms: Vec<String>,
    /// Classes a detector may confuse this one with.
    pub similar: Vec<String>,
}

/// The label ontology: every class a contract, a rule or a packet may name,
/// with the words that name it.
#[derive(Debug, Clone, Serialize)]
pub struct Ontology {
    /// The classes in file order; a [`LabelId`] indexes them.
    pub classes: Vec<LabelClass>,
    #[serde(skip)]
    index: HashMap<String, LabelId, BuildHasherDefault<Fnv>>,
}

/// Normalises a label as written in the DSL or in text: lower case, `_` for spaces.
pub fn normalise(s: &str) -> String {
    s.trim()
        .to_lowercase()
        .split(|c: char| c.is_whitespace() || c == '-' || c == '_')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("_")
}

impl Ontology {
    /// Reads and checks an ontology file.
    pub fn load(path: &std::path::Path) -> Result<Ontology, Vec<Diagnostic>> {
        let src = SourceFile::read(path).map_err(|d| vec![d])?;
        Ontology::from_source(&src)
    }

    /// Parses and checks ontology YAML already read; every error found is
    /// returned, located in `src`.
    // Kept whole: one pass over the YAML document, every error collected in
    // the order of the file.
    pub fn from_source(src: &SourceFile) -> Result<Ontology, Vec<Diagnostic>> {
        let root = yamlx::parse(src).map_err(|d| vec![d])?;
        let mut diags = vec![];
        let map = yamlx::as_map(src, &root, "the ontology").map_err(|d| vec![d])?;
        yamlx::check_keys(
            src,
            map,
            &["version", "classes"],
            "the ontology",
            &mut diags,
        );
        let classes_node =
            yamlx::required(src, map, "classes", "the ontology").map_err(|d| vec![d])?;
        let classes = yamlx::as_map(src, classes_node, "`classes`").map_err(|d| vec![d])?;
        let mut onto = Ontology {
            classes: vec![],
            index: HashMap::default(),
        };
        let mut spans = vec![];
        for (k, v) in classes.iter() {
            let name = normalise(k.as_str());
            let body = match yamlx::as_map(src, v, &format!("class `{name}`")) {
                Ok(b) => b,
                Err(d) => {
                    diags.push(d);
                    continue;
                }
            };
            yamlx::check_keys(
                src,
                body,
                &["kind", "synonyms", "similar"],
                "a class",
                &mut diags,
            );
            let kind = match body.get_scalar("kind") {
                Some(s) => match LabelKind::parse(s.as_str()) {
                    Some(k) => k,
                    None => {
                        diags.push(yamlx::at(
                            Diagnostic::error(
                                CheckCode::UnknownKind,
                                format!("unknown label kind `{}`", s.as_str()),
                            )
                            .expected(format!("one of {}", LabelKind::NAMES.join(", ")))
                            .maybe_help(did_you_mean(s.as_str(), LabelKind::NAMES)),
                            src,
                            s.span(),
                            s.as_str().len(),
                        ));
                        continue;
                    }
                },
                None => {
                    diags.push(yamlx::at(
                        Diagnostic::error(
                            ReadCode::MissingKey,
                            format!("class `{name}` has no `kind`"),
                        )
                        .expected("`kind: object|door|room|landmark|structure`"),
                        src,
                        k.span(),
                        k.as_str().len(),
                    ));
                    continue;
                }
            };
            let list = |key: &str, diags: &mut Vec<Diagnostic>| -> Vec<String> {
                match body.get_node(key) {
                    None => vec![],
                    Some(n) => match yamlx::as_seq(src, n, &format!("`{key}`")) {
                        Ok(seq) => seq
                            .iter()
                            .filter_map(|x| match yamlx::as_scalar(src, x, "an entry") {
                                Ok(s) => Some(s.as_str().trim().to_lowercase()),
                                Err(d) => {
                                    diags.push(d);
                                    None
                                }
                            })
                            .collect(),
                        Err(d) => {
                            diags.push(d);
                            vec![]
                        }
                    },
                }
            };
            let synonyms = list("synonyms", &mut diags);
            let similar = list("similar", &mut diags);
            let id = onto.classes.len() as LabelId;
            let mut keys = vec![name.clone(), normalise(&name.replace('_', " "))];
            keys.extend(synonyms.iter().map(|s| normalise(s)));
            for key in keys {
                if let Some(&other) = onto.index.get(&key) {
                    if other != id {
                        diags.push(yamlx::at(
                            Diagnostic::error(
                                CheckCode::AmbiguousLabel,
                                format!(
                                    "`{key}` names both `{}` and `{name}`",
                                    onto.classes[other as usize].name
                                ),
                            )
                            .expected("each name and synonym to belong to one class"),
                            src,
                            k.span(),
                            k.as_str().len(),
                        ));
                    }
                    continue;
                }
                onto.index.insert(key, id);
            }
            spans.push(*k.span());
            onto.classes.push(LabelClass {
                name,
                kind,
                synonyms,
                similar,
            });
        }
        for (c, span) in onto.classes.iter().zip(&spans) {
            for s in &c.similar {
                if onto.lookup(s).is_none() {
                    diags.push(yamlx::at(
                        Diagnostic::error(
                            CheckCode::UnknownLabel,
                            format!("`{}` lists unknown similar class `{s}`", c.name),
                        )
                        .expected("a class of this ontology")
                        .maybe_help(onto.suggest(s)),
                        src,
                        span,
                        c.name.len(),
                    ));
                }
            }
        }
        if diags.is_empty() {
            Ok(onto)
        } else {
            Err(diags)
        }
    }

    /// Resolves a class name or synonym (any case, spaces or underscores).
    pub fn lookup(&self, name: &str) -> Option<LabelId> {
        // Names as the ontology writes them (`double_doors`) need no
        // normalising: the common case, on the evidence hot path.
        let plain = !name.is_empty()
            && name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
            && !name.starts_with('_')
            && !name.ends_with('_')
            && !name.contains("__");
        if plain {
            return self.index.get(name).copied();
        }
        self.index.get(&normalise(name)).copied()
    }

    /// The class's canonical name (`?` for an id out of range).
    pub fn name(&self, id: LabelId) -> &str {
        self.classes
            .get(id as usize)
            .map(|c| c.name.as_str())
            .unwrap_or("?")
    }

    /// The class's kind, if the id is one.
    pub fn kind(&self, id: LabelId) -> Option<LabelKind> {
        self.classes.get(id as usize).map(|c| c.kind)
    }

    /// How many classes there are.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// "did you mean" over names and synonyms.
    pub fn suggest(&self, name: &str) -> Option<String> {
        let n = normalise(name);
        did_you_mean(&n, self.index.keys().map(String::as_str))
    }

    /// Every known surface form (names and synonyms), for text matching.
    pub fn surface_forms(&self) -> impl Iterator<Item = (&str, LabelId)> {
        self.index.iter().map(|(k, v)| (k.as_str(), *v))
    }
}

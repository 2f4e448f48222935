//! R2R's episode files: the paths with their instructions, FGR2R's
//! sub-instructions (a Python literal inside the JSON) and LAR2R's landmark
//! alignment.

use super::{error, parse_json, read, DataError};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

/// One R2R path with one of its instructions.
#[derive(Debug, Clone, PartialEq)]
pub struct R2rEpisode {
    /// `<path_id>_<instruction index>`, R2R's instruction id.
    pub id: String,
    pub scan: String,
    pub path_id: u64,
    pub instruction_index: usize,
    pub instruction: String,
    /// Reference path, viewpoint ids from start to goal.
    pub path: Vec<String>,
    /// Start heading (rad, simulator frame).
    pub heading: f32,
    /// FGR2R's sub-instructions (lemmatised tokens) with the 1-based
    /// [first, last] path indices each covers, when the split has them.
    pub sub_instructions: Option<Vec<(Vec<String>, [usize; 2])>>,
}

#[derive(Deserialize)]
struct RawPath {
    scan: String,
    path_id: u64,
    path: Vec<String>,
    heading: f64,
    instructions: Vec<String>,
    #[serde(default)]
    new_instructions: Option<String>,
    #[serde(default)]
    chunk_view: Option<Vec<Vec<Vec<usize>>>>,
}

/// Reads a split file: each path with each of its instructions.
pub fn load_split(path: &Path) -> Result<Vec<R2rEpisode>, DataError> {
    let expected = "an R2R split: a list of {scan, path_id, path, heading, instructions} (FGR2R adds new_instructions and chunk_view)";
    let raw: Vec<RawPath> = parse_json(path, &read(path, expected)?, expected)?;
    let mut out = vec![];
    for p in raw {
        let entry = || Some(format!("path_id {}", p.path_id));
        if p.path.len() < 2 {
            return Err(error(
                path,
                entry(),
                "a path of fewer than 2 viewpoints".into(),
                expected,
            ));
        }
        let subs: Option<Vec<Vec<Vec<String>>>> = match &p.new_instructions {
            Some(s) => Some(parse_python_tokens(s).map_err(|m| {
                error(
                    path,
                    entry(),
                    format!("new_instructions: {m}"),
                    "a Python-literal list of lists of lists of quoted tokens",
                )
            })?),
            None => None,
        };
        for (k, instruction) in p.instructions.iter().enumerate() {
            let sub_instructions = match (&subs, &p.chunk_view) {
                (Some(s), Some(c)) => {
                    // R2R has a few paths with a fourth instruction FGR2R did not annotate.
                    let (Some(tokens), Some(views)) = (s.get(k), c.get(k)) else {
                        out.push(R2rEpisode {
                            id: format!("{}_{k}", p.path_id),
                            scan: p.scan.clone(),
                            path_id: p.path_id,
                            instruction_index: k,
                            instruction: instruction.clone(),
                            path: p.path.clone(),
                            heading: p.heading as f32,
                            sub_instructions: None,
                        });
                        continue;
                    };
                    if tokens.len() != views.len() {
                        return Err(error(
                            path,
                            entry(),
                            format!(
                                "instruction {k}: {} sub-instructions but {} chunk_view ranges",
                                tokens.len(),
                                views.len()
                            ),
                            "one chunk_view range per sub-instruction",
                        ));
                    }
                    let mut v = vec![];
                    for (t, r) in tokens.iter().zip(views) {
                        let ok = r.len() == 2 && r[0] >= 1 && r[0] <= r[1] && r[1] <= p.path.len();
                        if !ok {
                            return Err(error(
                                path,
                                entry(),
                                format!("instruction {k}: chunk_view range {r:?} is not within the path of {} viewpoints", p.path.len()),
                                "[first, last] 1-based path indices with first <= last",
                            ));
                        }
                        v.push((t.clone(), [r[0], r[1]]));
                    }
                    Some(v)
                }
                _ => None,
            };
            out.push(R2rEpisode {
                id: format!("{}_{k}", p.path_id),
                scan: p.scan.clone(),
                path_id: p.path_id,
                instruction_index: k,
                instruction: instruction.clone(),
                path: p.path.clone(),
                heading: p.heading as f32,
                sub_instructions,
            });
        }
    }
    Ok(out)
}

/// FGR2R stores its sub-instructions as a Python literal
/// (`[[['exit', 'the', 'bedroom'], ...], ...]`), not JSON: strings may be
/// single- or double-quoted.
pub fn parse_python_tokens(s: &str) -> Result<Vec<Vec<Vec<String>>>, String> {
    #[derive(Debug)]
    enum Item {
        List(Vec<Item>),
        Str(String),
    }
    fn item(c: &[char], i: &mut usize) -> Result<Item, String> {
        skip(c, i);
        match c.get(*i) {
            Some('[') => {
                *i += 1;
                let mut v = vec![];
                loop {
                    skip(c, i);
                    if c.get(*i) == Some(&']') {
                        *i += 1;
                        return Ok(Item::List(v));
                    }
                    v.push(item(c, i)?);
                    skip(c, i);
                    match c.get(*i) {
                        Some(',') => *i += 1,
                        Some(']') => {}
                        other => {
                            return Err(format!(
                                "expected `,` or `]` at character {}, found {other:?}",
                                *i
                            ))
                        }
                    }
                }
            }
            Some(&q @ ('\'' | '"')) => {
                *i += 1;
                let mut out = String::new();
                loop {
                    match c.get(*i) {
                        None => return Err("unterminated string".into()),
                        Some('\\') => {
                            out.extend(c.get(*i + 1));
                            *i += 2;
                        }
                        Some(&ch) if ch == q => {
                            *i += 1;
                            return Ok(Item::Str(out));
                        }
                        Some(&ch) => {
                            out.push(ch);
                            *i += 1;
                        }
                    }
                }
            }
            other => Err(format!(
                "expected `[` or a quoted string at character {}, found {other:?}",
                *i
            )),
        }
    }
    fn skip(c: &[char], i: &mut usize) {
        while c.get(*i).is_some_and(|ch| ch.is_whitespace()) {
            *i += 1;
        }
    }
    let chars: Vec<char> = s.chars().collect();
    let mut i = 0;
    let top = item(&chars, &mut i)?;
    let lists = |it: Item, what: &str| match it {
        Item::List(v) => Ok(v),
        Item::Str(_) => Err(format!("expected a list of {what}")),
    };
    let mut out = vec![];
    for instr in lists(top, "instructions")? {
        let mut subs = vec![];
        for sub in lists(instr, "sub-instructions")? {
            let mut toks = vec![];
            for t in lists(sub, "tokens")? {
                match t {
                    Item::Str(s) => toks.push(s),
                    Item::List(_) => return Err("expected a token string".into()),
                }
            }
            subs.push(toks);
        }
        out.push(subs);
    }
    Ok(out)
}

/// LAR2R: per path id, per viewpoint of the path, per instruction index,
/// the word indices annotators tied to it.
pub type LandmarkAlignment = HashMap<u64, HashMap<String, HashMap<usize, Vec<usize>>>>;

/// Reads `LAR2R_<split>.json`, keeping action and landmark words together
/// (both say a viewpoint carries those words out).
pub fn load_landmark_alignment(path: &Path) -> Result<LandmarkAlignment, DataError> {
    let expected = "LAR2R: {path_id: {viewpoint: {instruction_index: {action: [word indices], landmark: [word indices]}}, id: n}}";
    let raw: HashMap<String, serde_json::Value> =
        parse_json(path, &read(path, expected)?, expected)?;
    let mut out = HashMap::new();
    for (pid, v) in raw {
        let entry = || Some(format!("path_id {pid}"));
        let id: u64 = pid
            .parse()
            .map_err(|_| error(path, entry(), "path id is not a number".into(), expected))?;
        let Some(vps) = v.as_object() else {
            return Err(error(path, entry(), "not an object".into(), expected));
        };
        let mut per_vp = HashMap::new();
        for (vp, instrs) in vps {
            let Some(instrs) = instrs.as_object() else {
                continue; // the `id` field
            };
            let mut per_instr = HashMap::new();
            for (k, words) in instrs {
                let k: usize = k.parse().map_err(|_| {
                    error(
                        path,
                        entry(),
                        format!("instruction index `{k}` is not a number"),
                        expected,
                    )
                })?;
                let mut ws = vec![];
                for field in ["action", "landmark"] {
                    if let Some(a) = words.get(field).and_then(|a| a.as_array()) {
                        for w in a {
                            let w = w.as_u64().ok_or_else(|| {
                                error(
                                    path,
                                    entry(),
                                    format!("{field} holds a non-index"),
                                    expected,
                                )
                            })?;
                            ws.push(w as usize);
                        }
                    }
                }
                ws.sort_unstable();
                ws.dedup();
                per_instr.insert(k, ws);
            }
            per_vp.insert(vp.clone(), per_instr);
        }
        out.insert(id, per_vp);
    }
    Ok(out)
}

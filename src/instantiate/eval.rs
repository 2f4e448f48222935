//! `eval-instantiate`: how well an instantiator reads real route
//! instructions, measured against Fine-Grained R2R (val-seen).
//!
//! * **Boundaries** — FGR2R's sub-instructions are lemmatised and
//!   unpunctuated, so they are aligned to the original words by token order
//!   (an edit-distance alignment where a word matches its lemma). A predicted
//!   stage boundary matches a reference one within one word; precision,
//!   recall and F1 are micro-averaged over all instructions.
//! * **Stage count error** — mean |stages − sub-instructions|.
//! * **Landmark recall** — for each sub-instruction, the ontology labels its
//!   words name; found when the stage overlapping it most mentions the label
//!   (as target or in a condition).
//! * **Stop cue** — of instructions with a stop word (stop, wait, halt,
//!   stand, stay, ...), the share whose terminal stage is a stop/wait stage
//!   covering it.
//! * **Clean** — share of outputs that parse and type-check.

use super::offline::{Action, OfflineInstantiator};
use super::text::{lemma, words};
use crate::diag::{Diagnostic, ReadCode, RunCode};
use crate::ontology::{LabelId, Ontology};
use serde::Serialize;

/// One FGR2R instruction with its reference sub-instructions.
#[derive(Debug, Clone)]
pub struct Example {
    /// R2R's `path_id` of the route.
    pub path_id: i64,
    /// The instruction as people wrote it.
    pub instruction: String,
    /// Reference sub-instructions, each a list of lemmatised tokens.
    pub chunks: Vec<Vec<String>>,
}

/// Reads `FGR2R_val_seen.json`: one example per (path, instruction).
pub fn load(path: &std::path::Path) -> Result<Vec<Example>, Diagnostic> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Diagnostic::error(
            ReadCode::Io,
            format!("cannot read `{}`: {e}", path.display()),
        )
    })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Diagnostic::error(
            ReadCode::Json,
            format!("`{}` is not valid JSON: {e}", path.display()),
        )
        .in_file(&path.display().to_string())
        .expected("the FGR2R JSON list")
    })?;
    let bad = |what: &str| {
        Diagnostic::error(RunCode::Data, format!("`{}`: {what}", path.display()))
            .expected("FGR2R entries with instructions and new_instructions")
    };
    let mut out = vec![];
    for (i, e) in v
        .as_array()
        .ok_or_else(|| bad("top level is not a list"))?
        .iter()
        .enumerate()
    {
        let instrs = e["instructions"]
            .as_array()
            .ok_or_else(|| bad(&format!("entry {i} has no instructions")))?;
        let news = e["new_instructions"]
            .as_str()
            .ok_or_else(|| bad(&format!("entry {i} has no new_instructions")))?;
        let parsed = parse_py_list(news).ok_or_else(|| {
            bad(&format!(
                "entry {i}: new_instructions is not a Python list literal"
            ))
        })?;
        for (k, ins) in instrs.iter().enumerate() {
            let Some(ins) = ins.as_str() else { continue };
            let chunks = parsed.get(k).and_then(|c| c.as_list()).unwrap_or_default();
            let chunks: Vec<Vec<String>> = chunks
                .iter()
                .filter_map(|c| c.as_list())
                .map(|c| {
                    c.iter()
                        .filter_map(|t| t.as_str().map(str::to_string))
                        .collect()
                })
                .collect();
            out.push(Example {
                path_id: e["path_id"].as_i64().unwrap_or(-1),
                instruction: ins.to_string(),
                chunks,
            });
        }
    }
    Ok(out)
}

#[derive(Debug, Clone)]
enum Py {
    Str(String),
    List(Vec<Py>),
}

impl Py {
    fn as_list(&self) -> Option<Vec<Py>> {
        match self {
            Py::List(l) => Some(l.clone()),
            _ => None,
        }
    }
    fn as_str(&self) -> Option<&str> {
        match self {
            Py::Str(s) => Some(s),
            _ => None,
        }
    }
}

/// Parses a Python literal made of lists and quoted strings.
fn parse_py_list(s: &str) -> Option<Vec<Py>> {
    let chars: Vec<char> = s.chars().collect();
    let mut i = 0;
    fn ws(c: &[char], i: &mut usize) {
        while *i < c.len() && c[*i].is_whitespace() {
            *i += 1;
        }
    }
    fn value(c: &[char], i: &mut usize, depth: usize) -> Option<Py> {
        if depth > 16 {
            return None;
        }
        ws(c, i);
        match c.get(*i)? {
            '[' => {
                *i += 1;
                let mut items = vec![];
                loop {
                    ws(c, i);
                    if c.get(*i) == Some(&']') {
                        *i += 1;
                        return Some(Py::List(items));
                    }
                    items.push(value(c, i, depth + 1)?);
                    ws(c, i);
                    match c.get(*i)? {
                        ',' => *i += 1,
                        ']' => {}
                        _ => return None,
                    }
                }
            }
            q @ ('\'' | '"') => {
                let q = *q;
                *i += 1;
                let mut out = String::new();
                while let Some(&ch) = c.get(*i) {
                    *i += 1;
                    match ch {
                        '\\' => {
                            let e = *c.get(*i)?;
                            *i += 1;
                            out.push(match e {
                                'n' => '\n',
                                't' => '\t',
                                o => o,
                            });
                        }
                        ch if ch == q => return Some(Py::Str(out)),
                        ch => out.push(ch),
                    }
                }
                None
            }
            _ => None,
        }
    }
    match value(&chars, &mut i, 0)? {
        Py::List(l) => Some(l),
        _ => None,
    }
}

fn similar(a: &str, b: &str) -> bool {
    if a == b || lemma(a) == lemma(b) || lemma(a) == b || a == lemma(b) {
        return true;
    }
    let common = a.chars().zip(b.chars()).take_while(|(x, y)| x == y).count();
    common >= 3 && (common + 3 >= a.len().max(b.len()))
}

/// For each reference token, the index of the original word it aligns to
/// (edit-distance alignment; unmatched reference tokens take the next word).
fn align(orig: &[String], reference: &[String]) -> Vec<usize> {
    let (n, m) = (orig.len(), reference.len());
    let mut d = vec![vec![0u32; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i as u32;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j as u32;
    }
    for i in 1..=n {
        for j in 1..=m {
            let sub = if similar(&orig[i - 1], &reference[j - 1]) {
                0
            } else {
                1
            };
            d[i][j] = (d[i - 1][j - 1] + sub)
                .min(d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1);
        }
    }
    let mut map = vec![usize::MAX; m];
    let (mut i, mut j) = (n, m);
    while i > 0 && j > 0 {
        let sub = if similar(&orig[i - 1], &reference[j - 1]) {
            0
        } else {
            1
        };
        if d[i][j] == d[i - 1][j - 1] + sub {
            map[j - 1] = i - 1;
            i -= 1;
            j -= 1;
        } else if d[i][j] == d[i - 1][j] + 1 {
            i -= 1;
        } else {
            j -= 1;
        }
    }
    // Unaligned reference tokens sit just before the next aligned one.
    let mut next = n;
    for k in (0..m).rev() {
        if map[k] == usize::MAX {
            map[k] = next;
        } else {
            next = map[k];
        }
    }
    map
}

/// Greedy one-to-one matching within `tol` words.
/// How many predicted boundaries match a reference one within `tol` words,
/// each reference boundary used once.
pub fn matched(pred: &[usize], gold: &[usize], tol: usize) -> usize {
    let mut used = vec![false; gold.len()];
    let mut tp = 0;
    for p in pred {
        let best = gold
            .iter()
            .enumerate()
            .filter(|(k, g)| !used[*k] && g.abs_diff(*p) <= tol)
            .min_by_key(|(_, g)| g.abs_diff(*p));
        if let Some((k, _)) = best {
            used[k] = true;
            tp += 1;
        }
    }
    tp
}

const STOP_WORDS: [&str; 7] = ["stop", "wait", "halt", "stand", "stay", "pause", "remain"];

/// Labels named in a list of lemmatised tokens (longest match first).
fn labels_in(tokens: &[String], onto: &Ontology) -> Vec<LabelId> {
    let mut out = vec![];
    let mut i = 0;
    while i < tokens.len() {
        if matches!(
            tokens[i].as_str(),
            "left" | "right" | "room" | "area" | "way" | "side" | "exit" | "step" | "stop"
        ) && {
            // Skip verb uses at a chunk start.
            i == 0 || tokens[i] != "step"
        } {
            i += 1;
            continue;
        }
        let mut hit = None;
        for len in (1..=4usize).rev() {
            if i + len > tokens.len() {
                continue;
            }
            if let Some(id) = onto.lookup(&tokens[i..i + len].join("_")) {
                hit = Some((id, len));
                break;
            }
        }
        match hit {
            Some((id, len)) => {
                if !out.contains(&id) {
                    out.push(id);
                }
                i += len;
            }
            None => i += 1,
        }
    }
    out
}

/// The instantiator measured on FGR2R (`eval-instantiate`): segmentation
/// against the sub-instructions (±1 word), landmarks, stop cues, and
/// whether its output checks.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EvalReport {
    /// Instructions measured.
    pub instructions: usize,
    /// Of those, the ones instantiated into a workflow that checks.
    pub clean: usize,
    /// `clean / instructions`.
    pub clean_share: f64,
    /// Stage boundaries within one word of a reference boundary.
    pub boundary_tp: usize,
    /// Stage boundaries written (between stages, not at the ends).
    pub boundary_predicted: usize,
    /// Reference boundaries (between sub-instructions).
    pub boundary_reference: usize,
    /// `boundary_tp / boundary_predicted`.
    pub boundary_precision: f64,
    /// `boundary_tp / boundary_reference`.
    pub boundary_recall: f64,
    /// Harmonic mean of precision and recall.
    pub boundary_f1: f64,
    /// Mean absolute difference of stage and sub-instruction counts.
    pub stage_count_error: f64,
    /// Mean stages per instruction.
    pub mean_stages: f64,
    /// Mean sub-instructions per instruction.
    pub mean_reference_stages: f64,
    /// Labels the sub-instructions name (see [`WorkflowScore`]).
    pub landmarks_reference: usize,
    /// Of those, the ones the matching stage is about.
    pub landmarks_found: usize,
    /// `landmarks_found / landmarks_reference`.
    pub landmark_recall: f64,
    /// Instructions with a stop word (stop, wait, …).
    pub stop_cue_instructions: usize,
    /// Of those, the ones whose workflow ends in a stop or wait stage cued
    /// where the word is.
    pub stop_cue_found: usize,
    /// `stop_cue_found / stop_cue_instructions`.
    pub stop_cue_recall: f64,
    /// A few worst instructions by boundary errors, to guide work.
    pub worst: Vec<WorstCase>,
}

/// An instruction the instantiator segmented badly, its stages beside the
/// reference.
#[derive(Debug, Clone, Serialize)]
pub struct WorstCase {
    /// R2R's `path_id`.
    pub path_id: i64,
    /// The instruction.
    pub instruction: String,
    /// The stages' goals, as segmented.
    pub predicted: Vec<String>,
    /// The reference sub-instructions.
    pub reference: Vec<String>,
}

/// Runs the offline instantiator over every example and scores it.
/// `progress` is called after each example with (done, total).
pub fn evaluate(
    examples: &[Example],
    inst: &OfflineInstantiator,
    mut progress: impl FnMut(usize, usize),
) -> EvalReport {
    let mut r = EvalReport {
        instructions: examples.len(),
        ..EvalReport::default()
    };
    let mut count_err = 0usize;
    let mut stages_total = 0usize;
    let mut ref_total = 0usize;
    let mut worst: Vec<(usize, WorstCase)> = vec![];
    for (n, ex) in examples.iter().enumerate() {
        progress(n + 1, examples.len());
        let ws = words(&ex.instruction);
        let orig: Vec<String> = ws.iter().map(|t| t.text.clone()).collect();
        let flat: Vec<String> = ex.chunks.iter().flatten().cloned().collect();
        let map = align(&orig, &flat);
        // Reference chunk word ranges in the original.
        let mut ref_starts = vec![];
        let mut k = 0;
        for c in &ex.chunks {
            ref_starts.push(map.get(k).copied().unwrap_or(orig.len()).min(orig.len()));
            k += c.len();
        }
        let gold: Vec<usize> = ref_starts.iter().skip(1).copied().collect();
        let out = inst.instantiate(&ex.instruction);
        let clauses = match &out {
            Ok(o) => {
                r.clean += 1;
                o.clauses.clone()
            }
            Err(_) => inst.clauses(&ex.instruction),
        };
        let pred: Vec<usize> = clauses.iter().skip(1).map(|c| c.words.0).collect();
        let tp = matched(&pred, &gold, 1);
        r.boundary_tp += tp;
        r.boundary_predicted += pred.len();
        r.boundary_reference += gold.len();
        count_err += clauses.len().abs_diff(ex.chunks.len());
        stages_total += clauses.len();
        ref_total += ex.chunks.len();
        let errors = pred.len() + gold.len() - 2 * tp;
        if errors > 0 {
            worst.push((
                errors,
                WorstCase {
                    path_id: ex.path_id,
                    instruction: ex.instruction.clone(),
                    predicted: clauses.iter().map(|c| c.text.clone()).collect(),
                    reference: ex.chunks.iter().map(|c| c.join(" ")).collect(),
                },
            ));
        }
        // Landmarks per reference chunk, found in the stage overlapping it most.
        let wf = out.as_ref().ok().map(|o| &o.workflow);
        for (ci, c) in ex.chunks.iter().enumerate() {
            let labels = labels_in(c, inst.onto);
            if labels.is_empty() {
                continue;
            }
            let a = ref_starts[ci];
            let b = ref_starts
                .get(ci + 1)
                .copied()
                .unwrap_or(orig.len())
                .max(a + 1);
            let best = clauses
                .iter()
                .enumerate()
                .map(|(si, cl)| (si, cl.words.1.min(b).saturating_sub(cl.words.0.max(a))))
                .max_by_key(|(si, ov)| (*ov, usize::MAX - si))
                .map(|(si, _)| si);
            for l in labels {
                r.landmarks_reference += 1;
                let found = best.is_some_and(|si| {
                    clauses[si].landmarks.iter().any(|x| x.label == l)
                        || wf.is_some_and(|w| w.stages.get(si).is_some_and(|s| s.target == Some(l)))
                });
                if found {
                    r.landmarks_found += 1;
                }
            }
        }
        // Stop cue.
        let cue = orig.iter().position(|w| STOP_WORDS.contains(&w.as_str()));
        if let Some(cue) = cue {
            r.stop_cue_instructions += 1;
            let found = wf.is_some_and(|w| {
                w.stages.last().is_some_and(|s| {
                    s.terminal && matches!(s.action.as_deref(), Some("stop") | Some("wait"))
                })
            }) && clauses.iter().any(|c| c.stop_cue && c.words.0 <= cue + 1)
                && clauses
                    .last()
                    .is_some_and(|c| matches!(c.action, Action::Stop | Action::Wait) || c.stop_cue);
            if found {
                r.stop_cue_found += 1;
            }
        }
    }
    r.clean_share = ratio(r.clean, r.instructions);
    r.boundary_precision = ratio(r.boundary_tp, r.boundary_predicted);
    r.boundary_recall = ratio(r.boundary_tp, r.boundary_reference);
    r.boundary_f1 = if r.boundary_precision + r.boundary_recall == 0.0 {
        0.0
    } else {
        2.0 * r.boundary_precision * r.boundary_recall / (r.boundary_precision + r.boundary_recall)
    };
    r.stage_count_error = ratio(count_err, r.instructions);
    r.mean_stages = ratio(stages_total, r.instructions);
    r.mean_reference_stages = ratio(ref_total, r.instructions);
    r.landmark_recall = ratio(r.landmarks_found, r.landmarks_reference);
    r.stop_cue_recall = ratio(r.stop_cue_found, r.stop_cue_instructions);
    worst.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.path_id.cmp(&b.1.path_id)));
    r.worst = worst.into_iter().take(12).map(|(_, w)| w).collect();
    r
}

/// Word index of each stage start (after the first), from stage spans.
pub fn span_boundaries(wf: &crate::contract::Workflow, instruction: &str) -> Vec<usize> {
    let ws = words(instruction);
    let mut out: Vec<usize> = wf
        .stages
        .iter()
        .skip(1)
        .filter_map(|s| s.span.map(|(a, _)| a))
        .map(|a| ws.iter().position(|t| t.end > a).unwrap_or(ws.len()))
        .collect();
    out.dedup();
    out
}

/// FGR2R's sub-instruction starts of an example, as word indices.
pub fn reference_boundaries(ex: &Example) -> Vec<usize> {
    chunk_boundaries(&ex.instruction, &ex.chunks)
}

/// Word index (into [`words`] of `instruction`) where each FGR2R
/// sub-instruction after the first starts: the lemmatised tokens are aligned
/// to the original words by order.
pub fn chunk_boundaries(instruction: &str, chunks: &[Vec<String>]) -> Vec<usize> {
    let orig: Vec<String> = words(instruction).iter().map(|t| t.text.clone()).collect();
    let flat: Vec<String> = chunks.iter().flatten().cloned().collect();
    let map = align(&orig, &flat);
    let mut starts = vec![];
    let mut k = 0;
    for c in chunks {
        starts.push(map.get(k).copied().unwrap_or(orig.len()).min(orig.len()));
        k += c.len();
    }
    starts.into_iter().skip(1).collect()
}

/// One workflow scored against one FGR2R example from its stages alone
/// (spans, targets, conditions), so that instantiators whose analyses differ
/// (the offline reader, a model's reading) are measured the same way.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct WorkflowScore {
    /// Stage boundaries matching a reference one within one word.
    pub boundary_tp: usize,
    /// Stage boundaries written.
    pub boundary_predicted: usize,
    /// Reference boundaries.
    pub boundary_reference: usize,
    /// Labels the reference sub-instructions name, and of those, the ones
    /// the stage overlapping the sub-instruction most is about (as target
    /// or in a condition).
    pub landmarks_reference: usize,
    /// See `landmarks_reference`.
    pub landmarks_found: usize,
}

impl WorkflowScore {
    /// Adds another instruction's counts (micro-averaging).
    pub fn add(&mut self, o: WorkflowScore) {
        self.boundary_tp += o.boundary_tp;
        self.boundary_predicted += o.boundary_predicted;
        self.boundary_reference += o.boundary_reference;
        self.landmarks_reference += o.landmarks_reference;
        self.landmarks_found += o.landmarks_found;
    }

    /// Boundary F1 (micro-averaged when scores were added).
    pub fn boundary_f1(&self) -> f64 {
        let p = ratio(self.boundary_tp, self.boundary_predicted);
        let r = ratio(self.boundary_tp, self.boundary_reference);
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }

    /// Share of the reference labels found.
    pub fn landmark_recall(&self) -> f64 {
        ratio(self.landmarks_found, self.landmarks_reference)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Scores `wf` (instantiated from `ex.instruction`) against `ex`.
pub fn score_workflow(
    ex: &Example,
    wf: &crate::contract::Workflow,
    onto: &Ontology,
) -> WorkflowScore {
    let ws = words(&ex.instruction);
    let n = ws.len();
    let pred = span_boundaries(wf, &ex.instruction);
    let gold = reference_boundaries(ex);
    let mut s = WorkflowScore {
        boundary_tp: matched(&pred, &gold, 1),
        boundary_predicted: pred.len(),
        boundary_reference: gold.len(),
        ..WorkflowScore::default()
    };
    // Word range of each stage, from its span.
    let ranges: Vec<(usize, usize)> = wf
        .stages
        .iter()
        .map(|st| match st.span {
            Some((a, b)) => (
                ws.iter().position(|t| t.end > a).unwrap_or(n),
                ws.iter().position(|t| t.start >= b).unwrap_or(n),
            ),
            None => (0, 0),
        })
        .collect();
    let mut starts = vec![0];
    starts.extend(gold.iter().copied());
    for (ci, c) in ex.chunks.iter().enumerate() {
        let labels = labels_in(c, onto);
        let a = starts.get(ci).copied().unwrap_or(n);
        let b = starts.get(ci + 1).copied().unwrap_or(n).max(a + 1);
        let best = ranges
            .iter()
            .enumerate()
            .map(|(si, r)| (si, r.1.min(b).saturating_sub(r.0.max(a))))
            .filter(|(_, ov)| *ov > 0)
            .max_by_key(|(si, ov)| (*ov, usize::MAX - si))
            .map(|(si, _)| &wf.stages[si]);
        for l in labels {
            s.landmarks_reference += 1;
            let name = onto.name(l);
            let mentions = |st: &crate::contract::Stage| {
                st.target == Some(l)
                    || [st.expected.as_ref(), Some(&st.handoff), st.refine.as_ref()]
                        .into_iter()
                        .flatten()
                        .any(|c| {
                            c.source
                                .split(|ch: char| !(ch.is_alphanumeric() || ch == '_'))
                                .any(|w| w == name)
                        })
            };
            if best.is_some_and(mentions) {
                s.landmarks_found += 1;
            }
        }
    }
    s
}

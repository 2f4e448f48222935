//! An R2R episode and the people's alignment of its instruction to its
//! route, read once for everything that uses them: `align` (timing against
//! people), the fault study (the stretches its followers walk) and the
//! benchmark. FGR2R gives sub-instructions with the viewpoints they cover
//! ([`Gold`]); LAR2R gives the viewpoints annotators tied each word to
//! ([`Ties`]). A leaf: it uses nothing else of the harness.

use contextflow::instantiate::eval::chunk_boundaries;
use contextflow::instantiate::{words, Token};
use contextflow_sim::graph::data::{Building, LandmarkAlignment, R2rEpisode};

/// An episode with its reference path as viewpoint indices of its building.
#[derive(Debug, Clone)]
pub struct GraphEpisode {
    pub episode: R2rEpisode,
    pub reference: Vec<usize>,
    pub start: usize,
}

impl GraphEpisode {
    /// A seed per instruction, so every agent sees the same noise stream.
    pub fn seed(&self) -> u64 {
        self.episode.path_id * 8 + self.episode.instruction_index as u64
    }

    pub fn words(&self) -> usize {
        self.episode.instruction.split_whitespace().count()
    }
}

/// The index of the word at (or first after) byte offset `at`.
pub(crate) fn word_at(ws: &[Token], at: usize) -> usize {
    ws.iter().position(|t| t.end > at).unwrap_or(ws.len())
}

/// FGR2R's gold: word starts of sub-instructions and the path index where
/// each ends (its `chunk_view` last, 0-based).
pub(crate) struct Gold {
    pub(crate) starts: Vec<usize>,
    pub(crate) ends: Vec<usize>,
    /// Per path index, the sub-instructions covering it.
    pub(crate) covering: Vec<Vec<usize>>,
    pub(crate) words: usize,
}

pub(crate) fn gold(e: &GraphEpisode) -> Option<Gold> {
    let subs = e.episode.sub_instructions.as_ref()?;
    let chunks: Vec<Vec<String>> = subs.iter().map(|(t, _)| t.clone()).collect();
    let mut starts = vec![0];
    starts.extend(chunk_boundaries(&e.episode.instruction, &chunks));
    let n = e.reference.len();
    let mut covering = vec![vec![]; n];
    for (k, (_, [a, b])) in subs.iter().enumerate() {
        for c in covering.iter_mut().take(*b).skip(a - 1) {
            c.push(k);
        }
    }
    Some(Gold {
        starts,
        ends: subs.iter().map(|(_, [_, b])| b - 1).collect(),
        covering,
        words: words(&e.episode.instruction).len(),
    })
}

/// The gold sub-instruction the words `a..b` overlap most (for an empty
/// range, the one `a` falls in).
pub(crate) fn overlapping_most(a: usize, b: usize, g: &Gold) -> usize {
    let mut best = (0usize, 0usize);
    for k in 0..g.starts.len() {
        let (c, d) = (g.starts[k], g.starts.get(k + 1).copied().unwrap_or(g.words));
        let overlap = b.min(d).saturating_sub(a.max(c));
        if overlap > best.0 {
            best = (overlap, k);
        }
    }
    if best.0 == 0 {
        // An empty stage range: the sub-instruction its start falls in.
        return g.starts.iter().rposition(|&c| c <= a).unwrap_or(0);
    }
    best.1
}
/// LAR2R's tokens: `re.findall(r"\w+|[^\w\s]", text.lower())`, with their
/// character offsets.
pub(crate) fn lar2r_tokens(text: &str) -> Vec<usize> {
    let lower = text.to_lowercase();
    let mut out = vec![];
    let mut in_word = false;
    for (i, c) in lower.char_indices() {
        let w = c.is_alphanumeric() || c == '_';
        if w {
            if !in_word {
                out.push(i);
            }
            in_word = true;
        } else {
            in_word = false;
            if !c.is_whitespace() {
                out.push(i);
            }
        }
    }
    out
}

/// LAR2R's ties of an instruction: the byte offset of each of its tokens,
/// and the path indices of the first and last viewpoints annotators tied
/// the token to (`None` when the path has no LAR2R entry).
pub(crate) struct Ties {
    pub offsets: Vec<usize>,
    pub first: Vec<Option<usize>>,
    pub last: Vec<Option<usize>>,
}

impl Ties {
    /// Where the words from byte `at` on begin: the first path index tied
    /// to any of them (FGR2R's convention for where the words before end).
    pub(crate) fn begin_from(&self, at: usize) -> Option<usize> {
        self.tied(at, usize::MAX, &self.first).min()
    }

    /// The path indices in `at` (`first` or `last`) of the tokens that start
    /// in bytes `a..z`.
    pub(crate) fn tied<'a>(
        &'a self,
        a: usize,
        z: usize,
        at: &'a [Option<usize>],
    ) -> impl Iterator<Item = usize> + 'a {
        self.offsets
            .iter()
            .zip(at)
            .filter(move |(&c, _)| c >= a && c < z)
            .filter_map(|(_, &v)| v)
    }
}

pub(crate) fn lar2r_ties(
    e: &GraphEpisode,
    building: &Building,
    lar: &LandmarkAlignment,
) -> Option<Ties> {
    let per_vp = lar.get(&e.episode.path_id)?;
    let offsets = lar2r_tokens(&e.episode.instruction);
    let mut first: Vec<Option<usize>> = vec![None; offsets.len()];
    let mut last: Vec<Option<usize>> = vec![None; offsets.len()];
    for (i, &v) in e.reference.iter().enumerate() {
        let id = &building.viewpoints[v].id;
        if let Some(idx) = per_vp
            .get(id)
            .and_then(|m| m.get(&e.episode.instruction_index))
        {
            for &w in idx {
                if let Some(slot) = last.get_mut(w) {
                    *slot = Some(slot.map_or(i, |x: usize| x.max(i)));
                }
                if let Some(slot) = first.get_mut(w) {
                    *slot = Some(slot.map_or(i, |x: usize| x.min(i)));
                }
            }
        }
    }
    Some(Ties {
        offsets,
        first,
        last,
    })
}

//! The shipped splits (the project's files, or the copies built in) and
//! finding one episode in them.

use contextflow::diag::{Diagnostic, RunCode};
use contextflow_sim::episodes::{Episode, Split, SplitKind};
use std::path::Path;

const SHIPPED_NATIVE: &str = include_str!("../../sim/splits/native.yaml");
const SHIPPED_STRESS: &str = include_str!("../../sim/splits/stress.yaml");

/// A shipped split: the project's file when there is one, else the copy built in.
pub fn shipped(root: Option<&Path>, kind: SplitKind) -> Result<Split, Diagnostic> {
    let rel = format!("sim/splits/{}.yaml", kind.name());
    let parsed = match root.map(|r| r.join(&rel)) {
        Some(p) if p.exists() => Split::load(&p),
        _ => Split::parse(
            &rel,
            match kind {
                SplitKind::Native => SHIPPED_NATIVE,
                SplitKind::Stress => SHIPPED_STRESS,
            },
        ),
    };
    parsed.map_err(|e| Diagnostic::error(RunCode::Split, e.to_string()))
}

pub fn split_kinds(s: &str) -> Result<Vec<SplitKind>, Diagnostic> {
    match s {
        "all" => Ok(vec![SplitKind::Native, SplitKind::Stress]),
        s => SplitKind::parse(s).map(|k| vec![k]).ok_or_else(|| {
            Diagnostic::error(
                RunCode::Usage,
                format!("unknown split `{s}`; expected native, stress or all"),
            )
        }),
    }
}

/// Finds one episode by id (`native-0003`) or index (`3`) in a shipped split.
pub fn find_episode(root: Option<&Path>, split: &str, id: &str) -> Result<Episode, Diagnostic> {
    let kinds = split_kinds(split)?;
    if kinds.len() != 1 {
        return Err(Diagnostic::error(
            RunCode::Usage,
            "give one split: native or stress",
        ));
    }
    let s = shipped(root, kinds[0])?;
    let by_index = id
        .parse::<usize>()
        .ok()
        .and_then(|i| s.episodes.get(i).cloned());
    by_index
        .or_else(|| s.episodes.iter().find(|e| e.id == id).cloned())
        .ok_or_else(|| {
            let ids: Vec<&str> = s.episodes.iter().map(|e| e.id.as_str()).collect();
            let hint = contextflow::diag::did_you_mean(id, ids.iter().copied());
            Diagnostic::error(
                RunCode::Usage,
                format!(
                    "no episode `{id}` in the {split} split ({} episodes, {} .. {})",
                    ids.len(),
                    ids.first().unwrap_or(&""),
                    ids.last().unwrap_or(&"")
                ),
            )
            .maybe_help(hint)
        })
}

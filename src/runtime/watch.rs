//! Hot reload: watch a project's rule and contract files while agents run.
//!
//! [`RuleWatch::poll`] notices that a watched file changed (by content, not
//! by timestamp, so an edit within the clock's resolution is still seen),
//! waits one poll for the change to settle, re-checks, and publishes the new table on the [`LiveEngine`] when it
//! compiles; when it does not, the located errors are reported and the
//! table in force stays. Sessions following the live engine take the new
//! table between two decisions. Contract files are re-checked and their
//! errors reported; a session opened from one after the change reads it
//! afresh, while a running session keeps the workflow it is part-way
//! through. The schema and ontology are watched too, but an edit to them is
//! refused: every running workflow was checked against them.
//!
//! Polling, rather than an OS notification API, keeps the engine free of a
//! platform dependency; the files are small and read only every interval.

use super::live::LiveEngine;
use crate::diag::{Diagnostic, RunCode};
use crate::project::{self, Project, ONTOLOGY_PATH, RULES_PATH, SCHEMA_PATH};
use crate::rules::RuleSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What a reload did.
#[derive(Debug, Clone, PartialEq)]
pub enum ReloadOutcome {
    /// The new table is in force; sessions take it at their next decision.
    Swapped {
        /// The digest of the table now in force.
        digest: String,
    },
    /// The files changed but decide as before (a comment, a reordering of
    /// keys, a contract that checks), so nothing was swapped.
    Unchanged,
    /// The files do not check: the table in force stays.
    Refused,
}

/// One reload: what it did, what the checks said, how long it took.
#[derive(Debug, Clone)]
pub struct Reload {
    /// What it did.
    pub outcome: ReloadOutcome,
    /// The errors that refused it, or the warnings of what was swapped in.
    pub diagnostics: Vec<Diagnostic>,
    /// From noticing the change to the new table in force.
    pub took: Duration,
}

/// Watches a project's rule, contract, schema and ontology files.
#[derive(Debug)]
pub struct RuleWatch {
    project: Project,
    rules: Option<PathBuf>,
    rule_files: Vec<PathBuf>,
    contract_files: Vec<PathBuf>,
    fixed: [PathBuf; 2],
    /// Fingerprints of the rules, the contracts and the schema + ontology as
    /// last seen; the last of them is the one the engine was built with.
    seen: [u64; 3],
    base: u64,
    /// Fingerprints of a change noticed on the last poll and not taken yet.
    settling: Option<[u64; 3]>,
}

impl RuleWatch {
    /// Watches the rules at `rules` (a file or a directory of `*.yaml`; the
    /// project's `rules/default.yaml` when `None`) and every contract file
    /// under `contracts` (files or directories). Refused when there is
    /// nothing on disk to watch (the embedded defaults).
    pub fn new(
        project: &Project,
        rules: Option<&Path>,
        contracts: &[PathBuf],
    ) -> Result<RuleWatch, Diagnostic> {
        let Some(root) = &project.root else {
            if rules.is_none() {
                return Err(Diagnostic::error(
                    RunCode::Watch,
                    "there is nothing to watch: the project runs on the embedded defaults",
                )
                .expected("a project root (`--root DIR`) or a rule file (`--rules FILE`)"));
            }
            return Ok(Self::with_files(project, rules, contracts, None));
        };
        let root = root.clone();
        Ok(Self::with_files(project, rules, contracts, Some(&root)))
    }

    fn with_files(
        project: &Project,
        rules: Option<&Path>,
        contracts: &[PathBuf],
        root: Option<&Path>,
    ) -> RuleWatch {
        let rule_files = match (rules, root) {
            (Some(p), _) => yaml_files(p),
            (None, Some(r)) => vec![r.join(RULES_PATH)],
            (None, None) => vec![],
        };
        let mut contract_files = vec![];
        for c in contracts {
            project::walk(c, &mut contract_files);
        }
        contract_files.retain(|f| f.extension().is_some_and(|e| e == "cf"));
        let fixed = match root {
            Some(r) => [r.join(SCHEMA_PATH), r.join(ONTOLOGY_PATH)],
            None => [PathBuf::new(), PathBuf::new()],
        };
        let mut w = RuleWatch {
            project: project.clone(),
            rules: rules.map(Path::to_path_buf),
            rule_files,
            contract_files,
            fixed,
            seen: [0; 3],
            base: 0,
            settling: None,
        };
        w.seen = w.fingerprints();
        w.base = w.seen[2];
        w
    }

    /// The files watched, for a "watching ..." line.
    pub fn files(&self) -> Vec<&Path> {
        self.rule_files
            .iter()
            .chain(&self.contract_files)
            .chain(self.fixed.iter().filter(|p| !p.as_os_str().is_empty()))
            .map(PathBuf::as_path)
            .collect()
    }

    fn fingerprints(&mut self) -> [u64; 3] {
        if let Some(r) = &self.rules {
            // A directory of rules may gain or lose files.
            self.rule_files = yaml_files(r);
        }
        [
            fingerprint(&self.rule_files),
            fingerprint(&self.contract_files),
            fingerprint(&self.fixed),
        ]
    }

    /// Looks at the files once: `None` when none changed since the last
    /// reload, or when they changed since the last poll (an editor's save
    /// is often several writes: a change is taken once the files have
    /// stayed the same for one poll); otherwise re-checks them and, when the
    /// rules compile, publishes the new table on `live`.
    pub fn poll(&mut self, live: &LiveEngine) -> Option<Reload> {
        let now = self.fingerprints();
        if now == self.seen {
            self.settling = None;
            return None;
        }
        if self.settling != Some(now) {
            self.settling = Some(now);
            return None;
        }
        self.settling = None;
        let started = Instant::now();
        self.seen = now;
        if now[2] != self.base {
            let d = Diagnostic::error(
                RunCode::ReloadSchema,
                "the schema or ontology changed while agents run: every running workflow was checked against the old one, so the change is not taken",
            )
            .in_file(&self.fixed[0].display().to_string())
            .expected("rule and contract edits only")
            .help("restart the service or the run to use the new schema or ontology; undo the edit to stop this message");
            return Some(Reload {
                outcome: ReloadOutcome::Refused,
                diagnostics: vec![d],
                took: started.elapsed(),
            });
        }
        let mut diagnostics = vec![];
        if !self.contract_files.is_empty() {
            let report = project::check(&self.project, &self.contract_files);
            diagnostics.extend(report.diagnostics.into_iter().filter(Diagnostic::is_error));
        }
        let rules = self.project.rules(self.rules.as_deref());
        let outcome = match rules {
            Err(d) => {
                diagnostics.extend(d);
                ReloadOutcome::Refused
            }
            Ok(_) if !diagnostics.is_empty() => ReloadOutcome::Refused,
            Ok(rs) => reload_into(live, &rs, &mut diagnostics),
        };
        Some(Reload {
            outcome,
            diagnostics,
            took: started.elapsed(),
        })
    }

    /// Polls every `interval` on a thread of its own, calling `report` with
    /// each reload, until the returned handle is dropped.
    pub fn spawn(
        mut self,
        live: LiveEngine,
        interval: Duration,
        mut report: impl FnMut(Reload) + Send + 'static,
    ) -> std::io::Result<Watching> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("contextflow-watch".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    if let Some(r) = self.poll(&live) {
                        report(r);
                    }
                    std::thread::sleep(interval);
                }
            })?;
        Ok(Watching {
            stop,
            thread: Some(thread),
        })
    }
}

fn reload_into(
    live: &LiveEngine,
    rs: &RuleSet,
    diagnostics: &mut Vec<Diagnostic>,
) -> ReloadOutcome {
    match live.reload(rs) {
        Ok(true) => {
            let engine = live.current();
            diagnostics.extend(engine.warnings.iter().cloned());
            ReloadOutcome::Swapped {
                digest: engine.table.digest.clone(),
            }
        }
        Ok(false) => ReloadOutcome::Unchanged,
        Err(d) => {
            diagnostics.extend(d);
            ReloadOutcome::Refused
        }
    }
}

/// A watch thread; dropping it stops the thread.
#[derive(Debug)]
pub struct Watching {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Watching {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `p` itself, or the `*.yaml` / `*.yml` files under it in name order.
fn yaml_files(p: &Path) -> Vec<PathBuf> {
    if !p.is_dir() {
        return vec![p.to_path_buf()];
    }
    let mut out = vec![];
    project::walk(p, &mut out);
    out.retain(|f| f.extension().is_some_and(|e| e == "yaml" || e == "yml"));
    out
}

/// FNV-1a over each file's path and bytes (a missing file counts as such).
fn fingerprint(files: &[PathBuf]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for b in bytes {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for f in files {
        feed(f.as_os_str().as_encoded_bytes());
        match std::fs::read(f) {
            Ok(bytes) => {
                feed(&(bytes.len() as u64).to_le_bytes());
                feed(&bytes);
            }
            Err(_) => feed(b"\0missing"),
        }
    }
    h
}

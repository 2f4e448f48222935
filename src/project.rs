//! Where authored data lives, and `check` over a set of paths.
//!
//! The data directories (`grammar/`, `contracts/`, `rules/`) are read at run
//! time from the project root, so editing them needs no rebuild. The root is
//! `--root`, else `$CONTEXTFLOW_ROOT`, else the nearest ancestor of the
//! working directory holding `grammar/evidence.cfs`. When none is found the
//! copies embedded in the binary at build time are used, so the tool works
//! from any directory.

use crate::contract::Workflow;
use crate::diag::{Diagnostic, ReadCode, SourceFile};
use crate::lang::Schema;
use crate::ontology::Ontology;
use crate::rules::compile;
use crate::rules::RuleSet;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The evidence schema, relative to a project root; its presence marks a
/// directory as one.
pub const SCHEMA_PATH: &str = "grammar/evidence.cfs";
/// The label ontology, relative to a project root.
pub const ONTOLOGY_PATH: &str = "contracts/ontology.yaml";
/// The default rule file, relative to a project root.
pub const RULES_PATH: &str = "rules/default.yaml";

pub(crate) const EMBEDDED_SCHEMA: &str = include_str!("../grammar/evidence.cfs");
const EMBEDDED_ONTOLOGY: &str = include_str!("../contracts/ontology.yaml");
const EMBEDDED_RULES: &str = include_str!("../rules/default.yaml");

/// The authored data of one project.
#[derive(Debug, Clone)]
pub struct Project {
    /// `None` when running on the embedded defaults.
    pub root: Option<PathBuf>,
}

impl Project {
    /// `explicit`, else `$CONTEXTFLOW_ROOT`, else the nearest ancestor of
    /// the working directory holding [`SCHEMA_PATH`], else the copies
    /// embedded in the binary.
    pub fn locate(explicit: Option<&Path>) -> Project {
        if let Some(p) = explicit {
            return Project {
                root: Some(p.to_path_buf()),
            };
        }
        if let Ok(p) = std::env::var("CONTEXTFLOW_ROOT") {
            return Project {
                root: Some(PathBuf::from(p)),
            };
        }
        let mut dir = std::env::current_dir().ok();
        while let Some(d) = dir {
            if d.join(SCHEMA_PATH).is_file() {
                return Project { root: Some(d) };
            }
            dir = d.parent().map(Path::to_path_buf);
        }
        Project { root: None }
    }

    fn source(&self, rel: &str, embedded: &str) -> Result<SourceFile, Diagnostic> {
        match &self.root {
            Some(r) => SourceFile::read(&r.join(rel)),
            None => Ok(SourceFile::new(format!("<embedded>/{rel}"), embedded)),
        }
    }

    /// The project's evidence schema, read and checked.
    pub fn schema(&self) -> Result<Schema, Vec<Diagnostic>> {
        Schema::from_source(
            &self
                .source(SCHEMA_PATH, EMBEDDED_SCHEMA)
                .map_err(|d| vec![d])?,
        )
    }

    /// The project's label ontology, read and checked.
    pub fn ontology(&self) -> Result<Ontology, Vec<Diagnostic>> {
        Ontology::from_source(
            &self
                .source(ONTOLOGY_PATH, EMBEDDED_ONTOLOGY)
                .map_err(|d| vec![d])?,
        )
    }

    /// `explicit` (a file or directory) or the project's default rules.
    pub fn rules(&self, explicit: Option<&Path>) -> Result<RuleSet, Vec<Diagnostic>> {
        match explicit {
            Some(p) => RuleSet::load(p),
            None => RuleSet::from_sources(vec![self
                .source(RULES_PATH, EMBEDDED_RULES)
                .map_err(|d| vec![d])?]),
        }
    }

    /// Schema, ontology and rules (`rules`, else the default) compiled into
    /// a decision engine.
    pub fn engine(&self, rules: Option<&Path>) -> Result<crate::decide::Engine, Vec<Diagnostic>> {
        let schema = self.schema()?;
        let onto = self.ontology()?;
        let rs = self.rules(rules)?;
        crate::decide::Engine::new(schema, onto, &rs)
    }
}

/// What an authored file is, as `check` classifies it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FileKind {
    /// The evidence schema (`.cfs`).
    Schema,
    /// The label ontology.
    Ontology,
    /// Stage contracts (`.cf`).
    Contracts,
    /// A rule set (the YAML files of one directory, or one file).
    Rules,
    /// An evidence packet (`.json`).
    Evidence,
}

/// One thing `check` looked at.
#[derive(Debug, Clone, Serialize)]
pub struct CheckedItem {
    /// What it is.
    pub kind: FileKind,
    /// The files it was read from (a rule set may span several).
    pub paths: Vec<String>,
    /// Whether it checked with no error.
    pub ok: bool,
}

/// What `check` found: each item looked at and every diagnostic.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// The items, in the order checked.
    pub items: Vec<CheckedItem>,
    /// Errors and warnings of all items.
    pub diagnostics: Vec<Diagnostic>,
}

impl CheckReport {
    /// Nothing to report: no error and no warning (`check` exits 0).
    pub fn clean(&self) -> bool {
        self.diagnostics.is_empty()
    }
}

fn classify(p: &Path) -> Option<FileKind> {
    let name = p.file_name()?.to_str()?;
    match p.extension()?.to_str()? {
        "cfs" => Some(FileKind::Schema),
        "cf" => Some(FileKind::Contracts),
        "json" => Some(FileKind::Evidence),
        "yaml" | "yml" if name.starts_with("ontology") => Some(FileKind::Ontology),
        "yaml" | "yml" => Some(FileKind::Rules),
        _ => None,
    }
}

/// Every file under `p` (or `p` itself when it is not a directory), depth
/// first in name order; a directory that cannot be read adds nothing (the
/// files that are there are then reported on, or found missing, by name).
pub fn walk(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(p)
            .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        entries.sort();
        for e in entries {
            walk(&e, out);
        }
    } else {
        out.push(p.to_path_buf());
    }
}

/// Parses, type-checks and lints everything under `paths` (default: the
/// project's grammar, contracts and rules). Rule files in one directory form
/// one rule set, as `--rules DIR` would load them.
// Kept whole: one pass over the files, in the order the report lists them.
pub fn check(project: &Project, paths: &[PathBuf]) -> CheckReport {
    let mut report = CheckReport {
        items: vec![],
        diagnostics: vec![],
    };
    let defaults: Vec<PathBuf> = match &project.root {
        Some(r) => ["grammar", "contracts", "rules"]
            .iter()
            .map(|d| r.join(d))
            .collect(),
        None => vec![],
    };
    let roots = if paths.is_empty() {
        defaults
    } else {
        paths.to_vec()
    };
    let mut files = vec![];
    for r in &roots {
        if !r.exists() {
            report.diagnostics.push(Diagnostic::error(
                ReadCode::Io,
                format!("`{}` does not exist", r.display()),
            ));
            continue;
        }
        walk(r, &mut files);
    }
    let kinds: Vec<(PathBuf, FileKind)> = files
        .into_iter()
        .filter_map(|f| classify(&f).map(|k| (f, k)))
        .collect();
    // The schema and ontology others are checked against: the ones given, else the project's.
    let mut schema = None;
    let mut onto = None;
    for (f, k) in &kinds {
        let item = |ok| CheckedItem {
            kind: *k,
            paths: vec![f.display().to_string()],
            ok,
        };
        match k {
            FileKind::Schema => match Schema::load(f) {
                Ok(s) => {
                    schema.get_or_insert(s);
                    report.items.push(item(true));
                }
                Err(d) => {
                    report.diagnostics.extend(d);
                    report.items.push(item(false));
                }
            },
            FileKind::Ontology => match Ontology::load(f) {
                Ok(o) => {
                    onto.get_or_insert(o);
                    report.items.push(item(true));
                }
                Err(d) => {
                    report.diagnostics.extend(d);
                    report.items.push(item(false));
                }
            },
            _ => {}
        }
    }
    let schema = match schema.map(Ok).unwrap_or_else(|| project.schema()) {
        Ok(s) => s,
        Err(d) => {
            report.diagnostics.extend(d);
            return report;
        }
    };
    let onto = match onto.map(Ok).unwrap_or_else(|| project.ontology()) {
        Ok(o) => o,
        Err(d) => {
            report.diagnostics.extend(d);
            return report;
        }
    };
    let mut rule_groups: Vec<(PathBuf, Vec<PathBuf>)> = vec![];
    for (f, k) in &kinds {
        match k {
            FileKind::Contracts => {
                let r = Workflow::load(f, &schema, &onto);
                report.items.push(CheckedItem {
                    kind: *k,
                    paths: vec![f.display().to_string()],
                    ok: r.is_ok(),
                });
                if let Err(d) = r {
                    report.diagnostics.extend(d);
                }
            }
            FileKind::Evidence => {
                let r = crate::evidence::read(f, &schema, &onto);
                report.items.push(CheckedItem {
                    kind: *k,
                    paths: vec![f.display().to_string()],
                    ok: r.is_ok(),
                });
                if let Err(d) = r {
                    report.diagnostics.extend(d);
                }
            }
            FileKind::Rules => {
                let dir = f.parent().map(Path::to_path_buf).unwrap_or_default();
                match rule_groups.iter_mut().find(|(d, _)| *d == dir) {
                    Some((_, g)) => g.push(f.clone()),
                    None => rule_groups.push((dir, vec![f.clone()])),
                }
            }
            _ => {}
        }
    }
    for (_, group) in rule_groups {
        let mut sources = vec![];
        let mut ok = true;
        for f in &group {
            match SourceFile::read(f) {
                Ok(s) => sources.push(s),
                Err(d) => {
                    report.diagnostics.push(d);
                    ok = false;
                }
            }
        }
        if ok {
            match RuleSet::from_sources(sources) {
                Ok(rs) => {
                    let c = compile(&rs, &schema, &onto);
                    ok = c.diagnostics.is_empty();
                    report.diagnostics.extend(c.diagnostics);
                }
                Err(d) => {
                    ok = false;
                    report.diagnostics.extend(d);
                }
            }
        }
        report.items.push(CheckedItem {
            kind: FileKind::Rules,
            paths: group.iter().map(|p| p.display().to_string()).collect(),
            ok,
        });
    }
    report
}

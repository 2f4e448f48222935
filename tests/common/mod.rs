//! Shared helpers for the integration tests.
#![allow(dead_code)]

pub mod reference;
pub mod runtime;

use contextflow::diag::{Diagnostic, SourceFile};
use contextflow::lang::Schema;
use contextflow::project::Project;
use contextflow::Engine;
use contextflow::Ontology;
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn project() -> Project {
    Project::locate(Some(&root()))
}

pub fn schema() -> Schema {
    project().schema().expect("shipped schema checks")
}

pub fn ontology() -> Ontology {
    project().ontology().expect("shipped ontology checks")
}

pub fn engine() -> Engine {
    project().engine(None).expect("shipped rules compile")
}

/// A source file named by its path relative to the crate root, so rendered
/// diagnostics are the same on every machine.
pub fn source(rel: &str) -> SourceFile {
    let text = std::fs::read_to_string(root().join(rel)).expect("fixture readable");
    SourceFile::new(rel, text)
}

pub fn render(diags: &[Diagnostic]) -> String {
    contextflow::diag::render_all(diags)
}

pub fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap_or(p).display().to_string()
}

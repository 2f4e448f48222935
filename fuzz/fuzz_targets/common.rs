//! What every fuzz target shares: the embedded schema, ontology and engine,
//! built once per process.
#![allow(dead_code)]

use contextflow::Engine;
use contextflow::lang::Schema;
use contextflow::Ontology;
use contextflow::project::Project;
use std::sync::OnceLock;

pub fn defaults() -> &'static (Schema, Ontology) {
    static D: OnceLock<(Schema, Ontology)> = OnceLock::new();
    D.get_or_init(|| {
        let p = Project { root: None };
        (p.schema().expect("embedded schema"), p.ontology().expect("embedded ontology"))
    })
}

pub fn engine() -> &'static Engine {
    static E: OnceLock<Engine> = OnceLock::new();
    E.get_or_init(|| Project { root: None }.engine(None).expect("embedded engine"))
}

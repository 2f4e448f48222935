//! Scene files (YAML) for the simulator: parsed, and on success turned into
//! a world (geometry, free-space grid). Any panic is a bug.
#![no_main]

use contextflow_sim::scene::{parse, ClassTable};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn classes() -> &'static ClassTable {
    static C: OnceLock<ClassTable> = OnceLock::new();
    C.get_or_init(ClassTable::embedded)
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match parse("fuzz.yaml", text, classes()) {
        Ok(scene) => {
            let _ = scene.world.landmarks();
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});

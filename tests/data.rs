//! Authored data that spans the engine and the simulator: every class the
//! simulator places, confuses or names in a scene is a class of the label
//! ontology. (Read as data: the engine does not depend on the simulator.)

mod common;

use common::*;

fn names_in(node: &marked_yaml::Node, out: &mut Vec<String>) {
    if let Some(m) = node.as_mapping() {
        for (k, v) in m.iter() {
            out.push(k.as_str().to_string());
            if let Some(sim) = v.as_mapping().and_then(|vm| vm.get_sequence("similar")) {
                out.extend(
                    sim.iter()
                        .filter_map(|s| s.as_scalar())
                        .map(|s| s.as_str().to_string()),
                );
            }
        }
    }
}

#[test]
fn every_simulator_class_is_in_the_ontology() {
    let onto = ontology();
    let text = std::fs::read_to_string(root().join("sim/classes.yaml")).expect("class table");
    let node = marked_yaml::parse_yaml(0, &text).expect("YAML");
    let m = node.as_mapping().expect("mapping");
    let mut names = vec![];
    names_in(m.get_node("objects").expect("objects"), &mut names);
    names_in(m.get_node("doors").expect("doors"), &mut names);
    names.extend(
        m.get_sequence("rooms")
            .expect("rooms")
            .iter()
            .filter_map(|s| s.as_scalar())
            .map(|s| s.as_str().to_string()),
    );
    assert!(names.len() > 30);
    for scene in std::fs::read_dir(root().join("sim/scenes")).expect("scenes") {
        let text = std::fs::read_to_string(scene.expect("entry").path()).expect("scene");
        let node = marked_yaml::parse_yaml(0, &text).expect("scene YAML");
        let m = node.as_mapping().expect("mapping");
        for (list, key) in [("rooms", "kind"), ("doors", "kind"), ("objects", "class")] {
            for item in m
                .get_sequence(list)
                .map(|s| s.iter().collect::<Vec<_>>())
                .unwrap_or_default()
            {
                if let Some(v) = item.as_mapping().and_then(|im| im.get_scalar(key)) {
                    names.push(v.as_str().to_string());
                }
            }
        }
    }
    let missing: Vec<&String> = names.iter().filter(|n| onto.lookup(n).is_none()).collect();
    assert!(
        missing.is_empty(),
        "classes missing from contracts/ontology.yaml: {missing:?}"
    );
}

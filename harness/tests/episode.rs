//! Episodes end to end: the paper's sink instruction in its demonstration
//! house, for the alignment layer and the executor-driven baseline.

use contextflow::project::Project;
use contextflow_harness::{run_episode, Agent, EpisodeSpec, Recording};
use contextflow_sim::scene::ClassTable;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn spec(seed: u64) -> EpisodeSpec {
    contextflow_harness::sink_demo_spec(&root(), &ClassTable::embedded(), seed).expect("scene")
}

#[test]
fn sink_episode_is_deterministic_and_traced() {
    let engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let classes = ClassTable::embedded();
    let wf = spec(1).workflow(&engine).expect("instantiates");
    for agent in [Agent::ContextFlow, Agent::ExecDriven] {
        let a = run_episode(&engine, &classes, &spec(1), &wf, agent, None).expect("runs");
        let b = run_episode(&engine, &classes, &spec(1), &wf, agent, None).expect("runs");
        assert_eq!(a.path, b.path, "{agent:?}: same seed, same trajectory");
        assert!(a.metrics.steps > 10);
    }
    // The alignment layer's trace replays with no change under the same rules.
    let buf = std::sync::Arc::new(std::sync::Mutex::new(Vec::<u8>::new()));
    struct W(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
    impl std::io::Write for W {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().expect("lock").extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let recording = Recording {
        out: Box::new(W(buf.clone())),
        meta: serde_json::json!({"scene": "sink_demo", "seed": 2}),
    };
    let out = run_episode(
        &engine,
        &classes,
        &spec(2),
        &wf,
        Agent::ContextFlow,
        Some(recording),
    )
    .expect("runs");
    let text = String::from_utf8(buf.lock().expect("lock").clone()).expect("utf8");
    let t = contextflow::runtime::trace::read(&contextflow::diag::SourceFile::new(
        "episode.jsonl",
        text,
    ))
    .expect("reads");
    // One record per decision; packets that predate an update are not decided on.
    assert!(!t.records.is_empty() && t.records.len() as u32 <= out.metrics.steps);
    let r = contextflow::runtime::replay::replay(&engine, &t, "episode.jsonl").expect("replays");
    assert!(r.changes.is_empty(), "{:?}", r.changes.first());
}

/// An end position that cannot reach the goal has an infinite NE; JSON writes
/// it as `null`, and `merge` must read such a result back.
#[test]
fn results_with_an_unreachable_end_survive_the_json_round_trip() {
    let m = contextflow_sim::metrics::EpisodeMetrics {
        ne: f32::INFINITY,
        success: false,
        end_success: false,
        oracle_success: false,
        spl: 0.0,
        progress: 0.0,
        steps: 29,
        path_length: 1.0,
        reference_length: f32::INFINITY,
        outcome: contextflow_sim::metrics::Outcome::EarlyStop,
    };
    let text = serde_json::to_string(&m).expect("serialises");
    assert!(text.contains(r#""ne":null"#), "{text}");
    let back: contextflow_sim::metrics::EpisodeMetrics =
        serde_json::from_str(&text).expect("reads back");
    assert!(back.ne.is_infinite() && back.reference_length.is_infinite());
    assert_eq!(back.steps, 29);
}

#[test]
fn an_executor_without_a_role_is_refused_with_the_line_to_write() {
    let mut engine = Project::locate(Some(&root())).engine(None).expect("engine");
    let classes = ClassTable::embedded();
    assert!(contextflow_harness::SimPort::new(&engine, &classes).is_ok());
    engine.schema.executors[1].role = None;
    let err = contextflow_harness::SimPort::new(&engine, &classes)
        .err()
        .expect("refused");
    assert!(
        err.contains("executor `local_search` declares no role")
            && err.contains("`local_search: route`"),
        "{err}"
    );
}

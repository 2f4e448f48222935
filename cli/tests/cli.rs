//! The `contextflow` binary end to end: exit codes and pinned output.

use std::path::PathBuf;
use std::process::Command;

/// The workspace root (this crate lives in `cli/`).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("cli/ has a parent")
        .to_path_buf()
}

/// Snapshots live with the engine's, in the workspace's `tests/snapshots/`.
macro_rules! snapshot {
    ($name:expr, $value:expr) => {
        insta::with_settings!({ snapshot_path => root().join("tests/snapshots") }, {
            insta::assert_snapshot!($name, $value);
        })
    };
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(args)
        .current_dir(root())
        .env_remove("CONTEXTFLOW_ROOT")
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_passes_on_everything_shipped() {
    let (code, stdout, _) = run(&["check"]);
    assert_eq!(code, 0, "{stdout}");
    assert!(stdout.contains("0 error(s), 0 warning(s)"), "{stdout}");
    let (code, stdout, _) = run(&["check", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert!(v["diagnostics"].as_array().expect("array").is_empty());
    assert!(v["items"].as_array().expect("array").len() >= 4);
}

#[test]
fn check_fails_on_bad_input_and_names_the_place() {
    let (code, stdout, _) = run(&["check", "tests/fixtures/errors/rules_unreachable.yaml"]);
    assert_eq!(code, 1);
    assert!(
        stdout.contains("tests/fixtures/errors/rules_unreachable.yaml:9:9"),
        "{stdout}"
    );
    let (code, _, stderr) = run(&[
        "table",
        "--rules",
        "tests/fixtures/errors/rules_yaml_syntax.yaml",
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("rules_yaml_syntax.yaml:7:11"), "{stderr}");
    let (code, _, stderr) = run(&["table", "--rules", "no/such/dir"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("does not exist"), "{stderr}");
}

#[test]
fn table_prints_the_compiled_default_table() {
    let (code, stdout, _) = run(&["table"]);
    assert_eq!(code, 0);
    snapshot!("table_default", stdout);
    let (_, json, _) = run(&["table", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v["rows"].as_array().expect("rows").len(), 19);
}

#[test]
fn decide_explains_one_decision() {
    let args = [
        "decide",
        "--workflow",
        "tests/fixtures/decide/sink_c3_active.cf",
        "--evidence",
        "contracts/examples/evidence/sink_search_in_view.json",
    ];
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "{stderr}");
    snapshot!("decide_sink_c3", stdout);
    let mut json_args = args.to_vec();
    json_args.push("--json");
    let (_, json, _) = run(&json_args);
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v["fired"], "stage_lock");
    assert_eq!(v["update"]["kind"], "promote");
    let tried = v["rows_tried"].as_array().expect("rows tried");
    assert_eq!(tried.len(), 11);
    assert!(tried[..10]
        .iter()
        .all(|r| r["matched"] == false && !r["failed"].as_array().unwrap().is_empty()));
}

#[test]
fn embedded_defaults_work_outside_the_project() {
    let dir = std::env::temp_dir();
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["table"])
        .current_dir(&dir)
        .env_remove("CONTEXTFLOW_ROOT")
        .output()
        .expect("runs");
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("decision table `default`"));
}

#[test]
fn replay_gates_a_rule_edit_with_its_exit_code_and_a_side_by_side_report() {
    let scratch = tempfile::Builder::new()
        .prefix("contextflow-cli-replay-")
        .tempdir()
        .expect("temp dir");
    let dir = scratch.path();
    let trace_path = dir.join("stage_lock.jsonl");
    let (code, out, err) = run(&[
        "follow",
        "tests/fixtures/runtime/stage_lock.json",
        "--trace",
        trace_path.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let rules = std::fs::read_to_string(root().join("rules/default.yaml")).unwrap();
    let edited = rules.replacen(
        "    update: { promote: supported }",
        "    update: continue",
        1,
    );
    assert_ne!(rules, edited);
    let rules_path = dir.join("edited.yaml");
    std::fs::write(&rules_path, edited).unwrap();
    let (code, stdout, _) = run(&[
        "replay",
        trace_path.to_str().unwrap(),
        "--rules",
        rules_path.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 1, "a changed decision fails the gate");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    let changes = report["changes"].as_array().unwrap();
    assert_eq!(changes.len(), 2, "{stdout}");
    for c in changes {
        assert_eq!(c["old_update"]["kind"], "promote");
        assert_eq!(c["new_update"]["kind"], "continue");
    }
    // Unedited rules pass the gate.
    let (code, stdout, _) = run(&["replay", trace_path.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}");
    // And the side-by-side text form names both rows.
    let (_, text, _) = run(&[
        "replay",
        trace_path.to_str().unwrap(),
        "--rules",
        rules_path.to_str().unwrap(),
    ]);
    snapshot!("replay_edited_stage_lock", text);
}

#[test]
fn the_live_board_reads_the_trace_as_it_is_written() {
    // The live board reads the records through the trace reader: a record
    // leaves out what the one before said, and the board must carry it on.
    let (code, stdout, stderr) = run(&["run", "--demo", "--board"]);
    assert_eq!(code, 0, "{stderr}");
    let frames = stdout.matches(&"-".repeat(72)).count();
    assert!(
        frames >= 3,
        "one frame per update expected, got {frames}:\n{stdout}"
    );
    assert!(stdout.contains("promote"), "{stdout}");
    // Each frame shows the stage belief, a probability per stage.
    let belief = stdout
        .lines()
        .find(|l| l.starts_with("Belief"))
        .unwrap_or_else(|| panic!("no belief row:\n{stdout}"));
    let sum: f64 = belief
        .split_whitespace()
        .filter_map(|w| w.parse::<f64>().ok())
        .sum();
    assert!((sum - 1.0).abs() < 0.05, "{belief}");
}

//! `contextflow serve` end to end: a real server process, real clients over
//! its standard input and over TCP on loopback, and hot reload of a rule
//! file while a session runs.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{project_in, root};

macro_rules! snapshot {
    ($name:expr, $value:expr) => {
        insta::with_settings!({ snapshot_path => root().join("tests/snapshots") }, {
            insta::assert_snapshot!($name, $value);
        })
    };
}

/// A server on stdio: one message out, replies (and events) in.
struct Stdio_ {
    child: Child,
    input: ChildStdin,
    output: BufReader<ChildStdout>,
    next_id: u64,
    /// Event lines (reloads) received so far.
    events: Vec<Value>,
}

impl Stdio_ {
    fn start(args: &[&str]) -> Stdio_ {
        let mut child = Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .arg("serve")
            .args(args)
            .current_dir(root())
            .env_remove("CONTEXTFLOW_ROOT")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serve starts");
        let input = child.stdin.take().expect("stdin");
        let output = BufReader::new(child.stdout.take().expect("stdout"));
        Stdio_ {
            child,
            input,
            output,
            next_id: 0,
            events: vec![],
        }
    }

    fn send_line(&mut self, line: &str) -> Value {
        self.input.write_all(line.as_bytes()).expect("write");
        self.input.write_all(b"\n").expect("write");
        self.input.flush().expect("flush");
        loop {
            let mut reply = String::new();
            let n = self.output.read_line(&mut reply).expect("read");
            assert!(n > 0, "the server closed its output after `{line}`");
            let v: Value = serde_json::from_str(&reply).expect("every line is JSON");
            if v.get("event").is_some() {
                self.events.push(v);
            } else {
                return v;
            }
        }
    }

    /// Sends `msg` with the next id and returns the reply, checking it
    /// answers this message.
    fn send(&mut self, mut msg: Value) -> Value {
        self.next_id += 1;
        msg["id"] = json!(self.next_id);
        let reply = self.send_line(&msg.to_string());
        assert_eq!(reply["id"], json!(self.next_id), "{reply}");
        reply
    }

    /// Closes stdin and returns what the server wrote on stderr.
    fn finish(self) -> String {
        drop(self.input);
        let out = self.child.wait_with_output().expect("server exits");
        assert!(out.status.success(), "serve exited with {}", out.status);
        String::from_utf8_lossy(&out.stderr).into_owned()
    }
}

/// A fixture sequence: its workflow path (relative to the workspace root,
/// as the server confines paths to its folders) and its (step, packet) pairs.
fn sequence(name: &str) -> (String, Vec<(u64, Value)>) {
    let path = root().join("tests/fixtures/runtime").join(name);
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture"))
        .expect("fixture is JSON");
    let wf = path
        .parent()
        .expect("dir")
        .join(v["workflow"].as_str().expect("workflow"));
    let wf = wf.canonicalize().expect("workflow exists");
    let wf = wf
        .strip_prefix(root().canonicalize().expect("root"))
        .expect("the fixture is inside the workspace")
        .to_path_buf();
    let packets = v["packets"]
        .as_array()
        .expect("packets")
        .iter()
        .map(|p| (p["step"].as_u64().expect("step"), p["packet"].clone()))
        .collect();
    (wf.display().to_string(), packets)
}

/// One decision as the tests compare them: step, fired row, update.
type Decided = (u64, String, Value);

/// A fixture to run: workflow path, packets by step, the decisions `follow` takes.
type Fixture = (String, Vec<(u64, Value)>, Vec<Decided>);

/// `contextflow follow --json` on a fixture.
fn follow(name: &str, root_arg: Option<&Path>) -> Vec<Decided> {
    let fixture = root().join("tests/fixtures/runtime").join(name);
    let mut args: Vec<&std::ffi::OsStr> = vec![];
    if let Some(r) = root_arg {
        args.extend(["--root".as_ref(), r.as_os_str()]);
    }
    args.extend(["follow".as_ref(), "--json".as_ref(), fixture.as_os_str()]);
    let rows = common::json_of(&args);
    rows.as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            (
                r["step"].as_u64().expect("step"),
                r["fired"].as_str().unwrap_or("-").to_string(),
                r["update"].clone(),
            )
        })
        .collect()
}

const FIXTURES: [&str; 5] = [
    "normal_progress.json",
    "stage_lock.json",
    "unsupported_handoff.json",
    "executor_context_mismatch.json",
    "over_scoped_repair.json",
];

#[test]
fn serve_decides_each_fixture_as_follow_does() {
    let mut s = Stdio_::start(&[]);
    for name in FIXTURES {
        let (wf, packets) = sequence(name);
        let open = s.send(json!({"op": "open", "session": name, "workflow": wf}));
        assert_eq!(open["ok"], json!(true), "{open}");
        assert_eq!(open["port"][0]["call"], json!("start"), "{open}");
        let mut got = vec![];
        for (step, packet) in packets {
            let r =
                s.send(json!({"op": "decide", "session": name, "step": step, "packet": packet}));
            assert_eq!(r["ok"], json!(true), "{r}");
            if r["decided"] == json!(true) {
                got.push((
                    step,
                    r["row"].as_str().unwrap_or("-").to_string(),
                    r["update"].clone(),
                ));
            }
        }
        assert_eq!(got, follow(name, None), "{name}");
        let closed = s.send(json!({"op": "close", "session": name}));
        assert_eq!(closed["decisions"], json!(got.len()), "{closed}");
    }
    s.finish();
}

#[test]
fn bad_messages_get_located_errors_and_the_connection_goes_on() {
    let mut s = Stdio_::start(&["--max-message", "4096"]);
    let (wf, packets) = sequence("normal_progress.json");
    let open = s.send(json!({"op": "open", "workflow": wf}));
    assert_eq!(open["session"], json!("s1"));
    let long = format!("{{\"op\":\"status\",\"pad\":\"{}\"}}", "x".repeat(5000));
    let bad = [
        "not json".to_string(),
        r#"{"op":"decide","session":"s1","step":1,"packet":{"region":"kitchn"}}"#.into(),
        r#"{"op":"decide","session":"s1","step":1,"packet":{"progress":"far"}}"#.into(),
        r#"{"op":"decide","session":"s1","step":1}"#.into(),
        r#"{"op":"decide","session":"s2","step":1,"packet":{}}"#.into(),
        r#"{"op":"step","session":"s1","step":1,"observation":{}}"#.into(),
        r#"{"op":"opne"}"#.into(),
        r#"{"op":"open","workflow":"a.cf","instruction":"walk"}"#.into(),
        r#"{"op":"open","contracts":"workflow w {\n stage A { goal: \"x\" carrier: nobody }\n}"}"#.into(),
        r#"{"op":"open","instruction":"walk to the sink","mode":"observations"}"#.into(),
        r#"{"op":"step","session":"s2","step":0,"observation":{"detections":[{"label":"snik","distance":1,"confidence":0.9}]}}"#.into(),
        r#"{"op":"step","session":"s2","step":0,"observation":{},"report":{"status":"done"}}"#.into(),
        r#"{"op":"close","session":"s1","step":3}"#.into(),
        long,
        "[1,2]".into(),
    ];
    let mut rendered = String::new();
    for (i, msg) in bad.iter().enumerate() {
        let r = s.send_line(msg);
        if r["ok"] == json!(true) {
            // The observations session opened for the next messages.
            assert_eq!(r["op"], json!("open"), "{r}");
            continue;
        }
        // Located in the message, or in the contract text it carries.
        let file = r["error"]["file"].as_str().unwrap_or_default();
        if file.contains("(contracts)") {
            assert!(
                file.contains(&format!("message {}", i + 2)),
                "message {i}: {r}"
            );
        } else {
            assert_eq!(r["error"]["line"], json!(i + 2), "message {i}: {r}");
        }
        assert!(r["error"]["column"].as_u64().is_some_and(|c| c >= 1), "{r}");
        rendered.push_str(&format!("# {}\n", &msg[..msg.len().min(100)]));
        rendered.push_str(r["error"]["rendered"].as_str().expect("rendered"));
    }
    // The connection and the session are intact: the sequence decides as
    // it does on its own.
    let mut rows = vec![];
    for (step, packet) in packets {
        let r = s.send(json!({"op": "decide", "session": "s1", "step": step, "packet": packet}));
        if r["decided"] == json!(true) {
            rows.push((
                step,
                r["row"].as_str().unwrap_or("-").to_string(),
                r["update"].clone(),
            ));
        }
    }
    assert_eq!(rows, follow("normal_progress.json", None));
    s.finish();
    snapshot!(
        "serve_bad_messages",
        rendered.replace(&root().display().to_string(), "<root>")
    );
}

#[test]
fn an_observations_session_runs_the_monitor_and_names_the_port_calls() {
    let mut s = Stdio_::start(&[]);
    let open = s.send(json!({
        "op": "open", "mode": "observations", "latency": 1, "explain": true,
        "instruction": "Walk out of the bedroom into the hallway and stop at the sink in the bathroom."
    }));
    assert_eq!(open["ok"], json!(true), "{open}");
    let first = &open["port"][0];
    assert_eq!(first["call"], json!("start"), "{open}");
    assert_eq!(first["stage"], open["stages"][0]["id"], "{open}");
    let id = open["session"].clone();
    let mut decided = 0;
    let mut seen_rows = vec![];
    for step in 0..12 {
        let region = if step < 6 { "bedroom" } else { "hallway" };
        let r = s.send(json!({
            "op": "step", "session": id, "step": step,
            "observation": {"region": region, "detections": [{"label": "door", "distance": 1.5, "bearing": 0, "confidence": 0.9}]},
            "report": {"status": "running", "progress": step as f64 / 12.0, "confidence": 0.8}
        }));
        assert_eq!(r["ok"], json!(true), "{r}");
        // One step of latency: nothing is decided on the first step (nor
        // on a packet that predates the last plan change).
        if step == 0 {
            assert_eq!(r["decided"], json!(false), "{r}");
        }
        if r["decided"] == json!(true) {
            decided += 1;
            assert!(
                r["explanation"].as_str().is_some_and(|e| !e.is_empty()),
                "{r}"
            );
            seen_rows.push(r["row"].as_str().unwrap_or("-").to_string());
        }
    }
    assert!(decided >= 8, "{decided} decisions in 12 steps");
    // Leaving the bedroom hands the exit stage on.
    assert!(
        seen_rows.iter().any(|r| r.contains("handoff")),
        "{seen_rows:?}"
    );
    s.finish();
}

/// A project of one's own: the shipped grammar, contracts and rules copied
/// into a temporary folder.
fn project_copy(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contextflow-serve-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    project_in(&dir)
}

/// Asks `status` until the server has seen `n` reload events.
fn wait_for_reloads(s: &mut Stdio_, n: usize) -> Value {
    let deadline = Instant::now() + Duration::from_secs(20);
    while s.events.len() < n {
        assert!(
            Instant::now() < deadline,
            "no reload event after 20 s: {:?}",
            s.events
        );
        std::thread::sleep(Duration::from_millis(20));
        s.send(json!({"op": "status"}));
    }
    s.events[n - 1].clone()
}

#[test]
fn watch_swaps_an_edited_row_in_between_decisions_and_keeps_it_through_a_broken_edit() {
    let dir = project_copy("watch");
    let rules = dir.join("rules/default.yaml");
    let original = std::fs::read_to_string(&rules).expect("rules");
    let root_arg = dir.display().to_string();
    let traces = dir.join("traces");
    let workspace = root().display().to_string();
    let mut s = Stdio_::start(&[
        "--root",
        &root_arg,
        "--allow",
        &workspace,
        "--trace-dir",
        &traces.display().to_string(),
        "--watch",
        "--poll-ms",
        "20",
    ]);
    let (wf, packets) = sequence("normal_progress.json");
    let trace = traces.join("session.jsonl");
    let open =
        s.send(json!({"op": "open", "session": "run", "workflow": wf, "trace": "session.jsonl"}));
    assert_eq!(open["ok"], json!(true), "{open}");
    let digest_before = open["rules"].clone();
    let mut replies = vec![];
    let mut packets = packets.into_iter();
    // Up to the first handoff, with the shipped rules.
    for (step, packet) in packets.by_ref() {
        let r = s.send(json!({"op": "decide", "session": "run", "step": step, "packet": packet}));
        let handoff = r["row"] == json!("handoff");
        replies.push(r);
        if handoff {
            break;
        }
    }
    // The edit: the same row under another name.
    std::fs::write(
        &rules,
        original.replace("  - id: handoff\n", "  - id: handoff_edited\n"),
    )
    .expect("edit");
    let event = wait_for_reloads(&mut s, 1);
    assert_eq!(event["outcome"], json!("swapped"), "{event}");
    assert_ne!(event["rules"], digest_before, "{event}");
    // Then a broken edit: reported, located, and the edited table stays.
    std::fs::write(
        &rules,
        original.replace("hit_policy: first", "hit_policy: [first"),
    )
    .expect("break");
    let refused = wait_for_reloads(&mut s, 2);
    assert_eq!(refused["outcome"], json!("refused"), "{refused}");
    let rendered = refused["rendered"].as_str().expect("rendered");
    assert!(rendered.contains("default.yaml:"), "{rendered}");
    for (step, packet) in packets {
        replies.push(
            s.send(json!({"op": "decide", "session": "run", "step": step, "packet": packet})),
        );
    }
    let closed = s.send(json!({"op": "close", "session": "run"}));
    // No packet was dropped: every one was decided and traced.
    let decided: Vec<Decided> = replies
        .iter()
        .filter(|r| r["decided"] == json!(true))
        .map(|r| {
            (
                r["step"].as_u64().expect("step"),
                r["row"].as_str().unwrap_or("-").to_string(),
                r["update"].clone(),
            )
        })
        .collect();
    assert_eq!(closed["traced"], json!(decided.len()), "{closed}");
    let expected: Vec<Decided> = follow("normal_progress.json", None)
        .into_iter()
        .map(|(step, row, update)| {
            let row = if row == "handoff" && step > 6 {
                "handoff_edited".into()
            } else {
                row
            };
            (step, row, update)
        })
        .collect();
    assert_eq!(decided, expected);
    s.finish();
    // Replay reads the trace whose rule set changed midway: with the edited
    // rules, only the first segment's handoff decides differently.
    std::fs::write(
        &rules,
        original.replace("  - id: handoff\n", "  - id: handoff_edited\n"),
    )
    .expect("edit");
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["--root", &root_arg, "replay", "--json"])
        .arg(&trace)
        .output()
        .expect("replay runs");
    let report: Value = serde_json::from_slice(&out.stdout).expect("replay json");
    let segments = report["segments"].as_array().expect("segments");
    assert_eq!(segments.len(), 2, "{report}");
    assert_eq!(segments[0]["digest"], digest_before, "{report}");
    assert_eq!(segments[0]["changed"], json!(1), "{report}");
    assert_eq!(segments[1]["changed"], json!(0), "{report}");
    assert_eq!(segments[1]["replayed_with"], json!(true), "{report}");
    assert_eq!(report["changed"], json!(1), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn watch_needs_something_on_disk() {
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--watch"])
        .current_dir(std::env::temp_dir())
        .env_remove("CONTEXTFLOW_ROOT")
        .stdin(Stdio::null())
        .output()
        .expect("serve runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nothing to watch"), "{err}");
}

#[test]
fn listen_refuses_an_address_beyond_loopback() {
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--listen", "0.0.0.0:0", "--no-auth"])
        .stdin(Stdio::null())
        .output()
        .expect("serve runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a loopback address"), "{err}");
}

/// Kills the server when the test ends, however it ends.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_hundred_tcp_sessions_of_a_thousand_packets_lose_and_reorder_nothing() {
    const CLIENTS: usize = 100;
    const PACKETS: usize = 1_000;
    let token_dir = tempfile::tempdir().expect("tmp");
    let token_file = token_dir.path().join("token");
    let mut child = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--listen", "127.0.0.1:0", "--token-file"])
        .arg(&token_file)
        .current_dir(root())
        .env_remove("CONTEXTFLOW_ROOT")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("serve starts");
    let listening = common::listening(&mut child);
    let server = Killed(child);
    let address = listening["address"].as_str().expect("address").to_string();
    let token = std::fs::read_to_string(&token_file).expect("token written");
    let token = std::sync::Arc::new(token.trim().to_string());
    let fixtures: Vec<Fixture> = FIXTURES
        .iter()
        .map(|n| {
            let (wf, packets) = sequence(n);
            (wf, packets, follow(n, None))
        })
        .collect();
    let fixtures = std::sync::Arc::new(fixtures);
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let address = address.clone();
            let fixtures = fixtures.clone();
            let token = token.clone();
            std::thread::spawn(move || {
                let stream = std::net::TcpStream::connect(&address).expect("connect");
                stream.set_nodelay(true).expect("nodelay");
                let mut reader = BufReader::new(stream.try_clone().expect("clone"));
                let mut writer = stream;
                let mut id = 0u64;
                let mut send = |msg: &mut Value| -> Value {
                    id += 1;
                    msg["id"] = json!(id);
                    writer.write_all(format!("{msg}\n").as_bytes()).expect("write");
                    let mut line = String::new();
                    reader.read_line(&mut line).expect("read");
                    let r: Value = serde_json::from_str(&line).expect("json reply");
                    // Nothing lost or reordered: each reply answers the
                    // message just sent.
                    assert_eq!(r["id"], json!(id), "{r}");
                    assert_eq!(r["ok"], json!(true), "{r}");
                    r
                };
                send(&mut json!({"op": "hello", "token": *token}));
                let mut sent = 0;
                let mut round = 0;
                while sent < PACKETS {
                    let (wf, packets, expected) = &fixtures[(c + round) % fixtures.len()];
                    let session = format!("c{c}r{round}");
                    send(&mut json!({"op": "open", "session": session, "workflow": wf}));
                    let mut got = vec![];
                    for (step, packet) in packets {
                        if sent == PACKETS {
                            break;
                        }
                        let r = send(&mut json!({"op": "decide", "session": session, "step": step, "packet": packet}));
                        sent += 1;
                        if r["decided"] == json!(true) {
                            got.push((*step, r["row"].as_str().unwrap_or("-").to_string(), r["update"].clone()));
                        }
                    }
                    assert_eq!(got[..], expected[..got.len()], "client {c} round {round}");
                    send(&mut json!({"op": "close", "session": session}));
                    round += 1;
                }
                sent
            })
        })
        .collect();
    let total: usize = clients.into_iter().map(|t| t.join().expect("client")).sum();
    assert_eq!(total, CLIENTS * PACKETS);
    drop(server);
}

#[test]
fn mutated_messages_each_get_one_reply_and_never_stop_the_server() {
    let (wf, packets) = sequence("normal_progress.json");
    let valid: Vec<String> = std::iter::once(json!({"op": "open", "session": "m", "workflow": wf}))
        .chain(
            packets
                .iter()
                .map(|(step, p)| json!({"op": "decide", "session": "m", "step": step, "packet": p})),
        )
        .chain([
            json!({"op": "open", "session": "o", "mode": "observations", "instruction": "walk to the sink"}),
            json!({"op": "step", "session": "o", "step": 1, "observation": {"region": "hallway", "detections": [{"label": "sink", "distance": 2, "confidence": 0.8}]}, "report": {"status": "running"}}),
            json!({"op": "status"}),
            json!({"op": "close", "session": "m"}),
        ])
        .map(|v| v.to_string())
        .collect();
    // A fixed-seed generator: the same mutations every run.
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut s = Stdio_::start(&["--max-message", "65536"]);
    let mut ok = 0;
    for i in 0..1_500 {
        let base = valid[(next() as usize) % valid.len()].as_bytes().to_vec();
        let mut m = base.clone();
        match next() % 5 {
            0 => {
                let at = next() as usize % m.len();
                m.truncate(at);
            }
            1 => {
                for _ in 0..1 + next() % 4 {
                    let at = next() as usize % m.len();
                    let alphabet = b" {}[]\",:0-9aez\\";
                    m[at] = alphabet[next() as usize % alphabet.len()];
                }
            }
            2 => {
                let at = next() as usize % m.len();
                let from = next() as usize % base.len();
                let len = (next() as usize % 40).min(base.len() - from);
                m.splice(at..at, base[from..from + len].iter().copied());
            }
            3 => {
                let at = next() as usize % m.len();
                m.insert(at, (next() % 256) as u8);
            }
            _ => {}
        }
        // One message per line: a newline inside it would make two.
        m.retain(|b| *b != b'\n' && *b != b'\r');
        let line = String::from_utf8_lossy(&m).into_owned();
        if line.trim().is_empty() {
            continue;
        }
        let r = s.send_line(&line);
        assert!(r["ok"].is_boolean(), "message {i}: {r}");
        if r["ok"] == json!(true) {
            ok += 1;
        } else {
            assert!(
                r["error"]["line"].as_u64().is_some() || r["error"]["file"].is_string(),
                "{r}"
            );
        }
    }
    assert!(ok > 100, "some mutations stay valid ({ok})");
    s.finish();
}

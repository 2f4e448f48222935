//! `contextflow serve` tried as an attacker would: files out of its folders,
//! traces over existing files, clients without the token, a thousand idle
//! connections, a line trickled for ever, a client that never reads, and a
//! `kill -9` in the middle of sessions. Every case runs the real server
//! process and talks to it over its real transports.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::root;

/// Kills the server when the test ends, however it ends.
struct Server {
    child: Child,
    /// Where it listens: a TCP address or a socket path.
    at: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    /// Starts `serve ARGS` in `dir` and waits for its listening line.
    fn start(dir: &Path, args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .arg("serve")
            .args(args)
            .current_dir(dir)
            .env_remove("CONTEXTFLOW_ROOT")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serve starts");
        let v = common::listening(&mut child);
        let at = v["address"]
            .as_str()
            .or(v["socket"].as_str())
            .expect("where it listens")
            .to_string();
        Server { child, at }
    }

    /// What the server wrote on standard error, once it is killed.
    fn stderr(&mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        err
    }
}

/// One client: messages out, one reply line each back.
struct Client<S: Read + Write> {
    reader: BufReader<S>,
    writer: S,
}

/// A connected stream a client reads and writes through two handles.
trait Stream: Read + Write + Sized {
    fn twin(&self) -> Self;
    fn patient(&self);
}

macro_rules! stream {
    ($t:ty) => {
        impl Stream for $t {
            fn twin(&self) -> Self {
                self.try_clone().expect("clone")
            }
            fn patient(&self) {
                self.set_read_timeout(Some(Duration::from_secs(30)))
                    .expect("timeout");
            }
        }
    };
}
stream!(TcpStream);
stream!(UnixStream);

impl<S: Stream> Client<S> {
    fn over(s: S) -> Self {
        s.patient();
        Client {
            reader: BufReader::new(s.twin()),
            writer: s,
        }
    }
}

impl Client<TcpStream> {
    fn tcp(address: &str) -> Self {
        Client::over(TcpStream::connect(address).expect("connect"))
    }
}

impl Client<UnixStream> {
    fn unix(path: &str) -> Self {
        Client::over(UnixStream::connect(path).expect("connect"))
    }
}

impl<S: Read + Write> Client<S> {
    fn send(&mut self, msg: &Value) -> Value {
        self.writer
            .write_all(format!("{msg}\n").as_bytes())
            .expect("write");
        self.reply().expect("a reply")
    }

    /// The next line, or `None` once the server has closed the connection.
    fn reply(&mut self) -> Option<Value> {
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) | Err(_) => None,
            Ok(_) => Some(serde_json::from_str(&line).expect("every line is JSON")),
        }
    }
}

/// A project of one's own in `dir/project`.
fn project_in(dir: &Path) -> PathBuf {
    common::project_in(&dir.join("project"))
}

/// Every file under `dir`, with its bytes (links read as their target).
fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir") {
            let p = e.expect("entry").path();
            let meta = std::fs::symlink_metadata(&p).expect("meta");
            if meta.is_dir() {
                stack.push(p);
            } else if meta.file_type().is_symlink() {
                out.push((
                    p.clone(),
                    std::fs::read_link(&p)
                        .expect("link")
                        .into_os_string()
                        .into_encoded_bytes(),
                ));
            } else {
                out.push((p.clone(), std::fs::read(&p).expect("read")));
            }
        }
    }
    out.sort();
    out
}

const SECRET: &str = "SECRET-FIRST-LINE do not show";

#[test]
fn path_attacks_are_refused_located_and_leave_every_file_untouched() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path();
    let project = project_in(dir);
    let traces = dir.join("traces");
    std::fs::create_dir_all(&traces).expect("mkdir");
    std::fs::write(dir.join("secret.cf"), format!("{SECRET}\nstage X {{}}\n")).expect("write");
    std::os::unix::fs::symlink("../../secret.cf", project.join("contracts/link.cf")).expect("link");
    std::os::unix::fs::symlink(dir, project.join("contracts/up")).expect("link");
    std::fs::write(traces.join("existing.jsonl"), "KEEP").expect("write");
    std::fs::write(dir.join("victim"), "KEEP").expect("write");
    std::os::unix::fs::symlink(dir.join("victim"), traces.join("planted.jsonl")).expect("link");
    let before = contents(dir);

    let mut server = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--root"])
        .arg(&project)
        .arg("--trace-dir")
        .arg(&traces)
        .current_dir(dir)
        .env_remove("CONTEXTFLOW_ROOT")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("serve starts");
    let mut input = server.stdin.take().expect("stdin");
    let mut output = BufReader::new(server.stdout.take().expect("stdout"));
    let good = "contracts/examples/sink_trace.cf";
    let abs_inside = project.join(good).display().to_string();
    let long_name = format!("{}.cf", "a".repeat(300));
    let long_path = format!("{}x.cf", "a/".repeat(600));
    let long_trace = format!("{}.jsonl", "t".repeat(300));
    let mut attacks: Vec<(&str, Value)> = vec![
        ("absolute path", json!({"workflow": "/etc/passwd"})),
        (
            "absolute path into the project",
            json!({"workflow": abs_inside}),
        ),
        ("climbing out", json!({"workflow": "../secret.cf"})),
        (
            "climbing out from inside",
            json!({"workflow": "contracts/../../secret.cf"}),
        ),
        (
            "symbolic link to a file outside",
            json!({"workflow": "contracts/link.cf"}),
        ),
        (
            "symbolic link to a folder outside",
            json!({"workflow": "contracts/up/secret.cf"}),
        ),
        ("NUL byte", json!({"workflow": format!("{good}\u{0}.cf")})),
        ("very long name", json!({"workflow": long_name})),
        ("very long path", json!({"workflow": long_path})),
        (
            "not a contract file",
            json!({"workflow": "rules/default.yaml"}),
        ),
        ("missing file", json!({"workflow": "contracts/none.cf"})),
    ];
    // The same attacks on the trace's name, with a contract that opens.
    let trace_attacks: [(&str, &str); 9] = [
        ("trace: absolute path", "/tmp/x.jsonl"),
        ("trace: climbing out", "../x.jsonl"),
        ("trace: a path", "sub/x.jsonl"),
        ("trace: existing file", "existing.jsonl"),
        ("trace: planted symbolic link", "planted.jsonl"),
        ("trace: over the README", "README.md"),
        ("trace: NUL byte", "x\u{0}.jsonl"),
        ("trace: very long name", &long_trace),
        ("trace: hidden name", ".x.jsonl"),
    ];
    attacks.extend(
        trace_attacks
            .iter()
            .map(|(what, name)| (*what, json!({"workflow": good, "trace": name}))),
    );
    let mut table = String::from("| attack | code | reply |\n|---|---|---|\n");
    // One message out, its reply line in (and as JSON).
    let mut exchange = |msg: &Value| -> (String, Value) {
        input
            .write_all(format!("{msg}\n").as_bytes())
            .expect("write");
        input.flush().expect("flush");
        let mut line = String::new();
        output.read_line(&mut line).expect("reply");
        let r = serde_json::from_str(&line).expect("json");
        (line, r)
    };
    for (i, (what, fields)) in attacks.iter().enumerate() {
        let mut msg = json!({"id": i, "op": "open"});
        for (k, v) in fields.as_object().expect("object") {
            msg[k] = v.clone();
        }
        let (line, r) = exchange(&msg);
        assert_eq!(r["ok"], json!(false), "{what}: {r}");
        assert_eq!(r["error"]["code"], json!("refused"), "{what}: {r}");
        assert_eq!(
            r["error"]["line"],
            json!(i + 1),
            "{what}: located at its message: {r}"
        );
        assert!(
            !line.contains("SECRET") && !line.contains("root:"),
            "{what} quoted a file: {line}"
        );
        assert!(
            !line.contains(&dir.display().to_string()) || what.contains("absolute"),
            "{what}: the reply names the server's folders: {line}"
        );
        table.push_str(&format!(
            "| {what} | {} | {} |\n",
            r["error"]["code"].as_str().unwrap_or("?"),
            r["error"]["message"].as_str().unwrap_or("?")
        ));
    }
    // What is allowed still works: a contract in the project, a new trace.
    let ok = json!({"id": "ok", "op": "open", "workflow": good, "trace": "new.jsonl"});
    let (_, r) = exchange(&ok);
    assert_eq!(r["ok"], json!(true), "{r}");
    drop(input);
    assert!(server.wait().expect("exit").success());
    let after: Vec<_> = contents(dir)
        .into_iter()
        .filter(|(p, _)| p != &traces.join("new.jsonl"))
        .collect();
    assert_eq!(before, after, "a refused request changed a file");
    assert!(traces.join("new.jsonl").is_file());
    insta::with_settings!({ snapshot_path => root().join("tests/snapshots") }, {
        insta::assert_snapshot!("serve_path_attacks", table);
    });
}

#[test]
fn tcp_clients_need_the_token_in_a_first_hello() {
    let tmp = tempfile::tempdir().expect("tmp");
    let token_file = tmp.path().join("token");
    let tf = token_file.display().to_string();
    let server = Server::start(&root(), &["--listen", "127.0.0.1:0", "--token-file", &tf]);
    let mode = std::fs::metadata(&token_file)
        .expect("token made")
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o600);
    let token = std::fs::read_to_string(&token_file).expect("token");
    let token = token.trim();

    let cases = [
        ("no hello", json!({"id": 1, "op": "status"})),
        ("hello without a token", json!({"id": 1, "op": "hello"})),
        (
            "a wrong token",
            json!({"id": 1, "op": "hello", "token": "0".repeat(64)}),
        ),
        (
            "the token cut short",
            json!({"id": 1, "op": "hello", "token": &token[..63]}),
        ),
        ("not JSON", json!("status")),
    ];
    for (what, msg) in cases {
        let mut c = Client::tcp(&server.at);
        let r = c.send(&msg);
        assert_eq!(r["ok"], json!(false), "{what}: {r}");
        assert_eq!(r["error"]["code"], json!("unauthenticated"), "{what}: {r}");
        assert!(
            !r.to_string().contains("rules"),
            "{what}: told more than no: {r}"
        );
        assert!(c.reply().is_none(), "{what}: the connection stays open");
    }
    let mut c = Client::tcp(&server.at);
    let hello = c.send(&json!({"id": 1, "op": "hello", "token": token}));
    assert_eq!(hello["ok"], json!(true), "{hello}");
    let status = c.send(&json!({"id": 2, "op": "status"}));
    assert_eq!(status["ok"], json!(true), "{status}");
    let again = c.send(&json!({"id": 3, "op": "hello"}));
    assert_eq!(
        again["ok"],
        json!(true),
        "a second hello is harmless: {again}"
    );
    // A new connection that says nothing is closed at the hello deadline.
    drop(server);
    let server = Server::start(
        &root(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            &tf,
            "--hello-timeout-ms",
            "200",
        ],
    );
    let mut quiet = Client::tcp(&server.at);
    let closed = quiet.reply().expect("a closing event");
    assert_eq!(closed["reason"], json!("no-hello"), "{closed}");
    assert!(quiet.reply().is_none());
}

#[test]
fn tcp_without_a_token_choice_and_a_token_others_can_read_are_refused_at_start() {
    let tmp = tempfile::tempdir().expect("tmp");
    let open = tmp.path().join("open-token");
    std::fs::write(&open, "x".repeat(64)).expect("write");
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let cases: [(&[&str], &str); 3] = [
        (&["--listen", "127.0.0.1:0"], "needs `--token-file FILE`"),
        (
            &[
                "--listen",
                "127.0.0.1:0",
                "--token-file",
                open.to_str().expect("utf-8"),
            ],
            "chmod 600",
        ),
        (
            &["--listen", "10.0.0.1:0", "--no-auth"],
            "not a loopback address",
        ),
    ];
    for (args, says) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
            .arg("serve")
            .args(args)
            .current_dir(root())
            .stdin(Stdio::null())
            .output()
            .expect("serve runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // --no-auth works, and says what it gives up.
    let mut server = Server::start(&root(), &["--listen", "127.0.0.1:0", "--no-auth"]);
    let mut c = Client::tcp(&server.at);
    assert_eq!(c.send(&json!({"op": "status"}))["ok"], json!(true));
    assert!(server.stderr().contains("warning: --no-auth"));
}

#[test]
fn the_unix_socket_is_private_serves_and_never_replaces_a_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = tmp.path().join("cf.sock");
    let p = path.display().to_string();
    let server = Server::start(&root(), &["--socket", &p]);
    let mode = std::fs::symlink_metadata(&path)
        .expect("socket")
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o600, "mode {mode:o}");
    let mut c = Client::unix(&server.at);
    let open =
        c.send(&json!({"id": 1, "op": "open", "workflow": "contracts/examples/sink_trace.cf"}));
    assert_eq!(open["ok"], json!(true), "{open}");
    // A second server on a live socket is refused.
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--socket", &p])
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("serve runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already listens"));
    // Killed, its socket is stale: the next server takes the path over.
    drop(c);
    drop(server);
    let server = Server::start(&root(), &["--socket", &p]);
    let mut c = Client::unix(&server.at);
    assert_eq!(c.send(&json!({"op": "status"}))["ok"], json!(true));
    drop(server);
    // A plain file at the path is never replaced.
    let file = tmp.path().join("plain");
    std::fs::write(&file, "KEEP").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--socket"])
        .arg(&file)
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("serve runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not a socket"));
    assert_eq!(std::fs::read_to_string(&file).expect("read"), "KEEP");
}

/// A fixture's workflow (relative to the workspace) and packets.
fn fixture(name: &str) -> (String, Vec<Value>) {
    let path = root().join("tests/fixtures/runtime").join(name);
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture")).expect("json");
    let wf = path
        .parent()
        .expect("dir")
        .join(v["workflow"].as_str().expect("workflow"))
        .canonicalize()
        .expect("workflow exists");
    let wf = wf
        .strip_prefix(root().canonicalize().expect("root"))
        .expect("inside the workspace")
        .to_path_buf();
    let packets = v["packets"].as_array().expect("packets").clone();
    (wf.display().to_string(), packets)
}

/// A well-behaved client's session: hello, open, every packet, close. The
/// rows it saw.
fn behave<S: Read + Write>(c: &mut Client<S>, token: &str, session: &str) -> Vec<String> {
    assert_eq!(
        c.send(&json!({"op": "hello", "token": token}))["ok"],
        json!(true)
    );
    let (wf, packets) = fixture("normal_progress.json");
    let open = c.send(&json!({"op": "open", "session": session, "workflow": wf}));
    assert_eq!(open["ok"], json!(true), "{open}");
    let mut rows = vec![];
    for p in packets {
        let r = c.send(
            &json!({"op": "decide", "session": session, "step": p["step"], "packet": p["packet"]}),
        );
        assert_eq!(r["ok"], json!(true), "{r}");
        if let Some(row) = r["row"].as_str() {
            rows.push(row.to_string());
        }
    }
    assert_eq!(
        c.send(&json!({"op": "close", "session": session}))["ok"],
        json!(true)
    );
    rows
}

#[test]
fn a_thousand_idle_connections_neither_stop_a_client_nor_get_dropped() {
    let tmp = tempfile::tempdir().expect("tmp");
    let tf = tmp.path().join("token").display().to_string();
    let server = Server::start(
        &root(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            &tf,
            "--hello-timeout-ms",
            "600000",
        ],
    );
    let token = std::fs::read_to_string(&tf)
        .expect("token")
        .trim()
        .to_string();
    let alone = behave(&mut Client::tcp(&server.at), &token, "alone");
    let idle: Vec<TcpStream> = (0..1_000)
        .map(|_| TcpStream::connect(&server.at).expect("connect"))
        .collect();
    let crowded = behave(&mut Client::tcp(&server.at), &token, "crowded");
    assert_eq!(alone, crowded);
    assert!(alone.iter().any(|r| r == "handoff"), "{alone:?}");
    // The idle ones are still served when they speak.
    for s in idle.iter().step_by(97) {
        let mut c = Client::over(s.twin());
        assert_eq!(
            c.send(&json!({"op": "hello", "token": token}))["ok"],
            json!(true)
        );
    }
}

#[test]
fn connections_over_the_cap_are_told_and_closed() {
    let server = Server::start(
        &root(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--no-auth",
            "--max-connections",
            "3",
        ],
    );
    let mut held: Vec<_> = (0..3).map(|_| Client::tcp(&server.at)).collect();
    for c in &mut held {
        assert_eq!(c.send(&json!({"op": "status"}))["ok"], json!(true));
    }
    let mut over = Client::tcp(&server.at);
    let told = over.reply().expect("a refusal");
    assert_eq!(told["error"]["code"], json!("too-many"), "{told}");
    assert!(over.reply().is_none());
    // One closes: a new one gets in.
    drop(held.pop());
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut c = Client::tcp(&server.at);
        c.writer.write_all(b"{\"op\":\"status\"}\n").expect("write");
        let r = c.reply().expect("a reply");
        if r["ok"] == json!(true) {
            break;
        }
        assert!(Instant::now() < deadline, "the freed slot never came back");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_trickled_line_and_an_idle_connection_are_closed_in_time() {
    let server = Server::start(
        &root(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--no-auth",
            "--line-timeout-ms",
            "300",
            "--idle-timeout-ms",
            "500",
        ],
    );
    // Slow loris: a byte every 50 ms, never a newline. Without a time
    // bound it would hold the connection for the 20 s it keeps trickling.
    let mut loris = Client::tcp(&server.at);
    loris
        .writer
        .set_read_timeout(Some(Duration::from_millis(10)))
        .expect("timeout");
    let mut closed = None;
    for b in "{\"op\":\"status\"".bytes().cycle().take(400) {
        if loris.writer.write_all(&[b]).is_err() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
        // Anything to read is the server's closing word.
        if loris.reader.fill_buf().is_ok_and(|b| !b.is_empty()) {
            closed = loris.reply();
            break;
        }
    }
    let closed = closed.expect("a closing event");
    assert_eq!(closed["reason"], json!("slow-message"), "{closed}");
    // Idle: says nothing at all.
    let mut idle = Client::tcp(&server.at);
    let closed = idle.reply().expect("a closing event");
    assert_eq!(closed["reason"], json!("idle"), "{closed}");
    assert!(idle.reply().is_none());
    // A client that keeps talking is never idle.
    let mut busy = Client::tcp(&server.at);
    for _ in 0..10 {
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(busy.send(&json!({"op": "status"}))["ok"], json!(true));
    }
}

#[test]
fn a_client_that_never_reads_is_disconnected_and_the_others_go_on() {
    let tmp = tempfile::tempdir().expect("tmp");
    let tf = tmp.path().join("token").display().to_string();
    let mut server = Server::start(
        &root(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            &tf,
            "--write-timeout-ms",
            "300",
        ],
    );
    let token = std::fs::read_to_string(&tf)
        .expect("token")
        .trim()
        .to_string();
    let deaf = TcpStream::connect(&server.at).expect("connect");
    let hello = format!("{}\n", json!({"op": "hello", "token": token}));
    let flood = {
        let mut deaf = deaf.try_clone().expect("clone");
        std::thread::spawn(move || {
            deaf.write_all(hello.as_bytes()).expect("hello");
            let batch = "{\"op\":\"status\"}\n".repeat(1_000);
            let started = Instant::now();
            // Writes until the server hangs up on it (or 60 s pass).
            while started.elapsed() < Duration::from_secs(60) {
                if deaf.write_all(batch.as_bytes()).is_err() {
                    return true;
                }
            }
            false
        })
    };
    // Meanwhile another client is served in full.
    let rows = behave(&mut Client::tcp(&server.at), &token, "polite");
    assert!(rows.iter().any(|r| r == "handoff"), "{rows:?}");
    assert!(
        flood.join().expect("flood"),
        "the deaf client was never disconnected"
    );
    drop(deaf);
    let rows_after = behave(&mut Client::tcp(&server.at), &token, "after");
    assert_eq!(rows, rows_after);
    let err = server.stderr();
    assert!(err.contains("took no reply for 300 ms"), "{err}");
}

#[test]
fn kill_9_mid_session_leaves_every_trace_readable_to_its_last_record() {
    let tmp = tempfile::tempdir().expect("tmp");
    let traces = tmp.path().join("traces");
    let sock = tmp.path().join("cf.sock");
    let server = Server::start(
        &root(),
        &[
            "--socket",
            sock.to_str().expect("utf-8"),
            "--trace-dir",
            traces.to_str().expect("utf-8"),
        ],
    );
    let (wf, packets) = fixture("normal_progress.json");
    let mut decided = vec![];
    let mut clients = vec![];
    for (k, cut) in [3usize, 7, packets.len()].into_iter().enumerate() {
        let mut c = Client::unix(&server.at);
        let session = format!("s{k}");
        let open = c.send(&json!({"op": "open", "session": session, "workflow": wf, "trace": format!("{session}.jsonl")}));
        assert_eq!(open["ok"], json!(true), "{open}");
        let mut n = 0;
        for p in &packets[..cut] {
            let r = c.send(&json!({"op": "decide", "session": session, "step": p["step"], "packet": p["packet"]}));
            n += usize::from(r["decided"] == json!(true));
        }
        decided.push(n);
        clients.push(c);
    }
    // SIGKILL: no destructor, no flush at exit.
    let pid = server.child.id().to_string();
    let status = Command::new("kill")
        .args(["-9", &pid])
        .status()
        .expect("kill");
    assert!(status.success());
    drop(server);
    for (k, n) in decided.iter().enumerate() {
        let trace = traces.join(format!("s{k}.jsonl"));
        let report = replay(&trace);
        assert_eq!(report["records"], json!(n), "s{k}: {report}");
        assert_eq!(report["truncated"], Value::Null, "s{k}: {report}");
        if *n == 0 {
            continue;
        }
        // A record cut off mid-write (a kill during the write) costs that
        // record only.
        let mut torn = std::fs::read(&trace).expect("read");
        let last_line = torn[..torn.len() - 1]
            .iter()
            .rposition(|b| *b == b'\n')
            .map_or(0, |i| i + 1);
        let whole = torn.len();
        torn.truncate(last_line + (whole - last_line) / 2);
        let cut = tmp.path().join(format!("torn{k}.jsonl"));
        std::fs::write(&cut, &torn).expect("write");
        let report = replay(&cut);
        assert_eq!(report["records"], json!(n - 1), "torn s{k}: {report}");
        assert!(report["truncated"].is_array(), "torn s{k}: {report}");
    }
}

fn replay(trace: &Path) -> Value {
    common::json_of(&["replay".as_ref(), "--json".as_ref(), trace.as_os_str()])
}

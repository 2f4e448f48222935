//! `cargo bench -p contextflow-cli --bench serve`: `contextflow serve` over
//! TCP on loopback, as a ROS 2 bridge or a Python loop would use it (each
//! connection says `hello` with the token first, as the server requires).
//!
//! - **Round trip under load**: 100 concurrent connections, one session each
//!   at a time, 1,000 `decide` messages per connection (the shipped runtime
//!   fixtures, replayed in turn), each sent when the last reply arrived. The
//!   latency of every message is recorded; p50, p99 and the maximum are
//!   printed, with the throughput.
//! - **One client alone**: the same messages from one connection, so the
//!   server's own cost per message shows without the two cores' contention;
//!   then the same again while 1,000 other connections sit open and idle
//!   (the server's threads for them must not slow it).
//! - **Reload**: `serve --watch` on a copy of the project, the rule file
//!   edited 20 times; the watcher's own figure (check, compile, publish) and
//!   the time from the edit to the first decision taken with the new table
//!   (which includes the poll interval and the settling poll).

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CLIENTS: usize = 100;
const PACKETS: usize = 1_000;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The token the servers of this run share.
fn token_file() -> PathBuf {
    std::env::temp_dir().join(format!(
        "contextflow-bench-serve-{}.token",
        std::process::id()
    ))
}

fn token() -> String {
    std::fs::read_to_string(token_file())
        .expect("the server wrote its token")
        .trim()
        .to_string()
}

fn start(args: &[&str]) -> (Server, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(["serve", "--listen", "127.0.0.1:0", "--token-file"])
        .arg(token_file())
        .args(["--hello-timeout-ms", "600000"])
        .args(args)
        .current_dir(root())
        .env_remove("CONTEXTFLOW_ROOT")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("serve starts");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("listening line");
    let v: Value = serde_json::from_str(&first).expect("json");
    let address = v["address"].as_str().expect("address").to_string();
    (Server(child), address)
}

/// (workflow path, packets) of each runtime fixture.
fn fixtures() -> Vec<(String, Vec<(u64, Value)>)> {
    let dir = root().join("tests/fixtures/runtime");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixtures")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    names.sort();
    names
        .iter()
        .map(|p| {
            let v: Value =
                serde_json::from_str(&std::fs::read_to_string(p).expect("fixture")).expect("json");
            // Paths relative to the project root: the server reads no other.
            let wf = dir
                .join(v["workflow"].as_str().expect("workflow"))
                .canonicalize()
                .expect("workflow");
            let wf = wf
                .strip_prefix(root().canonicalize().expect("root"))
                .expect("inside the project")
                .to_path_buf();
            let packets = v["packets"]
                .as_array()
                .expect("packets")
                .iter()
                .map(|p| (p["step"].as_u64().expect("step"), p["packet"].clone()))
                .collect();
            (wf.display().to_string(), packets)
        })
        .collect()
}

struct Conn {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
    line: String,
}

impl Conn {
    fn new(address: &str) -> Conn {
        let s = TcpStream::connect(address).expect("connect");
        s.set_nodelay(true).expect("nodelay");
        let mut c = Conn {
            reader: BufReader::new(s.try_clone().expect("clone")),
            writer: s,
            line: String::new(),
        };
        let hello = c.send(&json!({"op": "hello", "token": token()}).to_string());
        assert_eq!(hello["ok"], json!(true), "{hello}");
        c
    }

    fn send(&mut self, msg: &str) -> Value {
        self.writer.write_all(msg.as_bytes()).expect("write");
        self.writer.write_all(b"\n").expect("write");
        loop {
            self.line.clear();
            self.reader.read_line(&mut self.line).expect("read");
            let v: Value = serde_json::from_str(&self.line).expect("json");
            if v.get("event").is_none() {
                return v;
            }
        }
    }
}

/// Sends `packets` decide messages from one connection; returns each one's
/// round trip in microseconds.
fn client(address: &str, fixtures: &[(String, Vec<(u64, Value)>)], offset: usize) -> Vec<f64> {
    let mut c = Conn::new(address);
    let mut lat = Vec::with_capacity(PACKETS);
    let mut round = 0;
    while lat.len() < PACKETS {
        let (wf, packets) = &fixtures[(offset + round) % fixtures.len()];
        let session = format!("r{round}");
        c.send(&json!({"op": "open", "session": session, "workflow": wf}).to_string());
        // Messages are built before the clock starts: the figure is the
        // server's and the loopback's, not the client's JSON writing.
        let msgs: Vec<String> = packets
            .iter()
            .map(|(step, packet)| {
                json!({"op": "decide", "session": session, "step": step, "packet": packet})
                    .to_string()
            })
            .collect();
        for m in msgs.iter().take(PACKETS - lat.len()) {
            let t = Instant::now();
            let r = c.send(m);
            lat.push(t.elapsed().as_secs_f64() * 1e6);
            assert_eq!(r["ok"], json!(true), "{r}");
        }
        c.send(&json!({"op": "close", "session": session}).to_string());
        round += 1;
    }
    lat
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

fn report(name: &str, mut lat: Vec<f64>, wall: Duration) {
    lat.sort_by(f64::total_cmp);
    println!(
        "| {name} | {} | {:.0} | {:.0} | {:.0} | {:.0} |",
        lat.len(),
        percentile(&lat, 0.5),
        percentile(&lat, 0.99),
        lat[lat.len() - 1],
        lat.len() as f64 / wall.as_secs_f64()
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read dir") {
        let e = e.expect("entry");
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

fn main() {
    let fixtures = std::sync::Arc::new(fixtures());
    let (server, address) = start(&[]);
    // Warm up (page cache, allocator).
    client(&address, &fixtures, 0);

    println!("serve: round trip over TCP loopback (release build, 2 cores shared by server and clients)\n");
    println!("| load | messages | p50 µs | p99 µs | max µs | messages/s |");
    println!("|---|---:|---:|---:|---:|---:|");
    let t = Instant::now();
    let one = client(&address, &fixtures, 0);
    report("1 connection × 1,000 decide", one, t.elapsed());
    let idle: Vec<TcpStream> = (0..1_000)
        .map(|_| TcpStream::connect(&address).expect("connect"))
        .collect();
    let t = Instant::now();
    let crowded = client(&address, &fixtures, 0);
    report(
        "1 connection × 1,000 decide, 1,000 idle connections open",
        crowded,
        t.elapsed(),
    );
    drop(idle);
    let t = Instant::now();
    let threads: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let address = address.clone();
            let fixtures = fixtures.clone();
            std::thread::spawn(move || client(&address, &fixtures, c))
        })
        .collect();
    let all: Vec<f64> = threads
        .into_iter()
        .flat_map(|t| t.join().expect("client"))
        .collect();
    report(
        "100 connections × 1,000 decide, concurrently",
        all,
        t.elapsed(),
    );
    drop(server);

    // Reload.
    let dir = std::env::temp_dir().join(format!("contextflow-bench-serve-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for sub in ["grammar", "contracts", "rules"] {
        copy_dir(&root().join(sub), &dir.join(sub));
    }
    let rules = dir.join("rules/default.yaml");
    let original = std::fs::read_to_string(&rules).expect("rules");
    let poll_ms = 20;
    let (server, address) = start(&[
        "--root",
        dir.to_str().expect("utf-8 path"),
        "--watch",
        "--poll-ms",
        &poll_ms.to_string(),
    ]);
    let mut c = Conn::new(&address);
    let (wf, packets) = &fixtures[0];
    let mut took = vec![];
    let mut to_decision = vec![];
    for i in 0..20 {
        let edited = original.replace("  - id: handoff\n", &format!("  - id: handoff_{i}\n"));
        c.send(&json!({"op": "open", "session": "s", "workflow": wf}).to_string());
        let msg =
            json!({"op": "decide", "session": "s", "step": packets[0].0, "packet": packets[0].1})
                .to_string();
        let before = c.send(&msg)["rules"].clone();
        let t = Instant::now();
        std::fs::write(&rules, edited).expect("edit");
        let took_ms = loop {
            c.writer
                .write_all(format!("{msg}\n").as_bytes())
                .expect("write");
            let mut event = None;
            loop {
                c.line.clear();
                c.reader.read_line(&mut c.line).expect("read");
                let v: Value = serde_json::from_str(&c.line).expect("json");
                if v.get("event").is_some() {
                    event = Some(v);
                } else {
                    if v["rules"] != before {
                        break;
                    }
                    event = None;
                    break;
                }
            }
            if let Some(e) = event {
                break e["took_ms"].as_f64().expect("took_ms");
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        to_decision.push(t.elapsed().as_secs_f64() * 1e3);
        took.push(took_ms);
        c.send(&json!({"op": "close", "session": "s"}).to_string());
    }
    took.sort_by(f64::total_cmp);
    to_decision.sort_by(f64::total_cmp);
    println!("\nserve --watch --poll-ms {poll_ms}: 20 edits of rules/default.yaml\n");
    println!("| what | median ms | max ms |");
    println!("|---|---:|---:|");
    println!(
        "| reload: check, compile, publish (the watcher's figure) | {:.2} | {:.2} |",
        took[10], took[19]
    );
    println!(
        "| edit to the first decision with the new table | {:.1} | {:.1} |",
        to_decision[10], to_decision[19]
    );
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(token_file());
}

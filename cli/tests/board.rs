//! The board and the HTML report driven for real: the terminal board in a
//! tmux pseudo-terminal, the report in headless Chromium over WebDriver.
//! `.ci/run` installs tmux, chromium and chromium-driver; without them these
//! tests fail and say what to install.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_contextflow")
}

/// A scratch folder, removed when the guard drops.
fn tmp(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("contextflow-board-{tag}-"))
        .tempdir()
        .expect("temp dir")
}

/// Runs the binary in the project and insists it succeeds.
fn contextflow(args: &[&str]) {
    let out = Command::new(bin())
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The demonstration episode's trace and its board as the engine sees it.
fn demo_trace(dir: &Path) -> (PathBuf, Value) {
    let trace = dir.join("demo.jsonl");
    contextflow(&[
        "run",
        "--demo",
        "--seed",
        "13",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let engine = contextflow::project::Project::locate(Some(&root()))
        .engine(None)
        .unwrap();
    let t =
        contextflow::runtime::trace::read(&contextflow::diag::SourceFile::read(&trace).unwrap())
            .unwrap();
    let view = contextflow::runtime::board(&engine, &t, "demo").unwrap();
    (trace, serde_json::to_value(view).unwrap())
}

fn need(tool: &str) {
    let ok = Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(ok, "`{tool}` is not installed: run scripts/test, which installs it (or apt-get install tmux chromium chromium-driver)");
}

fn tmux(args: &[&str]) -> String {
    let out = Command::new("tmux").args(args).output().expect("tmux runs");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn wait_for(session: &str, needle: &str) -> String {
    let t0 = Instant::now();
    loop {
        let screen = tmux(&["capture-pane", "-p", "-t", session]);
        if screen.contains(needle) || t0.elapsed() > Duration::from_secs(10) {
            return screen;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn terminal_board_moves_between_steps_with_keys() {
    need("tmux");
    let scratch = tmp("tmux");
    let dir = scratch.path();
    let (trace, view) = demo_trace(dir);
    let steps = view["steps"].as_array().unwrap();
    let session = format!("cfboard{}", std::process::id());
    let cmd = format!("{} board {}", bin(), trace.display());
    let _ = Command::new("tmux")
        .args([
            "new-session",
            "-d",
            "-s",
            &session,
            "-x",
            "200",
            "-y",
            "80",
            &cmd,
        ])
        .env("TERM", "xterm-256color")
        .current_dir(root())
        .status();
    let first = format!("step {} (record 1/{}", steps[0]["step"], steps.len());
    let screen = wait_for(&session, &first);
    assert!(screen.contains(&first), "{screen}");
    tmux(&["send-keys", "-t", &session, "n"]);
    let second = format!("step {} (record 2/{}", steps[1]["step"], steps.len());
    let screen = wait_for(&session, &second);
    assert!(screen.contains(&second), "{screen}");
    // `u` jumps to the next update that is not `continue`.
    let k = steps
        .iter()
        .enumerate()
        .skip(2)
        .find(|(_, s)| s["update"] != "continue")
        .unwrap()
        .0;
    tmux(&["send-keys", "-t", &session, "u"]);
    let want = format!(
        "step {} (record {}/{}",
        steps[k]["step"],
        k + 1,
        steps.len()
    );
    let screen = wait_for(&session, &want);
    assert!(screen.contains(&want), "{screen}");
    assert!(
        screen.contains(steps[k]["update_text"].as_str().unwrap()),
        "{screen}"
    );
    tmux(&["send-keys", "-t", &session, "p"]);
    let back = format!("record {}/{}", k, steps.len());
    assert!(wait_for(&session, &back).contains(&back));
    tmux(&["send-keys", "-t", &session, "q"]);
    std::thread::sleep(Duration::from_millis(300));
    let alive = Command::new("tmux")
        .args(["has-session", "-t", &session])
        .status()
        .unwrap()
        .success();
    if alive {
        tmux(&["kill-session", "-t", &session]);
    }
    assert!(!alive, "q quits the board");
}

struct Driver {
    child: Child,
    base: String,
    http: reqwest::blocking::Client,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driver {
    fn start() -> Driver {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let d = Driver {
            child,
            base: format!("http://127.0.0.1:{port}"),
            http: reqwest::blocking::Client::builder()
                .timeout(Duration::from_secs(60))
                .build()
                .unwrap(),
        };
        let t0 = Instant::now();
        while d.http.get(format!("{}/status", d.base)).send().is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "chromedriver did not come up"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        d
    }

    fn post(&self, path: &str, body: Value) -> Value {
        let r = self
            .http
            .post(format!("{}{path}", self.base))
            .json(&body)
            .send()
            .expect("webdriver");
        let v: Value = r.json().expect("webdriver json");
        assert!(v["value"].get("error").is_none(), "{path}: {v}");
        v["value"].clone()
    }

    fn get(&self, path: &str) -> Value {
        let v: Value = self
            .http
            .get(format!("{}{path}", self.base))
            .send()
            .unwrap()
            .json()
            .unwrap();
        v["value"].clone()
    }
}

#[test]
// Kept whole: one browser session; each step reads the page the previous one
// left.
fn html_report_in_headless_chromium_follows_the_slider() {
    need("chromium");
    need("chromedriver");
    let scratch = tmp("chromium");
    let dir = scratch.path();
    let (trace, view) = demo_trace(dir);
    let html = dir.join("demo.html");
    contextflow(&[
        "report",
        trace.to_str().unwrap(),
        "-o",
        html.to_str().unwrap(),
    ]);
    let size = std::fs::metadata(&html).unwrap().len();
    assert!(size < 4_000_000, "report is {size} bytes");
    let page = std::fs::read_to_string(&html).unwrap();
    for external in [
        "src=\"http",
        "href=\"http",
        "<link",
        "<script src",
        "@import",
        "url(http",
    ] {
        assert!(
            !page.contains(external),
            "self-contained: found `{external}`"
        );
    }
    let d = Driver::start();
    let profile = dir.join("profile");
    let caps = json!({"capabilities": {"alwaysMatch": {
        "browserName": "chrome",
        "goog:loggingPrefs": {"browser": "ALL"},
        "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": [
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--window-size=1400,1000", format!("--user-data-dir={}", profile.display())
        ]}
    }}});
    let s = d.post("/session", caps);
    let sid = s["sessionId"].as_str().expect("session").to_string();
    d.post(
        &format!("/session/{sid}/url"),
        json!({"url": format!("file://{}", html.display())}),
    );
    // Reported, not asserted: timings belong to benchmarks on a shared machine.
    let load = d.post(&format!("/session/{sid}/execute/sync"), json!({"script":
        "const t = performance.getEntriesByType('navigation')[0]; return t ? t.loadEventEnd : -1;", "args": []}));
    eprintln!("page load in Chromium: {load} ms ({size} bytes)");
    let steps = view["steps"].as_array().unwrap();
    let panels = |d: &Driver| -> Value {
        d.post(&format!("/session/{sid}/execute/sync"), json!({"script": "return {
            label: document.getElementById('step-label').textContent,
            update: document.getElementById('panel-update').textContent,
            contract: document.getElementById('panel-contract').textContent,
            diff: document.getElementById('panel-diff').textContent,
            factors: document.getElementById('panel-factors').textContent,
            rows: document.getElementById('panel-rows').textContent,
            evidence: document.getElementById('panel-evidence').textContent,
            executor: document.getElementById('panel-executor').textContent,
            memory: document.getElementById('panel-memory').textContent,
            belief: document.getElementById('panel-belief').textContent,
            instruction: document.getElementById('panel-instruction').textContent,
            traj: (document.getElementById('traj').getAttribute('points') || '').trim().split(' ').filter(x => x).length
        };", "args": []}))
    };
    // Every update that is not `continue`, and a plain step, through the slider.
    let mut checked = 0;
    let picks: Vec<usize> = steps
        .iter()
        .enumerate()
        .filter(|(k, s)| s["update"] != "continue" || *k == 5)
        .map(|(k, _)| k)
        .collect();
    for &k in &picks {
        d.post(&format!("/session/{sid}/execute/sync"), json!({"script":
            "const s = document.getElementById('step'); s.value = arguments[0]; s.dispatchEvent(new Event('input'));", "args": [k]}));
        let p = panels(&d);
        let s = &steps[k];
        assert!(
            p["label"]
                .as_str()
                .unwrap()
                .starts_with(&format!("step {} ", s["step"])),
            "{k}: {p}"
        );
        assert!(
            p["update"]
                .as_str()
                .unwrap()
                .contains(s["update_text"].as_str().unwrap()),
            "{k}: {p}"
        );
        assert!(
            p["update"]
                .as_str()
                .unwrap()
                .contains(s["explanation"].as_str().unwrap()),
            "{k}: {p}"
        );
        if let Some(fired) = s["fired"].as_str() {
            assert!(
                p["rows"]
                    .as_str()
                    .unwrap()
                    .contains(&format!("{fired} fired")),
                "{k}: {p}"
            );
        }
        if let Some(c) = s["contract"]["id"].as_str() {
            assert!(p["contract"].as_str().unwrap().contains(c), "{k}: {p}");
            assert!(p["contract"]
                .as_str()
                .unwrap()
                .contains(s["contract"]["goal"].as_str().unwrap()));
        }
        for (name, value) in s["factors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| (f[0].as_str().unwrap(), f[1].as_str().unwrap()))
        {
            assert!(
                p["factors"]
                    .as_str()
                    .unwrap()
                    .contains(&format!("{name}{value}")),
                "{k}: factor {name}"
            );
        }
        assert!(p["executor"]
            .as_str()
            .unwrap()
            .contains(s["executor_status"].as_str().unwrap()));
        if let Some(a) = s["activated"].as_str() {
            assert!(p["diff"].as_str().unwrap().contains(a), "{k}: {p}");
        }
        if let Some(m) = s["memory"].as_array().and_then(|m| m.first()) {
            assert!(
                p["memory"].as_str().unwrap().contains(m.as_str().unwrap()),
                "{k}: {p}"
            );
        }
        // The belief a record carries stands until the next one.
        let belief = steps[..=k]
            .iter()
            .rev()
            .find_map(|s| s["belief"].as_array())
            .expect("the demo runs with a stage belief");
        let first = s["stages"][0][0].as_str().unwrap();
        assert!(
            p["belief"]
                .as_str()
                .unwrap()
                // + 0.0: a belief of -0 reads 0.00 on the page, as in JavaScript.
                .contains(&format!("{first}{:.2}", belief[0].as_f64().unwrap() + 0.0)),
            "{k}: {:?} in {p}",
            belief[0]
        );
        let with_pose = steps[..=k].iter().filter(|s| !s["pose"].is_null()).count();
        assert_eq!(
            p["traj"].as_u64().unwrap() as usize,
            with_pose,
            "{k}: trajectory up to the step"
        );
        checked += 1;
    }
    assert!(checked >= 5, "the demo has updates to step through");
    let kinds: std::collections::BTreeSet<&str> = steps
        .iter()
        .map(|s| s["update"].as_str().unwrap())
        .collect();
    for k in ["continue", "promote", "transfer", "refine", "complete"] {
        assert!(kinds.contains(k), "the demonstration shows {k}: {kinds:?}");
    }
    // No console errors.
    let logs = d.post(
        &format!("/session/{sid}/se/log"),
        json!({"type": "browser"}),
    );
    let errors: Vec<&Value> = logs
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["level"] == "SEVERE")
        .collect();
    assert!(errors.is_empty(), "console errors: {errors:?}");
    // A screenshot, at the first transfer.
    let k = steps
        .iter()
        .position(|s| s["update"] == "transfer")
        .unwrap();
    d.post(&format!("/session/{sid}/execute/sync"), json!({"script":
        "const s = document.getElementById('step'); s.value = arguments[0]; s.dispatchEvent(new Event('input'));", "args": [k]}));
    let png = d.get(&format!("/session/{sid}/screenshot"));
    use base64::Engine as _;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(png.as_str().unwrap())
        .unwrap();
    assert!(bytes.starts_with(b"\x89PNG"));
    let shot = dir.join("report.png");
    std::fs::write(&shot, &bytes).unwrap();
    eprintln!("screenshot: {}", shot.display());
    let _ = d.http.delete(format!("{}/session/{sid}", d.base)).send();
}

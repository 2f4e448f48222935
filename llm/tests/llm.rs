//! The LLM path against a real OpenAI-compatible server: llama.cpp
//! (llama-cpp-python's server with Gemma 3 270M, installed by
//! `scripts/setup-llm.sh`) started by this harness, behind a fault-injecting
//! proxy (`tests/support/llm_fault_proxy.py`). Every fault ends in a clean
//! fallback with its reason, within the configured timeouts.

use contextflow::instantiate::OfflineInstantiator;
use contextflow::instantiate::Reinstantiate;
use contextflow::lang::Schema;
use contextflow::project::Project;
use contextflow::rules::RepairScope;
use contextflow::runtime::{Lesson, Planner, RepairContext, SuffixRepairer};
use contextflow::Ontology;
use contextflow::{Engine, Update};
use contextflow_llm::{LlmConfig, LlmInstantiator, LlmRepairer, Source, Structured};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The project root (the engine crate's directory).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn schema() -> Schema {
    Project::locate(Some(&root()))
        .schema()
        .expect("shipped schema checks")
}

fn ontology() -> Ontology {
    Project::locate(Some(&root()))
        .ontology()
        .expect("shipped ontology checks")
}

/// Kills its processes when dropped, even if a test assertion fails.
struct Harness {
    server: Child,
    proxy: Child,
    proxy_port: u16,
    server_port: u16,
}

impl Drop for Harness {
    fn drop(&mut self) {
        let _ = self.proxy.kill();
        let _ = self.server.kill();
        let _ = self.proxy.wait();
        let _ = self.server.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

fn get(url: &str) -> Option<String> {
    let c = reqwest::blocking::Client::builder()
        .timeout(Duration::from_secs(2))
        .build()
        .ok()?;
    c.get(url)
        .send()
        .ok()
        .filter(|r| r.status().is_success())
        .and_then(|r| r.text().ok())
}

fn start() -> Harness {
    // The environment lives outside the clone (see the script): it prints
    // its python, then the model's path.
    let setup = Command::new(root().join("scripts/setup-llm.sh"))
        .output()
        .expect("scripts/setup-llm.sh runs");
    assert!(
        setup.status.success(),
        "setup-llm.sh failed:\n{}",
        String::from_utf8_lossy(&setup.stderr)
    );
    let printed = String::from_utf8_lossy(&setup.stdout);
    let lines: Vec<&str> = printed.trim().lines().collect();
    let [.., python, model] = lines[..] else {
        panic!("setup-llm.sh printed {printed:?}, not a python and a model path");
    };
    let (python, model) = (python.to_string(), model.to_string());
    let server_port = free_port();
    let log = std::fs::File::create(
        std::env::temp_dir().join(format!("contextflow-llm-server-{}.log", std::process::id())),
    )
    .expect("log");
    let server = Command::new(&python)
        .args([
            "-m",
            "llama_cpp.server",
            "--model",
            &model,
            "--host",
            "127.0.0.1",
            "--port",
            &server_port.to_string(),
        ])
        .args(["--n_ctx", "8192", "--chat_format", "gemma"])
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .expect("llama.cpp server starts");
    let mut proxy = Command::new("python3")
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/support/llm_fault_proxy.py"))
        .args([
            "--upstream",
            &format!("http://127.0.0.1:{server_port}"),
            "--delay",
            "4",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("proxy starts");
    let mut line = String::new();
    BufReader::new(proxy.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("proxy port");
    let proxy_port: u16 = line
        .trim()
        .trim_start_matches("PORT ")
        .parse()
        .expect("PORT n");
    let h = Harness {
        server,
        proxy,
        proxy_port,
        server_port,
    };
    let t = Instant::now();
    while get(&format!("http://127.0.0.1:{server_port}/v1/models")).is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(180),
            "the llama.cpp server did not come up"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    h
}

fn cfg(url: String, timeout_s: u64) -> LlmConfig {
    let mut c = LlmConfig::new(&url, "gemma-3-270m");
    c.timeout = Duration::from_secs(timeout_s);
    c.connect_timeout = Duration::from_secs(1);
    c.retries = 1;
    c.backoff = Duration::from_millis(100);
    c.repair_turns = 1;
    c.max_tokens = 200;
    c.cache_dir = None;
    c
}

fn reason(s: &Source) -> String {
    match s {
        Source::Fallback { reason } => reason.clone(),
        other => panic!("expected a fallback, got {other:?}"),
    }
}

#[test]
fn faults_end_in_clean_fallbacks_and_good_replies_are_cached() {
    let (schema, onto) = (schema(), ontology());
    let offline = OfflineInstantiator::new(&schema, &onto);
    let instruction = "Walk past the bed and stop at the door.";
    let offline_dsl = offline.instantiate(instruction).expect("offline").dsl;

    // Server not running: refused at once, offline takes over.
    let dead = format!("http://127.0.0.1:{}", free_port());
    let t = Instant::now();
    let out = LlmInstantiator::new(cfg(dead, 5), &schema, &onto).instantiate(instruction, &offline);
    let r = reason(&out.source);
    assert!(r.contains("unreachable"), "{r}");
    assert_eq!(out.dsl, offline_dsl);
    assert!(t.elapsed() < Duration::from_secs(5));

    let h = start();
    let via = |mode: &str| format!("http://127.0.0.1:{}/{mode}", h.proxy_port);

    // Slower than the timeout: bounded retries, then fallback.
    let t = Instant::now();
    let out = LlmInstantiator::new(cfg(via("slow"), 1), &schema, &onto)
        .instantiate(instruction, &offline);
    assert!(reason(&out.source).contains("timeout"), "{:?}", out.source);
    assert!(t.elapsed() < Duration::from_secs(8), "{:?}", t.elapsed());

    // HTTP 500, retried once.
    let out = LlmInstantiator::new(cfg(via("http500"), 10), &schema, &onto)
        .instantiate(instruction, &offline);
    assert!(reason(&out.source).contains("HTTP 500"), "{:?}", out.source);
    let stats: serde_json::Value = serde_json::from_str(
        &get(&format!("http://127.0.0.1:{}/stats", h.proxy_port)).expect("stats"),
    )
    .expect("json");
    assert_eq!(stats["http500"], 2, "one try and one retry");

    // Malformed JSON from the server.
    let out = LlmInstantiator::new(cfg(via("malformed"), 60), &schema, &onto)
        .instantiate(instruction, &offline);
    assert!(
        reason(&out.source).contains("malformed"),
        "{:?}",
        out.source
    );
    assert_eq!(out.dsl, offline_dsl);

    // A reply naming an unknown label and executor: a repair turn quotes the
    // checker's error, then offline takes over.
    let out = LlmInstantiator::new(cfg(via("unknown_labels"), 60), &schema, &onto)
        .instantiate(instruction, &offline);
    let r = reason(&out.source);
    assert!(r.contains("did not check after 1 repair turn"), "{r}");
    assert!(
        r.contains("unknown label `unicorn`") || r.contains("unknown executor `teleporter`"),
        "{r}"
    );
    assert_eq!(out.turns.len(), 2);

    // A reply that checks is used, and cached by instruction, model and prompt version.
    let cache = std::env::temp_dir().join(format!("contextflow-llm-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cache);
    let mut c = cfg(via("fixed"), 60);
    c.cache_dir = Some(cache.clone());
    let llm = LlmInstantiator::new(c, &schema, &onto);
    let first = llm.instantiate("Walk to the sofa.", &offline);
    assert_eq!(first.source, Source::Llm { repairs: 0 });
    assert_eq!(
        first.workflow.stages[0].target.map(|t| onto.name(t)),
        Some("sofa")
    );
    let second = llm.instantiate("Walk to the sofa.", &offline);
    assert_eq!(second.source, Source::Cache);
    let stats: serde_json::Value = serde_json::from_str(
        &get(&format!("http://127.0.0.1:{}/stats", h.proxy_port)).expect("stats"),
    )
    .expect("json");
    assert_eq!(stats["fixed"], 1, "the second answer came from the cache");

    let _ = std::fs::remove_dir_all(&cache);

    replies_under_the_schema_check(&h);
    repairs_through_the_model(&h);
}

/// The real model, unmodified, its replies held to the reading's grammar
/// (detected from the server: llama-cpp-python's "owned_by": "me"): they
/// check on the first turn, and each stage quotes the instruction in order.
/// The OpenAI spelling of a constraint this server refuses, and the path
/// falls back saying so. (Its own `json_object` spelling with this schema
/// ends the server process in llama-cpp-python 0.3.36: not tested here;
/// see docs/llm.md.)
fn replies_under_the_schema_check(h: &Harness) {
    let (schema, onto) = (schema(), ontology());
    let offline = OfflineInstantiator::new(&schema, &onto);
    let url = format!("http://127.0.0.1:{}", h.server_port);
    let llm = LlmInstantiator::new(cfg(url.clone(), 120), &schema, &onto);
    assert_eq!(llm.structured(), Structured::Grammar);
    for instruction in [
        "Walk past the bed and stop at the door.",
        "Exit the bedroom and turn left. Walk down the hallway and wait by the stairs.",
    ] {
        let out = llm.instantiate(instruction, &offline);
        assert_eq!(
            out.source,
            Source::Llm { repairs: 0 },
            "{instruction}: {:?}",
            out.turns
        );
        let stages = &out.workflow.stages;
        assert!(stages.last().is_some_and(|s| s.terminal));
        let spans: Vec<(usize, usize)> = stages.iter().filter_map(|s| s.span).collect();
        assert_eq!(spans.len(), stages.len(), "every stage has its span");
        assert!(spans.windows(2).all(|w| w[0].1 <= w[1].0), "{spans:?}");
        // A sentence's end is a stage's end.
        if instruction.contains(". ") {
            assert!(stages.len() >= 2, "{}", out.dsl);
        }
        let reading: serde_json::Value =
            serde_json::from_str(out.reading.as_deref().expect("the model's reading"))
                .expect("JSON");
        assert_eq!(
            reading["stages"].as_array().map(Vec::len),
            Some(stages.len())
        );
        assert!(out.turns[0].prompt_tokens.is_some_and(|t| t > 100));
    }

    // The OpenAI spelling: this server refuses it (HTTP 500, a validation
    // error naming `json_schema`); a clean fallback.
    let mut c = cfg(url, 120);
    c.structured = Structured::JsonSchema;
    let out = LlmInstantiator::new(c, &schema, &onto)
        .instantiate("Walk past the bed and stop at the door.", &offline);
    let r = reason(&out.source);
    assert!(r.contains("HTTP 500") && r.contains("json_schema"), "{r}");
}

/// A repair context at the first stage of `wf`, its target contradicted once.
fn first_stage_failed(wf: &contextflow::Workflow) -> RepairContext {
    let s = &wf.stages[0];
    let lesson = Lesson {
        step: 30,
        stage: s.id.clone(),
        span: s.span,
        contradicted: s.target.into_iter().collect(),
        carrier: s.carriers.first().copied(),
    };
    RepairContext {
        step: 30,
        from: 0,
        lessons: vec![lesson],
    }
}

/// `LlmRepairer` against a dead server, a reply that checks and the real
/// model: a checked suffix from the model, or the offline re-reading with
/// the reason.
fn repairs_through_the_model(h: &Harness) {
    let engine: Engine = Project::locate(Some(&root()))
        .engine(None)
        .expect("shipped rules compile");
    let offline = OfflineInstantiator::new(&engine.schema, &engine.ontology);
    let reread = Reinstantiate::default();
    let model = |url: String, timeout_s: u64| LlmRepairer {
        cfg: cfg(url, timeout_s),
        reach: Default::default(),
    };

    let wf = offline
        .instantiate("Walk past the bed and stop at the door.")
        .expect("offline")
        .workflow;
    let ctx = first_stage_failed(&wf);
    let dead = model(format!("http://127.0.0.1:{}", free_port()), 5).repair(&engine, &wf, &ctx);
    assert!(dead.how.contains("the model was not used"), "{}", dead.how);
    assert!(dead.how.contains("unreachable"), "{}", dead.how);
    assert_eq!(dead.stages, reread.repair(&engine, &wf, &ctx).stages);

    // The proxy's checked reply for "Walk to the sofa." covers the suffix.
    let sofa = offline
        .instantiate("Walk to the sofa.")
        .expect("offline")
        .workflow;
    let ctx = first_stage_failed(&sofa);
    let fixed =
        model(format!("http://127.0.0.1:{}/fixed", h.proxy_port), 60).repair(&engine, &sofa, &ctx);
    assert_eq!(
        fixed.how, "the model re-read the instruction (0 repair turn(s))",
        "{}",
        fixed.how
    );
    assert_eq!(fixed.stages.len(), 1);
    assert_eq!(fixed.stages[0].target, engine.ontology.lookup("sofa"));
    // Applied through the planner, the model's stage replaces the suffix.
    let mut p = Planner::new(sofa.clone()).with_repairer(Box::new(model(
        format!("http://127.0.0.1:{}/fixed", h.proxy_port),
        60,
    )));
    p.apply(
        &engine,
        &Update::Repair {
            from: 0,
            scope: RepairScope::Suffix,
        },
        false,
        30,
        &ctx.lessons[0].contradicted,
    );
    assert_eq!(p.workflow.stages.len(), 1);
    assert!(p.workflow.stages[0].terminal);

    // The real model, unmodified: whatever it says, the rewrite is whole.
    let ctx = first_stage_failed(&wf);
    let real = model(format!("http://127.0.0.1:{}", h.server_port), 120).repair(&engine, &wf, &ctx);
    assert!(
        real.stages.last().is_some_and(|s| s.terminal),
        "{}",
        real.how
    );
    if real.how.contains("the model was not used") {
        assert_eq!(real.stages, reread.repair(&engine, &wf, &ctx).stages);
    }
}

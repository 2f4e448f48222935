//! The LLM path of contract instantiation: any OpenAI-compatible
//! chat-completions endpoint (llama.cpp server, vLLM, Ollama, hosted APIs).
//!
//! The reply is untrusted. It must parse as contract DSL and type-check
//! against the schema and ontology; if it does not, up to `repair_turns`
//! further turns quote the checker's error back; after that the offline
//! instantiator takes over and the reason is recorded. Transport faults
//! (refused connection, timeouts, HTTP errors, malformed JSON) are retried a
//! bounded number of times with backoff, then fall back the same way.
//! Nothing here can hang past its timeouts or panic on a reply.
//!
//! The API key is read from the environment variable named in
//! [`LlmConfig::api_key_env`] and never logged or echoed. Successful results
//! are cached on disk by instruction, model and prompt version.

use contextflow::contract::Workflow;
use contextflow::diag::{render_all, SourceFile};
use contextflow::instantiate::offline::{Learned, OfflineInstantiator};
use contextflow::lang::ast::quote;
use contextflow::lang::schema::Schema;
use contextflow::ontology::Ontology;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Duration;

/// Bump when the prompt changes: it is part of the cache key.
pub const PROMPT_VERSION: &str = "cf-prompt-1";

#[derive(Debug, Clone)]
pub struct LlmConfig {
    /// Base URL, e.g. `http://127.0.0.1:8080` or `https://api.example.com/v1`.
    pub base_url: String,
    pub model: String,
    /// Environment variable holding the API key (unset: no Authorization header).
    pub api_key_env: String,
    pub timeout: Duration,
    pub connect_timeout: Duration,
    /// Further attempts after a transport failure.
    pub retries: u32,
    pub backoff: Duration,
    /// Turns that quote the checker's error back to the model.
    pub repair_turns: u32,
    pub max_tokens: u32,
    /// `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
}

impl LlmConfig {
    pub fn new(base_url: &str, model: &str) -> LlmConfig {
        LlmConfig {
            base_url: base_url.trim_end_matches('/').to_string(),
            model: model.to_string(),
            api_key_env: "CONTEXTFLOW_LLM_API_KEY".into(),
            timeout: Duration::from_secs(60),
            connect_timeout: Duration::from_secs(3),
            retries: 2,
            backoff: Duration::from_millis(250),
            repair_turns: 2,
            max_tokens: 700,
            cache_dir: default_cache_dir(),
        }
    }

    fn endpoint(&self) -> String {
        if self.base_url.ends_with("/v1") {
            format!("{}/chat/completions", self.base_url)
        } else {
            format!("{}/v1/chat/completions", self.base_url)
        }
    }
}

/// `$CONTEXTFLOW_CACHE`, else `$XDG_CACHE_HOME/contextflow`, else `~/.cache/contextflow`.
pub fn default_cache_dir() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("CONTEXTFLOW_CACHE") {
        return Some(PathBuf::from(p));
    }
    if let Ok(p) = std::env::var("XDG_CACHE_HOME") {
        return Some(PathBuf::from(p).join("contextflow"));
    }
    std::env::var("HOME")
        .ok()
        .map(|h| PathBuf::from(h).join(".cache/contextflow"))
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Source {
    /// The model's reply checked, after `repairs` repair turns.
    Llm { repairs: u32 },
    /// A cached earlier result.
    Cache,
    /// The offline instantiator's output, and why.
    Fallback { reason: String },
}

#[derive(Debug, Clone, Serialize)]
pub struct Turn {
    pub turn: u32,
    /// `None` when the reply checked.
    pub error: Option<String>,
}

#[derive(Debug, Clone)]
pub struct LlmOutcome {
    pub workflow: Workflow,
    pub dsl: String,
    pub source: Source,
    pub turns: Vec<Turn>,
}

/// Why a request produced no usable reply text.
#[derive(Debug, Clone, PartialEq)]
pub enum TransportError {
    Unreachable(String),
    Timeout,
    Http(u16, String),
    Malformed(String),
}

impl std::fmt::Display for TransportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransportError::Unreachable(e) => write!(f, "server unreachable: {e}"),
            TransportError::Timeout => write!(f, "no reply within the timeout"),
            TransportError::Http(code, body) => write!(f, "HTTP {code}: {body}"),
            TransportError::Malformed(e) => write!(f, "malformed reply: {e}"),
        }
    }
}

pub struct LlmInstantiator<'a> {
    pub cfg: LlmConfig,
    pub schema: &'a Schema,
    pub onto: &'a Ontology,
    client: Result<reqwest::blocking::Client, String>,
}

impl<'a> LlmInstantiator<'a> {
    pub fn new(cfg: LlmConfig, schema: &'a Schema, onto: &'a Ontology) -> Self {
        let client = reqwest::blocking::Client::builder()
            .timeout(cfg.timeout)
            .connect_timeout(cfg.connect_timeout)
            .build()
            .map_err(|e| e.to_string());
        LlmInstantiator {
            cfg,
            schema,
            onto,
            client,
        }
    }

    /// The system prompt: the DSL's shape, the vocabulary, and examples.
    pub fn system_prompt(&self) -> String {
        let offline = OfflineInstantiator::new(self.schema, self.onto);
        let mut s = String::from(
            "You turn a route instruction for a household robot into stage contracts written in the ContextFlow DSL. \
Reply with the workflow only, inside one ```cf code block. Rules:\n\
- `workflow instantiated { instruction \"<the instruction verbatim>\" stage ... terminal stage ... }`\n\
- One stage per clause, in order, ids S1, S2, ...; the last stage is `terminal stage` (the stop).\n\
- Each stage: `goal \"<clause text>\"`, `action A`, optional `target LABEL`, `span START..END` (byte offsets of the clause in the instruction), \
`expected COND;`, `handoff COND;`, optional `refine COND;`, `carriers E1, E2`, and `status active` on the first stage only.\n\
- Conditions use: and, or, not, ==, !=, <, <=, >, >=, numbers, lengths like 1.5m, angles like 30deg, and the calls \
seen(L), near(L, 1.5m), confidence(L), distance(L), bearing(L), discovered(L), remembered(L), contradicted(L); \
fields region (a room label), region_changed, progress, fitness, uncertainty, executor.status (idle|running|succeeded|failed|blocked).\n\
- A passed landmark is not an endpoint: hand off with remembered(L) and not seen(L). The terminal stage needs near(L, 1.0m).\n",
        );
        s.push_str(&format!(
            "- Actions: {}.\n",
            contextflow::contract::ACTIONS.join(", ")
        ));
        s.push_str(&format!(
            "- Executors (carriers): {}.\n",
            self.schema
                .executors
                .iter()
                .map(|e| e.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
        s.push_str(&format!(
            "- Labels (use only these): {}.\n\nExamples:\n",
            self.onto
                .classes
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
        for ex in [
            "Walk past the dining table and stop at the fridge.",
            "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.",
        ] {
            if let Ok(o) = offline.instantiate(ex) {
                s.push_str(&format!("Instruction: {ex}\n```cf\n{}```\n\n", o.dsl));
            }
        }
        s
    }

    fn chat(&self, messages: &[serde_json::Value]) -> Result<String, TransportError> {
        let client = self
            .client
            .as_ref()
            .map_err(|e| TransportError::Unreachable(e.clone()))?;
        let body = serde_json::json!({
            "model": self.cfg.model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.cfg.max_tokens,
        });
        let mut last = TransportError::Timeout;
        for attempt in 0..=self.cfg.retries {
            if attempt > 0 {
                std::thread::sleep(self.cfg.backoff * 2u32.pow(attempt - 1));
            }
            let mut req = client.post(self.cfg.endpoint()).json(&body);
            if let Ok(key) = std::env::var(&self.cfg.api_key_env) {
                if !key.is_empty() {
                    req = req.bearer_auth(key);
                }
            }
            let resp = match req.send() {
                Ok(r) => r,
                Err(e) => {
                    last = if e.is_timeout() {
                        TransportError::Timeout
                    } else {
                        TransportError::Unreachable(short(&e))
                    };
                    continue;
                }
            };
            let status = resp.status();
            let text = match resp.text() {
                Ok(t) => t,
                Err(e) => {
                    last = if e.is_timeout() {
                        TransportError::Timeout
                    } else {
                        TransportError::Malformed(short(&e))
                    };
                    continue;
                }
            };
            if !status.is_success() {
                last = TransportError::Http(status.as_u16(), text.chars().take(200).collect());
                // Client errors will not improve on retry; server errors may.
                if status.is_client_error() && status.as_u16() != 429 {
                    return Err(last);
                }
                continue;
            }
            let v: serde_json::Value = match serde_json::from_str(&text) {
                Ok(v) => v,
                Err(e) => {
                    last = TransportError::Malformed(format!("not JSON ({e})"));
                    continue;
                }
            };
            return match v["choices"][0]["message"]["content"].as_str() {
                Some(c) => Ok(c.to_string()),
                None => Err(TransportError::Malformed(
                    "no choices[0].message.content string".into(),
                )),
            };
        }
        Err(last)
    }

    /// Instruction → checked workflow, falling back to `offline` on any failure.
    pub fn instantiate(&self, instruction: &str, offline: &OfflineInstantiator) -> LlmOutcome {
        self.instantiate_noted(instruction, "", offline, &Learned::default())
    }

    /// The same, with `note` (what an episode has learned, for a repair)
    /// after the instruction in the request; the fallback is the offline
    /// reading with `learned`. The note is part of the cache key.
    pub fn instantiate_noted(
        &self,
        instruction: &str,
        note: &str,
        offline: &OfflineInstantiator,
        learned: &Learned,
    ) -> LlmOutcome {
        let key = if note.is_empty() {
            instruction.to_string()
        } else {
            format!("{instruction}\u{0}{note}")
        };
        if let Some(hit) = self.cache_get(&key, instruction) {
            return hit;
        }
        let fallback = |reason: String, turns: Vec<Turn>| {
            let off = offline.instantiate_learned(instruction, learned);
            match off {
                Ok(o) => LlmOutcome {
                    workflow: o.workflow,
                    dsl: o.dsl,
                    source: Source::Fallback { reason },
                    turns,
                },
                Err(d) => {
                    // The offline instantiator always checks; if it ever does not, say so loudly.
                    let msg = render_all(&d);
                    let wf = Workflow {
                        name: "empty".into(),
                        instruction: Some(instruction.into()),
                        stages: vec![],
                    };
                    LlmOutcome {
                        workflow: wf,
                        dsl: String::new(),
                        source: Source::Fallback {
                            reason: format!("{reason}; offline failed too: {msg}"),
                        },
                        turns,
                    }
                }
            }
        };
        let mut messages = vec![
            serde_json::json!({"role": "system", "content": self.system_prompt()}),
            serde_json::json!({"role": "user", "content": if note.is_empty() {
                format!("Instruction: {instruction}")
            } else {
                format!("Instruction: {instruction}\n\n{note}")
            }}),
        ];
        let mut turns = vec![];
        for turn in 0..=self.cfg.repair_turns {
            let reply = match self.chat(&messages) {
                Ok(r) => r,
                Err(e) => return fallback(e.to_string(), turns),
            };
            let dsl = extract_dsl(&reply, instruction);
            let src = SourceFile::new("<llm reply>", dsl.clone());
            match Workflow::from_source(&src, self.schema, self.onto) {
                Ok(wf) if !wf.stages.is_empty() => {
                    turns.push(Turn { turn, error: None });
                    let out = LlmOutcome {
                        workflow: wf,
                        dsl,
                        source: Source::Llm { repairs: turn },
                        turns,
                    };
                    self.cache_put(&key, instruction, &out);
                    return out;
                }
                Ok(_) => {
                    turns.push(Turn {
                        turn,
                        error: Some("the workflow has no stages".into()),
                    });
                }
                Err(d) => {
                    let rendered = render_all(&d[..d.len().min(3)]);
                    turns.push(Turn {
                        turn,
                        error: Some(d[0].message.clone()),
                    });
                    messages.push(serde_json::json!({"role": "assistant", "content": reply}));
                    messages.push(serde_json::json!({
                        "role": "user",
                        "content": format!("The checker rejected that workflow:\n{rendered}\nReply with the corrected workflow only, in one ```cf code block."),
                    }));
                }
            }
        }
        let last = turns
            .last()
            .and_then(|t| t.error.clone())
            .unwrap_or_default();
        fallback(
            format!(
                "the reply did not check after {} repair turn(s): {last}",
                self.cfg.repair_turns
            ),
            turns,
        )
    }

    /// `key` is the instruction, with the note of a repair when there is one.
    fn cache_path(&self, key: &str) -> Option<PathBuf> {
        let dir = self.cfg.cache_dir.as_ref()?;
        let key = format!("{key}\u{0}{}\u{0}{PROMPT_VERSION}", self.cfg.model);
        Some(
            dir.join("llm")
                .join(format!("{:016x}.json", fnv1a(key.as_bytes()))),
        )
    }

    fn cache_get(&self, key: &str, instruction: &str) -> Option<LlmOutcome> {
        let p = self.cache_path(key)?;
        let text = std::fs::read_to_string(&p).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        // Guard against hash collisions and stale formats.
        if v["key"].as_str().unwrap_or(v["instruction"].as_str()?) != key
            || v["instruction"].as_str()? != instruction
            || v["model"].as_str()? != self.cfg.model
            || v["prompt_version"].as_str()? != PROMPT_VERSION
        {
            return None;
        }
        let dsl = v["dsl"].as_str()?.to_string();
        let wf = Workflow::from_source(
            &SourceFile::new("<llm cache>", dsl.clone()),
            self.schema,
            self.onto,
        )
        .ok()?;
        Some(LlmOutcome {
            workflow: wf,
            dsl,
            source: Source::Cache,
            turns: vec![],
        })
    }

    fn cache_put(&self, key: &str, instruction: &str, out: &LlmOutcome) {
        let Some(p) = self.cache_path(key) else {
            return;
        };
        let v = serde_json::json!({
            "key": key,
            "instruction": instruction,
            "model": self.cfg.model,
            "prompt_version": PROMPT_VERSION,
            "dsl": out.dsl,
            "source": out.source,
        });
        // Write then rename: a crash never leaves a half-written entry.
        let Some(dir) = p.parent() else { return };
        if std::fs::create_dir_all(dir).is_err() {
            return;
        }
        let tmp = p.with_extension(format!("tmp{}", std::process::id()));
        if std::fs::write(&tmp, v.to_string()).is_ok() {
            let _ = std::fs::rename(&tmp, &p);
        }
    }
}

fn short(e: &reqwest::Error) -> String {
    // reqwest errors carry the URL but never headers: safe to show.
    let mut s = e.to_string();
    let mut src = std::error::Error::source(e);
    while let Some(inner) = src {
        s.push_str(&format!(": {inner}"));
        src = inner.source();
    }
    s.chars().take(300).collect()
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The DSL inside a reply: the first fenced block if any, else from
/// `workflow` to the last `}`. The instruction line is set to the real
/// instruction so spans are measured against it.
pub fn extract_dsl(reply: &str, instruction: &str) -> String {
    let body = match reply.find("```") {
        Some(a) => {
            let rest = &reply[a + 3..];
            let rest = rest.find('\n').map(|n| &rest[n + 1..]).unwrap_or(rest);
            match rest.find("```") {
                Some(b) => &rest[..b],
                None => rest,
            }
        }
        None => reply,
    };
    let start = body.find("workflow").unwrap_or(0);
    let end = body.rfind('}').map(|e| e + 1).unwrap_or(body.len());
    let text = if start < end { &body[start..end] } else { body };
    let quoted = quote(instruction);
    let mut out = String::new();
    let mut replaced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("instruction ") {
            out.push_str(&format!("  instruction {quoted}\n"));
            replaced = true;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !replaced {
        if let Some(brace) = out.find('{') {
            out.insert_str(brace + 1, &format!("\n  instruction {quoted}"));
        }
    }
    out
}

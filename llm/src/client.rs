//! The LLM path of contract instantiation: any OpenAI-compatible
//! chat-completions endpoint (llama.cpp server, vLLM, Ollama, hosted APIs).
//!
//! The model's one job is a *reading* of the instruction (clauses, actions,
//! targets; [`contextflow::instantiate::reading`]), written as JSON under a
//! schema or grammar made from the project's own files and sent the way the
//! server expects ([`Structured`]). The reading becomes contracts through
//! the offline instantiator's own builder, so the model never writes
//! condition syntax. The reply is untrusted all the same: one that does not
//! parse or check (an unknown label past the schema, a quote that is not in
//! the instruction, no terminal stage) gets up to `repair_turns` further
//! turns quoting the located error; after that the offline instantiator
//! takes over and the reason is recorded. Transport faults (refused
//! connection, timeouts, HTTP errors, malformed JSON) are retried a bounded
//! number of times with backoff, then fall back the same way. Nothing here
//! can hang past its timeouts or panic on a reply.
//!
//! The API key is read from the environment variable named in
//! [`LlmConfig::api_key_env`] and never logged or echoed. Successful
//! readings are cached on disk by instruction, model and prompt version.

use contextflow::diag::{render_all, SourceFile};
use contextflow::instantiate::reading::{self, Vocabulary};
use contextflow::instantiate::{Learned, OfflineInstantiator};
use contextflow::lang::Schema;
use contextflow::Ontology;
use contextflow::Workflow;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

/// Bump when the prompt or the reply format changes: it is part of the cache key.
pub const PROMPT_VERSION: &str = "cf-reading-1";

/// How the reply is held to the reading's shape: each family of server
/// takes the constraint in a field of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Structured {
    /// Ask the server which it is (`GET /v1/models`: llama.cpp's servers
    /// take the grammar, vLLM its guided JSON, anything else the OpenAI
    /// JSON schema).
    Auto,
    /// llama.cpp's `grammar` field (llama-server and llama-cpp-python) with
    /// the GBNF of [`reading::gbnf`] for this instruction: stage texts can
    /// only be runs of the instruction's own words, and only the last stage
    /// is terminal. The strongest constraint.
    Grammar,
    /// OpenAI's `response_format: {"type": "json_schema", ...}` with the
    /// reading's JSON schema, strict (OpenAI, Ollama, vLLM, llama-server).
    JsonSchema,
    /// llama-cpp-python's `response_format: {"type": "json_object",
    /// "schema": ...}` (its server's own spelling of a schema).
    JsonObject,
    /// vLLM's `guided_json` request field.
    GuidedJson,
    /// No constraint: the prompt alone asks for the JSON.
    Prompt,
}

impl Structured {
    /// Every mode with its flag name, the one list `parse`, `name` and
    /// `--help` read.
    const ALL: [(&'static str, Structured); 6] = [
        ("auto", Structured::Auto),
        ("grammar", Structured::Grammar),
        ("json-schema", Structured::JsonSchema),
        ("json-object", Structured::JsonObject),
        ("guided-json", Structured::GuidedJson),
        ("prompt", Structured::Prompt),
    ];

    pub fn names() -> impl Iterator<Item = &'static str> {
        Structured::ALL.iter().map(|(n, _)| *n)
    }

    pub fn parse(name: &str) -> Option<Structured> {
        Structured::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, m)| *m)
    }

    pub fn name(self) -> &'static str {
        Structured::ALL
            .iter()
            .find(|(_, m)| *m == self)
            .map_or("auto", |(n, _)| n)
    }

    /// The mode for a server whose `/v1/models` answered `models`.
    pub fn detect(models: &serde_json::Value) -> Structured {
        let owners: Vec<&str> = models["data"]
            .as_array()
            .map(|a| a.iter().filter_map(|m| m["owned_by"].as_str()).collect())
            .unwrap_or_default();
        if owners.contains(&"vllm") {
            Structured::GuidedJson
        } else if owners.iter().any(|o| *o == "llamacpp" || *o == "me") {
            // llama-server says "llamacpp"; llama-cpp-python's server "me".
            Structured::Grammar
        } else {
            Structured::JsonSchema
        }
    }
}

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
    /// How the reply is constrained.
    pub structured: Structured,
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
            structured: Structured::Auto,
            cache_dir: default_cache_dir(),
        }
    }

    fn endpoint(&self, path: &str) -> String {
        if self.base_url.ends_with("/v1") {
            format!("{}/{path}", self.base_url)
        } else {
            format!("{}/v1/{path}", self.base_url)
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
    /// Tokens of the request and of the reply, as the server counted them.
    pub prompt_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
}

#[derive(Debug, Clone)]
pub struct LlmOutcome {
    pub workflow: Workflow,
    /// The contracts built, as DSL.
    pub dsl: String,
    /// The reading they were built from (the model's reply), when the model's.
    pub reading: Option<String>,
    pub source: Source,
    pub turns: Vec<Turn>,
    /// The constraint the request carried (after detection).
    pub structured: Structured,
}

/// One reply: its content and the server's token counts.
struct Reply {
    content: String,
    prompt_tokens: Option<u64>,
    completion_tokens: Option<u64>,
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
    /// The mode `Structured::Auto` resolved to, asked once.
    detected: OnceLock<Structured>,
    /// The prompt's fixed part, made once.
    prompt: OnceLock<String>,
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
            detected: OnceLock::new(),
            prompt: OnceLock::new(),
        }
    }

    /// The system prompt: the reply's fields, the closed vocabularies, and
    /// two instructions read by the offline instantiator as examples. The
    /// schema or grammar carries the exact shape; the prompt says what the
    /// fields mean.
    pub fn system_prompt(&self) -> &str {
        self.prompt.get_or_init(|| self.make_prompt())
    }

    fn make_prompt(&self) -> String {
        let v = Vocabulary::new(self.schema, self.onto);
        let offline = OfflineInstantiator::new(self.schema, self.onto);
        let mut s = String::from(
            "Split a robot's route instruction into stages, in order, and say what each is about. Reply with JSON only.\n\
Each stage: text = the clause copied word for word from the instruction (the stages together cover it, one motion each); \
action; target = the room, door or object the stage is about, or null; relation = how the motion relates to the target; \
modifiers = words that pick out the target; executor = null; terminal = true only for the last stage, where the robot stops.\n",
        );
        s.push_str(&format!("Actions: {}.\n", v.actions.join(", ")));
        s.push_str(&format!("Relations: {}.\n", v.relations.join(", ")));
        s.push_str(&format!("Targets: {}.\n\n", v.labels.join(", ")));
        for ex in [
            "Walk past the dining table and stop at the fridge.",
            "Exit the bedroom, turn left and enter the bathroom. Wait by the sink.",
        ] {
            s.push_str(&format!(
                "Instruction: {ex}\n{}\n\n",
                reading::to_reply(&offline.reading(ex))
            ));
        }
        s
    }

    /// The structured-output mode in force: the configured one, or the one
    /// the server's `/v1/models` suggests.
    pub fn structured(&self) -> Structured {
        if self.cfg.structured != Structured::Auto {
            return self.cfg.structured;
        }
        *self.detected.get_or_init(|| {
            let models = self.client.as_ref().ok().and_then(|c| {
                let req = self.authorised(c.get(self.cfg.endpoint("models")));
                let r = req.send().ok().filter(|r| r.status().is_success())?;
                serde_json::from_str::<serde_json::Value>(&r.text().ok()?).ok()
            });
            models.map_or(Structured::JsonSchema, |m| Structured::detect(&m))
        })
    }

    /// The request's bearer token, when the key's variable is set.
    fn authorised(
        &self,
        req: reqwest::blocking::RequestBuilder,
    ) -> reqwest::blocking::RequestBuilder {
        match std::env::var(&self.cfg.api_key_env) {
            Ok(key) if !key.is_empty() => req.bearer_auth(key),
            _ => req,
        }
    }

    /// The request fields that carry the constraint for `instruction` in
    /// `mode` (made once per instruction, sent on every turn).
    pub fn constraint(
        &self,
        instruction: &str,
        mode: Structured,
    ) -> serde_json::Map<String, serde_json::Value> {
        let offline = OfflineInstantiator::new(self.schema, self.onto);
        let v = Vocabulary::new(self.schema, self.onto).named_in(&offline, instruction);
        let mut fields = serde_json::Map::new();
        match mode {
            Structured::Grammar => {
                fields.insert(
                    "grammar".into(),
                    reading::gbnf(&v, Some(instruction)).into(),
                );
            }
            Structured::JsonSchema => {
                fields.insert(
                    "response_format".into(),
                    serde_json::json!({
                        "type": "json_schema",
                        "json_schema": {"name": "reading", "strict": true, "schema": reading::json_schema(&v)},
                    }),
                );
            }
            Structured::JsonObject => {
                fields.insert(
                    "response_format".into(),
                    serde_json::json!({"type": "json_object", "schema": reading::json_schema(&v)}),
                );
            }
            Structured::GuidedJson => {
                fields.insert("guided_json".into(), reading::json_schema(&v));
            }
            Structured::Auto | Structured::Prompt => {}
        }
        fields
    }

    /// The request body: the messages and the constraint's fields.
    fn request(
        &self,
        messages: &[serde_json::Value],
        constraint: &serde_json::Map<String, serde_json::Value>,
    ) -> serde_json::Value {
        let mut body = serde_json::json!({
            "model": self.cfg.model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.cfg.max_tokens,
        });
        for (k, v) in constraint {
            body[k] = v.clone();
        }
        body
    }

    fn chat(&self, body: &serde_json::Value) -> Result<Reply, TransportError> {
        let client = self
            .client
            .as_ref()
            .map_err(|e| TransportError::Unreachable(e.clone()))?;
        let mut last = TransportError::Timeout;
        for attempt in 0..=self.cfg.retries {
            if attempt > 0 {
                std::thread::sleep(self.cfg.backoff * 2u32.pow(attempt - 1));
            }
            let req = self.authorised(
                client
                    .post(self.cfg.endpoint("chat/completions"))
                    .json(body),
            );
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
                Some(c) => Ok(Reply {
                    content: c.to_string(),
                    prompt_tokens: v["usage"]["prompt_tokens"].as_u64(),
                    completion_tokens: v["usage"]["completion_tokens"].as_u64(),
                }),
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
    /// after the instruction in the request; the contracts are built with
    /// `learned`, from the model's reading or the offline one. The note is
    /// part of the cache key.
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
        if let Some(hit) = self.cache_get(&key, instruction, offline, learned) {
            return hit;
        }
        let mode = self.structured();
        let fallback = |reason: String, turns: Vec<Turn>| {
            let off = offline.instantiate_learned(instruction, learned);
            match off {
                Ok(o) => LlmOutcome {
                    workflow: o.workflow,
                    dsl: o.dsl,
                    reading: None,
                    source: Source::Fallback { reason },
                    turns,
                    structured: mode,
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
                        reading: None,
                        source: Source::Fallback {
                            reason: format!("{reason}; offline failed too: {msg}"),
                        },
                        turns,
                        structured: mode,
                    }
                }
            }
        };
        // One user message, the fixed text first: some chat formats drop a
        // system role (llama-cpp-python's Gemma format does, as Gemma's own
        // template folds it into the first user turn), and a fixed prefix
        // is reused from the server's prompt cache.
        let mut messages = vec![
            serde_json::json!({"role": "user", "content": if note.is_empty() {
                format!("{}Instruction: {instruction}\n", self.system_prompt())
            } else {
                format!("{}Instruction: {instruction}\n{note}\n", self.system_prompt())
            }}),
        ];
        let constraint = self.constraint(instruction, mode);
        let mut turns = vec![];
        for turn in 0..=self.cfg.repair_turns {
            let reply = match self.chat(&self.request(&messages, &constraint)) {
                Ok(r) => r,
                Err(e) => return fallback(e.to_string(), turns),
            };
            let text = extract_json(&reply.content);
            let mut record = |error: Option<String>| {
                turns.push(Turn {
                    turn,
                    error,
                    prompt_tokens: reply.prompt_tokens,
                    completion_tokens: reply.completion_tokens,
                })
            };
            match self.build(instruction, text, offline, learned) {
                Ok((workflow, dsl)) => {
                    record(None);
                    let out = LlmOutcome {
                        workflow,
                        dsl,
                        reading: Some(text.to_string()),
                        source: Source::Llm { repairs: turn },
                        turns,
                        structured: mode,
                    };
                    self.cache_put(&key, instruction, &out);
                    return out;
                }
                Err((first, rendered)) => {
                    record(Some(first));
                    messages
                        .push(serde_json::json!({"role": "assistant", "content": reply.content}));
                    messages.push(serde_json::json!({
                        "role": "user",
                        "content": format!("That reply does not check:\n{rendered}\nReply with the corrected JSON only."),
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

    /// A reply's reading, built into checked contracts by the offline
    /// instantiator's builder; or the first error and the rendered ones.
    fn build(
        &self,
        instruction: &str,
        reply: &str,
        offline: &OfflineInstantiator,
        learned: &Learned,
    ) -> Result<(Workflow, String), (String, String)> {
        let src = SourceFile::new("<llm reply>", reply.to_string());
        let fail = |d: Vec<contextflow::diag::Diagnostic>| {
            let first = d.first().map(|d| d.message.clone()).unwrap_or_default();
            (first, render_all(&d[..d.len().min(3)]))
        };
        let clauses =
            reading::parse_reply(&src, instruction, self.schema, self.onto).map_err(fail)?;
        let built = offline.build(instruction, clauses, learned).map_err(fail)?;
        if built.workflow.stages.is_empty() {
            return Err(("the workflow has no stages".into(), String::new()));
        }
        Ok((built.workflow, built.dsl))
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

    /// A cached reading, built again (the builder's reach and lessons are
    /// this call's, not the cached call's).
    fn cache_get(
        &self,
        key: &str,
        instruction: &str,
        offline: &OfflineInstantiator,
        learned: &Learned,
    ) -> Option<LlmOutcome> {
        let p = self.cache_path(key)?;
        let text = std::fs::read_to_string(&p).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        // Guard against hash collisions and stale formats.
        if v["key"].as_str()? != key
            || v["instruction"].as_str()? != instruction
            || v["model"].as_str()? != self.cfg.model
            || v["prompt_version"].as_str()? != PROMPT_VERSION
        {
            return None;
        }
        let reading = v["reading"].as_str()?.to_string();
        let (workflow, dsl) = self.build(instruction, &reading, offline, learned).ok()?;
        Some(LlmOutcome {
            workflow,
            dsl,
            reading: Some(reading),
            source: Source::Cache,
            turns: vec![],
            structured: self.cfg.structured,
        })
    }

    fn cache_put(&self, key: &str, instruction: &str, out: &LlmOutcome) {
        let (Some(p), Some(reading)) = (self.cache_path(key), out.reading.as_ref()) else {
            return;
        };
        let v = serde_json::json!({
            "key": key,
            "instruction": instruction,
            "model": self.cfg.model,
            "prompt_version": PROMPT_VERSION,
            "reading": reading,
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

/// The JSON inside a reply: all of it when unconstrained models wrap it
/// in a fenced block or prose, from the first `{` to the last `}`.
pub fn extract_json(reply: &str) -> &str {
    match (reply.find('{'), reply.rfind('}')) {
        (Some(a), Some(b)) if a < b => &reply[a..=b],
        _ => reply.trim(),
    }
}

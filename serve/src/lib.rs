//! `contextflow serve`: the engine as a JSON-lines service, over standard
//! input and output, a Unix domain socket, or TCP on loopback (the shape a
//! ROS 2 bridge node or a Python VLN loop talks to). Each connection holds
//! its own sessions; every session decides with the engine in force, which
//! `--watch` swaps between two decisions when the rule files change and
//! check.
//!
//! The service treats its clients as untrusted (docs/serve.md, "Threat
//! model"): the files they name are confined ([`files`]), TCP clients
//! present a token ([`auth`]), and what one client may hold is bounded
//! ([`transport::Limits`]).

pub mod auth;
pub mod files;
mod protocol;
mod remote_port;
pub mod transport;

use auth::Token;
use contextflow::diag::{render_all, Diagnostic, ReadCode, RunCode};
use contextflow::project::Project;
use contextflow::{LiveEngine, ReloadOutcome, RuleWatch};
use files::Files;
pub use protocol::{Connection, Shared, MAX_SESSIONS};
use serde_json::json;
use std::io::Write;
use std::net::{SocketAddr, TcpListener};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use transport::{accept_loop, serve_stream, Gate, Limits, Untimed};

/// Where the server takes its clients.
#[derive(Debug, Clone)]
pub enum Listen {
    /// One client: the process on the other end of standard input and output.
    Stdio,
    /// A Unix domain socket at this path, created with mode 0600: the
    /// recommended local transport (the file's mode says who may connect).
    Socket(PathBuf),
    /// TCP on a loopback address.
    Tcp(String),
}

/// How TCP clients prove who they are.
#[derive(Debug, Clone)]
pub enum TcpAuth {
    /// The token in this file (made, mode 0600, if there is none).
    TokenFile(PathBuf),
    /// No authentication: any local process may open sessions.
    None,
}

/// `serve`'s options.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub listen: Listen,
    /// With [`Listen::Tcp`]: how clients authenticate (required).
    pub auth: Option<TcpAuth>,
    pub rules: Option<PathBuf>,
    pub watch: bool,
    pub poll_ms: u64,
    /// Folders besides the project root that contract paths may name.
    pub allow: Vec<PathBuf>,
    /// The folder traces are written in; without one, none are.
    pub trace_dir: Option<PathBuf>,
    pub limits: Limits,
}

fn fail(code: impl Into<contextflow::diag::Code>, msg: impl Into<String>) -> Vec<Diagnostic> {
    vec![Diagnostic::error(code, msg)]
}

/// Runs the server until its input ends (stdio) or it is killed.
pub fn run(project: &Project, opts: ServeOptions) -> Result<(), Vec<Diagnostic>> {
    let gate = match (&opts.listen, &opts.auth) {
        (Listen::Tcp(_), None) => {
            return Err(fail(
                RunCode::Usage,
                "`serve --listen` needs `--token-file FILE` (clients present its token in a first `hello` message), or `--no-auth` to let any local process in; `--socket PATH` is the recommended local transport",
            ))
        }
        (Listen::Tcp(_), Some(TcpAuth::TokenFile(_))) => Gate::Hello,
        (Listen::Tcp(_), Some(TcpAuth::None)) => Gate::Open,
        (_, Some(_)) => {
            return Err(fail(
                RunCode::Usage,
                "`--token-file` and `--no-auth` go with `--listen` (a Unix socket is guarded by its file mode; standard input by the process that started the server)",
            ))
        }
        _ => Gate::Open,
    };
    let token = match &opts.auth {
        Some(TcpAuth::TokenFile(path)) => {
            let (token, created) =
                Token::load_or_create(path).map_err(|e| fail(RunCode::Usage, e))?;
            if created {
                eprintln!("serve: wrote a new token to {} (mode 0600)", path.display());
            }
            Some(token)
        }
        Some(TcpAuth::None) => {
            eprintln!("serve: warning: --no-auth: any process on this machine may connect and open sessions");
            None
        }
        None => None,
    };
    let root = project.root.as_deref();
    let files = Files::new(root, &opts.allow, opts.trace_dir.as_deref())
        .map_err(|e| fail(RunCode::Usage, e))?;
    let engine = project.engine(opts.rules.as_deref())?;
    let live = LiveEngine::new(engine);
    let shared = Arc::new(Shared {
        live: live.clone(),
        reloads: std::sync::Mutex::new(vec![]),
        files,
        token,
    });
    let _watching = if opts.watch {
        Some(watch(project, &opts, &shared, &live)?)
    } else {
        None
    };
    match &opts.listen {
        Listen::Stdio => {
            let stdin = std::io::stdin();
            let stdout = std::io::stdout();
            serve_stream(
                &shared,
                "stdin".into(),
                Untimed(stdin.lock()),
                stdout.lock(),
                &opts.limits,
                Gate::Open,
                false,
            )
            .map_err(|e| fail(ReadCode::Io, format!("serve: {e}")))?;
        }
        Listen::Tcp(addr) => {
            let listener = bind_tcp(addr)?;
            let bound = listener
                .local_addr()
                .map_err(|e| fail(ReadCode::Io, format!("cannot listen on {addr}: {e}")))?;
            announce(json!({"event": "listening", "address": bound.to_string()}));
            accept_loop(&shared, &opts.limits, gate, || {
                let (s, peer) = listener.accept()?;
                Ok((s, format!("tcp {peer}")))
            });
        }
        Listen::Socket(path) => {
            let listener = bind_unix(path)?;
            announce(json!({"event": "listening", "socket": path.display().to_string()}));
            let mut n = 0u64;
            accept_loop(&shared, &opts.limits, Gate::Open, || {
                let (s, _) = listener.accept()?;
                n += 1;
                Ok((s, format!("socket {n}")))
            });
        }
    }
    Ok(())
}

/// The first line on standard output says where to connect.
fn announce(event: serde_json::Value) {
    println!("{event}");
    let _ = std::io::stdout().flush();
}

fn bind_tcp(addr: &str) -> Result<TcpListener, Vec<Diagnostic>> {
    let parsed: SocketAddr = addr.parse().map_err(|_| {
        fail(
            RunCode::Usage,
            format!("`--listen {addr}` is not an address and port (127.0.0.1:7878, [::1]:7878)"),
        )
    })?;
    if !parsed.ip().is_loopback() {
        return Err(fail(
            RunCode::Usage,
            format!("`--listen {addr}` is not a loopback address: serve listens on 127.0.0.1 or ::1 only (reach it from elsewhere through a tunnel)"),
        ));
    }
    TcpListener::bind(parsed)
        .map_err(|e| fail(ReadCode::Io, format!("cannot listen on {addr}: {e}")))
}

/// Binds a Unix socket at `path` that only this user can connect to. The
/// socket is made in a fresh private folder, given mode 0600 and only then
/// renamed into place, so no other user can connect in between. A stale
/// socket left by a killed server is replaced; a live one, or any other
/// file, is not.
fn bind_unix(path: &Path) -> Result<UnixListener, Vec<Diagnostic>> {
    let io = |what: &str, e: std::io::Error| {
        fail(
            ReadCode::Io,
            format!("cannot {what} the socket `{}`: {e}", path.display()),
        )
    };
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_socket() => {
            if UnixStream::connect(path).is_ok() {
                return Err(fail(
                    RunCode::Usage,
                    format!("a server already listens on `{}`", path.display()),
                ));
            }
            std::fs::remove_file(path).map_err(|e| io("replace the stale", e))?;
        }
        Ok(_) => {
            return Err(fail(
                RunCode::Usage,
                format!(
                    "`{}` exists and is not a socket: serve never replaces a file",
                    path.display()
                ),
            ))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io("look at", e)),
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let private = parent.join(format!(".contextflow-serve-{}", std::process::id()));
    std::fs::create_dir(&private).map_err(|e| io("prepare", e))?;
    let made = (|| {
        std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o700))?;
        let inside = private.join("socket");
        let listener = UnixListener::bind(&inside)?;
        std::fs::set_permissions(&inside, std::fs::Permissions::from_mode(0o600))?;
        std::fs::rename(&inside, path)?;
        Ok(listener)
    })();
    let _ = std::fs::remove_dir_all(&private);
    made.map_err(|e| io("create", e))
}

/// Starts the watcher of the rule and contract files (`--watch`). It reads
/// only what the operator named: the rule files and the project's own
/// contracts, schema and ontology.
fn watch(
    project: &Project,
    opts: &ServeOptions,
    shared: &Arc<Shared>,
    live: &LiveEngine,
) -> Result<contextflow::runtime::Watching, Vec<Diagnostic>> {
    let contracts: Vec<PathBuf> = project
        .root
        .iter()
        .map(|r| r.join("contracts"))
        .filter(|p| p.is_dir())
        .collect();
    let watch = RuleWatch::new(project, opts.rules.as_deref(), &contracts).map_err(|d| vec![d])?;
    eprintln!(
        "serve: watching {} file(s) for changes",
        watch.files().len()
    );
    let log = shared.clone();
    watch
        .spawn(
            live.clone(),
            Duration::from_millis(opts.poll_ms),
            move |r| {
                let (outcome, digest) = match &r.outcome {
                    ReloadOutcome::Swapped { digest } => ("swapped", Some(digest.clone())),
                    ReloadOutcome::Unchanged => ("unchanged", None),
                    ReloadOutcome::Refused => ("refused", None),
                };
                eprintln!(
                    "serve: reload {outcome}{} in {:.2} ms",
                    digest
                        .as_deref()
                        .map(|d| format!(" (rules {d})"))
                        .unwrap_or_default(),
                    r.took.as_secs_f64() * 1e3
                );
                if !r.diagnostics.is_empty() {
                    eprint!("{}", render_all(&r.diagnostics));
                }
                let event = json!({
                    "event": "reload",
                    "outcome": outcome,
                    "rules": digest,
                    "took_ms": r.took.as_secs_f64() * 1e3,
                    "rendered": render_all(&r.diagnostics),
                    "diagnostics": r.diagnostics,
                });
                log.reloads
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(event);
            },
        )
        .map_err(|e| fail(ReadCode::Io, format!("cannot start the watcher: {e}")))
}

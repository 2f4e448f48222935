//! `contextflow serve`: the engine as a JSON-lines service, over standard
//! input and output or over TCP on loopback (the shape a ROS 2 bridge node
//! or a Python VLN loop talks to). Each connection holds its own sessions;
//! every session decides with the engine in force, which `--watch` swaps
//! between two decisions when the rule files change and check.

mod protocol;
mod remote_port;

use crate::error::{fail, CmdResult};
use contextflow::diag::{render_all, ReadCode, RunCode};
use contextflow::project::Project;
use contextflow::{LiveEngine, ReloadOutcome, RuleWatch};
use protocol::{Connection, Shared};
use serde_json::json;
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// `serve`'s options.
pub struct ServeArgs {
    pub listen: Option<String>,
    pub rules: Option<PathBuf>,
    pub watch: bool,
    pub poll_ms: u64,
    pub max_message: usize,
}

pub fn cmd_serve(project: &Project, args: ServeArgs) -> CmdResult {
    let engine = project.engine(args.rules.as_deref())?;
    let live = LiveEngine::new(engine);
    let shared = Arc::new(Shared {
        live: live.clone(),
        reloads: std::sync::Mutex::new(vec![]),
    });
    let _watching = if args.watch {
        let contracts: Vec<PathBuf> = project
            .root
            .iter()
            .map(|r| r.join("contracts"))
            .filter(|p| p.is_dir())
            .collect();
        let watch =
            RuleWatch::new(project, args.rules.as_deref(), &contracts).map_err(|d| vec![d])?;
        let files = watch
            .files()
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>();
        eprintln!("serve: watching {} file(s) for changes", files.len());
        let log = shared.clone();
        Some(
            watch
                .spawn(
                    live.clone(),
                    Duration::from_millis(args.poll_ms),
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
                .map_err(|e| fail(ReadCode::Io, format!("cannot start the watcher: {e}")))?,
        )
    } else {
        None
    };
    match &args.listen {
        None => {
            let stdin = std::io::stdin();
            let stdout = std::io::stdout();
            serve_stream(
                &shared,
                "stdin".into(),
                stdin.lock(),
                stdout.lock(),
                args.max_message,
            )
            .map_err(|e| fail(ReadCode::Io, format!("serve: {e}")))?;
        }
        Some(addr) => listen(&shared, addr, args.max_message)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// Accepts connections on a loopback address, a thread each, until killed.
fn listen(
    shared: &Arc<Shared>,
    addr: &str,
    max_message: usize,
) -> Result<(), Vec<contextflow::Diagnostic>> {
    let parsed: SocketAddr = addr.parse().map_err(|_| {
        fail(
            RunCode::Usage,
            format!("`--listen {addr}` is not an address and port (127.0.0.1:7878, [::1]:7878)"),
        )
    })?;
    if !parsed.ip().is_loopback() {
        return Err(fail(
            RunCode::Usage,
            format!("`--listen {addr}` is not a loopback address: the protocol has no authentication, so serve listens on 127.0.0.1 or ::1 only (reach it from elsewhere through a tunnel)"),
        ));
    }
    let listener = TcpListener::bind(parsed)
        .map_err(|e| fail(ReadCode::Io, format!("cannot listen on {addr}: {e}")))?;
    let bound = listener
        .local_addr()
        .map_err(|e| fail(ReadCode::Io, format!("cannot listen on {addr}: {e}")))?;
    // The first line on stdout says where to connect (port 0 picks one).
    println!(
        "{}",
        json!({"event": "listening", "address": bound.to_string()})
    );
    let _ = std::io::stdout().flush();
    for stream in listener.incoming() {
        let stream = match stream {
            Ok(s) => s,
            Err(e) => {
                eprintln!("serve: a connection failed: {e}");
                continue;
            }
        };
        let shared = shared.clone();
        let spawned = std::thread::Builder::new()
            .name("contextflow-conn".into())
            .spawn(move || {
                if let Err(e) = serve_tcp(&shared, stream, max_message) {
                    eprintln!("serve: {e}");
                }
            });
        if let Err(e) = spawned {
            eprintln!("serve: cannot start a connection thread: {e}");
        }
    }
    Ok(())
}

fn serve_tcp(shared: &Shared, stream: TcpStream, max_message: usize) -> std::io::Result<()> {
    let peer = stream
        .peer_addr()
        .map(|a| a.to_string())
        .unwrap_or_else(|_| "?".into());
    // Replies are small and awaited one by one: send each at once.
    stream.set_nodelay(true)?;
    let reader = BufReader::new(stream.try_clone()?);
    serve_stream(shared, format!("tcp {peer}"), reader, stream, max_message)
}

/// Reads messages line by line and answers each, until the input ends.
fn serve_stream(
    shared: &Shared,
    name: String,
    mut input: impl BufRead,
    output: impl Write,
    max_message: usize,
) -> std::io::Result<()> {
    use std::io::Read;
    let mut out = std::io::BufWriter::new(output);
    let mut conn = Connection::new(shared, name);
    let mut buf = Vec::with_capacity(4096);
    let mut lines = Vec::with_capacity(2);
    loop {
        buf.clear();
        let n = (&mut input)
            .take(max_message as u64 + 1)
            .read_until(b'\n', &mut buf)?;
        if n == 0 {
            return Ok(());
        }
        lines.clear();
        conn.events(&mut lines);
        if buf.last() != Some(&b'\n') && buf.len() > max_message {
            // Too long: answer once, then skip to the end of the line.
            lines.push(conn.refuse(
                ReadCode::TooLarge,
                format!("the message is longer than {max_message} bytes"),
                "one message per line, at most --max-message bytes",
            ));
            skip_line(&mut input)?;
        } else {
            while matches!(buf.last(), Some(b'\n' | b'\r')) {
                buf.pop();
            }
            if buf.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            match std::str::from_utf8(&buf) {
                Ok(text) => lines.push(conn.handle(text)),
                Err(e) => lines.push(conn.refuse(
                    RunCode::Message,
                    format!(
                        "the message is not UTF-8 text (byte {})",
                        e.valid_up_to() + 1
                    ),
                    "one JSON object per line, in UTF-8",
                )),
            }
        }
        for l in &lines {
            out.write_all(l.as_bytes())?;
            out.write_all(b"\n")?;
        }
        out.flush()?;
    }
}

/// Discards input up to and including the next newline.
fn skip_line(input: &mut impl BufRead) -> std::io::Result<()> {
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            return Ok(());
        }
        match chunk.iter().position(|b| *b == b'\n') {
            Some(i) => {
                input.consume(i + 1);
                return Ok(());
            }
            None => {
                let n = chunk.len();
                input.consume(n);
            }
        }
    }
}

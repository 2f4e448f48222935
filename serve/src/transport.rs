//! How messages reach the protocol: standard input and output, TCP on
//! loopback, or a Unix domain socket; and the bounds that keep one client
//! from hurting the server or the other clients.
//!
//! Each connection is served on a thread of its own, so a client that stalls
//! stalls only its own thread. What a client may hold is bounded: the number
//! of connections, how long a connection may sit idle, how long one message
//! may take to arrive (a line trickled byte by byte is cut off in time as
//! well as in size), and how long the server waits for a client to take a
//! reply it is not reading.

use crate::protocol::{Connection, Shared};
use contextflow::diag::{ReadCode, RunCode};
use serde_json::json;
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::os::unix::net::UnixStream;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What a connection may take of the server.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Longest message, in bytes; a longer one is answered `too-large` and
    /// skipped.
    pub max_message: usize,
    /// Connections open at once; one more is told so and closed.
    pub max_connections: usize,
    /// A connection with no message under way for this long is closed.
    pub idle_timeout: Duration,
    /// A message must arrive whole within this long of its first byte.
    pub line_timeout: Duration,
    /// A TCP connection that needs a token must say `hello` within this long.
    pub hello_timeout: Duration,
    /// A reply the client does not take within this long (its socket buffer
    /// stays full) ends the connection.
    pub write_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_message: 1 << 20,
            max_connections: 1024,
            idle_timeout: Duration::from_secs(300),
            line_timeout: Duration::from_secs(10),
            hello_timeout: Duration::from_secs(10),
            write_timeout: Duration::from_secs(10),
        }
    }
}

/// A byte source whose reads can be given a time limit.
pub trait TimedRead {
    /// Reads into `buf`, waiting at most `limit` (`None`: as long as it takes).
    fn read_within(&mut self, buf: &mut [u8], limit: Option<Duration>) -> std::io::Result<usize>;
}

impl<R: Read> TimedRead for Untimed<R> {
    fn read_within(&mut self, buf: &mut [u8], _: Option<Duration>) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

/// A source read without time limits: standard input, whose other end is
/// the process that started the server.
pub struct Untimed<R>(pub R);

/// A socket a connection thread owns: a TCP or a Unix stream. Both halves
/// of a connection use the one socket (one file descriptor), so a thousand
/// connections cost a thousand descriptors, not two thousand.
pub trait Socket: Send + Sized + 'static {
    /// Readies the socket for a connection: replies leave as soon as they
    /// are written, and a write waits at most `limit`.
    fn prepare(&self, limit: Duration) -> std::io::Result<()>;
    /// Reads, waiting at most `limit`.
    fn read_within(&self, buf: &mut [u8], limit: Option<Duration>) -> std::io::Result<usize>;
    /// Writes some of `buf`.
    fn write_some(&self, buf: &[u8]) -> std::io::Result<usize>;
    /// Ends the sending side, so the last line written reaches the client
    /// before the connection closes.
    fn end_sending(&self);
}

macro_rules! socket {
    ($t:ty, |$s:ident| $prepare:expr) => {
        impl Socket for $t {
            fn prepare(&self, limit: Duration) -> std::io::Result<()> {
                let $s = self;
                $prepare?;
                self.set_write_timeout(Some(limit))
            }
            fn read_within(
                &self,
                buf: &mut [u8],
                limit: Option<Duration>,
            ) -> std::io::Result<usize> {
                // A zero duration means "no limit" to the socket: keep a floor.
                self.set_read_timeout(limit.map(|d| d.max(Duration::from_millis(1))))?;
                Read::read(&mut &*self, buf)
            }
            fn write_some(&self, buf: &[u8]) -> std::io::Result<usize> {
                Write::write(&mut &*self, buf)
            }
            fn end_sending(&self) {
                let _ = self.shutdown(std::net::Shutdown::Write);
            }
        }
    };
}
// Replies are small and awaited one by one: TCP sends each at once.
socket!(TcpStream, |s| s.set_nodelay(true));
socket!(UnixStream, |_s| std::io::Result::Ok(()));

/// One direction of a connection's socket.
struct Half<'a, S>(&'a S);

impl<S: Socket> TimedRead for Half<'_, S> {
    fn read_within(&mut self, buf: &mut [u8], limit: Option<Duration>) -> std::io::Result<usize> {
        self.0.read_within(buf, limit)
    }
}

impl<S: Socket> Write for Half<'_, S> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write_some(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// What reading the next message gave.
#[derive(Debug, PartialEq, Eq)]
pub enum Next {
    /// A whole message (without its line end) is in the line buffer.
    Line,
    /// A message longer than the limit arrived and was skipped.
    TooLong,
    /// The input ended.
    End,
    /// No message began within the idle limit.
    Idle,
    /// A message began but did not end within the line limit.
    Slow,
}

/// Splits a byte stream into lines of at most `max` bytes, under time limits.
pub struct LineReader<R> {
    inner: R,
    max: usize,
    /// Bytes read past the last line handed out.
    pending: Vec<u8>,
    chunk: Vec<u8>,
    /// When the message now under way began (its first byte arrived).
    started: Option<Instant>,
    ended: bool,
}

impl<R: TimedRead> LineReader<R> {
    pub fn new(inner: R, max: usize) -> Self {
        LineReader {
            inner,
            max,
            pending: Vec::new(),
            chunk: vec![0; 64 << 10],
            started: None,
            ended: false,
        }
    }

    /// Reads the next message into `line`. `idle` is when to give up if no
    /// message has begun, `per_line` how long one may take once it has
    /// (both `None` for no limit).
    pub fn next(
        &mut self,
        line: &mut Vec<u8>,
        idle: Option<Instant>,
        per_line: Option<Duration>,
    ) -> std::io::Result<Next> {
        line.clear();
        let mut skipping = false;
        loop {
            if let Some(i) = self.pending.iter().position(|b| *b == b'\n') {
                skipping |= i > self.max;
                if skipping {
                    self.pending.drain(..=i);
                } else {
                    line.extend_from_slice(&self.pending[..i]);
                    self.pending.drain(..=i);
                }
                self.started = (!self.pending.is_empty()).then(Instant::now);
                return Ok(if skipping { Next::TooLong } else { Next::Line });
            }
            if self.pending.len() > self.max {
                skipping = true;
                self.pending.clear();
            }
            if self.ended {
                if skipping {
                    return Ok(Next::TooLong);
                }
                if self.pending.is_empty() {
                    return Ok(Next::End);
                }
                // A last message without its newline is still a message.
                line.append(&mut self.pending);
                return Ok(Next::Line);
            }
            let under_way = skipping || !self.pending.is_empty();
            let deadline = if under_way {
                let started = *self.started.get_or_insert_with(Instant::now);
                per_line.map(|d| started + d)
            } else {
                idle
            };
            let limit = match deadline {
                None => None,
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(left) if !left.is_zero() => Some(left),
                    _ => return Ok(if under_way { Next::Slow } else { Next::Idle }),
                },
            };
            match self.inner.read_within(&mut self.chunk, limit) {
                Ok(0) => self.ended = true,
                Ok(n) => {
                    if self.pending.is_empty() && !skipping {
                        self.started = Some(Instant::now());
                    }
                    self.pending.extend_from_slice(&self.chunk[..n]);
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }
}

/// Whether a connection must present the token before anything else.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    Open,
    Hello,
}

/// Why a connection ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Ended {
    /// The client closed its end.
    ByClient,
    /// The server closed it: idle, a message too slow, or refused at hello.
    ByServer(&'static str),
}

/// Reads messages and answers each, until the input ends or a limit is hit.
/// `timed` is false on standard input, where no limit but size applies.
pub fn serve_stream(
    shared: &Shared,
    name: String,
    input: impl TimedRead,
    output: impl Write,
    limits: &Limits,
    gate: Gate,
    timed: bool,
) -> std::io::Result<Ended> {
    let mut out = std::io::BufWriter::new(output);
    let mut conn = Connection::new(shared, name, gate == Gate::Hello);
    let mut reader = LineReader::new(input, limits.max_message);
    let mut buf = Vec::with_capacity(4096);
    let mut lines = Vec::with_capacity(2);
    let opened = Instant::now();
    let mut last = Instant::now();
    loop {
        let idle = timed.then(|| {
            if conn.awaiting_hello() {
                opened + limits.hello_timeout
            } else {
                last + limits.idle_timeout
            }
        });
        let per_line = timed.then_some(limits.line_timeout);
        let next = reader.next(&mut buf, idle, per_line)?;
        last = Instant::now();
        lines.clear();
        conn.events(&mut lines);
        let mut ended = None;
        match next {
            Next::End => return Ok(Ended::ByClient),
            Next::Idle | Next::Slow => {
                let (reason, message) = if next == Next::Slow {
                    (
                        "slow-message",
                        format!(
                            "a message took longer than {} ms to arrive whole",
                            limits.line_timeout.as_millis()
                        ),
                    )
                } else if conn.awaiting_hello() {
                    (
                        "no-hello",
                        format!(
                            "no `hello` with the token within {} ms",
                            limits.hello_timeout.as_millis()
                        ),
                    )
                } else {
                    (
                        "idle",
                        format!("no message for {} ms", limits.idle_timeout.as_millis()),
                    )
                };
                lines.push(
                    json!({"event": "closed", "reason": reason, "message": message}).to_string(),
                );
                ended = Some(Ended::ByServer(reason));
            }
            Next::TooLong => lines.push(conn.refuse(
                ReadCode::TooLarge,
                format!("the message is longer than {} bytes", limits.max_message),
                "one message per line, at most --max-message bytes",
            )),
            Next::Line => {
                while matches!(buf.last(), Some(b'\r')) {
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
        }
        for l in &lines {
            out.write_all(l.as_bytes())?;
            out.write_all(b"\n")?;
        }
        out.flush()?;
        if conn.closing() {
            ended = Some(Ended::ByServer("refused"));
        }
        if let Some(e) = ended {
            return Ok(e);
        }
    }
}

/// Connections open now; the count goes down when a connection's thread
/// drops its guard, however the thread ends.
struct Slot(Arc<AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Serves connections from `accept` until the process is killed. No
/// client's behaviour ends the loop: a failed accept (out of file
/// descriptors, say) waits a moment and goes on.
pub fn accept_loop<S: Socket>(
    shared: &Arc<Shared>,
    limits: &Limits,
    gate: Gate,
    mut accept: impl FnMut() -> std::io::Result<(S, String)>,
) {
    let active = Arc::new(AtomicUsize::new(0));
    loop {
        let (stream, peer) = match accept() {
            Ok(s) => s,
            Err(e) => {
                eprintln!("serve: a connection failed: {e}");
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
        };
        if active.fetch_add(1, Ordering::SeqCst) >= limits.max_connections {
            let slot = Slot(active.clone());
            refuse_connection(stream, limits.max_connections);
            drop(slot);
            continue;
        }
        let slot = Slot(active.clone());
        let shared = shared.clone();
        let limits = limits.clone();
        let spawned = std::thread::Builder::new()
            .name("contextflow-conn".into())
            .spawn(move || {
                let _slot = slot;
                match serve_socket(&shared, stream, peer.clone(), &limits, gate) {
                    Ok(Ended::ByClient) => {}
                    Ok(Ended::ByServer(reason)) => {
                        eprintln!("serve: {peer}: closed ({reason})");
                    }
                    Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                        eprintln!(
                            "serve: {peer}: closed: it took no reply for {} ms",
                            limits.write_timeout.as_millis()
                        );
                    }
                    Err(e) => eprintln!("serve: {peer}: {e}"),
                }
            });
        if let Err(e) = spawned {
            eprintln!("serve: cannot start a connection thread: {e}");
        }
    }
}

fn serve_socket<S: Socket>(
    shared: &Shared,
    stream: S,
    name: String,
    limits: &Limits,
    gate: Gate,
) -> std::io::Result<Ended> {
    stream.prepare(limits.write_timeout)?;
    let ended = serve_stream(
        shared,
        name,
        Half(&stream),
        Half(&stream),
        limits,
        gate,
        true,
    )?;
    if let Ended::ByServer(_) = ended {
        linger(&stream);
    }
    Ok(ended)
}

/// Closes a connection the server ends so that its last line is read:
/// closing a socket with unread input makes the kernel send a reset, which
/// can destroy the reply still in flight. So the server stops sending and
/// drains what the client still sends, briefly, before it closes.
fn linger<S: Socket>(stream: &S) {
    stream.end_sending();
    let until = Instant::now() + Duration::from_millis(200);
    let mut sink = [0u8; 4096];
    while let Some(left) = until.checked_duration_since(Instant::now()) {
        match stream.read_within(&mut sink, Some(left)) {
            Ok(0) => return,
            Ok(_) => {}
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => return,
        }
    }
}

/// Tells a connection over the cap why it is closed, without waiting on it.
fn refuse_connection<S: Socket>(stream: S, cap: usize) {
    let _ = stream.prepare(Duration::from_millis(100));
    let line = crate::protocol::error_reply(
        None,
        None,
        &[contextflow::Diagnostic::error(
            RunCode::TooMany,
            format!("the server holds {cap} connections open already"),
        )
        .expected("a connection when another closes")],
    );
    let _ = Half(&stream).write_all(format!("{line}\n").as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source that hands out its chunks one read at a time, and then
    /// times out for ever (a client that stopped sending).
    struct Trickle(Vec<Vec<u8>>);

    impl TimedRead for Trickle {
        fn read_within(
            &mut self,
            buf: &mut [u8],
            limit: Option<Duration>,
        ) -> std::io::Result<usize> {
            if self.0.is_empty() {
                std::thread::sleep(limit.unwrap_or(Duration::from_millis(5)));
                return Err(ErrorKind::TimedOut.into());
            }
            let c = self.0.remove(0);
            buf[..c.len()].copy_from_slice(&c);
            Ok(c.len())
        }
    }

    #[test]
    fn lines_are_split_bounded_in_size_and_in_time() {
        let mut r = LineReader::new(
            Trickle(vec![
                b"ab\ncd".to_vec(),
                b"e\n".to_vec(),
                vec![b'x'; 40],
                b"\nok\n".to_vec(),
                b"half".to_vec(),
            ]),
            16,
        );
        let mut line = vec![];
        let idle = Some(Instant::now() + Duration::from_secs(5));
        let per_line = Some(Duration::from_millis(50));
        assert_eq!(r.next(&mut line, idle, per_line).expect("read"), Next::Line);
        assert_eq!(line, b"ab");
        assert_eq!(r.next(&mut line, idle, per_line).expect("read"), Next::Line);
        assert_eq!(line, b"cde");
        assert_eq!(
            r.next(&mut line, idle, per_line).expect("read"),
            Next::TooLong
        );
        assert_eq!(r.next(&mut line, idle, per_line).expect("read"), Next::Line);
        assert_eq!(line, b"ok");
        // "half" never gets its newline: cut off by the line limit.
        assert_eq!(r.next(&mut line, idle, per_line).expect("read"), Next::Slow);
        let mut quiet = LineReader::new(Trickle(vec![]), 16);
        let soon = Some(Instant::now() + Duration::from_millis(30));
        assert_eq!(
            quiet.next(&mut line, soon, per_line).expect("read"),
            Next::Idle
        );
    }

    #[test]
    fn a_last_message_without_newline_is_read_then_the_end() {
        let mut r = LineReader::new(Untimed(&b"one\ntwo"[..]), 16);
        let mut line = vec![];
        assert_eq!(r.next(&mut line, None, None).expect("read"), Next::Line);
        assert_eq!(r.next(&mut line, None, None).expect("read"), Next::Line);
        assert_eq!(line, b"two");
        assert_eq!(r.next(&mut line, None, None).expect("read"), Next::End);
    }
}

//! The alignment board in the terminal: `contextflow board TRACE` steps
//! through a recorded trace; `contextflow run ... --board` draws it live.
//! Without a terminal (a pipe, a log) it prints plain text instead.

use crate::error::{fail, out, CmdResult};
use contextflow::diag::ReadCode;
use contextflow::project::Project;
use contextflow::runtime::{BoardView, Part, StepView};
use contextflow::UpdateKind;
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyModifiers};
use crossterm::{cursor, execute, terminal};
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

const BOLD: &str = "\x1b[1m";
const REV: &str = "\x1b[7m";
const GREEN: &str = "\x1b[32m";
const RED: &str = "\x1b[31m";
const DIM: &str = "\x1b[2m";
const RESET: &str = "\x1b[0m";

/// Styling on or off (plain text for pipes and logs).
#[derive(Clone, Copy)]
pub struct Style {
    pub colour: bool,
}

impl Style {
    fn s(self, code: &'static str) -> &'static str {
        if self.colour {
            code
        } else {
            ""
        }
    }
}

fn parts(ps: &[Part], st: Style) -> String {
    if ps.is_empty() {
        return "–".into();
    }
    ps.iter()
        .map(|p| {
            if p.holds {
                format!("{}[holds] {}{}", st.s(GREEN), p.text, st.s(RESET))
            } else {
                format!("{}[missing] {}{}", st.s(RED), p.text, st.s(RESET))
            }
        })
        .collect::<Vec<_>>()
        .join("  and  ")
}

/// The instruction with the active span marked (reverse video, or [[...]]).
fn instruction(text: &str, span: Option<(usize, usize)>, st: Style) -> String {
    match span {
        Some((a, b))
            if a <= b
                && b <= text.len()
                && text.is_char_boundary(a)
                && text.is_char_boundary(b) =>
        {
            let (open, close) = if st.colour {
                (REV, RESET)
            } else {
                ("[[", "]]")
            };
            format!("{}{open}{}{close}{}", &text[..a], &text[a..b], &text[b..])
        }
        _ => text.to_string(),
    }
}

/// One step of the board as text.
pub fn render(view: &BoardView, k: usize, st: Style) -> String {
    let Some(s) = view.steps.get(k) else {
        return "(empty trace)\n".into();
    };
    let mut o = String::new();
    let b = st.s(BOLD);
    let r = st.s(RESET);
    let d = st.s(DIM);
    o.push_str(&format!(
        "{b}ContextFlow board{r}  step {} (record {}/{}; packet of step {})  rules {}\n",
        s.step,
        k + 1,
        view.steps.len(),
        s.packet_step,
        view.rules
    ));
    o.push_str(&format!(
        "{b}Instruction{r}  {}\n",
        instruction(&view.instruction, s.span, st)
    ));
    o.push_str(&format!(
        "{b}Stages{r}       {}\n",
        s.stages
            .iter()
            .map(|(id, status)| format!("{id}:{status}"))
            .collect::<Vec<_>>()
            .join("  ")
    ));
    if let Some(p) = &s.belief {
        o.push_str(&format!(
            "{b}Belief{r}       {}\n",
            s.stages
                .iter()
                .zip(p)
                .map(|((id, _), p)| format!("{id} {p:.2}"))
                .collect::<Vec<_>>()
                .join("  ")
        ));
    }
    match &s.contract {
        Some(c) => {
            o.push_str(&format!(
                "{b}Contract{r}     {} {}{} — \"{}\"  carriers {}\n",
                c.id,
                c.action.as_deref().unwrap_or("-"),
                if c.terminal { " (terminal)" } else { "" },
                c.goal,
                c.carriers.join(", ")
            ));
            o.push_str(&format!("  expected   {}\n", parts(&c.expected, st)));
            o.push_str(&format!(
                "  handoff    {}{}\n",
                parts(&c.handoff, st),
                if c.refined { "  (refined)" } else { "" }
            ));
            if !c.refine.is_empty() {
                o.push_str(&format!("  refine     {}\n", parts(&c.refine, st)));
            }
        }
        None => o.push_str(&format!("{b}Contract{r}     (none active)\n")),
    }
    o.push_str(&format!(
        "{b}Executor{r}     {} ({})\n",
        s.executor.as_deref().unwrap_or("none"),
        s.executor_status
    ));
    o.push_str(&format!("{b}Evidence{r}\n"));
    for (k, v) in &s.evidence {
        o.push_str(&format!("  {k:<24} {v}\n"));
    }
    o.push_str(&format!(
        "{b}Memory{r}       {}\n",
        if s.memory.is_empty() {
            "–".to_string()
        } else {
            String::new()
        }
    ));
    for m in &s.memory {
        o.push_str(&format!("  {d}{m}{r}\n"));
    }
    o.push_str(&format!(
        "{b}Factors{r}      {}\n",
        s.factors
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join("  ")
    ));
    o.push_str(&format!("{b}Rows tried{r}\n"));
    for (row, matched, failed) in &s.rows {
        if *matched {
            o.push_str(&format!("  {}=> {row} fired{r}\n", st.s(GREEN)));
        } else {
            o.push_str(&format!("  {d}-  {row}: {}{r}\n", failed.join(", ")));
        }
    }
    o.push_str(&format!(
        "{b}Update{r}       {}{}{r}  {}\n  {}\n",
        if s.update == UpdateKind::Continue {
            ""
        } else {
            st.s(BOLD)
        },
        s.update,
        s.update_text,
        s.explanation
    ));
    o.push_str(&format!(
        "{b}Plan diff{r}    retained [{}]  revised [{}]{}{}\n",
        s.retained.join(", "),
        s.revised.join(", "),
        s.activated
            .as_ref()
            .map(|a| format!("  activated {a}"))
            .unwrap_or_default(),
        s.reassigned
            .as_ref()
            .map(|(st_, f, t)| format!("  reassigned {st_}: {f} -> {t}"))
            .unwrap_or_default()
    ));
    for (stage, field, before, after) in &s.changes {
        o.push_str(&format!("  {stage}.{field}: {before} -> {after}\n"));
    }
    o
}

/// The next record after `k` whose update is not `continue`.
pub fn next_update(steps: &[StepView], k: usize) -> Option<usize> {
    (k + 1..steps.len()).find(|&i| steps[i].update != UpdateKind::Continue)
}

pub fn prev_update(steps: &[StepView], k: usize) -> Option<usize> {
    (0..k)
        .rev()
        .find(|&i| steps[i].update != UpdateKind::Continue)
}

const KEYS: &str = "keys: n/→/space next · p/← previous · u next update · U previous update · g first · G last · q quit";

/// Steps through the board with keys until `q`.
pub fn interactive(view: &BoardView, start: usize) -> std::io::Result<()> {
    let mut out = std::io::stdout();
    terminal::enable_raw_mode()?;
    execute!(out, terminal::EnterAlternateScreen, cursor::Hide)?;
    let result = (|| -> std::io::Result<()> {
        let mut k = start.min(view.steps.len().saturating_sub(1));
        loop {
            let text = render(view, k, Style { colour: true });
            execute!(
                out,
                terminal::Clear(terminal::ClearType::All),
                cursor::MoveTo(0, 0)
            )?;
            // Raw mode needs explicit carriage returns.
            for line in text.lines() {
                write!(out, "{line}\r\n")?;
            }
            write!(out, "{DIM}{KEYS}{RESET}\r\n")?;
            out.flush()?;
            let Event::Key(KeyEvent {
                code, modifiers, ..
            }) = event::read()?
            else {
                continue;
            };
            let last = view.steps.len().saturating_sub(1);
            k = match code {
                KeyCode::Char('q') | KeyCode::Esc => return Ok(()),
                KeyCode::Char('c') if modifiers.contains(KeyModifiers::CONTROL) => return Ok(()),
                KeyCode::Char('n') | KeyCode::Right | KeyCode::Char(' ') | KeyCode::Down => {
                    (k + 1).min(last)
                }
                KeyCode::Char('p') | KeyCode::Left | KeyCode::Up => k.saturating_sub(1),
                KeyCode::Char('u') => next_update(&view.steps, k).unwrap_or(k),
                KeyCode::Char('U') => prev_update(&view.steps, k).unwrap_or(k),
                KeyCode::Char('g') | KeyCode::Home => 0,
                KeyCode::Char('G') | KeyCode::End => last,
                _ => k,
            };
        }
    })();
    execute!(out, cursor::Show, terminal::LeaveAlternateScreen)?;
    terminal::disable_raw_mode()?;
    result
}

/// Plain form: the given record, or every record whose update is not `continue`.
pub fn plain(view: &BoardView, only: Option<usize>) -> String {
    let st = Style { colour: false };
    match only {
        Some(k) => render(view, k, st),
        None => {
            let mut o = String::new();
            for (k, s) in view.steps.iter().enumerate() {
                if s.update != UpdateKind::Continue || k == 0 {
                    o.push_str(&render(view, k, st));
                    o.push_str(&"-".repeat(72));
                    o.push('\n');
                }
            }
            o
        }
    }
}

/// A trace sink that forwards each whole line to the live board's thread.
/// The channel holds one line, so the episode runs at the board's pace.
pub struct LiveSink {
    tx: std::sync::mpsc::SyncSender<String>,
    buf: Vec<u8>,
}

impl LiveSink {
    pub fn new(tx: std::sync::mpsc::SyncSender<String>) -> Self {
        LiveSink { tx, buf: vec![] }
    }
}

impl Write for LiveSink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        while let Some(i) = self.buf.iter().position(|&c| c == b'\n') {
            let line: Vec<u8> = self.buf.drain(..=i).collect();
            let line = String::from_utf8_lossy(&line).trim_end().to_string();
            // A board that went away (closed terminal) must not stop the run.
            let _ = self.tx.send(line);
        }
        Ok(b.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Writes every line to both sinks (the trace file and the live board).
pub struct Tee<A: Write, B: Write>(pub A, pub B);

impl<A: Write, B: Write> Write for Tee<A, B> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.write_all(b)?;
        let _ = self.1.write_all(b);
        Ok(b.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()?;
        let _ = self.1.flush();
        Ok(())
    }
}

/// Draws records as they arrive until the channel closes. On a terminal the
/// screen is redrawn each step; otherwise each update that is not `continue`
/// is printed in plain text.
pub fn live(
    engine: &contextflow::Engine,
    rx: std::sync::mpsc::Receiver<String>,
    delay: std::time::Duration,
) -> Result<(), String> {
    use std::io::IsTerminal;
    let tty = std::io::stdout().is_terminal();
    let mut view = BoardView {
        instruction: String::new(),
        rules: String::new(),
        meta: serde_json::Value::Null,
        steps: vec![],
    };
    let mut out = std::io::stdout();
    // The records come as the trace writer writes them (version 4 leaves
    // out what the record before said): read them through the trace reader.
    let mut stream = contextflow::runtime::trace::TraceStream::new("live", Lines::new(rx))
        .map_err(|d| format!("live board: {}", contextflow::diag::render_all(&[d])))?;
    let h = stream.header.clone();
    view.instruction = h.instruction.clone().unwrap_or_default();
    view.rules = h.rules.clone();
    view.meta = h.meta.clone();
    let mut builder = contextflow::runtime::BoardBuilder::new(engine, &h, "live")
        .map_err(|d| contextflow::diag::render_all(&d))?;
    for r in stream.by_ref() {
        let r = r.map_err(|d| format!("live board: {}", contextflow::diag::render_all(&[d])))?;
        let s = builder
            .push(&r)
            .map_err(|d| contextflow::diag::render_all(&d))?;
        let show = tty || s.update != UpdateKind::Continue || view.steps.is_empty();
        view.steps.push(s);
        let k = view.steps.len() - 1;
        if tty {
            let text = render(&view, k, Style { colour: true });
            let _ = write!(out, "\x1b[2J\x1b[H{text}");
            let _ = out.flush();
            std::thread::sleep(delay);
        } else if show {
            let _ = writeln!(
                out,
                "{}{}",
                render(&view, k, Style { colour: false }),
                "-".repeat(72)
            );
        }
    }
    Ok(())
}

/// The lines a [`LiveSink`] sends, as a byte stream (one line each, with
/// its newline), for the trace reader.
struct Lines {
    rx: std::sync::mpsc::Receiver<String>,
    buf: Vec<u8>,
    pos: usize,
}

impl Lines {
    fn new(rx: std::sync::mpsc::Receiver<String>) -> Self {
        Lines {
            rx,
            buf: vec![],
            pos: 0,
        }
    }
}

impl std::io::Read for Lines {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        use std::io::BufRead;
        let n = {
            let have = self.fill_buf()?;
            let n = have.len().min(out.len());
            out[..n].copy_from_slice(&have[..n]);
            n
        };
        self.consume(n);
        Ok(n)
    }
}

impl std::io::BufRead for Lines {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        if self.pos == self.buf.len() {
            // A closed channel is the end of the trace.
            if let Ok(line) = self.rx.recv() {
                self.buf = line.into_bytes();
                if self.buf.last() != Some(&b'\n') {
                    self.buf.push(b'\n');
                }
                self.pos = 0;
            }
        }
        Ok(&self.buf[self.pos..])
    }
    fn consume(&mut self, n: usize) {
        self.pos = (self.pos + n).min(self.buf.len());
    }
}

pub fn cmd_board(project: &Project, trace: &Path, plain: bool, step: Option<u32>) -> CmdResult {
    use std::io::IsTerminal;
    let t = crate::report::load_trace(trace)?;
    let engine = project.engine(None)?;
    let view = contextflow::runtime::board(&engine, &t, &trace.display().to_string())?;
    let index = step.map(|s| {
        view.steps
            .iter()
            .position(|v| v.step >= s)
            .unwrap_or(view.steps.len().saturating_sub(1))
    });
    if plain || !std::io::stdout().is_terminal() || !std::io::stdin().is_terminal() {
        out(&crate::board::plain(&view, index));
    } else {
        crate::board::interactive(&view, index.unwrap_or(0))
            .map_err(|e| fail(ReadCode::Io, format!("terminal: {e}")))?;
    }
    Ok(ExitCode::SUCCESS)
}

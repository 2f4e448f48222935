//! What every command returns, and the small helpers that build its errors
//! and print its output.

use contextflow::diag::{Code, Diagnostic, ReadCode};
use std::io::Write;
use std::process::ExitCode;

pub type CmdResult = Result<ExitCode, Vec<Diagnostic>>;

pub fn out(s: &str) {
    // A closed pipe (e.g. `| head`) is not an error worth a panic.
    let _ = std::io::stdout().write_all(s.as_bytes());
}

pub fn io_diag(what: &str, path: &std::path::Path, e: std::io::Error) -> Vec<Diagnostic> {
    vec![Diagnostic::error(
        ReadCode::Io,
        format!("cannot {what} `{}`: {e}", path.display()),
    )]
}

pub fn fail(code: impl Into<Code>, msg: impl Into<String>) -> Vec<Diagnostic> {
    vec![Diagnostic::error(code, msg)]
}

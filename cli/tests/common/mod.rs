//! What the command's end-to-end tests share: the workspace root and
//! projects of one's own copied from the shipped files.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Child;

/// The workspace root (the tests run from `cli/`).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("cli/ has a parent")
        .to_path_buf()
}

/// A project of one's own in `dir`: the shipped grammar, contracts and
/// rules copied there.
pub fn project_in(dir: &Path) -> PathBuf {
    for sub in ["grammar", "contracts", "rules"] {
        copy_dir(&root().join(sub), &dir.join(sub));
    }
    dir.to_path_buf()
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

/// The first line a listening server prints (`{"event":"listening",…}`).
pub fn listening(child: &mut Child) -> serde_json::Value {
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("the server's stdout is piped"))
        .read_line(&mut first)
        .expect("listening line");
    serde_json::from_str(&first).unwrap_or_else(|_| panic!("not a listening line: {first:?}"))
}

/// `contextflow ARGS` run from the workspace root: its JSON output (it must
/// succeed).
pub fn json_of(args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(args)
        .current_dir(root())
        .env_remove("CONTEXTFLOW_ROOT")
        .output()
        .expect("contextflow runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

//! Which files a client may make the server read or write.
//!
//! A service often runs as root on a robot, so a path in a message is the
//! client's wish, never the server's: contract files are read only from
//! inside the folders the operator named (the project root and each
//! `--allow DIR`), and traces are only created, never overwritten, inside
//! the one folder `--trace-dir` names. A refused path is answered with what
//! was wrong with the *name*; nothing of any file is read for it, so a
//! refusal never quotes a file the client could not otherwise see.
//!
//! What this does not defend against: someone who can already write inside
//! an allowed folder (they can change the contracts themselves, or swap a
//! file for a link between the check and the read).

use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Component, Path, PathBuf};

/// The longest path a client may name, in bytes.
pub const MAX_PATH_BYTES: usize = 1024;
/// The longest name of one folder or file in a path, in bytes (the usual
/// file-system limit).
pub const MAX_NAME_BYTES: usize = 255;
/// The extension a contract file must have.
pub const CONTRACT_EXTENSION: &str = "cf";
/// The extension a trace's name must have.
pub const TRACE_EXTENSION: &str = "jsonl";

/// Why a path was refused: what was wrong, and what would be accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathRefusal {
    pub message: String,
    pub expected: String,
}

impl PathRefusal {
    fn new(message: impl Into<String>, expected: impl Into<String>) -> Self {
        PathRefusal {
            message: message.into(),
            expected: expected.into(),
        }
    }
}

/// The folders a server's clients may name files in.
#[derive(Debug, Clone)]
pub struct Files {
    /// Canonical folders a contract path is looked up in, in order.
    roots: Vec<PathBuf>,
    /// The canonical folder traces are created in; `None`: no traces.
    trace_dir: Option<PathBuf>,
}

impl Files {
    /// The project root (if the server runs on a project on disk), the
    /// `--allow` folders, and the `--trace-dir` folder (created if missing).
    /// A folder that does not exist or is not a folder is an error: the
    /// operator named it.
    pub fn new(
        project_root: Option<&Path>,
        allow: &[PathBuf],
        trace_dir: Option<&Path>,
    ) -> Result<Files, String> {
        let mut roots = vec![];
        for dir in project_root
            .into_iter()
            .chain(allow.iter().map(PathBuf::as_path))
        {
            let canonical = dir
                .canonicalize()
                .map_err(|e| format!("cannot use the folder `{}`: {e}", dir.display()))?;
            if !canonical.is_dir() {
                return Err(format!("`{}` is not a folder", dir.display()));
            }
            if !roots.contains(&canonical) {
                roots.push(canonical);
            }
        }
        let trace_dir = match trace_dir {
            None => None,
            Some(dir) => {
                std::fs::create_dir_all(dir).map_err(|e| {
                    format!("cannot create the trace folder `{}`: {e}", dir.display())
                })?;
                let canonical = dir
                    .canonicalize()
                    .map_err(|e| format!("cannot use the trace folder `{}`: {e}", dir.display()))?;
                if !canonical.is_dir() {
                    return Err(format!("`{}` is not a folder", dir.display()));
                }
                Some(canonical)
            }
        };
        Ok(Files { roots, trace_dir })
    }

    /// Whether traces may be written at all.
    pub fn traces_allowed(&self) -> bool {
        self.trace_dir.is_some()
    }

    /// The file a contract path names: a relative path, without `..`, to a
    /// `.cf` file inside one of the allowed folders (looked up in order),
    /// once every link in it is followed.
    pub fn contract(&self, name: &str) -> Result<PathBuf, PathRefusal> {
        let expected = "a relative path to a `.cf` file inside the project root or a folder the server was started with `--allow DIR`";
        check_text(name, "path", MAX_PATH_BYTES, expected)?;
        let path = Path::new(name);
        for part in path.components() {
            match part {
                Component::Normal(n) => {
                    if n.len() > MAX_NAME_BYTES {
                        return Err(PathRefusal::new(
                            format!("a name in the path is longer than {MAX_NAME_BYTES} bytes"),
                            expected,
                        ));
                    }
                }
                Component::CurDir => {}
                Component::ParentDir => {
                    return Err(PathRefusal::new(
                        "the path climbs out with `..`: paths stay inside the server's folders",
                        expected,
                    ))
                }
                Component::RootDir | Component::Prefix(_) => {
                    return Err(PathRefusal::new(
                        "the path is absolute: paths are relative to the server's folders",
                        expected,
                    ))
                }
            }
        }
        if path.extension().and_then(|e| e.to_str()) != Some(CONTRACT_EXTENSION) {
            return Err(PathRefusal::new(
                "the path does not name a contract file (`.cf`)",
                expected,
            ));
        }
        if self.roots.is_empty() {
            return Err(PathRefusal::new(
                "this server reads no contract files: it runs on the embedded defaults and was given no `--allow DIR`",
                "the contracts as text (`contracts`) or an `instruction`; or start serve with `--root DIR` or `--allow DIR`",
            ));
        }
        for root in &self.roots {
            match root.join(path).canonicalize() {
                Ok(found) if !found.starts_with(root) => {
                    return Err(PathRefusal::new(
                        "the path leads out of the server's folders through a symbolic link",
                        expected,
                    ))
                }
                Ok(found) if found.is_file() => return Ok(found),
                Ok(_) => {
                    return Err(PathRefusal::new(
                        "the path names a folder, not a file",
                        expected,
                    ))
                }
                Err(e) if e.kind() == ErrorKind::NotFound => continue,
                // Permission and the like: say so without saying where.
                Err(e) => {
                    return Err(PathRefusal::new(
                        format!("the path cannot be followed: {}", e.kind()),
                        expected,
                    ))
                }
            }
        }
        Err(PathRefusal::new(
            "no such contract file in the server's folders",
            expected,
        ))
    }

    /// Creates a new trace file named `name` in the trace folder. An
    /// existing file of that name is never replaced: the name is refused.
    pub fn create_trace(&self, name: &str) -> Result<File, PathRefusal> {
        let expected = "a new file name of letters, digits, `.`, `_` and `-` ending in `.jsonl` (no folders), created in the server's `--trace-dir`";
        let Some(dir) = &self.trace_dir else {
            return Err(PathRefusal::new(
                "this server writes no traces",
                "no `trace` field; or start serve with `--trace-dir DIR` to let sessions write traces there",
            ));
        };
        check_text(name, "trace name", MAX_NAME_BYTES, expected)?;
        if name.contains('/') {
            return Err(PathRefusal::new(
                "a trace name is a file name, not a path: traces all go in the server's trace folder",
                expected,
            ));
        }
        if let Some(c) = name
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
        {
            return Err(PathRefusal::new(
                format!("the trace name has the character {c:?}"),
                expected,
            ));
        }
        if name.starts_with('.') || name.starts_with('-') {
            return Err(PathRefusal::new(
                "a trace name starts with a letter, digit or `_`",
                expected,
            ));
        }
        if Path::new(name).extension().and_then(|e| e.to_str()) != Some(TRACE_EXTENSION) {
            return Err(PathRefusal::new("a trace name ends in `.jsonl`", expected));
        }
        // `create_new` is O_CREAT | O_EXCL: it fails on any existing name,
        // a symbolic link included, so nothing is ever followed or replaced.
        OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(dir.join(name))
            .map_err(|e| match e.kind() {
                ErrorKind::AlreadyExists => PathRefusal::new(
                    format!("a trace named `{name}` exists already: traces are never overwritten"),
                    "a name not used yet in the trace folder",
                ),
                kind => PathRefusal::new(format!("the trace cannot be created: {kind}"), expected),
            })
    }
}

/// The checks every name shares: not empty, no NUL byte, not too long.
fn check_text(name: &str, what: &str, max: usize, expected: &str) -> Result<(), PathRefusal> {
    if name.is_empty() {
        return Err(PathRefusal::new(format!("the {what} is empty"), expected));
    }
    if name.contains('\0') {
        return Err(PathRefusal::new(
            format!("the {what} contains a NUL byte"),
            expected,
        ));
    }
    if name.len() > max {
        return Err(PathRefusal::new(
            format!("the {what} is {} bytes long, over {max}", name.len()),
            expected,
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folders() -> (tempfile::TempDir, Files) {
        let tmp = tempfile::tempdir().expect("tmp");
        let root = tmp.path().join("project");
        std::fs::create_dir_all(root.join("contracts")).expect("dirs");
        std::fs::write(root.join("contracts/a.cf"), "workflow a {}").expect("write");
        std::fs::write(tmp.path().join("secret.cf"), "outside").expect("write");
        std::os::unix::fs::symlink(tmp.path().join("secret.cf"), root.join("out.cf"))
            .expect("link");
        let files = Files::new(Some(&root), &[], Some(&tmp.path().join("traces"))).expect("files");
        (tmp, files)
    }

    #[test]
    fn a_contract_path_resolves_inside_the_root_only() {
        let (_tmp, files) = folders();
        assert!(files.contract("contracts/a.cf").is_ok());
        assert!(files.contract("./contracts/a.cf").is_ok());
        let refused = |p: &str, why: &str| {
            let r = files.contract(p).expect_err(p);
            assert!(r.message.contains(why), "{p}: {r:?}");
        };
        refused("/etc/passwd", "absolute");
        refused("../secret.cf", "`..`");
        refused("contracts/../../secret.cf", "`..`");
        refused("out.cf", "symbolic link");
        refused("contracts/a.cf\0", "NUL");
        refused("README.md", "contract file");
        refused("contracts", "contract file");
        refused("", "empty");
        refused(&format!("{}.cf", "a".repeat(300)), "longer than");
        refused(&format!("{}.cf", "a/".repeat(600)), "over 1024");
        refused("contracts/missing.cf", "no such");
    }

    #[test]
    fn a_trace_is_created_new_in_the_trace_folder_or_refused() {
        let (tmp, files) = folders();
        files.create_trace("run-1.jsonl").expect("created");
        let again = files.create_trace("run-1.jsonl").expect_err("exists");
        assert!(again.message.contains("never overwritten"), "{again:?}");
        for bad in [
            "../x.jsonl",
            "a/b.jsonl",
            ".hidden.jsonl",
            "x.txt",
            "x\0.jsonl",
            "",
            "é.jsonl",
        ] {
            assert!(files.create_trace(bad).is_err(), "{bad:?} was accepted");
        }
        // A link planted under a free name is not followed.
        let target = tmp.path().join("victim");
        std::fs::write(&target, "keep").expect("write");
        std::os::unix::fs::symlink(&target, tmp.path().join("traces/planted.jsonl")).expect("link");
        assert!(files.create_trace("planted.jsonl").is_err());
        assert_eq!(std::fs::read_to_string(&target).expect("read"), "keep");
        let none = Files::new(None, &[], None).expect("files");
        assert!(none
            .create_trace("a.jsonl")
            .expect_err("off")
            .expected
            .contains("--trace-dir"));
        assert!(none
            .contract("a.cf")
            .expect_err("none")
            .message
            .contains("no contract files"));
    }
}

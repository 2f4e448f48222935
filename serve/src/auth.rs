//! Who may talk to the server over TCP: a client proves it can read the
//! server's token file by presenting the token in its first message
//! (`{"op":"hello","token":"…"}`). Any local process can open a loopback
//! connection, so a port number is no secret; a file of mode 0600 is.
//! Over the Unix socket the socket file's own mode (0600) does this job.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;

/// Bytes of randomness in a generated token (written as hex).
const TOKEN_BYTES: usize = 32;
/// The shortest token the server accepts from a file.
pub const MIN_TOKEN_CHARS: usize = 32;
/// The longest token the server accepts from a file.
pub const MAX_TOKEN_CHARS: usize = 1024;

/// The secret a TCP client must present.
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

impl Token {
    /// A token from its secret text: [`MIN_TOKEN_CHARS`] to
    /// [`MAX_TOKEN_CHARS`] printable ASCII characters without spaces.
    pub fn new(secret: &str) -> Result<Token, String> {
        let chars = secret.chars().count();
        if !(MIN_TOKEN_CHARS..=MAX_TOKEN_CHARS).contains(&chars)
            || !secret.chars().all(|c| c.is_ascii_graphic())
        {
            return Err(format!(
                "not a usable token: {MIN_TOKEN_CHARS} to {MAX_TOKEN_CHARS} printable ASCII characters without spaces"
            ));
        }
        Ok(Token(secret.to_string()))
    }

    /// Reads the token in `path`, or, when there is no such file, makes a
    /// random one and writes it there with mode 0600. The flag says which.
    /// A file that others may read is refused: its token is no secret.
    pub fn load_or_create(path: &Path) -> Result<(Token, bool), String> {
        match std::fs::symlink_metadata(path) {
            Ok(meta) => {
                if !meta.is_file() {
                    return Err(format!(
                        "the token file `{}` is not a plain file",
                        path.display()
                    ));
                }
                let mode = meta.permissions().mode();
                if mode & 0o077 != 0 {
                    return Err(format!(
                        "the token file `{}` may be read by others (mode {:o}): `chmod 600` it",
                        path.display(),
                        mode & 0o777
                    ));
                }
                let text = std::fs::read_to_string(path)
                    .map_err(|e| format!("cannot read the token file `{}`: {e}", path.display()))?;
                let token = Token::new(text.trim())
                    .map_err(|e| format!("the token file `{}` holds {e}", path.display()))?;
                Ok((token, false))
            }
            Err(e) if e.kind() == ErrorKind::NotFound => {
                let token = Token(random_hex()?);
                let mut f = std::fs::OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .mode(0o600)
                    .open(path)
                    .map_err(|e| {
                        format!("cannot create the token file `{}`: {e}", path.display())
                    })?;
                f.write_all(format!("{}\n", token.0).as_bytes())
                    .and_then(|()| f.sync_all())
                    .map_err(|e| {
                        format!("cannot write the token file `{}`: {e}", path.display())
                    })?;
                Ok((token, true))
            }
            Err(e) => Err(format!(
                "cannot read the token file `{}`: {e}",
                path.display()
            )),
        }
    }

    /// Whether `presented` is the token, in time that depends only on the
    /// token's own length: a client learns nothing from how long the
    /// answer takes.
    pub fn matches(&self, presented: &str) -> bool {
        let secret = self.0.as_bytes();
        let given = presented.as_bytes();
        let mut diff = secret.len() ^ given.len();
        for (i, s) in secret.iter().enumerate() {
            let g = given.get(i).copied().unwrap_or(0);
            diff |= usize::from(std::hint::black_box(s ^ g));
        }
        std::hint::black_box(diff) == 0
    }
}

/// A token's worth of the kernel's randomness, as hex.
fn random_hex() -> Result<String, String> {
    let mut bytes = [0u8; TOKEN_BYTES];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| format!("cannot read randomness for a token from /dev/urandom: {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_made_private_read_back_and_matched_exactly() {
        let tmp = tempfile::tempdir().expect("tmp");
        let path = tmp.path().join("token");
        let (made, created) = Token::load_or_create(&path).expect("made");
        assert!(created);
        let mode = std::fs::metadata(&path).expect("meta").permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        let (read, created) = Token::load_or_create(&path).expect("read");
        assert!(!created);
        assert!(read.matches(&made.0));
        assert_eq!(made.0.len(), 2 * TOKEN_BYTES);
        assert!(!read.matches(""));
        assert!(!read.matches(&made.0[..made.0.len() - 1]));
        assert!(!read.matches(&format!("{}0", made.0)));
        let mut flipped = made.0.clone().into_bytes();
        flipped[0] ^= 1;
        assert!(!read.matches(std::str::from_utf8(&flipped).expect("ascii")));
        // Two generated tokens differ.
        let (other, _) = Token::load_or_create(&tmp.path().join("other")).expect("made");
        assert!(!other.matches(&made.0));
    }

    #[test]
    fn a_token_file_others_can_read_or_too_short_is_refused() {
        let tmp = tempfile::tempdir().expect("tmp");
        let open = tmp.path().join("open");
        std::fs::write(&open, "x".repeat(40)).expect("write");
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let e = Token::load_or_create(&open).expect_err("readable");
        assert!(e.contains("chmod 600"), "{e}");
        let short = tmp.path().join("short");
        std::fs::write(&short, "abc").expect("write");
        std::fs::set_permissions(&short, std::fs::Permissions::from_mode(0o600)).expect("chmod");
        let e = Token::load_or_create(&short).expect_err("short");
        assert!(e.contains("not a usable token"), "{e}");
    }
}

//! Team keys on the host (protocol/SPEC.md §4.1): key files, fresh random keys and nonces.
//!
//! Key file format: exactly 64 hexadecimal digits (the 32 key bytes, upper or lower case),
//! optionally followed by one line end (`\n` or `\r\n`); nothing else. Anything else is refused
//! with a [`KeyFileError`] that names the flag (`--key`). The all-zero key is refused too: it
//! is the documented insecure key, asked for with `--insecure`, never by a file.

use std::fmt;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use protocol::auth::{KEY_LEN, NONCE_LEN};
use protocol::Key;

/// Why a key file was refused.
#[derive(Debug)]
pub enum KeyFileError {
    /// It could not be read.
    Io(PathBuf, io::Error),
    /// Its contents are not a key file.
    Format(PathBuf, String),
}

impl fmt::Display for KeyFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeyFileError::Io(p, e) => write!(f, "--key {}: {e}", p.display()),
            KeyFileError::Format(p, why) => write!(
                f,
                "--key {}: {why} (a key file holds exactly 64 hex digits, the 32-byte key, and \
                 at most a line end; `vigil key new FILE` writes one)",
                p.display()
            ),
        }
    }
}

impl std::error::Error for KeyFileError {}

/// The key in a key file's text.
pub fn parse_key(text: &[u8]) -> Result<Key, String> {
    let body = text
        .strip_suffix(b"\r\n")
        .or_else(|| text.strip_suffix(b"\n"))
        .unwrap_or(text);
    if body.len() != 2 * KEY_LEN {
        return Err(format!(
            "{} characters before the line end, expected {}",
            body.len(),
            2 * KEY_LEN
        ));
    }
    let mut k = [0u8; KEY_LEN];
    for (i, pair) in body.chunks(2).enumerate() {
        let digit = |c: u8| match c {
            b'0'..=b'9' => Some(c - b'0'),
            b'a'..=b'f' => Some(c - b'a' + 10),
            b'A'..=b'F' => Some(c - b'A' + 10),
            _ => None,
        };
        match (digit(pair[0]), digit(pair[1])) {
            (Some(h), Some(l)) => k[i] = (h << 4) | l,
            _ => {
                return Err(format!(
                    "character {} is not a hex digit",
                    2 * i + usize::from(digit(pair[0]).is_some()) + 1
                ))
            }
        }
    }
    let key = Key(k);
    if key.is_insecure() {
        return Err("the all-zero key is the insecure key: use --insecure instead".into());
    }
    Ok(key)
}

/// Reads a key file.
pub fn read_key_file(path: &Path) -> Result<Key, KeyFileError> {
    let text = fs::read(path).map_err(|e| KeyFileError::Io(path.to_path_buf(), e))?;
    parse_key(&text).map_err(|why| KeyFileError::Format(path.to_path_buf(), why))
}

/// The key file text of `key`: 64 lower-case hex digits and a newline.
pub fn key_file_text(key: &Key) -> String {
    let mut s: String = key.0.iter().map(|b| format!("{b:02x}")).collect();
    s.push('\n');
    s
}

/// Writes `key` to a new file at `path`, readable by its owner only (mode 0600); refuses to
/// overwrite an existing file.
pub fn write_key_file(path: &Path, key: &Key) -> io::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)?;
    f.write_all(key_file_text(key).as_bytes())?;
    f.sync_all()
}

/// A fresh random key from the operating system's generator.
pub fn random_key() -> io::Result<Key> {
    let mut k = [0u8; KEY_LEN];
    getrandom::fill(&mut k).map_err(|e| io::Error::other(format!("no random key: {e}")))?;
    Ok(Key(k))
}

/// A fresh random Hello nonce.
pub fn random_nonce() -> io::Result<[u8; NONCE_LEN]> {
    let mut n = [0u8; NONCE_LEN];
    getrandom::fill(&mut n).map_err(|e| io::Error::other(format!("no random nonce: {e}")))?;
    Ok(n)
}

/// A key file in the temporary directory, removed when dropped: how a run hands its fresh
/// key to the planner process it spawns (`vigil planner --key FILE`).
#[derive(Debug)]
pub struct TempKeyFile(PathBuf);

impl TempKeyFile {
    /// Writes `key` to a new owner-only file.
    pub fn new(key: &Key) -> io::Result<Self> {
        let nonce = random_nonce()?;
        let name: String = nonce[..8].iter().map(|b| format!("{b:02x}")).collect();
        let path = std::env::temp_dir().join(format!("vigil-key-{}-{name}", std::process::id()));
        write_key_file(&path, key)?;
        Ok(TempKeyFile(path))
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempKeyFile {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_file_round_trips_and_bad_ones_are_refused_by_name() {
        let k = Key([0xAB; KEY_LEN]);
        assert_eq!(parse_key(key_file_text(&k).as_bytes()), Ok(k.clone()));
        let upper = key_file_text(&k).to_uppercase();
        assert_eq!(parse_key(upper.trim_end().as_bytes()), Ok(k.clone()));
        assert_eq!(
            parse_key(format!("{}\r\n", upper.trim_end()).as_bytes()),
            Ok(k)
        );
        assert!(parse_key(b"abcd").unwrap_err().contains("4 characters"));
        let mut bad = "ab".repeat(32);
        bad.replace_range(10..11, "g");
        assert!(parse_key(bad.as_bytes())
            .unwrap_err()
            .contains("character 11"));
        assert!(parse_key("00".repeat(32).as_bytes())
            .unwrap_err()
            .contains("--insecure"));
        assert!(parse_key(format!("{}\n\n", "ab".repeat(32)).as_bytes()).is_err());
        let raw = [0xABu8; 32];
        assert!(parse_key(&raw).is_err(), "32 raw bytes are not a key file");
    }

    #[test]
    fn a_missing_or_bad_file_names_the_flag() {
        let dir = std::env::temp_dir().join(format!("vigil-keys-test-{}", std::process::id()));
        let e = read_key_file(&dir.join("none")).unwrap_err().to_string();
        assert!(e.starts_with("--key "), "{e}");
        let t = TempKeyFile::new(&random_key().unwrap()).unwrap();
        assert!(read_key_file(t.path()).is_ok());
        let path = t.path().to_path_buf();
        assert!(
            write_key_file(&path, &Key([1; 32])).is_err(),
            "never overwrites"
        );
        drop(t);
        assert!(!path.exists());
    }

    #[test]
    fn random_keys_differ() {
        assert_ne!(random_key().unwrap(), random_key().unwrap());
    }
}

//! Loading the pre-shared link key from its file: 64 hex digits (whitespace
//! around them ignored) or exactly 32 raw bytes. Errors name the path and what is wrong.

use std::fs;
use std::path::{Path, PathBuf};

use shared_msgs::frame::{KEY_HEX_LEN, KEY_LEN, LinkKey};

/// A key file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    #[error("link key file {path}: cannot read it: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "link key file {path}: {what} (expected {KEY_HEX_LEN} hex digits or {KEY_LEN} raw bytes)"
    )]
    Malformed { path: PathBuf, what: String },
}

/// Reads the key at `path`.
pub fn load_key(path: &Path) -> Result<LinkKey, KeyFileError> {
    let bytes = fs::read(path).map_err(|source| KeyFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_key(&bytes).map_err(|what| KeyFileError::Malformed {
        path: path.to_path_buf(),
        what,
    })
}

/// Parses key file contents (hex text, else raw bytes).
pub fn parse_key(bytes: &[u8]) -> Result<LinkKey, String> {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let t = text.trim();
        if t.bytes().all(|b| b.is_ascii_hexdigit()) {
            return LinkKey::from_hex(t).map_err(|e| e.to_string());
        }
    }
    if bytes.len() == KEY_LEN {
        return LinkKey::from_bytes(bytes).map_err(|e| e.to_string());
    }
    Err(format!(
        "{} bytes that are neither hex digits nor a raw key",
        bytes.len()
    ))
}

//! The one loader of link key files (std only), shared by the base station,
//! the onboard program and the operator tools so that every program accepts
//! the same formats and refuses the same files:
//!
//! - text: [`KEY_HEX_LEN`] (64) hex digits, surrounding ASCII whitespace
//!   ignored;
//! - exactly [`KEY_LEN`] (32) bytes that are not all hex digits and
//!   whitespace: a raw key. A file of only hex digits and whitespace is always
//!   read as hex, so a truncated hex key is an error, never a raw key by accident.
//!
//! The file must be accessible by its owner only (no group or other
//! permission bits) and at most [`MAX_KEY_FILE`] bytes long. Errors name the
//! file and say what is wrong by positions and lengths only: they never carry
//! any byte of the file, so a log of a failed start does not leak the key.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::files::{FileError, MAX_KEY_FILE, read_secret_capped};
use crate::frame::{KEY_HEX_LEN, KEY_LEN, KeyError, LinkKey};

/// Why a key file could not be loaded. `Display` names the file; no variant
/// holds any content of the file.
#[derive(Debug)]
pub enum KeyFileError {
    /// Unreadable, too large, or accessible by group or others.
    File(FileError),
    /// Not 32 raw bytes, and the text (whitespace trimmed) is not 64 characters long.
    Length {
        path: PathBuf,
        file_len: usize,
        trimmed_len: usize,
    },
    /// The text has the right length but a character at `position` (0-based,
    /// after trimming) is not a hex digit.
    NotHex { path: PathBuf, position: usize },
}

impl KeyFileError {
    /// The key file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            KeyFileError::File(e) => e.path(),
            KeyFileError::Length { path, .. } | KeyFileError::NotHex { path, .. } => path,
        }
    }
}

impl fmt::Display for KeyFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeyFileError::File(e) => write!(f, "link key file {e}"),
            KeyFileError::Length {
                path,
                file_len,
                trimmed_len,
            } => write!(
                f,
                "link key file {}: {file_len} bytes ({trimmed_len} without surrounding \
                 whitespace): expected {KEY_HEX_LEN} hex digits or {KEY_LEN} raw bytes",
                path.display()
            ),
            KeyFileError::NotHex { path, position } => write!(
                f,
                "link key file {}: the character at position {position} is not a hex digit \
                 (expected {KEY_HEX_LEN} hex digits or {KEY_LEN} raw bytes)",
                path.display()
            ),
        }
    }
}

impl std::error::Error for KeyFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            KeyFileError::File(e) => Some(e),
            _ => None,
        }
    }
}

/// Loads the link key at `path` (see the module documentation for the formats).
pub fn load(path: &Path) -> Result<LinkKey, KeyFileError> {
    let mut bytes = read_secret_capped(path, MAX_KEY_FILE).map_err(KeyFileError::File)?;
    let key = parse(&bytes, path);
    wipe(&mut bytes);
    key
}

/// Parses key file contents; `path` only names the file in errors.
pub fn parse(bytes: &[u8], path: &Path) -> Result<LinkKey, KeyFileError> {
    let hex_text = bytes
        .iter()
        .all(|b| b.is_ascii_hexdigit() || b.is_ascii_whitespace());
    if !hex_text && bytes.len() == KEY_LEN {
        return LinkKey::from_bytes(bytes).map_err(|_| KeyFileError::Length {
            path: path.to_path_buf(),
            file_len: bytes.len(),
            trimmed_len: bytes.len(),
        });
    }
    let text = bytes.trim_ascii();
    // Only hex digits and whitespace here, so it is ASCII (valid UTF-8) when it matters.
    let text_str = core::str::from_utf8(text).unwrap_or_default();
    LinkKey::from_hex(text_str).map_err(|e| match e {
        KeyError::HexDigit { position } => KeyFileError::NotHex {
            path: path.to_path_buf(),
            position,
        },
        KeyError::HexLength { .. } | KeyError::ByteLength { .. } => KeyFileError::Length {
            path: path.to_path_buf(),
            file_len: bytes.len(),
            trimmed_len: text.len(),
        },
    })
}

/// Overwrites the file's bytes once they are parsed (best effort: the buffer
/// is dropped right after).
fn wipe(bytes: &mut [u8]) {
    use zeroize::Zeroize;
    bytes.zeroize();
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    const HEX: &str = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF";

    fn write(dir: &Path, name: &str, content: &[u8], mode: u32) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, content).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
        p
    }

    fn tempdir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("outrider-keyfile-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn hex_with_whitespace_and_raw_bytes_give_the_same_key() {
        let d = tempdir("formats");
        let hex = write(&d, "hex.key", format!("  {HEX}\n").as_bytes(), 0o600);
        let expected: [u8; 32] = [
            0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, 0x99, 0xaa, 0xbb, 0xcc, 0xdd,
            0xee, 0xff, 0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, 0x99, 0xaa, 0xbb,
            0xcc, 0xdd, 0xee, 0xff,
        ];
        assert_eq!(load(&hex).unwrap().expose_secret(), &expected);
        let raw = write(&d, "raw.key", &expected, 0o400);
        assert_eq!(load(&raw).unwrap().expose_secret(), &expected);
        // 32 hex digits are a truncated hex key, not a raw key.
        let half = write(&d, "half.key", &HEX.as_bytes()[..32], 0o600);
        assert!(matches!(
            load(&half),
            Err(KeyFileError::Length {
                file_len: 32,
                trimmed_len: 32,
                ..
            })
        ));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn group_or_world_readable_key_is_refused() {
        let d = tempdir("mode");
        let p = write(&d, "open.key", HEX.as_bytes(), 0o644);
        let e = load(&p).unwrap_err();
        assert!(
            matches!(e, KeyFileError::File(FileError::Permissions { .. })),
            "{e}"
        );
        assert!(
            e.to_string().contains("open.key") && e.to_string().contains("0644"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn errors_carry_no_key_material() {
        let d = tempdir("leak");
        // One bad character at the end of an otherwise valid key.
        let mut bad = HEX.as_bytes().to_vec();
        bad[63] = b'z';
        let p = write(&d, "bad.key", &bad, 0o600);
        let e = load(&p).unwrap_err();
        assert!(
            matches!(e, KeyFileError::NotHex { position: 63, .. }),
            "{e}"
        );
        let msg = format!("{e} {e:?}");
        for window in HEX.as_bytes().windows(4) {
            let w = std::str::from_utf8(window).unwrap();
            assert!(!msg.contains(w), "`{w}` of the key leaked into `{msg}`");
        }
        assert!(
            !msg.contains("'z'") && !msg.contains("`z`") && !msg.contains("\"z\""),
            "{msg}"
        );
        // Too short: lengths only.
        let p = write(&d, "short.key", b"deadbeefcafe\n", 0o600);
        let e = load(&p).unwrap_err();
        assert!(
            matches!(
                e,
                KeyFileError::Length {
                    file_len: 13,
                    trimmed_len: 12,
                    ..
                }
            ),
            "{e}"
        );
        let msg = format!("{e} {e:?}");
        assert!(!msg.contains("dead") && !msg.contains("cafe"), "{msg}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn oversized_and_missing_files_name_the_path() {
        let d = tempdir("size");
        let p = write(&d, "big.key", &vec![b'0'; MAX_KEY_FILE as usize + 1], 0o600);
        let e = load(&p).unwrap_err();
        assert!(
            matches!(e, KeyFileError::File(FileError::TooLarge { .. })),
            "{e}"
        );
        assert!(e.to_string().contains("big.key"), "{e}");
        let e = load(&d.join("absent.key")).unwrap_err();
        assert!(e.to_string().contains("absent.key"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

//! The pre-shared 256-bit link key: parsing from hex or raw bytes, and a `Debug`
//! that never prints the secret.

use core::fmt;

/// Length of a link key in bytes.
pub const KEY_LEN: usize = 32;
/// Length of a link key written as hex digits.
pub const KEY_HEX_LEN: usize = 2 * KEY_LEN;

/// A pre-shared ChaCha20-Poly1305 key for one link (base ⇄ one agent).
///
/// Deliberately not `Copy` and without `PartialEq` (no accidental copies or
/// non-constant-time comparisons); `Debug` prints `LinkKey(<redacted>)`.
#[derive(Clone)]
pub struct LinkKey(pub [u8; KEY_LEN]);

/// Why a key could not be parsed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyError {
    /// The hex text (whitespace trimmed) does not have 64 characters.
    HexLength { got: usize },
    /// A character of the hex text is not a hex digit.
    HexDigit { position: usize },
    /// A raw key is not 32 bytes long.
    ByteLength { got: usize },
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeyError::HexLength { got } => write!(
                f,
                "link key must be {KEY_HEX_LEN} hex digits ({KEY_LEN} bytes), got {got} characters"
            ),
            KeyError::HexDigit { position } => {
                write!(f, "link key has a non-hex character at position {position}")
            }
            KeyError::ByteLength { got } => {
                write!(f, "raw link key must be {KEY_LEN} bytes, got {got}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for KeyError {}

fn hex_value(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

impl LinkKey {
    /// Parses 64 hex digits; surrounding whitespace is ignored.
    pub fn from_hex(s: &str) -> Result<LinkKey, KeyError> {
        let t = s.trim().as_bytes();
        if t.len() != KEY_HEX_LEN {
            return Err(KeyError::HexLength { got: t.len() });
        }
        let mut key = [0u8; KEY_LEN];
        for (i, (byte, pair)) in key.iter_mut().zip(t.chunks_exact(2)).enumerate() {
            let (hi, lo) = match pair {
                [hi, lo] => (*hi, *lo),
                _ => return Err(KeyError::HexLength { got: t.len() }),
            };
            let hi = hex_value(hi).ok_or(KeyError::HexDigit { position: 2 * i })?;
            let lo = hex_value(lo).ok_or(KeyError::HexDigit {
                position: 2 * i + 1,
            })?;
            *byte = (hi << 4) | lo;
        }
        Ok(LinkKey(key))
    }

    /// A key from exactly 32 raw bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<LinkKey, KeyError> {
        <[u8; KEY_LEN]>::try_from(bytes)
            .map(LinkKey)
            .map_err(|_| KeyError::ByteLength { got: bytes.len() })
    }
}

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LinkKey(<redacted>)")
    }
}

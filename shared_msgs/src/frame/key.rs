//! Key material and the key schedule of the link.
//!
//! - [`LinkKey`]: the pre-shared 256-bit key of one link (base ⇄ one agent).
//!   It never encrypts a frame itself: it only feeds HKDF-SHA256.
//! - [`MacKey`]: HKDF(link key) for the handshake messages, which are
//!   authenticated with HMAC-SHA256 (no nonce, so nothing can repeat).
//! - [`SessionKeys`]: per-session AES-256-CCM-8 keys, one per direction,
//!   derived from the link key and *both* sides' fresh handshake nonces
//!   (Noise/WireGuard-style key separation). Every session has new keys, so a
//!   (key, nonce) pair can never repeat even if a device forgets every counter.
//!
//! All secrets are zeroized on drop, none is `Clone` or `Copy`, and the AEAD
//! ciphers are keyed once per session (no per-frame key copies). `Debug`
//! never prints key material.

use core::fmt;

use aes::Aes256Enc;
use ccm::Ccm;
use ccm::aead::KeyInit;
use ccm::aead::consts::{U8, U12};
use hkdf::Hkdf;
use hmac::Hmac;
use sha2::Sha256;
use zeroize::{Zeroize, ZeroizeOnDrop};

use crate::ids::AgentId;

/// Length of a link key in bytes.
pub const KEY_LEN: usize = 32;
/// Length of a link key written as hex digits.
pub const KEY_HEX_LEN: usize = 2 * KEY_LEN;
/// Bytes of each side's handshake nonce.
pub const HANDSHAKE_NONCE_LEN: usize = 16;

/// HKDF salt of the link key's extract step: names the protocol and version.
const LINK_SALT: &[u8] = b"outrider link v3";
const INFO_HANDSHAKE: &[u8] = b"outrider handshake mac";
const INFO_I2R: &[u8] = b"outrider initiator->responder";
const INFO_R2I: &[u8] = b"outrider responder->initiator";
const INFO_SESSION_ID: &[u8] = b"outrider session id";

/// A pre-shared key for one link (base ⇄ one agent).
///
/// Not `Clone`, `Copy` or `PartialEq` (no accidental copies or non-constant-time
/// comparisons); zeroized on drop; `Debug` prints `LinkKey(<redacted>)`.
pub struct LinkKey([u8; KEY_LEN]);

/// Why a key could not be parsed. Carries positions and lengths only, never
/// key material.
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
    /// A key from its 32 bytes (e.g. from a board's secure storage).
    pub const fn new(bytes: [u8; KEY_LEN]) -> LinkKey {
        LinkKey(bytes)
    }

    /// The key's bytes, for the few places that must see them (deriving keys
    /// elsewhere, tests). Never log or print them.
    pub fn expose_secret(&self) -> &[u8; KEY_LEN] {
        &self.0
    }

    /// Parses 64 hex digits; surrounding whitespace is ignored.
    pub fn from_hex(s: &str) -> Result<LinkKey, KeyError> {
        let t = s.trim().as_bytes();
        if t.len() != KEY_HEX_LEN {
            return Err(KeyError::HexLength { got: t.len() });
        }
        let mut key = LinkKey([0u8; KEY_LEN]);
        for (i, (byte, pair)) in key.0.iter_mut().zip(t.chunks_exact(2)).enumerate() {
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
        Ok(key)
    }

    /// A key from exactly 32 raw bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<LinkKey, KeyError> {
        let raw: &[u8; KEY_LEN] = bytes
            .try_into()
            .map_err(|_| KeyError::ByteLength { got: bytes.len() })?;
        Ok(LinkKey(*raw))
    }

    /// HKDF-Extract of the link key (the pseudo-random key every other key is expanded from).
    fn hkdf(&self, salt: &[u8]) -> Hkdf<Sha256> {
        Hkdf::<Sha256>::new(Some(salt), &self.0)
    }

    /// The key that authenticates this link's handshake messages.
    pub fn handshake_key(&self) -> MacKey {
        let mut okm = [0u8; 32];
        // 32 bytes is far below HKDF-SHA256's 8160-byte limit: expand cannot fail.
        let _ = self.hkdf(LINK_SALT).expand(INFO_HANDSHAKE, &mut okm);
        let key = MacKey::from_bytes(&okm);
        okm.zeroize();
        key
    }

    /// The keys of one session: HKDF over the link key with both handshake
    /// nonces as salt and both endpoints' addresses bound into the info.
    pub fn session_keys(
        &self,
        initiator: AgentId,
        responder: AgentId,
        initiator_nonce: &[u8; HANDSHAKE_NONCE_LEN],
        responder_nonce: &[u8; HANDSHAKE_NONCE_LEN],
    ) -> SessionSecrets {
        self.session_key_bytes(initiator, responder, initiator_nonce, responder_nonce)
            .secrets()
    }

    /// [`Self::session_keys`] as raw key bytes (68 bytes instead of two key
    /// schedules: what a responder keeps for a pending session).
    pub fn session_key_bytes(
        &self,
        initiator: AgentId,
        responder: AgentId,
        initiator_nonce: &[u8; HANDSHAKE_NONCE_LEN],
        responder_nonce: &[u8; HANDSHAKE_NONCE_LEN],
    ) -> SessionKeyBytes {
        let mut salt = [0u8; 2 * HANDSHAKE_NONCE_LEN];
        salt[..HANDSHAKE_NONCE_LEN].copy_from_slice(initiator_nonce);
        salt[HANDSHAKE_NONCE_LEN..].copy_from_slice(responder_nonce);
        let hk = self.hkdf(&salt);
        let ids = [initiator.0, responder.0];
        let mut i2r = [0u8; KEY_LEN];
        let mut r2i = [0u8; KEY_LEN];
        let mut id = [0u8; 4];
        let _ = hk.expand_multi_info(&[INFO_I2R, &ids], &mut i2r);
        let _ = hk.expand_multi_info(&[INFO_R2I, &ids], &mut r2i);
        let _ = hk.expand_multi_info(&[INFO_SESSION_ID, &ids], &mut id);
        let bytes = SessionKeyBytes {
            id: u32::from_le_bytes(id),
            i2r,
            r2i,
        };
        i2r.zeroize();
        r2i.zeroize();
        bytes
    }
}

impl Drop for LinkKey {
    fn drop(&mut self) {
        self.0.zeroize();
    }
}

impl ZeroizeOnDrop for LinkKey {}

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LinkKey(<redacted>)")
    }
}

/// The data frames' AEAD: AES-256-CCM with an 8-byte tag and a 12-byte nonce
/// (CCM only ever runs the block cipher forwards: the encryption key
/// schedule alone, 240 bytes, is kept).
pub type FrameCipher = Ccm<Aes256Enc, U8, U12>;

/// An AES-256-CCM-8 cipher keyed once for one direction of one session.
/// The cipher zeroizes its key schedule on drop.
pub struct AeadKey(pub(super) FrameCipher);

impl AeadKey {
    /// A cipher under `key` (tests and tools; sessions derive theirs).
    pub fn new(key: &[u8; KEY_LEN]) -> AeadKey {
        AeadKey(FrameCipher::new(&(*key).into()))
    }
}

impl fmt::Debug for AeadKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("AeadKey(<redacted>)")
    }
}

/// A keyed HMAC-SHA256 for the handshake messages (the keyed state is
/// cloned per message; the key bytes themselves are never copied again).
#[derive(Clone)]
pub struct MacKey(pub(super) Hmac<Sha256>);

impl MacKey {
    /// An HMAC-SHA256 keyed with `key`.
    pub fn from_bytes(key: &[u8; 32]) -> MacKey {
        // HMAC zero-pads a key shorter than the hash's 64-byte block, so keying
        // with the padded block is the same MAC, and infallible.
        let mut block = [0u8; 64];
        block[..32].copy_from_slice(key);
        let mac = <Hmac<Sha256> as hmac::KeyInit>::new(&block.into());
        block.zeroize();
        MacKey(mac)
    }
}

impl fmt::Debug for MacKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("MacKey(<redacted>)")
    }
}

/// A session's key id and its two directional keys as bytes; zeroized on drop.
pub struct SessionKeyBytes {
    pub id: u32,
    i2r: [u8; KEY_LEN],
    r2i: [u8; KEY_LEN],
}

impl SessionKeyBytes {
    /// Both ciphers.
    pub fn secrets(&self) -> SessionSecrets {
        SessionSecrets {
            id: self.id,
            initiator_to_responder: AeadKey::new(&self.i2r),
            responder_to_initiator: AeadKey::new(&self.r2i),
        }
    }

    /// The cipher that opens what the peer of `role` sends.
    pub fn rx(&self, role: Role) -> AeadKey {
        match role {
            Role::Initiator => AeadKey::new(&self.r2i),
            Role::Responder => AeadKey::new(&self.i2r),
        }
    }
}

impl Drop for SessionKeyBytes {
    fn drop(&mut self) {
        self.i2r.zeroize();
        self.r2i.zeroize();
    }
}

impl ZeroizeOnDrop for SessionKeyBytes {}

impl fmt::Debug for SessionKeyBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SessionKeyBytes")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

/// What one handshake derives: the session's key id (carried in every
/// header) and its two directional ciphers.
pub struct SessionSecrets {
    pub id: u32,
    pub initiator_to_responder: AeadKey,
    pub responder_to_initiator: AeadKey,
}

impl fmt::Debug for SessionSecrets {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SessionSecrets")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

/// Which end of the handshake an endpoint is: the agent initiates, the base responds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Initiator,
    Responder,
}

/// The session's keys as one endpoint uses them.
pub struct SessionKeys {
    /// Key id of the session (the header's `session` field).
    pub id: u32,
    /// Seals what this endpoint sends.
    pub tx: AeadKey,
    /// Opens what the peer sends.
    pub rx: AeadKey,
}

impl SessionKeys {
    /// Splits derived secrets into this endpoint's send and receive keys.
    pub fn for_role(secrets: SessionSecrets, role: Role) -> SessionKeys {
        let SessionSecrets {
            id,
            initiator_to_responder: i2r,
            responder_to_initiator: r2i,
        } = secrets;
        match role {
            Role::Initiator => SessionKeys {
                id,
                tx: i2r,
                rx: r2i,
            },
            Role::Responder => SessionKeys {
                id,
                tx: r2i,
                rx: i2r,
            },
        }
    }
}

impl fmt::Debug for SessionKeys {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SessionKeys")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

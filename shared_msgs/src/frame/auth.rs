//! How a frame is authenticated: data frames with AES-256-CCM and an 8-byte
//! tag (CCM-8: NIST SP 800-38C with Tlen = 64, as TLS's `*_CCM_8` suites,
//! RFC 6655, and IPsec ESP, RFC 4309) under the session's directional key,
//! the header and the expanded counters as associated data, in place, tag
//! detached; handshake frames with HMAC-SHA256 under the link's handshake key,
//! truncated to 16 bytes.
//!
//! Why CCM-8: a 64-bit tag from a mode that is specified with it, rather than
//! a truncated Poly1305 or GCM tag (whose forgery bounds degrade with
//! truncation in ways the standards warn about). An attacker gets one forgery
//! attempt per radio frame (at most a few hundred per second at 57600 baud),
//! so 2^-64 per attempt is ample; there is no decryption oracle to amplify it
//! (a failed frame is dropped silently, counted only).
//!
//! HMAC needs no nonce, so the handshake — the only thing sent before a
//! session has fresh keys — cannot repeat a (key, nonce) pair. Handshake
//! frames are rare and keep a 16-byte tag.

use aes::cipher::array::Array;
use ccm::aead::AeadInOut;
use hmac::Mac;

use super::header::NONCE_LEN;
use super::key::{AeadKey, MacKey};

/// Bytes of a data frame's tag (AES-256-CCM-8).
pub const DATA_TAG_LEN: usize = 8;
/// Bytes of a handshake frame's tag (HMAC-SHA256 truncated).
pub const HANDSHAKE_TAG_LEN: usize = 16;
/// The longest tag.
pub const MAX_TAG_LEN: usize = HANDSHAKE_TAG_LEN;

/// The key a frame is sealed or opened with.
#[derive(Clone, Copy, Debug)]
pub enum FrameAuth<'a> {
    /// A data frame of a live session: encrypted and authenticated.
    Aead(&'a AeadKey),
    /// A handshake frame: authenticated, cleartext.
    Mac(&'a MacKey),
}

impl<'a> From<&'a AeadKey> for FrameAuth<'a> {
    fn from(key: &'a AeadKey) -> Self {
        FrameAuth::Aead(key)
    }
}

impl<'a> From<&'a MacKey> for FrameAuth<'a> {
    fn from(key: &'a MacKey) -> Self {
        FrameAuth::Mac(key)
    }
}

/// A tag of either length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameTag {
    bytes: [u8; MAX_TAG_LEN],
    len: usize,
}

impl FrameTag {
    pub fn as_slice(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or_default()
    }
}

impl FrameAuth<'_> {
    /// Bytes of the tag this key makes.
    pub const fn tag_len(self) -> usize {
        match self {
            FrameAuth::Aead(_) => DATA_TAG_LEN,
            FrameAuth::Mac(_) => HANDSHAKE_TAG_LEN,
        }
    }

    /// Seals `buf` in place (AEAD encrypts it; MAC leaves it clear) and
    /// returns the tag over `aad` and `buf`.
    pub(crate) fn seal(
        self,
        nonce: &[u8; NONCE_LEN],
        aad: &[u8],
        buf: &mut [u8],
    ) -> Option<FrameTag> {
        let mut tag = FrameTag {
            bytes: [0; MAX_TAG_LEN],
            len: self.tag_len(),
        };
        match self {
            FrameAuth::Aead(key) => {
                let t = key
                    .0
                    .encrypt_inout_detached(&Array::from(*nonce), aad, buf.into())
                    .ok()?;
                tag.bytes.get_mut(..DATA_TAG_LEN)?.copy_from_slice(&t);
            }
            FrameAuth::Mac(key) => {
                let mut mac = key.0.clone();
                mac.update(aad);
                mac.update(buf);
                let full = mac.finalize().into_bytes();
                tag.bytes.copy_from_slice(full.get(..HANDSHAKE_TAG_LEN)?);
            }
        }
        Some(tag)
    }

    /// Verifies `tag` (constant time) and, for AEAD, decrypts `buf` in place;
    /// `false` if the frame is not authentic (or the tag has the wrong length).
    pub(crate) fn open(
        self,
        nonce: &[u8; NONCE_LEN],
        aad: &[u8],
        buf: &mut [u8],
        tag: &[u8],
    ) -> bool {
        match self {
            FrameAuth::Aead(key) => {
                let Ok(t) = <[u8; DATA_TAG_LEN]>::try_from(tag) else {
                    return false;
                };
                key.0
                    .decrypt_inout_detached(&Array::from(*nonce), aad, buf.into(), &Array::from(t))
                    .is_ok()
            }
            FrameAuth::Mac(key) => {
                if tag.len() != HANDSHAKE_TAG_LEN {
                    return false;
                }
                let mut mac = key.0.clone();
                mac.update(aad);
                mac.update(buf);
                mac.verify_truncated_left(tag).is_ok()
            }
        }
    }
}

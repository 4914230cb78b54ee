//! How a frame is authenticated: data frames with ChaCha20-Poly1305 under the
//! session's directional key (header as associated data, in place, tag
//! detached); handshake frames with HMAC-SHA256 under the link's handshake
//! key, truncated to the same 16-byte tag, so every frame has one shape.
//!
//! HMAC needs no nonce, so the handshake — the only thing sent before a
//! session has fresh keys — cannot repeat a (key, nonce) pair.

use chacha20poly1305::aead::AeadInOut;
use chacha20poly1305::{Nonce, Tag};
use hmac::Mac;

use super::header::NONCE_LEN;
use super::key::{AeadKey, MacKey};

/// Bytes of the authentication tag (Poly1305, or HMAC-SHA256 truncated).
pub const TAG_LEN: usize = 16;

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

impl FrameAuth<'_> {
    /// Seals `buf` in place (AEAD encrypts it; MAC leaves it clear) and
    /// returns the tag over `aad` and `buf`.
    pub(crate) fn seal(
        self,
        nonce: &[u8; NONCE_LEN],
        aad: &[u8],
        buf: &mut [u8],
    ) -> Option<[u8; TAG_LEN]> {
        match self {
            FrameAuth::Aead(key) => {
                let tag = key
                    .0
                    .encrypt_inout_detached(&Nonce::from(*nonce), aad, buf.into())
                    .ok()?;
                Some(tag.into())
            }
            FrameAuth::Mac(key) => Some(mac_tag(key, aad, buf)),
        }
    }

    /// Verifies `tag` (constant time) and, for AEAD, decrypts `buf` in place;
    /// `false` if the frame is not authentic.
    pub(crate) fn open(
        self,
        nonce: &[u8; NONCE_LEN],
        aad: &[u8],
        buf: &mut [u8],
        tag: &[u8; TAG_LEN],
    ) -> bool {
        match self {
            FrameAuth::Aead(key) => key
                .0
                .decrypt_inout_detached(&Nonce::from(*nonce), aad, buf.into(), &Tag::from(*tag))
                .is_ok(),
            FrameAuth::Mac(key) => {
                let mut mac = key.0.clone();
                mac.update(aad);
                mac.update(buf);
                mac.verify_truncated_left(tag).is_ok()
            }
        }
    }
}

fn mac_tag(key: &MacKey, aad: &[u8], body: &[u8]) -> [u8; TAG_LEN] {
    let mut mac = key.0.clone();
    mac.update(aad);
    mac.update(body);
    let full = mac.finalize().into_bytes();
    let mut tag = [0u8; TAG_LEN];
    tag.copy_from_slice(&full[..TAG_LEN]);
    tag
}

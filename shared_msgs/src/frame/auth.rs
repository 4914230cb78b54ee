//! Authenticated encryption of the payload: ChaCha20-Poly1305 with the header
//! as associated data, in place, tag detached.

use chacha20poly1305::aead::AeadInOut;
use chacha20poly1305::{ChaCha20Poly1305, Key, KeyInit, Nonce, Tag};

use super::header::NONCE_LEN;
use super::key::LinkKey;

/// Bytes of the Poly1305 authentication tag.
pub const TAG_LEN: usize = 16;

fn cipher(key: &LinkKey) -> ChaCha20Poly1305 {
    ChaCha20Poly1305::new(&Key::from(key.0))
}

/// Encrypts `buf` in place; returns the tag over `aad` and the ciphertext.
pub(crate) fn seal(
    key: &LinkKey,
    nonce: &[u8; NONCE_LEN],
    aad: &[u8],
    buf: &mut [u8],
) -> Option<[u8; TAG_LEN]> {
    let tag = cipher(key)
        .encrypt_inout_detached(&Nonce::from(*nonce), aad, buf.into())
        .ok()?;
    Some(tag.into())
}

/// Verifies `tag` and decrypts `buf` in place; `false` (and `buf` untouched
/// in meaning) if the frame is not authentic.
pub(crate) fn open(
    key: &LinkKey,
    nonce: &[u8; NONCE_LEN],
    aad: &[u8],
    buf: &mut [u8],
    tag: &[u8; TAG_LEN],
) -> bool {
    cipher(key)
        .decrypt_inout_detached(&Nonce::from(*nonce), aad, buf.into(), &Tag::from(*tag))
        .is_ok()
}

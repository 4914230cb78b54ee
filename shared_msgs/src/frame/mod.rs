//! The authenticated radio frame codec (DESIGN.md "Wire contract"; protocol
//! version 3, the compact frame).
//!
//! One frame = `COBS(header ‖ AES-256-CCM(postcard(payload)) ‖ tag 8)`
//! (handshake frames: cleartext payload, 16-byte HMAC-SHA256 tag)
//! followed by a 0x00 delimiter, at most [`crate::limits::MAX_WIRE_FRAME`] bytes.
//! - [`header`]: the compact header (varints, truncated counters, optional
//!   ack fields), their expansion, the nonce and the associated data;
//! - [`version`]: the protocol version byte ([`WIRE_VERSION`]);
//! - [`codec`]: [`encode`] / [`parse`] + [`SealedFrame::open_with`] of one frame;
//! - [`accumulator`]: byte stream → frames, resync at the next 0x00;
//! - [`replay`]: the 64-frame sliding replay window;
//! - [`key`], [`auth`]: the link key, the key schedule (HKDF), the AEAD
//!   for data frames and the HMAC for handshake frames;
//! - [`error`]: encode/decode errors and reject counters.
//!
//! No allocation: every buffer is a stack array sized from the limits.

pub mod accumulator;
pub mod auth;
pub mod codec;
pub mod error;
pub mod header;
pub mod key;
pub mod replay;
pub mod version;

pub use accumulator::{FrameAccumulator, LinkAccumulator};
pub use auth::{DATA_TAG_LEN, FrameAuth, HANDSHAKE_TAG_LEN};
pub use codec::{
    FRAME_TRAILER, MAX_ENCODED, MAX_FRAME_OVERHEAD, MAX_PAYLOAD, MAX_UNSTUFFED, MIN_FRAME_OVERHEAD,
    SealedFrame, decode, decode_payload, encode, encode_payload, encode_raw, frame_len, parse,
};
pub use error::{DecodeError, EncodeError, Field, RejectCounts, RejectReason};
pub use header::{
    Acks, Expect, Header, MAX_HEADER_LEN, MIN_HEADER_LEN, NONCE_LEN, Width, Widths, WireHeader,
};
pub use key::{
    AeadKey, HANDSHAKE_NONCE_LEN, KEY_HEX_LEN, KEY_LEN, KeyError, LinkKey, MacKey, Role,
    SessionKeyBytes, SessionKeys, SessionSecrets,
};
pub use replay::ReplayWindow;
pub use version::WIRE_VERSION;

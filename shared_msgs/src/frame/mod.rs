//! The authenticated radio frame codec (DESIGN.md "Wire contract").
//!
//! One frame = `COBS(header ‖ ChaCha20-Poly1305(postcard(payload)) ‖ tag ‖ CRC-32C)`
//! (handshake frames: cleartext payload, HMAC-SHA256 tag)
//! followed by a 0x00 delimiter, at most [`crate::limits::MAX_WIRE_FRAME`] bytes.
//! - [`header`]: the fixed 31-byte little-endian header and the nonce;
//! - [`version`]: the protocol version byte ([`WIRE_VERSION`]);
//! - [`codec`]: [`encode`] / [`decode`] of one frame;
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
pub use auth::{FrameAuth, TAG_LEN};
pub use codec::{
    CRC_LEN, FRAME_OVERHEAD, MAX_ENCODED, MAX_PAYLOAD, MAX_UNSTUFFED, SealedFrame, crc32c, decode,
    decode_payload, encode, encode_payload, encode_raw, parse,
};
pub use error::{DecodeError, EncodeError, RejectCounts, RejectReason};
pub use header::{HEADER_LEN, Header, NONCE_LEN};
pub use key::{
    AeadKey, HANDSHAKE_NONCE_LEN, KEY_HEX_LEN, KEY_LEN, KeyError, LinkKey, MacKey, Role,
    SessionKeys, SessionSecrets,
};
pub use replay::ReplayWindow;
pub use version::WIRE_VERSION;

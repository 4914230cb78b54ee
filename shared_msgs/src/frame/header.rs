//! The fixed little-endian frame header: what it holds, its byte layout, and
//! the nonce derived from it.
//!
//! Layout (31 bytes, [`HEADER_LEN`]):
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 1 | protocol version (`PROTOCOL_VERSION as u8`) |
//! | 1 | 1 | flags: bit 0 = traffic class (0 reliable, 1 telemetry); bits 1–7 must be 0 |
//! | 2 | 1 | source agent id |
//! | 3 | 1 | destination agent id |
//! | 4 | 2 | message tag (u16) |
//! | 6 | 1 | payload length (ciphertext bytes, ≤ [`super::MAX_PAYLOAD`]) |
//! | 7 | 4 | session id |
//! | 11 | 4 | sequence number |
//! | 15 | 4 | cumulative ack |
//! | 19 | 8 | selective ack bitmap |
//! | 27 | 4 | reliable sequence number (`rseq`; telemetry frames: the sender's reliable send base) |
//!
//! The version byte comes first so that a peer of another version is told
//! apart from line noise (its CRC still checks) before anything else is parsed.

use crate::ids::AgentId;
use crate::msg::{MessageTag, TrafficClass};

use super::error::DecodeError;
use super::version::WIRE_VERSION;

/// Bytes of the encoded header.
pub const HEADER_LEN: usize = 31;
/// Bytes of the AEAD nonce.
pub const NONCE_LEN: usize = 12;

const FLAG_TELEMETRY: u8 = 0x01;
const FLAGS_RESERVED: u8 = !FLAG_TELEMETRY;

/// The authenticated, cleartext header of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Header {
    /// Protocol version byte ([`WIRE_VERSION`]).
    pub version: u8,
    pub src: AgentId,
    pub dst: AgentId,
    /// Sender's session id (its persisted boot counter; new per boot).
    pub session: u32,
    /// Sender's per-direction frame counter (every frame, both classes); part of the nonce.
    pub seq: u32,
    /// Cumulative ack in the peer's `rseq` space: every reliable rseq < `ack` has
    /// been received from the peer.
    pub ack: u32,
    /// Bit i set = the peer's reliable rseq `ack + 1 + i` received (selective-repeat bitmap).
    pub ack_bits: u64,
    pub class: TrafficClass,
    /// Explicit message tag; must equal the message's [`crate::Message::tag`].
    pub tag: MessageTag,
    /// Reliable frames: the message's reliable sequence number (a retransmit keeps
    /// it, with a fresh `seq`). Telemetry frames: the sender's reliable send base
    /// (lowest unacknowledged rseq), so the receiver can resynchronise.
    pub rseq: u32,
}

impl Header {
    /// Writes the header with the given payload (ciphertext) length.
    pub fn to_bytes(&self, payload_len: u8) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0] = self.version;
        b[1] = match self.class {
            TrafficClass::Reliable => 0,
            TrafficClass::Telemetry => FLAG_TELEMETRY,
        };
        b[2] = self.src.0;
        b[3] = self.dst.0;
        b[4..6].copy_from_slice(&(self.tag as u16).to_le_bytes());
        b[6] = payload_len;
        b[7..11].copy_from_slice(&self.session.to_le_bytes());
        b[11..15].copy_from_slice(&self.seq.to_le_bytes());
        b[15..19].copy_from_slice(&self.ack.to_le_bytes());
        b[19..27].copy_from_slice(&self.ack_bits.to_le_bytes());
        b[27..31].copy_from_slice(&self.rseq.to_le_bytes());
        b
    }

    /// Parses a header; returns it with its declared payload length.
    ///
    /// Refuses another protocol version, reserved flag bits and unknown tags.
    pub fn parse(b: &[u8; HEADER_LEN]) -> Result<(Header, u8), DecodeError> {
        let version = b[0];
        if version != WIRE_VERSION {
            return Err(DecodeError::Version { got: version });
        }
        let flags = b[1];
        if flags & FLAGS_RESERVED != 0 {
            return Err(DecodeError::Flags { flags });
        }
        let class = if flags & FLAG_TELEMETRY != 0 {
            TrafficClass::Telemetry
        } else {
            TrafficClass::Reliable
        };
        let raw_tag = u16::from_le_bytes([b[4], b[5]]);
        let tag = MessageTag::from_u16(raw_tag).ok_or(DecodeError::UnknownTag(raw_tag))?;
        let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let header = Header {
            version,
            src: AgentId(b[2]),
            dst: AgentId(b[3]),
            session: u32_at(7),
            seq: u32_at(11),
            ack: u32_at(15),
            ack_bits: u64::from(u32_at(19)) | (u64::from(u32_at(23)) << 32),
            class,
            tag,
            rseq: u32_at(27),
        };
        Ok((header, b[6]))
    }

    /// The AEAD nonce: session ‖ seq ‖ src ‖ dst ‖ 0 0 (little-endian).
    ///
    /// Unique per key as long as each sender never reuses (session, seq): the
    /// session comes from a boot counter persisted before use
    /// ([`crate::nvstore::next_session`]), and src/dst make the two directions distinct.
    pub fn nonce(&self) -> [u8; NONCE_LEN] {
        let mut n = [0u8; NONCE_LEN];
        n[0..4].copy_from_slice(&self.session.to_le_bytes());
        n[4..8].copy_from_slice(&self.seq.to_le_bytes());
        n[8] = self.src.0;
        n[9] = self.dst.0;
        n
    }
}

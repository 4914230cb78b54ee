//! The compact frame header (protocol version 3): what it holds, its byte
//! layout, how truncated counters are expanded, and the nonce and associated
//! data derived from it.
//!
//! Layout (variable, [`MIN_HEADER_LEN`]..=[`MAX_HEADER_LEN`] bytes, little-endian):
//!
//! | size | field |
//! | --- | --- |
//! | 1 | protocol version ([`WIRE_VERSION`]) |
//! | 1 | flags: bit 0 traffic class (1 = telemetry); bits 1–2 seq width (0: 1 B, 1: 2 B, 2: 4 B; 3 refused); bits 3–4 rseq width, bits 5–6 ack width (0: absent, 1: 1 B, 2: 2 B, 3: 4 B); bit 7 selective-ack bitmap present |
//! | 1 | source agent id |
//! | 1 | destination agent id |
//! | 1–3 | message tag (LEB128 u16, minimal) |
//! | 1 | session key id, low byte (data frames only; handshake frames have none) |
//! | 1/2/4 | `seq`, truncated |
//! | 0/1/2/4 | `rseq`, truncated (reliable frames: always; telemetry-class frames: the sender's send base, when it is needed) |
//! | 0/1/2/4 | cumulative `ack`, truncated (only when there is something to acknowledge) |
//! | 1–10 | selective-ack bitmap (LEB128 u64, non-zero; only with `ack`) |
//!
//! There is no length field (the frame's length gives the payload's) and no
//! CRC: the AEAD tag covers the whole frame.
//!
//! Truncated counters are expanded by the receiver as QUIC expands packet
//! numbers (RFC 9000 §A.3): the value nearest to what it expects next
//! ([`Expect`]). The AEAD's nonce holds the full `seq` and its associated data
//! the wire header bytes followed by the full `seq`, `rseq` and `ack`
//! ([`Header::aad`]), so a wrong expansion can only make the frame fail
//! authentication, never deliver a wrong value. Senders pick widths that the
//! receiver is sure to expand correctly (see `session`).
//!
//! The version byte comes first so that a peer of another version is told
//! apart before anything else is parsed.

use crate::ids::AgentId;
use crate::msg::{MessageTag, TrafficClass};

use super::error::{DecodeError, EncodeError, Field};
use super::version::WIRE_VERSION;

/// Bytes of the LEB128 varint of `v`.
const fn varint_len(mut v: u64) -> usize {
    let mut n = 1;
    while v >= 0x80 {
        v >>= 7;
        n += 1;
    }
    n
}

/// Bytes of the largest known message tag's varint (unknown tags are refused).
const TAG_VARINT_LEN: usize = {
    let mut i = 0;
    let mut max = 0u16;
    while i < MessageTag::ALL.len() {
        let t = MessageTag::ALL[i] as u16;
        if t > max {
            max = t;
        }
        i += 1;
    }
    varint_len(max as u64)
};

/// Largest valid encoded header: version, flags, src, dst, the tag, key id,
/// 4-byte seq, rseq and ack, a 10-byte bitmap.
pub const MAX_HEADER_LEN: usize = 1 + 1 + 2 + TAG_VARINT_LEN + 1 + 4 + 4 + 4 + 10;

/// Smallest encoded header (a handshake frame: no key id, 1-byte seq).
pub const MIN_HEADER_LEN: usize = 1 + 1 + 2 + 1 + 1;

/// Bytes of the AEAD nonce.
pub const NONCE_LEN: usize = 12;
/// Bytes of the expanded counters appended to the wire header in the associated data.
pub const AAD_SUFFIX_LEN: usize = 12;
/// Most bytes of associated data one frame has.
pub const MAX_AAD_LEN: usize = MAX_HEADER_LEN + AAD_SUFFIX_LEN;

const FLAG_TELEMETRY: u8 = 0x01;
const SEQ_SHIFT: u8 = 1;
const RSEQ_SHIFT: u8 = 3;
const ACK_SHIFT: u8 = 5;
const FLAG_ACK_BITS: u8 = 0x80;

/// How many low bytes of a counter the wire carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Width {
    U8,
    U16,
    U32,
}

impl Width {
    /// Bytes on the wire.
    pub const fn bytes(self) -> usize {
        match self {
            Width::U8 => 1,
            Width::U16 => 2,
            Width::U32 => 4,
        }
    }

    /// The smallest width that a receiver expanding around a value at most
    /// `distance` away (in either direction) still expands correctly:
    /// `distance < 2^(8·bytes − 1)`.
    pub const fn for_distance(distance: u32) -> Width {
        if distance < 1 << 7 {
            Width::U8
        } else if distance < 1 << 15 {
            Width::U16
        } else {
            Width::U32
        }
    }

    const fn mask(self) -> u32 {
        match self {
            Width::U8 => 0xff,
            Width::U16 => 0xffff,
            Width::U32 => u32::MAX,
        }
    }

    /// 2-bit code of an optional field (0 = absent).
    const fn opt_code(w: Option<Width>) -> u8 {
        match w {
            None => 0,
            Some(Width::U8) => 1,
            Some(Width::U16) => 2,
            Some(Width::U32) => 3,
        }
    }

    const fn from_opt_code(code: u8) -> Option<Width> {
        match code & 3 {
            1 => Some(Width::U8),
            2 => Some(Width::U16),
            3 => Some(Width::U32),
            _ => None,
        }
    }
}

/// The widths a header is written with. Ignored for absent fields (a
/// decoded header has [`Width::U32`] there).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Widths {
    pub seq: Width,
    pub rseq: Width,
    pub ack: Width,
}

impl Widths {
    /// Every counter in full: decodes without any expectation (tests, tools).
    pub const FULL: Widths = Widths {
        seq: Width::U32,
        rseq: Width::U32,
        ack: Width::U32,
    };
    /// Every counter in one byte.
    pub const COMPACT: Widths = Widths {
        seq: Width::U8,
        rseq: Width::U8,
        ack: Width::U8,
    };
}

/// The acknowledgement fields: cumulative ack and selective bitmap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Acks {
    /// Cumulative ack in the peer's `rseq` space: every reliable rseq < `ack`
    /// has been received from the peer.
    pub ack: u32,
    /// Bit i set = the peer's reliable rseq `ack + 1 + i` received.
    pub bits: u64,
}

/// The authenticated, cleartext header of one frame, with its counters in full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Header {
    /// Protocol version byte ([`WIRE_VERSION`]).
    pub version: u8,
    pub src: AgentId,
    pub dst: AgentId,
    pub class: TrafficClass,
    /// Explicit message tag; must equal the message's [`crate::Message::tag`].
    pub tag: MessageTag,
    /// The session key id (data frames; only its low byte is on the wire, the
    /// receiver picks the key by it). A decoded header carries the full id of
    /// the session it was expanded against, or just the byte.
    pub session: u32,
    /// Sender's per-direction frame counter (every data frame); the nonce.
    pub seq: u32,
    /// Reliable frames: the message's reliable sequence number (a retransmit
    /// keeps it, with a fresh `seq`). Telemetry-class frames: the sender's
    /// reliable send base (lowest unacknowledged rseq) when the receiver needs it
    /// to resynchronise, else `None`.
    pub rseq: Option<u32>,
    /// Acknowledgements, when there is something to acknowledge.
    pub ack: Option<Acks>,
    /// How the counters are truncated on the wire.
    pub widths: Widths,
}

/// What a receiver expects of the next frame: the values truncated counters
/// are expanded around. [`Expect::default`] (all zero) expands full-width
/// counters exactly and truncated ones around 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Expect {
    /// Full key id of the session whose key will open the frame.
    pub session: u32,
    /// Next `seq` expected from the sender (highest accepted + 1).
    pub seq: u32,
    /// Next reliable `rseq` expected in order from the sender.
    pub rseq: u32,
    /// The receiver's own next reliable `rseq` (acks never exceed it).
    pub ack: u32,
}

/// The value nearest to `expected` whose low bytes are `truncated`
/// (RFC 9000 §A.3, on wrapping 32-bit counters).
pub const fn expand(expected: u32, truncated: u32, width: Width) -> u32 {
    let mask = width.mask();
    if mask == u32::MAX {
        return truncated;
    }
    let win = mask.wrapping_add(1);
    let hwin = win / 2;
    let candidate = (expected & !mask) | (truncated & mask);
    // Distance from the expected value, in wrapping arithmetic.
    let ahead = candidate.wrapping_sub(expected) as i32;
    if ahead > hwin as i32 {
        candidate.wrapping_sub(win)
    } else if ahead <= -(hwin as i32) {
        candidate.wrapping_add(win)
    } else {
        candidate
    }
}

/// An encoded header.
#[derive(Clone, Copy, Debug)]
pub struct HeaderBytes {
    buf: [u8; MAX_HEADER_LEN],
    len: usize,
}

impl HeaderBytes {
    pub fn as_slice(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or_default()
    }
}

struct Writer {
    buf: [u8; MAX_HEADER_LEN],
    len: usize,
}

impl Writer {
    fn byte(&mut self, b: u8) {
        if let Some(slot) = self.buf.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }
    fn counter(&mut self, v: u32, w: Width) {
        for b in v.to_le_bytes().iter().take(w.bytes()) {
            self.byte(*b);
        }
    }
    fn varint(&mut self, mut v: u64) {
        loop {
            let low = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.byte(low);
                return;
            }
            self.byte(low | 0x80);
        }
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn byte(&mut self) -> Result<u8, DecodeError> {
        let b = *self.bytes.get(self.pos).ok_or(DecodeError::Short {
            len: self.bytes.len(),
        })?;
        self.pos += 1;
        Ok(b)
    }
    fn counter(&mut self, w: Width) -> Result<u32, DecodeError> {
        let mut le = [0u8; 4];
        for slot in le.iter_mut().take(w.bytes()) {
            *slot = self.byte()?;
        }
        Ok(u32::from_le_bytes(le))
    }
    /// A minimal LEB128 of at most `max_bits` significant bits.
    fn varint(&mut self, max_bits: u32, field: Field) -> Result<u64, DecodeError> {
        let mut v: u64 = 0;
        let mut shift = 0u32;
        loop {
            let b = self.byte()?;
            let low = u64::from(b & 0x7f);
            if shift >= max_bits || (shift > 0 && low >> (max_bits - shift).min(63) != 0) {
                return Err(DecodeError::Varint { field });
            }
            v |= low << shift;
            shift += 7;
            if b & 0x80 == 0 {
                // Minimal: no trailing zero group (except the value 0 itself).
                if b == 0 && shift > 7 {
                    return Err(DecodeError::Varint { field });
                }
                return Ok(v);
            }
        }
    }
}

impl Header {
    /// Writes the header. A reliable frame must carry its `rseq`.
    pub fn write(&self) -> Result<HeaderBytes, EncodeError> {
        if self.class == TrafficClass::Reliable && self.rseq.is_none() {
            return Err(EncodeError::MissingRseq);
        }
        let seq_code = match self.widths.seq {
            Width::U8 => 0u8,
            Width::U16 => 1,
            Width::U32 => 2,
        };
        let rseq_w = self.rseq.map(|_| self.widths.rseq);
        let ack_w = self.ack.map(|_| self.widths.ack);
        let bits = self.ack.map_or(0, |a| a.bits);
        let mut flags = seq_code << SEQ_SHIFT
            | Width::opt_code(rseq_w) << RSEQ_SHIFT
            | Width::opt_code(ack_w) << ACK_SHIFT;
        if self.class == TrafficClass::Telemetry {
            flags |= FLAG_TELEMETRY;
        }
        if bits != 0 {
            flags |= FLAG_ACK_BITS;
        }
        let mut w = Writer {
            buf: [0; MAX_HEADER_LEN],
            len: 0,
        };
        w.byte(self.version);
        w.byte(flags);
        w.byte(self.src.0);
        w.byte(self.dst.0);
        w.varint(u64::from(self.tag as u16));
        if !self.tag.is_handshake() {
            w.byte(self.session as u8);
        }
        w.counter(self.seq, self.widths.seq);
        if let (Some(r), Some(width)) = (self.rseq, rseq_w) {
            w.counter(r, width);
        }
        if let (Some(a), Some(width)) = (self.ack, ack_w) {
            w.counter(a.ack, width);
            if bits != 0 {
                w.varint(bits);
            }
        }
        Ok(HeaderBytes {
            buf: w.buf,
            len: w.len,
        })
    }

    /// Bytes [`Self::write`] produces.
    pub fn len(&self) -> usize {
        self.write().map_or(0, |h| h.len)
    }

    /// Never empty; for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The AEAD nonce: seq ‖ src ‖ dst ‖ 0…0 (little-endian).
    ///
    /// Unique per key: every session has fresh keys, one per direction
    /// (`LinkKey::session_keys`), and a sender never reuses a `seq` under
    /// one key (the session stops before `seq` could wrap and rekeys long before).
    pub fn nonce(&self) -> [u8; NONCE_LEN] {
        let mut n = [0u8; NONCE_LEN];
        n[0..4].copy_from_slice(&self.seq.to_le_bytes());
        n[4] = self.src.0;
        n[5] = self.dst.0;
        n
    }

    /// The full counters the associated data appends to the wire header:
    /// seq ‖ rseq ‖ ack (absent ones as 0; the flags say which are present).
    pub fn aad_suffix(&self) -> [u8; AAD_SUFFIX_LEN] {
        let mut s = [0u8; AAD_SUFFIX_LEN];
        s[0..4].copy_from_slice(&self.seq.to_le_bytes());
        s[4..8].copy_from_slice(&self.rseq.unwrap_or(0).to_le_bytes());
        s[8..12].copy_from_slice(&self.ack.map_or(0, |a| a.ack).to_le_bytes());
        s
    }
}

/// A header as parsed from the wire, its counters still truncated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WireHeader {
    pub version: u8,
    pub src: AgentId,
    pub dst: AgentId,
    pub class: TrafficClass,
    pub tag: MessageTag,
    /// Low byte of the session key id (`None` for handshake frames).
    pub key_id: Option<u8>,
    pub seq: u32,
    pub rseq: Option<u32>,
    pub ack: Option<u32>,
    pub ack_bits: u64,
    pub widths: Widths,
    /// Bytes the header took.
    pub len: usize,
}

impl WireHeader {
    /// Parses the header at the start of `b` (an unstuffed frame).
    ///
    /// Refuses another protocol version, invalid flags (a seq width code of 3,
    /// a bitmap without an ack, a reliable frame without `rseq`), unknown tags
    /// and non-minimal varints.
    pub fn parse(b: &[u8]) -> Result<WireHeader, DecodeError> {
        let mut r = Reader { bytes: b, pos: 0 };
        let version = r.byte()?;
        if version != WIRE_VERSION {
            return Err(DecodeError::Version { got: version });
        }
        let flags = r.byte()?;
        let seq_w = match (flags >> SEQ_SHIFT) & 3 {
            0 => Width::U8,
            1 => Width::U16,
            2 => Width::U32,
            _ => return Err(DecodeError::Flags { flags }),
        };
        let rseq_w = Width::from_opt_code(flags >> RSEQ_SHIFT);
        let ack_w = Width::from_opt_code(flags >> ACK_SHIFT);
        let has_bits = flags & FLAG_ACK_BITS != 0;
        let class = if flags & FLAG_TELEMETRY != 0 {
            TrafficClass::Telemetry
        } else {
            TrafficClass::Reliable
        };
        if (has_bits && ack_w.is_none()) || (class == TrafficClass::Reliable && rseq_w.is_none()) {
            return Err(DecodeError::Flags { flags });
        }
        let src = AgentId(r.byte()?);
        let dst = AgentId(r.byte()?);
        let raw_tag = r.varint(16, Field::Tag)?;
        let raw_tag =
            u16::try_from(raw_tag).map_err(|_| DecodeError::Varint { field: Field::Tag })?;
        let tag = MessageTag::from_u16(raw_tag).ok_or(DecodeError::UnknownTag(raw_tag))?;
        let key_id = if tag.is_handshake() {
            None
        } else {
            Some(r.byte()?)
        };
        let seq = r.counter(seq_w)?;
        let rseq = match rseq_w {
            Some(w) => Some(r.counter(w)?),
            None => None,
        };
        let ack = match ack_w {
            Some(w) => Some(r.counter(w)?),
            None => None,
        };
        let ack_bits = if has_bits {
            let bits = r.varint(64, Field::AckBits)?;
            if bits == 0 {
                return Err(DecodeError::Varint {
                    field: Field::AckBits,
                });
            }
            bits
        } else {
            0
        };
        Ok(WireHeader {
            version,
            src,
            dst,
            class,
            tag,
            key_id,
            seq,
            rseq,
            ack,
            ack_bits,
            widths: Widths {
                seq: seq_w,
                rseq: rseq_w.unwrap_or(Width::U32),
                ack: ack_w.unwrap_or(Width::U32),
            },
            len: r.pos,
        })
    }

    /// The full header, counters expanded around what the receiver expects.
    pub fn expand(&self, e: &Expect) -> Header {
        let w = self.widths;
        let session = match self.key_id {
            None => 0,
            Some(id) if id == e.session as u8 => e.session,
            Some(id) => u32::from(id),
        };
        Header {
            version: self.version,
            src: self.src,
            dst: self.dst,
            class: self.class,
            tag: self.tag,
            session,
            seq: expand(e.seq, self.seq, w.seq),
            rseq: self.rseq.map(|r| expand(e.rseq, r, w.rseq)),
            ack: self.ack.map(|a| Acks {
                ack: expand(e.ack, a, w.ack),
                bits: self.ack_bits,
            }),
            widths: w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expansion_picks_the_nearest_value() {
        assert_eq!(expand(0x1_00, 0x05, Width::U8), 0x1_05);
        assert_eq!(expand(0x1_fe, 0x02, Width::U8), 0x2_02);
        assert_eq!(expand(0x2_02, 0xfe, Width::U8), 0x1_fe);
        assert_eq!(expand(0, 0xff, Width::U8), u32::MAX, "wraps below zero");
        assert_eq!(expand(u32::MAX, 0x01, Width::U8), 1, "wraps above");
        assert_eq!(
            expand(0xa82f_30ea, 0x9b32, Width::U16),
            0xa82f_9b32,
            "RFC 9000 A.3"
        );
        assert_eq!(expand(7, 0xdead_beef, Width::U32), 0xdead_beef);
        for d in 0..128u32 {
            let e = 1_000u32;
            assert_eq!(expand(e, e + d, Width::for_distance(d)), e + d);
            assert_eq!(expand(e, e - d, Width::for_distance(d)), e - d);
        }
        // Exactly half a window away is resolved forwards (RFC 9000 A.3:
        // only a candidate more than half a window ahead is moved back).
        assert_eq!(expand(1_000, (1_000 + 128) & 0xff, Width::U8), 1_128);
        assert_eq!(
            expand(1_000, (1_000 + 0x8000) & 0xffff, Width::U16),
            0x8000 + 1_000
        );
        assert_eq!(Width::for_distance(127), Width::U8);
        assert_eq!(Width::for_distance(128), Width::U16);
        assert_eq!(Width::for_distance(1 << 15), Width::U32);
    }

    #[test]
    fn a_reliable_frame_header_is_eight_bytes() {
        let h = Header {
            version: WIRE_VERSION,
            src: AgentId::BASE,
            dst: AgentId(1),
            class: TrafficClass::Reliable,
            tag: MessageTag::MacroAction,
            session: 0x1234_5678,
            seq: 1000,
            rseq: Some(0xdead_beef),
            ack: None,
            widths: Widths::COMPACT,
        };
        let bytes = h.write().unwrap_or_else(|_| unreachable!());
        assert_eq!(bytes.as_slice().len(), 8);
        let wire = WireHeader::parse(bytes.as_slice()).unwrap_or_else(|_| unreachable!());
        let e = Expect {
            session: 0x1234_5678,
            seq: 990,
            rseq: 0xdead_bee0,
            ack: 0,
        };
        // An absent field's width reads back as U32.
        let want = Header {
            widths: Widths {
                ack: Width::U32,
                ..h.widths
            },
            ..h
        };
        assert_eq!(wire.expand(&e), want);
    }

    /// A header of the given message tag, class and counters, widths as given.
    fn header(
        tag: MessageTag,
        class: TrafficClass,
        rseq: Option<u32>,
        ack: Option<Acks>,
        widths: Widths,
    ) -> Header {
        Header {
            version: WIRE_VERSION,
            src: AgentId::BASE,
            dst: AgentId(1),
            class,
            tag,
            session: 0x1234_5678,
            seq: u32::MAX,
            rseq,
            ack,
            widths,
        }
    }

    #[test]
    fn header_lengths_span_min_to_max_header_len() {
        // The smallest: a handshake frame (no key id), 1-byte seq, nothing else.
        let least = header(
            MessageTag::HandshakeInit,
            TrafficClass::Telemetry,
            None,
            None,
            Widths::COMPACT,
        );
        assert_eq!(least.len(), MIN_HEADER_LEN);
        assert!(!least.is_empty(), "a header is never empty");
        // The largest: a data frame with the longest tag, every counter in
        // full and a 10-byte bitmap; it is written whole and reads back.
        let longest_tag = MessageTag::ALL
            .iter()
            .copied()
            .filter(|t| !t.is_handshake())
            .max_by_key(|t| *t as u16)
            .unwrap_or(MessageTag::Control);
        let acks = Acks {
            ack: u32::MAX,
            bits: u64::MAX,
        };
        let most = header(
            longest_tag,
            TrafficClass::Reliable,
            Some(u32::MAX),
            Some(acks),
            Widths::FULL,
        );
        let bytes = most.write().unwrap_or_else(|_| unreachable!());
        assert_eq!(bytes.as_slice().len(), MAX_HEADER_LEN);
        let wire = WireHeader::parse(bytes.as_slice()).unwrap_or_else(|_| unreachable!());
        assert_eq!(wire.len, MAX_HEADER_LEN);
        assert_eq!(
            wire.expand(&Expect {
                session: most.session,
                ..Expect::default()
            }),
            most
        );
    }

    #[test]
    fn every_counter_width_reads_back() {
        const WIDTHS: [Width; 3] = [Width::U8, Width::U16, Width::U32];
        for seq in WIDTHS {
            for rseq in WIDTHS {
                for ack in WIDTHS {
                    let widths = Widths { seq, rseq, ack };
                    let acks = Acks {
                        ack: 0x0102_0304,
                        bits: 5,
                    };
                    let h = Header {
                        seq: 0x0a0b_0c0d,
                        ..header(
                            MessageTag::MacroAction,
                            TrafficClass::Reliable,
                            Some(0x1122_3344),
                            Some(acks),
                            widths,
                        )
                    };
                    let bytes = h.write().unwrap_or_else(|_| unreachable!());
                    let wire =
                        WireHeader::parse(bytes.as_slice()).unwrap_or_else(|_| unreachable!());
                    assert_eq!(wire.widths, widths);
                    let e = Expect {
                        session: h.session,
                        seq: h.seq,
                        rseq: 0x1122_3344,
                        ack: acks.ack,
                    };
                    assert_eq!(wire.expand(&e), h, "{widths:?}");
                }
            }
        }
    }

    #[test]
    fn varints_must_be_minimal() {
        let mut r = Reader {
            bytes: &[0x80, 0x00],
            pos: 0,
        };
        assert!(r.varint(64, Field::AckBits).is_err());
        // Zero itself is one 0x00 byte, minimal (an unknown tag, not a bad varint).
        let mut r = Reader {
            bytes: &[0x00],
            pos: 0,
        };
        assert_eq!(r.varint(16, Field::Tag), Ok(0));
        let mut r = Reader {
            bytes: &[0xff, 0xff, 0x03],
            pos: 0,
        };
        assert_eq!(r.varint(16, Field::Tag), Ok(0xffff));
        let mut r = Reader {
            bytes: &[0xff, 0xff, 0x04],
            pos: 0,
        };
        assert!(r.varint(16, Field::Tag).is_err(), "17 bits");
        let mut w = Writer {
            buf: [0; MAX_HEADER_LEN],
            len: 0,
        };
        w.varint(u64::MAX);
        assert_eq!(w.len, 10);
        let mut r = Reader {
            bytes: &w.buf[..10],
            pos: 0,
        };
        assert_eq!(r.varint(64, Field::AckBits), Ok(u64::MAX));
    }
}

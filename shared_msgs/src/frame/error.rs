//! Why a frame could not be encoded or was rejected, and a counter table of
//! rejections by reason (for link statistics and `linkdump`).

use core::fmt;

use crate::msg::MessageTag;

use super::version::WIRE_VERSION;

/// Why [`super::encode`] refused a message. Nothing is ever truncated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The header's tag is not the message's tag.
    TagMismatch {
        header: MessageTag,
        message: MessageTag,
    },
    /// The frame would take `needed` bytes on the wire, more than `limit`
    /// ([`crate::limits::MAX_WIRE_FRAME`]).
    TooLarge { needed: usize, limit: usize },
    /// The caller's output buffer holds `got` bytes; this frame needs `needed`.
    BufferTooSmall { needed: usize, got: usize },
    /// postcard could not serialize the payload (not a size problem).
    Payload,
    /// The AEAD refused to seal (cannot happen for frame-sized payloads).
    Seal,
    /// A reliable frame's header has no `rseq`.
    MissingRseq,
}

/// A variable-length header field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// The message tag (LEB128 u16).
    Tag,
    /// The selective-ack bitmap (LEB128 u64, non-zero).
    AckBits,
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::TagMismatch { header, message } => write!(
                f,
                "header tag {header:?} does not match message tag {message:?}"
            ),
            EncodeError::TooLarge { needed, limit } => write!(
                f,
                "frame would need {needed} bytes on the wire, the limit is {limit}"
            ),
            EncodeError::BufferTooSmall { needed, got } => write!(
                f,
                "output buffer of {got} bytes is too small, the frame needs {needed}"
            ),
            EncodeError::Payload => f.write_str("postcard could not serialize the payload"),
            EncodeError::Seal => f.write_str("AEAD sealing failed"),
            EncodeError::MissingRseq => {
                f.write_str("a reliable frame's header must carry its rseq")
            }
        }
    }
}

/// Why [`super::decode`] rejected a frame, in the order the checks run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The bytes are not valid COBS (or contain a 0x00).
    Cobs,
    /// The COBS bytes are longer than any frame can be.
    TooLong { len: usize },
    /// The unstuffed frame is shorter than its header and tag.
    Short { len: usize },
    /// A header varint is overlong, not minimal, or (the bitmap) zero.
    Varint { field: Field },
    /// Another protocol version.
    Version { got: u8 },
    /// Invalid header flags: a seq width code of 3, a bitmap without an ack,
    /// or a reliable frame without `rseq`.
    Flags { flags: u8 },
    /// Tag not known to this protocol version.
    UnknownTag(u16),
    /// AEAD verification failed: wrong key, forged, spliced or corrupted
    /// frame (line noise lands here: there is no separate checksum), or a
    /// counter expanded to another value than the sender's.
    Auth,
    /// Authentic, but the payload is not a valid postcard encoding of the tag's type.
    Payload,
    /// A data frame of a session whose keys the decoder does not hold.
    UnknownSession(u32),
}

impl DecodeError {
    /// The counter index of this rejection.
    pub fn reason(&self) -> RejectReason {
        match self {
            DecodeError::Cobs => RejectReason::Cobs,
            DecodeError::TooLong { .. } => RejectReason::TooLong,
            DecodeError::Short { .. } => RejectReason::Short,
            DecodeError::Varint { .. } => RejectReason::Varint,
            DecodeError::Version { .. } => RejectReason::Version,
            DecodeError::Flags { .. } => RejectReason::Flags,
            DecodeError::UnknownTag(_) => RejectReason::UnknownTag,
            DecodeError::Auth => RejectReason::Auth,
            DecodeError::Payload => RejectReason::Payload,
            DecodeError::UnknownSession(_) => RejectReason::StaleSession,
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Cobs => f.write_str("invalid COBS framing"),
            DecodeError::TooLong { len } => write!(f, "frame of {len} bytes is too long"),
            DecodeError::Short { len } => write!(f, "frame of {len} bytes is too short"),
            DecodeError::Varint { field } => write!(f, "malformed header varint ({field:?})"),
            DecodeError::Version { got } => write!(
                f,
                "protocol version {got}, this build speaks {WIRE_VERSION}"
            ),
            DecodeError::Flags { flags } => write!(f, "invalid header flags: {flags:#04x}"),
            DecodeError::UnknownTag(t) => write!(f, "unknown message tag {t:#06x}"),
            DecodeError::Auth => f.write_str("authentication failed (wrong key or forged frame)"),
            DecodeError::Payload => f.write_str("payload does not decode as its tag's message"),
            DecodeError::UnknownSession(id) => write!(
                f,
                "data frame of session {id:#010x}, whose handshake is not known (not in this capture?)"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}
#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

/// Why a received frame was dropped: a counter index.
///
/// The first nine mirror [`DecodeError`]; the last ones are for the session
/// layer, which rejects authentic frames that are replayed, addressed to
/// someone else, or from a stale session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RejectReason {
    Cobs,
    TooLong,
    Short,
    Varint,
    Version,
    Flags,
    UnknownTag,
    Auth,
    Payload,
    /// Seq already seen or older than the replay window.
    Replay,
    /// Destination is not this endpoint (or source not the expected peer).
    Misaddressed,
    /// A data frame under a session key this endpoint does not hold (an old
    /// session, a forged id, or none established yet).
    StaleSession,
    /// Accumulator overflow: bytes without a delimiter longer than any frame.
    Overflow,
    /// An authentic handshake message that answers no challenge of ours, or
    /// came faster than the handshake rate limit.
    Handshake,
}

impl RejectReason {
    /// Number of reasons (length of a counter table).
    pub const COUNT: usize = 14;
    /// Every reason, in index order.
    pub const ALL: [RejectReason; RejectReason::COUNT] = [
        RejectReason::Cobs,
        RejectReason::TooLong,
        RejectReason::Short,
        RejectReason::Varint,
        RejectReason::Version,
        RejectReason::Flags,
        RejectReason::UnknownTag,
        RejectReason::Auth,
        RejectReason::Payload,
        RejectReason::Replay,
        RejectReason::Misaddressed,
        RejectReason::StaleSession,
        RejectReason::Overflow,
        RejectReason::Handshake,
    ];

    /// Index into a `[_; RejectReason::COUNT]` table.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Short stable name (for logs and summaries).
    pub const fn as_str(self) -> &'static str {
        match self {
            RejectReason::Cobs => "cobs",
            RejectReason::TooLong => "too_long",
            RejectReason::Short => "short",
            RejectReason::Varint => "varint",
            RejectReason::Version => "version",
            RejectReason::Flags => "flags",
            RejectReason::UnknownTag => "unknown_tag",
            RejectReason::Auth => "auth",
            RejectReason::Payload => "payload",
            RejectReason::Replay => "replay",
            RejectReason::Misaddressed => "misaddressed",
            RejectReason::StaleSession => "stale_session",
            RejectReason::Overflow => "overflow",
            RejectReason::Handshake => "handshake",
        }
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Rejected-frame counters, one per [`RejectReason`] (saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RejectCounts {
    counts: [u32; RejectReason::COUNT],
}

impl RejectCounts {
    pub const fn new() -> Self {
        RejectCounts {
            counts: [0; RejectReason::COUNT],
        }
    }
    pub fn record(&mut self, reason: RejectReason) {
        if let Some(c) = self.counts.get_mut(reason.index()) {
            *c = c.saturating_add(1);
        }
    }
    pub fn get(&self, reason: RejectReason) -> u32 {
        self.counts.get(reason.index()).copied().unwrap_or(0)
    }
    pub fn total(&self) -> u32 {
        self.counts.iter().fold(0u32, |a, c| a.saturating_add(*c))
    }
    /// (reason, count) for every reason with a non-zero count.
    pub fn nonzero(&self) -> impl Iterator<Item = (RejectReason, u32)> + '_ {
        RejectReason::ALL
            .iter()
            .map(|r| (*r, self.get(*r)))
            .filter(|(_, c)| *c != 0)
    }
}

const _: () = {
    let mut i = 0;
    while i < RejectReason::COUNT {
        assert!(RejectReason::ALL[i] as usize == i);
        i += 1;
    }
};

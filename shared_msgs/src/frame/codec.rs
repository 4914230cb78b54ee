//! Encode a message into one wire frame and decode one frame back.
//!
//! Unstuffed frame: `header (6..=MAX_HEADER_LEN, 28 today) ‖ ciphertext (n) ‖ tag` — an 8-byte
//! AES-256-CCM tag for data frames, a 16-byte HMAC-SHA256 tag for handshake
//! frames. No length field and no CRC: the frame's length gives the payload's,
//! and the tag covers every byte (line noise costs one AEAD verify and is
//! counted as [`DecodeError::Auth`]). On the wire: COBS of that, then 0x00.
//! Decoding checks, cheapest first: length, COBS, header (version, flags,
//! tag, varints), then — after the caller has chosen a key and expanded the
//! counters ([`SealedFrame::open_with`]) — the AEAD and postcard.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::limits::MAX_WIRE_FRAME;
use crate::msg::Message;

use super::auth::{DATA_TAG_LEN, FrameAuth, HANDSHAKE_TAG_LEN};
use super::error::{DecodeError, EncodeError};
use super::header::{AAD_SUFFIX_LEN, Expect, Header, MAX_AAD_LEN, MAX_HEADER_LEN, WireHeader};

/// Largest unstuffed frame: COBS adds one byte below 254 bytes, plus the delimiter.
pub const MAX_UNSTUFFED: usize = MAX_WIRE_FRAME - 2;
/// Largest COBS-encoded frame without its delimiter (what [`decode`] accepts).
pub const MAX_ENCODED: usize = MAX_WIRE_FRAME - 1;
/// Largest postcard payload that fits [`MAX_WIRE_FRAME`] under any header.
pub const MAX_PAYLOAD: usize = MAX_UNSTUFFED - MAX_HEADER_LEN - DATA_TAG_LEN;
/// Bytes a data frame adds to its payload on the wire besides its header:
/// the tag, one COBS code byte and the delimiter.
pub const FRAME_TRAILER: usize = DATA_TAG_LEN + 2;
/// Least overhead of a data frame (7-byte header: no acks, 1-byte seq and rseq
/// absent — a telemetry frame to a synchronised peer).
pub const MIN_FRAME_OVERHEAD: usize = 7 + FRAME_TRAILER;
/// Most overhead of a data frame (every counter in full, a 10-byte bitmap).
pub const MAX_FRAME_OVERHEAD: usize = MAX_HEADER_LEN + FRAME_TRAILER;

// COBS adds exactly one byte only while no run reaches 254 bytes.
const _: () = assert!(MAX_UNSTUFFED < 254);
const _: () = assert!(MAX_PAYLOAD <= u8::MAX as usize);
const _: () = assert!(MAX_PAYLOAD + MAX_FRAME_OVERHEAD == MAX_WIRE_FRAME);
// A handshake body is tiny; its longer tag must still fit with any header.
const _: () = assert!(MAX_HEADER_LEN + HANDSHAKE_TAG_LEN + 64 <= MAX_UNSTUFFED);

/// Bytes on the wire (delimiter included) of an unstuffed frame of `unstuffed` bytes.
const fn wire_len(unstuffed: usize) -> usize {
    cobs::max_encoding_length(unstuffed) + 1
}

/// Wire bytes of a frame carrying a `payload`-byte body under the largest header.
const fn wire_len_for_payload(payload: usize) -> usize {
    wire_len(MAX_HEADER_LEN + payload + DATA_TAG_LEN)
}

/// Bytes on the wire of a data frame with this header and a `payload`-byte body.
pub fn frame_len(header: &Header, payload: usize) -> usize {
    wire_len(header.len() + payload + DATA_TAG_LEN)
}

fn serialize<T: Serialize>(value: &T, buf: &mut [u8]) -> Result<usize, EncodeError> {
    let got = buf.len();
    let area = buf.get_mut(..MAX_PAYLOAD.min(got)).unwrap_or_default();
    match postcard::to_slice(value, area) {
        Ok(used) => Ok(used.len()),
        Err(postcard::Error::SerializeBufferFull) => {
            let needed =
                postcard::experimental::serialized_size(value).map_err(|_| EncodeError::Payload)?;
            Err(if needed > MAX_PAYLOAD {
                EncodeError::TooLarge {
                    needed: wire_len_for_payload(needed),
                    limit: MAX_WIRE_FRAME,
                }
            } else {
                EncodeError::BufferTooSmall { needed, got }
            })
        }
        Err(_) => Err(EncodeError::Payload),
    }
}

/// Serializes the message's payload (postcard of the inner struct) into `out`,
/// returns its length. Refuses a payload above [`MAX_PAYLOAD`] with
/// [`EncodeError::TooLarge`], so a body that encodes here always fits one frame.
pub fn encode_payload(msg: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    serialize_message(msg, out)
}

fn serialize_message(msg: &Message, buf: &mut [u8]) -> Result<usize, EncodeError> {
    match msg {
        Message::Hello(m) => serialize(m, buf),
        Message::Welcome(m) => serialize(m, buf),
        Message::Ack(m) => serialize(m, buf),
        Message::Heartbeat(m) => serialize(m, buf),
        Message::HandshakeInit(m) => serialize(m, buf),
        Message::HandshakeResponse(m) => serialize(m, buf),
        Message::HandshakeRequest(m) => serialize(m, buf),
        Message::Telemetry(m) => serialize(m, buf),
        Message::MacroAction(m) => serialize(m, buf),
        Message::Interrupt(m) => serialize(m, buf),
        Message::MacroResult(m) => serialize(m, buf),
        Message::Control(m) => serialize(m, buf),
    }
}

fn deserialize<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    match postcard::take_from_bytes::<T>(bytes) {
        Ok((value, [])) => Ok(value),
        _ => Err(DecodeError::Payload),
    }
}

/// Decodes a payload produced by [`encode_payload`] as the message `tag` names.
/// Trailing bytes are refused.
pub fn decode_payload(tag: crate::MessageTag, bytes: &[u8]) -> Result<Message, DecodeError> {
    use crate::MessageTag as T;
    Ok(match tag {
        T::Hello => Message::Hello(deserialize(bytes)?),
        T::Welcome => Message::Welcome(deserialize(bytes)?),
        T::Ack => Message::Ack(deserialize(bytes)?),
        T::Heartbeat => Message::Heartbeat(deserialize(bytes)?),
        T::HandshakeInit => Message::HandshakeInit(deserialize(bytes)?),
        T::HandshakeResponse => Message::HandshakeResponse(deserialize(bytes)?),
        T::HandshakeRequest => Message::HandshakeRequest(deserialize(bytes)?),
        T::Telemetry => Message::Telemetry(deserialize(bytes)?),
        T::MacroAction => Message::MacroAction(deserialize(bytes)?),
        T::Interrupt => Message::Interrupt(deserialize(bytes)?),
        T::MacroResult => Message::MacroResult(deserialize(bytes)?),
        T::Control => Message::Control(deserialize(bytes)?),
    })
}

/// Encodes, seals and frames `msg`: writes `COBS(header ‖ ciphertext ‖ tag)`
/// and the trailing 0x00 into `out`, returns the bytes written.
///
/// Refuses (never truncates) a frame above [`MAX_WIRE_FRAME`] with
/// [`EncodeError::TooLarge`]; `header.tag` must equal `msg.tag()`.
/// `header.version` is written as given (the caller sets [`super::WIRE_VERSION`]).
pub fn encode<'k>(
    auth: impl Into<FrameAuth<'k>>,
    header: &Header,
    msg: &Message,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if header.tag != msg.tag() {
        return Err(EncodeError::TagMismatch {
            header: header.tag,
            message: msg.tag(),
        });
    }
    let mut body = [0u8; MAX_PAYLOAD];
    let n = serialize_message(msg, &mut body)?;
    seal_and_frame(auth.into(), header, body.get(..n).unwrap_or_default(), out)
}

/// Like [`encode`], for a payload already serialized by [`encode_payload`]
/// (e.g. a queued reliable message being retransmitted): produces the same
/// frame `encode` would. `header.tag` must name the body's message type; a
/// body of another type is refused by the receiver ([`DecodeError::Payload`]).
pub fn encode_raw<'k>(
    auth: impl Into<FrameAuth<'k>>,
    header: &Header,
    body: &[u8],
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if body.len() > MAX_PAYLOAD {
        return Err(EncodeError::TooLarge {
            needed: wire_len_for_payload(body.len()),
            limit: MAX_WIRE_FRAME,
        });
    }
    seal_and_frame(auth.into(), header, body, out)
}

/// The associated data of a frame: its wire header, then the expanded counters.
fn aad(wire: &[u8], header: &Header) -> ([u8; MAX_AAD_LEN], usize) {
    let mut aad = [0u8; MAX_AAD_LEN];
    let n = wire.len().min(MAX_HEADER_LEN);
    for (d, s) in aad.iter_mut().zip(wire.iter().take(n)) {
        *d = *s;
    }
    for (d, s) in aad.iter_mut().skip(n).zip(header.aad_suffix()) {
        *d = s;
    }
    (aad, n + AAD_SUFFIX_LEN)
}

/// Writes the header, seals `body`, appends the tag, COBS-encodes into `out`
/// with the delimiter.
fn seal_and_frame(
    auth: FrameAuth<'_>,
    header: &Header,
    body: &[u8],
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let head = header.write()?;
    let head = head.as_slice();
    let (h, n, t) = (head.len(), body.len(), auth.tag_len());
    let unstuffed_len = h + n + t;
    let needed = wire_len(unstuffed_len);
    if unstuffed_len > MAX_UNSTUFFED || needed > MAX_WIRE_FRAME {
        return Err(EncodeError::TooLarge {
            needed,
            limit: MAX_WIRE_FRAME,
        });
    }
    let mut frame = [0u8; MAX_UNSTUFFED];
    let (head_area, rest) = frame.split_at_mut(h);
    head_area.copy_from_slice(head);
    let (payload, trailer) = rest.split_at_mut(n);
    payload.copy_from_slice(body);
    let (aad, aad_len) = aad(head, header);
    let tag = auth
        .seal(
            &header.nonce(),
            aad.get(..aad_len).unwrap_or_default(),
            payload,
        )
        .ok_or(EncodeError::Seal)?;
    trailer
        .get_mut(..t)
        .ok_or(EncodeError::Payload)?
        .copy_from_slice(tag.as_slice());

    let got = out.len();
    let dest = out
        .get_mut(..needed)
        .ok_or(EncodeError::BufferTooSmall { needed, got })?;
    let unstuffed = frame.get(..unstuffed_len).ok_or(EncodeError::Payload)?;
    let (stuffed, delimiter) = dest.split_at_mut(needed - 1);
    let written = cobs::try_encode(unstuffed, stuffed)
        .map_err(|_| EncodeError::BufferTooSmall { needed, got })?;
    if written != needed - 1 {
        return Err(EncodeError::Payload);
    }
    delimiter.fill(0);
    Ok(needed)
}

/// A frame whose framing and header checked out, not yet authenticated: the
/// receiver picks the key from its [`WireHeader`] (the message tag says
/// handshake or data, the key id byte names the session key), expands the
/// truncated counters around what it expects, then opens it
/// ([`SealedFrame::open_with`]).
pub struct SealedFrame {
    wire: WireHeader,
    buf: [u8; MAX_UNSTUFFED],
    len: usize,
}

impl SealedFrame {
    /// The header as on the wire (authenticated only once opened).
    pub fn wire(&self) -> &WireHeader {
        &self.wire
    }

    /// The header expanded around zero: exact for full-width counters.
    pub fn header(&self) -> Header {
        self.wire.expand(&Expect::default())
    }

    /// Verifies the tag under `auth` with the counters expanded around `expect`,
    /// decrypts and decodes the payload; returns the authenticated header too.
    /// The frame is left as it was, so a caller may try another key.
    pub fn open_with<'k>(
        &self,
        auth: impl Into<FrameAuth<'k>>,
        expect: &Expect,
    ) -> Result<(Header, Message), DecodeError> {
        let auth = auth.into();
        let header = self.wire.expand(expect);
        let short = DecodeError::Short { len: self.len };
        let h = self.wire.len;
        let t = auth.tag_len();
        // Too short for this key's tag (a data frame tried under the 16-byte
        // MAC): not authentic under it.
        let n = self.len.checked_sub(h + t).ok_or(DecodeError::Auth)?;
        let head = self.buf.get(..h).ok_or(short)?;
        let mut payload = [0u8; MAX_UNSTUFFED];
        let body = payload.get_mut(..n).ok_or(short)?;
        body.copy_from_slice(self.buf.get(h..h + n).ok_or(short)?);
        let tag = self.buf.get(h + n..h + n + t).ok_or(short)?;
        let (aad, aad_len) = aad(head, &header);
        if !auth.open(
            &header.nonce(),
            aad.get(..aad_len).unwrap_or_default(),
            body,
            tag,
        ) {
            return Err(DecodeError::Auth);
        }
        Ok((header, decode_payload(header.tag, body)?))
    }

    /// [`Self::open_with`] expanding around zero.
    pub fn open<'k>(&self, auth: impl Into<FrameAuth<'k>>) -> Result<Message, DecodeError> {
        self.open_with(auth, &Expect::default()).map(|(_, m)| m)
    }
}

/// Checks one frame's framing and header: the COBS bytes of one frame
/// *without* its 0x00 delimiter (as [`super::FrameAccumulator`] yields them).
pub fn parse(frame: &[u8]) -> Result<SealedFrame, DecodeError> {
    if frame.len() > MAX_ENCODED {
        return Err(DecodeError::TooLong { len: frame.len() });
    }
    if frame.is_empty() || frame.contains(&0) {
        return Err(DecodeError::Cobs);
    }
    let mut buf = [0u8; MAX_UNSTUFFED];
    let report = cobs::decode(frame, &mut buf).map_err(|_| DecodeError::Cobs)?;
    let len = report.frame_size();
    let unstuffed = buf.get(..len).ok_or(DecodeError::Cobs)?;
    let wire = WireHeader::parse(unstuffed).map_err(|e| match e {
        DecodeError::Short { .. } => DecodeError::Short { len },
        other => other,
    })?;
    // The key (and so the tag's length) is the opener's choice; no tag is
    // shorter than a data frame's.
    if len < wire.len + DATA_TAG_LEN {
        return Err(DecodeError::Short { len });
    }
    Ok(SealedFrame { wire, buf, len })
}

/// Decodes one frame under a known key, counters expanded around zero:
/// [`parse`], then [`SealedFrame::open_with`] (tests, tools; a session
/// expands around its own state).
pub fn decode<'k>(
    auth: impl Into<FrameAuth<'k>>,
    frame: &[u8],
) -> Result<(Header, Message), DecodeError> {
    parse(frame)?.open_with(auth.into(), &Expect::default())
}

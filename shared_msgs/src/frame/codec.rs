//! Encode a message into one wire frame and decode one frame back.
//!
//! Unstuffed frame: `header (31) ‖ ciphertext (n) ‖ Poly1305 tag (16) ‖ CRC-32C (4)`,
//! CRC over everything before it. On the wire: COBS of that, then 0x00.
//! Decoding checks, cheapest first: length, COBS, CRC (drops line noise
//! before any crypto), header (version, flags, tag, length), AEAD, postcard.

use crc::{CRC_32_ISCSI, Crc};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::limits::MAX_WIRE_FRAME;
use crate::msg::Message;

use super::auth::{FrameAuth, TAG_LEN};
use super::error::{DecodeError, EncodeError};
use super::header::{HEADER_LEN, Header};

/// Bytes of the CRC-32C trailer.
pub const CRC_LEN: usize = 4;
/// Largest unstuffed frame: COBS adds one byte below 254 bytes, plus the delimiter.
pub const MAX_UNSTUFFED: usize = MAX_WIRE_FRAME - 2;
/// Largest COBS-encoded frame without its delimiter (what [`decode`] accepts).
pub const MAX_ENCODED: usize = MAX_WIRE_FRAME - 1;
/// Largest postcard payload that still fits [`MAX_WIRE_FRAME`].
pub const MAX_PAYLOAD: usize = MAX_UNSTUFFED - HEADER_LEN - TAG_LEN - CRC_LEN;
/// Bytes every frame adds to its payload on the wire
/// (header, AEAD tag, CRC, one COBS code byte, the delimiter).
pub const FRAME_OVERHEAD: usize = HEADER_LEN + TAG_LEN + CRC_LEN + 2;

// COBS adds exactly one byte only while no run reaches 254 bytes.
const _: () = assert!(MAX_UNSTUFFED < 254);
const _: () = assert!(MAX_PAYLOAD <= u8::MAX as usize);
const _: () = assert!(MAX_PAYLOAD + FRAME_OVERHEAD == MAX_WIRE_FRAME);

const CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// CRC-32C (Castagnoli) of `bytes`, as the frame trailer carries it.
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// Bytes on the wire (delimiter included) of an unstuffed frame of `unstuffed` bytes.
const fn wire_len(unstuffed: usize) -> usize {
    cobs::max_encoding_length(unstuffed) + 1
}

/// Wire bytes of a frame carrying a `payload`-byte body.
const fn wire_len_for_payload(payload: usize) -> usize {
    wire_len(HEADER_LEN + payload + TAG_LEN + CRC_LEN)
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

/// Encodes, seals and frames `msg`: writes `COBS(header ‖ ciphertext ‖ tag ‖ crc)`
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
    let mut frame = [0u8; MAX_UNSTUFFED];
    let body = frame.get_mut(HEADER_LEN..).unwrap_or_default();
    let n = serialize_message(msg, body)?;
    seal_and_frame(auth.into(), header, &mut frame, n, out)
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
    let n = body.len();
    if n > MAX_PAYLOAD {
        return Err(EncodeError::TooLarge {
            needed: wire_len_for_payload(n),
            limit: MAX_WIRE_FRAME,
        });
    }
    let mut frame = [0u8; MAX_UNSTUFFED];
    frame
        .get_mut(HEADER_LEN..HEADER_LEN + n)
        .ok_or(EncodeError::Payload)?
        .copy_from_slice(body);
    seal_and_frame(auth.into(), header, &mut frame, n, out)
}

/// `frame[HEADER_LEN..HEADER_LEN + n]` holds the plaintext payload: writes the
/// header, seals, appends tag and CRC, COBS-encodes into `out` with the delimiter.
fn seal_and_frame(
    auth: FrameAuth<'_>,
    header: &Header,
    frame: &mut [u8; MAX_UNSTUFFED],
    n: usize,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let payload_len = u8::try_from(n).map_err(|_| EncodeError::Payload)?;
    let unstuffed_len = HEADER_LEN + n + TAG_LEN + CRC_LEN;
    let needed = wire_len(unstuffed_len);
    if n > MAX_PAYLOAD || needed > MAX_WIRE_FRAME {
        return Err(EncodeError::TooLarge {
            needed,
            limit: MAX_WIRE_FRAME,
        });
    }
    let (head, rest) = frame.split_at_mut(HEADER_LEN);
    head.copy_from_slice(&header.to_bytes(payload_len));
    let (payload, trailer) = rest.split_at_mut(n);
    let tag = auth
        .seal(&header.nonce(), head, payload)
        .ok_or(EncodeError::Seal)?;
    let (tag_area, crc_area) = trailer.split_at_mut(TAG_LEN);
    tag_area.copy_from_slice(&tag);
    let mut digest = CRC32C.digest();
    digest.update(head);
    digest.update(payload);
    digest.update(tag_area);
    crc_area
        .get_mut(..CRC_LEN)
        .ok_or(EncodeError::Payload)?
        .copy_from_slice(&digest.finalize().to_le_bytes());

    let got = out.len();
    let dest = out
        .get_mut(..needed)
        .ok_or(EncodeError::BufferTooSmall { needed, got })?;
    let unstuffed = frame.get(..unstuffed_len).ok_or(EncodeError::Payload)?;
    let (body, delimiter) = dest.split_at_mut(needed - 1);
    let written = cobs::try_encode(unstuffed, body)
        .map_err(|_| EncodeError::BufferTooSmall { needed, got })?;
    if written != needed - 1 {
        return Err(EncodeError::Payload);
    }
    delimiter.fill(0);
    Ok(needed)
}

/// A frame whose framing, CRC and header checked out, not yet authenticated:
/// the receiver picks the key from its [`Header`] (the message tag says
/// handshake or data, the session field names the session key), then
/// [`SealedFrame::open`]s it.
pub struct SealedFrame {
    header: Header,
    buf: [u8; MAX_UNSTUFFED],
    body_len: usize,
}

impl SealedFrame {
    /// The cleartext header (authenticated only once [`Self::open`] succeeds).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Verifies the tag under `auth`, decrypts and decodes the payload.
    /// The frame is left as it was, so a caller may try another key.
    pub fn open<'k>(&self, auth: impl Into<FrameAuth<'k>>) -> Result<Message, DecodeError> {
        let auth = auth.into();
        let n = self.body_len;
        let head = self
            .buf
            .get(..HEADER_LEN)
            .ok_or(DecodeError::Short { len: n })?;
        let mut payload = [0u8; MAX_PAYLOAD];
        let body = payload.get_mut(..n).ok_or(DecodeError::Short { len: n })?;
        body.copy_from_slice(
            self.buf
                .get(HEADER_LEN..HEADER_LEN + n)
                .ok_or(DecodeError::Short { len: n })?,
        );
        let tag: &[u8; TAG_LEN] = self
            .buf
            .get(HEADER_LEN + n..HEADER_LEN + n + TAG_LEN)
            .and_then(|t| t.try_into().ok())
            .ok_or(DecodeError::Short { len: n })?;
        if !auth.open(&self.header.nonce(), head, body, tag) {
            return Err(DecodeError::Auth);
        }
        decode_payload(self.header.tag, body)
    }
}

/// Checks one frame's framing, CRC and header: the COBS bytes of one frame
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
    let short = DecodeError::Short { len };
    let unstuffed = buf.get(..len).ok_or(DecodeError::Cobs)?;
    let body_len = len
        .checked_sub(HEADER_LEN + TAG_LEN + CRC_LEN)
        .ok_or(short)?;
    let (covered, crc_bytes) = unstuffed.split_at_checked(len - CRC_LEN).ok_or(short)?;
    let expected = u32::from_le_bytes(crc_bytes.try_into().map_err(|_| short)?);
    let got = crc32c(covered);
    if expected != got {
        return Err(DecodeError::Crc { expected, got });
    }
    let head: &[u8; HEADER_LEN] = covered
        .get(..HEADER_LEN)
        .and_then(|h| h.try_into().ok())
        .ok_or(short)?;
    let (header, declared) = Header::parse(head)?;
    if usize::from(declared) != body_len {
        return Err(DecodeError::Length {
            declared: declared.into(),
            actual: body_len,
        });
    }
    Ok(SealedFrame {
        header,
        buf,
        body_len,
    })
}

/// Decodes one frame under a known key: [`parse`], then [`SealedFrame::open`].
pub fn decode<'k>(
    auth: impl Into<FrameAuth<'k>>,
    frame: &[u8],
) -> Result<(Header, Message), DecodeError> {
    let sealed = parse(frame)?;
    let msg = sealed.open(auth.into())?;
    Ok((sealed.header, msg))
}

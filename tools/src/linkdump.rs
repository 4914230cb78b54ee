//! `linkdump`: decode a captured radio byte stream with the link key, one line
//! per frame, and count rejected frames by reason.
//!
//! Data frames are sealed under per-session keys that a handshake derives from
//! the link key and both sides' nonces, so linkdump follows the handshakes in
//! the capture: a base's `HandshakeResponse` (which carries both nonces) makes
//! the frames of that session readable. Frames of a session whose handshake
//! is not in the capture are counted as `stale_session`. Headers carry the
//! session key id's low byte and truncated counters (protocol version 3):
//! linkdump follows each session's two streams (the last seq and rseq of each
//! direction) and expands every header around them, as the receiving
//! session does, so it prints the full values.
//!
//! The key file is loaded by the loader every Outrider program shares
//! (`shared_msgs::keyfile`): 64 hex digits (whitespace ignored) or 32 raw
//! bytes, in a file only its owner may access. A capture is raw bytes or hex
//! text (auto-detected: only hex digits and
//! whitespace, an even number of digits).
//!
//! The key file is a secret: it is refused if its group or others may access
//! it, and errors never quote it. Both files are read with a size cap.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use shared_msgs::files::{self, FileError, MAX_JOURNAL_FILE};
use shared_msgs::frame::{
    self, DecodeError, Expect, Header, LinkAccumulator, LinkKey, MacKey, RejectCounts,
    RejectReason, SessionSecrets,
};
use shared_msgs::keyfile::{self, KeyFileError};
use shared_msgs::{AgentId, Message, TrafficClass};

#[derive(Debug, thiserror::Error)]
pub enum LinkdumpError {
    #[error(transparent)]
    Key(#[from] KeyFileError),
    /// `source` names the file (`<stdin>` for standard input).
    #[error("cannot read capture {0}")]
    CaptureRead(FileError),
    #[error("cannot write output: {0}")]
    Output(#[from] io::Error),
}

/// Loads a link key (see `shared_msgs::keyfile::load`).
pub fn load_key(path: &Path) -> Result<LinkKey, LinkdumpError> {
    Ok(keyfile::load(path)?)
}

/// Largest capture read: a link log, bounded like the journal it accompanies.
pub const MAX_CAPTURE: u64 = MAX_JOURNAL_FILE;

/// Reads the capture from a file, or from stdin for `None` / `-`.
pub fn read_capture(path: Option<&Path>) -> Result<Vec<u8>, LinkdumpError> {
    read_capture_capped(path, MAX_CAPTURE)
}

/// [`read_capture`] with a given size cap.
pub fn read_capture_capped(path: Option<&Path>, cap: u64) -> Result<Vec<u8>, LinkdumpError> {
    let bytes = match path {
        Some(p) if p != Path::new("-") => files::read_capped(p, cap),
        _ => files::read_capped_from(io::stdin().lock(), Path::new("<stdin>"), cap),
    }
    .map_err(LinkdumpError::CaptureRead)?;
    Ok(hex_text(&bytes).unwrap_or(bytes))
}

/// Decodes `bytes` if they are hex text (hex digits and whitespace only, an
/// even number of digits, at least one); `None` means treat them as raw.
pub fn hex_text(bytes: &[u8]) -> Option<Vec<u8>> {
    if !bytes
        .iter()
        .all(|b| b.is_ascii_hexdigit() || b.is_ascii_whitespace())
    {
        return None;
    }
    let digits: Vec<u8> = bytes
        .iter()
        .copied()
        .filter(u8::is_ascii_hexdigit)
        .collect();
    if digits.is_empty() {
        return None;
    }
    hex::decode(digits).ok()
}

/// What a dump found.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Summary {
    pub accepted: u32,
    pub rejected: RejectCounts,
    /// Bytes after the last delimiter (an unfinished frame).
    pub trailing: usize,
}

/// The sessions whose handshakes the capture showed so far.
struct Sessions<'k> {
    key: &'k LinkKey,
    mac: MacKey,
    /// Session id → (initiator, its keys).
    known: HashMap<u32, (AgentId, SessionSecrets)>,
    /// (session id, sender) → the latest (seq, rseq) accepted from that sender.
    streams: HashMap<(u32, AgentId), (u32, Option<u32>)>,
}

impl Sessions<'_> {
    fn decode(&mut self, body: &[u8]) -> Result<(Header, Message), DecodeError> {
        let sealed = frame::parse(body)?;
        let wire = *sealed.wire();
        let Some(key_id) = wire.key_id else {
            let h = sealed.header();
            let msg = sealed.open(&self.mac)?;
            if let Message::HandshakeResponse(r) = &msg {
                // The response goes responder → initiator and carries both nonces.
                let secrets = self.key.session_keys(h.dst, h.src, &r.init_nonce, &r.nonce);
                self.known.insert(secrets.id, (h.dst, secrets));
            }
            return Ok((h, msg));
        };
        // Every known session whose id has this low byte, oldest id first.
        let mut ids: Vec<u32> = self
            .known
            .keys()
            .filter(|id| **id as u8 == key_id)
            .copied()
            .collect();
        ids.sort_unstable();
        let mut error = DecodeError::UnknownSession(u32::from(key_id));
        for id in ids {
            let Some((initiator, secrets)) = self.known.get(&id) else {
                continue;
            };
            let key = if wire.src == *initiator {
                &secrets.initiator_to_responder
            } else {
                &secrets.responder_to_initiator
            };
            let tx = self.streams.get(&(id, wire.src)).copied();
            let rx = self.streams.get(&(id, wire.dst)).copied();
            let expect = Expect {
                session: id,
                seq: tx.map_or(0, |(seq, _)| seq.wrapping_add(1)),
                rseq: tx.and_then(|(_, r)| r).unwrap_or(0),
                ack: rx.and_then(|(_, r)| r).map_or(0, |r| r.wrapping_add(1)),
            };
            match sealed.open_with(key, &expect) {
                Ok((h, msg)) => {
                    let entry = self.streams.entry((id, h.src)).or_insert((h.seq, None));
                    entry.0 = entry.0.max(h.seq);
                    if h.rseq.is_some() {
                        entry.1 = h.rseq;
                    }
                    return Ok((h, msg));
                }
                Err(e) => error = e,
            }
        }
        Err(error)
    }
}

/// Decodes every frame of `stream`, writing one line per frame and then the summary.
pub fn dump(key: &LinkKey, stream: &[u8], out: &mut impl Write) -> Result<Summary, LinkdumpError> {
    let mut sessions = Sessions {
        key,
        mac: key.handshake_key(),
        known: HashMap::new(),
        streams: HashMap::new(),
    };
    let mut acc = LinkAccumulator::new();
    let mut summary = Summary::default();
    let mut index = 0u32;
    let mut start = 0usize;
    for (offset, &byte) in stream.iter().enumerate() {
        let overflows = acc.overflows();
        let Some(body) = acc.push(byte) else {
            if acc.overflows() != overflows {
                summary.rejected.record(RejectReason::Overflow);
                writeln!(
                    out,
                    "#{index} @{start}: rejected overflow: no delimiter within {} bytes",
                    frame::MAX_ENCODED
                )?;
                index += 1;
            }
            if byte == 0 {
                start = offset + 1;
            }
            continue;
        };
        let line = match sessions.decode(body) {
            Ok((h, msg)) => {
                summary.accepted += 1;
                let class = match h.class {
                    TrafficClass::Reliable => "reliable",
                    TrafficClass::Telemetry => "telemetry",
                };
                let mut line = String::new();
                let _ = write!(
                    line,
                    "#{index} @{start} ok v{} {}->{} session={} seq={} rseq={} ack={} ack_bits={:#018x} {class} {:?}: {:?}",
                    h.version,
                    h.src,
                    h.dst,
                    h.session,
                    h.seq,
                    h.rseq.map_or_else(|| "-".to_string(), |r| r.to_string()),
                    h.ack.map_or_else(|| "-".to_string(), |a| a.ack.to_string()),
                    h.ack.map_or(0, |a| a.bits),
                    h.tag,
                    msg
                );
                line
            }
            Err(e) => {
                summary.rejected.record(e.reason());
                format!(
                    "#{index} @{start} rejected {}: {e} ({} bytes)",
                    e.reason(),
                    body.len()
                )
            }
        };
        writeln!(out, "{line}")?;
        index += 1;
        start = offset + 1;
    }
    summary.trailing = acc.pending();
    writeln!(out, "accepted: {}", summary.accepted)?;
    let mut by_reason = String::new();
    for (reason, count) in summary.rejected.nonzero() {
        let _ = write!(by_reason, " {reason}={count}");
    }
    writeln!(out, "rejected: {}{}", summary.rejected.total(), by_reason)?;
    if summary.trailing > 0 {
        writeln!(
            out,
            "trailing: {} bytes without a delimiter",
            summary.trailing
        )?;
    }
    Ok(summary)
}

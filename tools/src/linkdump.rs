//! `linkdump`: decode a captured radio byte stream with the link key, one line
//! per frame, and count rejected frames by reason.
//!
//! The key file is loaded by the loader every Outrider program shares
//! (`shared_msgs::keyfile`): 64 hex digits (whitespace ignored) or 32 raw
//! bytes, in a file only its owner may access. A capture is raw bytes or hex text (auto-detected: only hex digits and
//! whitespace, an even number of digits).

use std::fmt::Write as _;
use std::io::{self, Read, Write};
use std::path::Path;

use shared_msgs::TrafficClass;
use shared_msgs::frame::{self, LinkAccumulator, LinkKey, RejectCounts, RejectReason};
use shared_msgs::keyfile::{self, KeyFileError};

#[derive(Debug, thiserror::Error)]
pub enum LinkdumpError {
    #[error(transparent)]
    Key(#[from] KeyFileError),
    #[error("cannot read capture {what}: {source}")]
    CaptureRead { what: String, source: io::Error },
    #[error("cannot write output: {0}")]
    Output(#[from] io::Error),
}

/// Loads a link key (see `shared_msgs::keyfile::load`).
pub fn load_key(path: &Path) -> Result<LinkKey, LinkdumpError> {
    Ok(keyfile::load(path)?)
}

/// Reads the capture from a file, or from stdin for `None` / `-`.
pub fn read_capture(path: Option<&Path>) -> Result<Vec<u8>, LinkdumpError> {
    let mut bytes = Vec::new();
    let (what, result) = match path {
        Some(p) if p != Path::new("-") => {
            (p.display().to_string(), std::fs::read(p).map(|b| bytes = b))
        }
        _ => (
            "<stdin>".to_string(),
            io::stdin().read_to_end(&mut bytes).map(|_| ()),
        ),
    };
    result.map_err(|source| LinkdumpError::CaptureRead { what, source })?;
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

/// Decodes every frame of `stream`, writing one line per frame and then the summary.
pub fn dump(key: &LinkKey, stream: &[u8], out: &mut impl Write) -> Result<Summary, LinkdumpError> {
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
        let line = match frame::decode(key, body) {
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
                    h.rseq,
                    h.ack,
                    h.ack_bits,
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

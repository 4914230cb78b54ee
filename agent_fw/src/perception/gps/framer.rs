//! Byte stream → NMEA sentence lines. A receiver's UART carries NMEA text mixed
//! with binary (UBX), line noise and truncated sentences; this framer finds the
//! sentences in it with a fixed buffer, resynchronising at the next `$`, and
//! verifies the checksum before any parser sees the text.

/// Longest sentence kept, `$` to the last checksum digit. NMEA 0183 allows 82
/// characters with CR LF; real receivers exceed it a little (the nmea crate
/// accepts up to 102), so anything longer is junk.
pub const LINE_CAPACITY: usize = 120;

/// What the framer did with one byte.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameEvent {
    /// Nothing complete yet.
    Pending,
    /// The byte was outside any sentence (binary, comments, noise) and was skipped.
    Skipped,
    /// A complete line of this many bytes (starting with `$`) is in [`NmeaFramer::line`].
    Line(usize),
    /// A line was abandoned because a new `$` arrived before its end.
    Truncated,
    /// A line was abandoned because a non-text byte arrived inside it.
    Garbage,
    /// A line was abandoned because it exceeded [`LINE_CAPACITY`].
    Overflow,
}

/// Why a complete line was not a valid sentence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineError {
    /// No `*hh` checksum field at the end.
    MissingChecksum,
    /// The checksum digits are not hexadecimal.
    BadChecksumDigits,
    /// The checksum does not match the sentence.
    ChecksumMismatch { computed: u8, found: u8 },
}

impl core::fmt::Display for LineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LineError::MissingChecksum => write!(f, "NMEA line has no *hh checksum"),
            LineError::BadChecksumDigits => write!(f, "NMEA checksum digits are not hex"),
            LineError::ChecksumMismatch { computed, found } => write!(
                f,
                "NMEA checksum mismatch: computed {computed:02X}, found {found:02X}"
            ),
        }
    }
}

/// Incremental line framer with a fixed [`LINE_CAPACITY`] buffer.
#[derive(Clone, Debug)]
pub struct NmeaFramer {
    buf: [u8; LINE_CAPACITY],
    len: usize,
    in_line: bool,
}

impl Default for NmeaFramer {
    fn default() -> Self {
        Self::new()
    }
}

impl NmeaFramer {
    pub const fn new() -> Self {
        NmeaFramer {
            buf: [0; LINE_CAPACITY],
            len: 0,
            in_line: false,
        }
    }

    /// Feeds one byte. After [`FrameEvent::Line`], the line is in [`Self::line`]
    /// until the next call.
    pub fn push(&mut self, b: u8) -> FrameEvent {
        match b {
            b'$' => {
                let was_in_line = self.in_line && self.len > 1;
                self.start_line();
                if was_in_line {
                    FrameEvent::Truncated
                } else {
                    FrameEvent::Pending
                }
            }
            b'\r' | b'\n' => {
                if self.in_line {
                    self.in_line = false;
                    FrameEvent::Line(self.len)
                } else {
                    FrameEvent::Pending
                }
            }
            _ if !self.in_line => FrameEvent::Skipped,
            0x20..=0x7E => match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = b;
                    self.len += 1;
                    FrameEvent::Pending
                }
                None => {
                    self.abandon();
                    FrameEvent::Overflow
                }
            },
            _ => {
                self.abandon();
                FrameEvent::Garbage
            }
        }
    }

    /// The last complete line (valid right after [`FrameEvent::Line`]).
    pub fn line(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    fn start_line(&mut self) {
        self.buf[0] = b'$';
        self.len = 1;
        self.in_line = true;
    }

    fn abandon(&mut self) {
        self.in_line = false;
        self.len = 0;
    }
}

fn hex_digit(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

/// Checks `$body*hh` and returns the line without trailing bytes after the checksum.
pub fn verify_checksum(line: &[u8]) -> Result<&[u8], LineError> {
    let star = line
        .iter()
        .rposition(|&b| b == b'*')
        .ok_or(LineError::MissingChecksum)?;
    let body = line.get(1..star).ok_or(LineError::MissingChecksum)?;
    let digits = line.get(star + 1..).ok_or(LineError::MissingChecksum)?;
    let (hi, lo) = match digits {
        [hi, lo] => (*hi, *lo),
        _ => return Err(LineError::MissingChecksum),
    };
    let found = match (hex_digit(hi), hex_digit(lo)) {
        (Some(h), Some(l)) => (h << 4) | l,
        _ => return Err(LineError::BadChecksumDigits),
    };
    let computed = body.iter().fold(0u8, |c, &b| c ^ b);
    if computed == found {
        Ok(line)
    } else {
        Err(LineError::ChecksumMismatch { computed, found })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_all(bytes: &[u8]) -> (usize, usize) {
        let mut f = NmeaFramer::new();
        let (mut lines, mut dropped) = (0, 0);
        for &b in bytes {
            match f.push(b) {
                FrameEvent::Line(_) => lines += 1,
                FrameEvent::Pending | FrameEvent::Skipped => {}
                _ => dropped += 1,
            }
        }
        (lines, dropped)
    }

    #[test]
    fn checksum_of_a_real_sentence_verifies_and_a_flipped_digit_fails() {
        let ok = b"$GNVTG,,T,,M,0.117,N,0.216,K,A*3F";
        assert!(verify_checksum(ok).is_ok());
        let bad = b"$GNVTG,,T,,M,0.118,N,0.216,K,A*3F";
        assert!(matches!(
            verify_checksum(bad),
            Err(LineError::ChecksumMismatch { .. })
        ));
        assert_eq!(
            verify_checksum(b"$GNVTG,,T"),
            Err(LineError::MissingChecksum)
        );
        assert_eq!(
            verify_checksum(b"$GNVTG,,T*G1"),
            Err(LineError::BadChecksumDigits)
        );
    }

    #[test]
    fn binary_inside_a_line_abandons_it_and_the_next_dollar_resyncs() {
        let mut input = b"$GNVTG,,T,\x01\xB5b".to_vec();
        input.extend_from_slice(b"$GNVTG,,T,,M,0.117,N,0.216,K,A*3F\r\n");
        assert_eq!(frame_all(&input), (1, 1));
    }

    #[test]
    fn an_overlong_line_is_dropped_without_losing_the_next() {
        let mut input = b"$".to_vec();
        input.extend(core::iter::repeat_n(b'A', LINE_CAPACITY + 5));
        input.extend_from_slice(b"\r\n$GNVTG,,T,,M,0.117,N,0.216,K,A*3F\r\n");
        assert_eq!(frame_all(&input), (1, 1));
    }
}

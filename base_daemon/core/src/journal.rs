//! The coordinator's write-ahead journal: an append-only, checksummed,
//! fsync'd log of [`Record`]s, so a killed daemon resumes its mission.
//!
//! Layout (format 2): the 8-byte magic [`MAGIC`], then records, each
//!
//! ```text
//! len: u32 LE ‖ len_crc: u32 LE ‖ payload[len] ‖ payload_crc: u32 LE
//! ```
//!
//! with `payload` the postcard encoding of one [`Record`], `len_crc` the
//! CRC-32C of the four length bytes and `payload_crc` the CRC-32C of the
//! payload. [`Journal::append`] writes a record with one `write` and
//! `fdatasync`s it before returning, so a record is durable before the caller
//! acts on it.
//!
//! Recovery ([`Journal::open_with`], [`recover_with`]) is one forward pass
//! that checksums every byte at most once. The length has its own checksum so
//! that a torn tail can be told from damage:
//!
//! - *Torn tail* (a crash cut the last append short): fewer than a header's
//!   bytes left; or a header whose length checksum is good but whose record
//!   runs past the end of the file; or zeros only from a record's start to
//!   the end of the file (a file system that extended the file but did not
//!   write the data); or a last record whose payload checksum is still zeros.
//!   It is dropped, the file truncated, and a warning names the offset and the
//!   bytes dropped. A torn record was never acted on (an append returns only
//!   after `fdatasync`), so nothing is lost.
//! - *Corruption*: a bad length checksum with non-zero bytes after it, a
//!   length beyond [`MAX_RECORD_LEN`], a complete record (last or not) whose
//!   payload checksum fails, or a payload that does not decode. Under
//!   [`CorruptPolicy::Refuse`] (the default) this is an error naming the file
//!   and the byte offset, and the file is left untouched; under
//!   [`CorruptPolicy::Truncate`] (`--journal-truncate-corrupt`) the bad record
//!   and everything after it are dropped and logged.
//!
//! Format 1 (`OUTRJNL1`: one checksum over length and payload) could not tell
//! a torn length from a damaged one without scanning; its files are refused
//! with [`JournalError::OldFormat`], untouched.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use shared_msgs::files::{FileError, MAX_JOURNAL_FILE, read_capped_from};

use crate::coordinator::Record;

/// First bytes of every journal file (format version 2).
pub const MAGIC: &[u8; 8] = b"OUTRJNL2";
/// First bytes of a format-1 journal (refused, see [`JournalError::OldFormat`]).
pub const MAGIC_V1: &[u8; 8] = b"OUTRJNL1";
/// Largest record payload accepted (a record is well under 2 KiB in practice).
pub const MAX_RECORD_LEN: u32 = 1 << 20;
/// Bytes before each payload: the length and the length's checksum.
pub const RECORD_HEADER_LEN: usize = 8;
/// Bytes after each payload: the payload's checksum.
pub const RECORD_TRAILER_LEN: usize = 4;
/// Largest journal file read (larger files are refused, not truncated).
pub const MAX_FILE_LEN: u64 = MAX_JOURNAL_FILE;

const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("journal {path}: cannot {op}: {source}")]
    Io {
        path: PathBuf,
        op: &'static str,
        source: std::io::Error,
    },
    #[error("{path} is not an Outrider journal (bad magic)")]
    NotAJournal { path: PathBuf },
    #[error(
        "journal {path} is in format 1 (written by an older base_daemon); this version reads \
         format 2 only. The file was left as it is: finish its mission with the older version, \
         or start a new mission with another --journal file"
    )]
    OldFormat { path: PathBuf },
    #[error("journal {path} is larger than the {cap}-byte limit; the file was left as it is")]
    TooLarge { path: PathBuf, cap: u64 },
    #[error(
        "journal {path} is corrupt at byte offset {offset}: {why}. The file was left as it is; \
         to resume from the records before offset {offset} (dropping it and everything after \
         it), restart with --journal-truncate-corrupt"
    )]
    Corrupt {
        path: PathBuf,
        offset: u64,
        why: String,
    },
    #[error("journal {path} is full: one more record would pass the {cap}-byte limit of a journal")]
    Full { path: PathBuf, cap: u64 },
    #[error("journal {path}: record cannot be encoded: {why}")]
    Encode { path: PathBuf, why: String },
}

/// What recovery does with a corrupt record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CorruptPolicy {
    /// Refuse to open the journal ([`JournalError::Corrupt`]); the file is untouched.
    #[default]
    Refuse,
    /// Drop the corrupt record and everything after it (the operator's choice).
    Truncate,
}

/// What recovery dropped after the valid prefix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Tail {
    /// Every byte after the magic is part of a whole, valid record.
    Clean,
    /// The last record was cut short by a crash (or the file ends in zeros).
    Torn {
        offset: u64,
        bytes: u64,
        what: &'static str,
    },
    /// A corrupt record and everything after it ([`CorruptPolicy::Truncate`]).
    CorruptDropped {
        offset: u64,
        bytes: u64,
        why: String,
    },
}

/// What recovery found in a journal's bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    pub records: Vec<Record>,
    /// Length of the valid prefix (magic and whole records).
    pub valid_len: u64,
    /// What was dropped after `valid_len`.
    pub tail: Tail,
    /// Bytes fed to the checksum (recovery's work: at most the file's length).
    pub crc_bytes: u64,
}

impl Recovered {
    /// Bytes dropped after the valid prefix (torn or corrupt).
    pub fn dropped_bytes(&self) -> u64 {
        match &self.tail {
            Tail::Clean => 0,
            Tail::Torn { bytes, .. } | Tail::CorruptDropped { bytes, .. } => *bytes,
        }
    }
}

/// Parses journal bytes, refusing corruption; `path` only names the file in errors.
pub fn recover(path: &Path, bytes: &[u8]) -> Result<Recovered, JournalError> {
    recover_with(path, bytes, CorruptPolicy::Refuse)
}

/// Parses journal bytes in one forward pass (see the module documentation).
pub fn recover_with(
    path: &Path,
    bytes: &[u8],
    policy: CorruptPolicy,
) -> Result<Recovered, JournalError> {
    let total = bytes.len();
    let Some(magic) = bytes.get(..MAGIC.len()) else {
        // Empty, or a torn header: a prefix of the magic is a fresh journal.
        if MAGIC.starts_with(bytes) {
            return Ok(Recovered {
                records: Vec::new(),
                valid_len: 0,
                tail: if bytes.is_empty() {
                    Tail::Clean
                } else {
                    Tail::Torn {
                        offset: 0,
                        bytes: total as u64,
                        what: "the file header was cut short",
                    }
                },
                crc_bytes: 0,
            });
        }
        return Err(JournalError::NotAJournal { path: path.into() });
    };
    if magic == MAGIC_V1 {
        return Err(JournalError::OldFormat { path: path.into() });
    }
    if magic != MAGIC {
        return Err(JournalError::NotAJournal { path: path.into() });
    }
    let mut records = Vec::new();
    let mut crc_bytes = 0u64;
    let mut at = MAGIC.len();
    let tail = loop {
        let rest = bytes.get(at..).unwrap_or_default();
        if rest.is_empty() {
            break Tail::Clean;
        }
        let torn = |what| Tail::Torn {
            offset: at as u64,
            bytes: rest.len() as u64,
            what,
        };
        match parse_record(rest, &mut crc_bytes) {
            Parsed::Record { record, len } => {
                records.push(record);
                at += len;
            }
            Parsed::Torn(what) => break torn(what),
            Parsed::Corrupt(why) => match policy {
                CorruptPolicy::Refuse => {
                    return Err(JournalError::Corrupt {
                        path: path.into(),
                        offset: at as u64,
                        why,
                    });
                }
                CorruptPolicy::Truncate => {
                    break Tail::CorruptDropped {
                        offset: at as u64,
                        bytes: rest.len() as u64,
                        why,
                    };
                }
            },
        }
    };
    Ok(Recovered {
        records,
        valid_len: at as u64,
        tail,
        crc_bytes,
    })
}

/// One record at the start of `rest` (which is not empty).
enum Parsed {
    Record { record: Record, len: usize },
    Torn(&'static str),
    Corrupt(String),
}

fn parse_record(rest: &[u8], crc_bytes: &mut u64) -> Parsed {
    let zeros = |b: &[u8]| b.iter().all(|x| *x == 0);
    let Some((len_bytes, len_crc)) = rest
        .get(..4)
        .zip(rest.get(4..RECORD_HEADER_LEN))
        .and_then(|(l, c)| Some((<[u8; 4]>::try_from(l).ok()?, read_u32(c)?)))
    else {
        return Parsed::Torn("the record header was cut short");
    };
    *crc_bytes += 4;
    if CRC32C.checksum(&len_bytes) != len_crc {
        if zeros(rest) {
            return Parsed::Torn("the file ends in zeros");
        }
        return Parsed::Corrupt("the record length fails its checksum".into());
    }
    let len = u32::from_le_bytes(len_bytes);
    if len > MAX_RECORD_LEN {
        return Parsed::Corrupt(format!(
            "record length {len} exceeds the {MAX_RECORD_LEN}-byte limit"
        ));
    }
    let body_end = RECORD_HEADER_LEN + len as usize;
    let end = body_end + RECORD_TRAILER_LEN;
    let (Some(payload), Some(stored)) = (
        rest.get(RECORD_HEADER_LEN..body_end),
        rest.get(body_end..end).and_then(read_u32),
    ) else {
        return Parsed::Torn("the record runs past the end of the file");
    };
    *crc_bytes += u64::from(len);
    if CRC32C.checksum(payload) != stored {
        // The payload checksum is written last: still zeros (with nothing but
        // zeros after it) means the data of the last append never reached
        // the disk. Anything else is a complete record damaged since.
        if stored == 0 && zeros(rest.get(end..).unwrap_or_default()) {
            return Parsed::Torn("the last record's data was never written (zeros)");
        }
        return Parsed::Corrupt(format!("checksum mismatch in a complete {len}-byte record"));
    }
    match postcard::from_bytes(payload) {
        Ok(record) => Parsed::Record { record, len: end },
        Err(e) => Parsed::Corrupt(format!(
            "checksums are good but the record does not decode ({e}); written by another version?"
        )),
    }
}

fn read_u32(b: &[u8]) -> Option<u32> {
    Some(u32::from_le_bytes(<[u8; 4]>::try_from(b).ok()?))
}

/// Encodes one record as it is stored (header, payload, trailer).
pub fn encode_record(path: &Path, record: &Record) -> Result<Vec<u8>, JournalError> {
    let payload = postcard::to_stdvec(record).map_err(|e| JournalError::Encode {
        path: path.into(),
        why: e.to_string(),
    })?;
    let len = u32::try_from(payload.len())
        .ok()
        .filter(|l| *l <= MAX_RECORD_LEN)
        .ok_or_else(|| JournalError::Encode {
            path: path.into(),
            why: format!("record of {} bytes exceeds {MAX_RECORD_LEN}", payload.len()),
        })?;
    let len_bytes = len.to_le_bytes();
    let mut out = Vec::with_capacity(RECORD_HEADER_LEN + payload.len() + RECORD_TRAILER_LEN);
    out.extend_from_slice(&len_bytes);
    out.extend_from_slice(&CRC32C.checksum(&len_bytes).to_le_bytes());
    out.extend_from_slice(&payload);
    out.extend_from_slice(&CRC32C.checksum(&payload).to_le_bytes());
    Ok(out)
}

/// An open journal, positioned for appending.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    records: u64,
    /// The file's length (kept below [`MAX_FILE_LEN`] so it can be reopened).
    bytes: u64,
}

impl Journal {
    /// Opens (creating if missing) the journal at `path`, recovers its records,
    /// drops and truncates a torn tail, refuses corruption, and positions for
    /// appending.
    pub fn open(path: &Path) -> Result<(Journal, Vec<Record>), JournalError> {
        let (j, rec) = Self::open_recovered(path)?;
        Ok((j, rec.records))
    }

    /// As [`Self::open`], also saying what was dropped.
    pub fn open_recovered(path: &Path) -> Result<(Journal, Recovered), JournalError> {
        Self::open_with(path, CorruptPolicy::Refuse)
    }

    /// Opens the journal, handling corruption as `policy` says. A torn tail,
    /// and under [`CorruptPolicy::Truncate`] a corrupt record with everything
    /// after it, is truncated and logged (offset and bytes dropped). On an
    /// error the file's bytes are left as they were.
    pub fn open_with(
        path: &Path,
        policy: CorruptPolicy,
    ) -> Result<(Journal, Recovered), JournalError> {
        let io = |op: &'static str| {
            let path = path.to_path_buf();
            move |source| JournalError::Io { path, op, source }
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io("open for reading and writing"))?;
        // Refuse an oversized file before reading it (the capped read below
        // also catches a file that grows meanwhile).
        let on_disk = file.metadata().map_err(io("stat"))?.len();
        if on_disk > MAX_FILE_LEN {
            return Err(JournalError::TooLarge {
                path: path.into(),
                cap: MAX_FILE_LEN,
            });
        }
        let bytes = read_capped_from(&file, path, MAX_FILE_LEN).map_err(|e| match e {
            FileError::TooLarge { cap, .. } => JournalError::TooLarge {
                path: path.into(),
                cap,
            },
            FileError::Io { source, .. } => io("read")(source),
            other => io("read")(std::io::Error::other(other.to_string())),
        })?;
        let rec = recover_with(path, &bytes, policy)?;
        match &rec.tail {
            Tail::Clean => {}
            Tail::Torn {
                offset,
                bytes,
                what,
            } => tracing::warn!(
                journal = %path.display(),
                offset,
                bytes,
                records = rec.records.len(),
                "dropped a torn last record ({what}): it was never acted on"
            ),
            Tail::CorruptDropped { offset, bytes, why } => tracing::warn!(
                journal = %path.display(),
                offset,
                bytes,
                records = rec.records.len(),
                "--journal-truncate-corrupt: dropped a corrupt record and everything after it ({why})"
            ),
        }
        let mut valid = rec.valid_len;
        if valid < MAGIC.len() as u64 {
            valid = MAGIC.len() as u64;
            file.set_len(0).map_err(io("truncate"))?;
            write_at_end(&mut file, MAGIC).map_err(io("write the header"))?;
        } else if valid < bytes.len() as u64 {
            file.set_len(valid)
                .map_err(io("truncate the dropped tail"))?;
        }
        file.sync_all().map_err(io("fsync"))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            // Make the file's creation durable too; best effort (not every FS allows it).
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok((
            Journal {
                path: path.to_path_buf(),
                file,
                records: rec.records.len() as u64,
                bytes: valid,
            },
            rec,
        ))
    }

    /// Appends one record and makes it durable (`fdatasync`) before returning.
    pub fn append(&mut self, record: &Record) -> Result<(), JournalError> {
        let bytes = encode_record(&self.path, record)?;
        let after = self.bytes.saturating_add(bytes.len() as u64);
        if after > MAX_FILE_LEN {
            return Err(JournalError::Full {
                path: self.path.clone(),
                cap: MAX_FILE_LEN,
            });
        }
        let path = self.path.clone();
        write_at_end(&mut self.file, &bytes).map_err(|source| JournalError::Io {
            path: path.clone(),
            op: "append",
            source,
        })?;
        self.file.sync_data().map_err(|source| JournalError::Io {
            path,
            op: "fsync",
            source,
        })?;
        self.records += 1;
        self.bytes = after;
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records in the file (recovered plus appended).
    pub fn len(&self) -> u64 {
        self.records
    }

    pub fn is_empty(&self) -> bool {
        self.records == 0
    }
}

fn write_at_end(file: &mut File, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::{Seek, SeekFrom};
    file.seek(SeekFrom::End(0))?;
    file.write_all(bytes)
}

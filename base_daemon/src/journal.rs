//! The coordinator's write-ahead journal: an append-only, checksummed,
//! fsync'd log of [`Record`]s, so a killed daemon resumes its mission.
//!
//! Layout: the 8-byte magic [`MAGIC`], then records, each
//! `len: u32 LE ‖ crc: u32 LE ‖ payload[len]` with `payload` the postcard
//! encoding of one [`Record`] and `crc` the CRC-32C of `len ‖ payload`.
//! [`Journal::append`] writes a record with one `write` and `fdatasync`s it
//! before returning, so a record is durable before the caller acts on it.
//!
//! Recovery ([`Journal::open`], [`recover`]): a kill can only tear the last
//! record, leaving a prefix of it (or, on some file systems, a tail of
//! zeros). A record that runs past the end of the file with no whole record
//! after it, or whose checksum fails and which ends exactly at the end of the
//! file (or is followed by zeros only), is a torn tail: it is dropped and the
//! file truncated, never decoded. Anything else that fails its checksum is
//! corruption in the middle: an error naming the offset, the file untouched.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::coordinator::Record;

/// First bytes of every journal file (format version 1).
pub const MAGIC: &[u8; 8] = b"OUTRJNL1";
/// Largest record payload accepted (a record is well under 2 KiB in practice).
pub const MAX_RECORD_LEN: u32 = 1 << 20;
/// Bytes before each payload: length and checksum.
pub const RECORD_HEADER_LEN: usize = 8;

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
    #[error("journal {path} is corrupt at byte offset {offset}: {why}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        why: String,
    },
    #[error("journal {path}: record cannot be encoded: {why}")]
    Encode { path: PathBuf, why: String },
}

/// What recovery found in a journal's bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    pub records: Vec<Record>,
    /// Length of the valid prefix (magic and whole records).
    pub valid_len: u64,
    /// Bytes of a torn last record that were dropped.
    pub torn_bytes: u64,
}

/// Parses journal bytes; `path` only names the file in errors.
pub fn recover(path: &Path, bytes: &[u8]) -> Result<Recovered, JournalError> {
    if bytes.len() < MAGIC.len() {
        // Empty, or a torn header: a prefix of the magic is a fresh journal.
        if MAGIC.starts_with(bytes) {
            return Ok(Recovered {
                records: Vec::new(),
                valid_len: 0,
                torn_bytes: bytes.len() as u64,
            });
        }
        return Err(JournalError::NotAJournal { path: path.into() });
    }
    if &bytes[..MAGIC.len()] != MAGIC {
        return Err(JournalError::NotAJournal { path: path.into() });
    }
    let mut records = Vec::new();
    let mut at = MAGIC.len();
    let total = bytes.len();
    while at < total {
        let torn = || Recovered {
            records: Vec::new(),
            valid_len: at as u64,
            torn_bytes: (total - at) as u64,
        };
        let Some(head) = bytes.get(at..at + RECORD_HEADER_LEN) else {
            return Ok(Recovered { records, ..torn() });
        };
        let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
        let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        let end = at + RECORD_HEADER_LEN + len as usize;
        if end > total {
            // A prefix of a record: torn, unless whole records follow (then the
            // length itself is corrupt).
            if let Some(next) = find_record(bytes, at + 1) {
                return Err(JournalError::Corrupt {
                    path: path.into(),
                    offset: at as u64,
                    why: format!(
                        "record length {len} runs past the end of the file, but a valid record follows at offset {next}"
                    ),
                });
            }
            return Ok(Recovered { records, ..torn() });
        }
        let payload = &bytes[at + RECORD_HEADER_LEN..end];
        if len > MAX_RECORD_LEN || checksum(&head[0..4], payload) != crc {
            let zeros = bytes[at..].iter().all(|b| *b == 0);
            if end == total || zeros {
                return Ok(Recovered { records, ..torn() });
            }
            let why = if len > MAX_RECORD_LEN {
                format!("record length {len} exceeds {MAX_RECORD_LEN}")
            } else {
                format!("checksum mismatch in a {len}-byte record followed by more records")
            };
            return Err(JournalError::Corrupt {
                path: path.into(),
                offset: at as u64,
                why,
            });
        }
        let record: Record = postcard::from_bytes(payload).map_err(|e| JournalError::Corrupt {
            path: path.into(),
            offset: at as u64,
            why: format!(
                "checksum is good but the record does not decode ({e}); written by another version?"
            ),
        })?;
        records.push(record);
        at = end;
    }
    Ok(Recovered {
        records,
        valid_len: total as u64,
        torn_bytes: 0,
    })
}

/// The offset of the first whole, checksum-valid record at or after `from`.
fn find_record(bytes: &[u8], from: usize) -> Option<usize> {
    (from..bytes.len()).find(|&p| {
        let Some(head) = bytes.get(p..p + RECORD_HEADER_LEN) else {
            return false;
        };
        let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
        let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        len > 0
            && len <= MAX_RECORD_LEN
            && bytes
                .get(p + RECORD_HEADER_LEN..p + RECORD_HEADER_LEN + len as usize)
                .is_some_and(|payload| checksum(&head[0..4], payload) == crc)
    })
}

fn checksum(len: &[u8], payload: &[u8]) -> u32 {
    let mut d = CRC32C.digest();
    d.update(len);
    d.update(payload);
    d.finalize()
}

/// Encodes one record as it is stored (header and payload).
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
    let mut out = Vec::with_capacity(RECORD_HEADER_LEN + payload.len());
    out.extend_from_slice(&len_bytes);
    out.extend_from_slice(&checksum(&len_bytes, &payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// An open journal, positioned for appending.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    records: u64,
}

impl Journal {
    /// Opens (creating if missing) the journal at `path`, recovers its records,
    /// drops and truncates a torn tail, and positions for appending.
    pub fn open(path: &Path) -> Result<(Journal, Vec<Record>), JournalError> {
        let (j, rec) = Self::open_recovered(path)?;
        Ok((j, rec.records))
    }

    /// As [`Self::open`], also saying how much torn tail was dropped.
    pub fn open_recovered(path: &Path) -> Result<(Journal, Recovered), JournalError> {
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
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io("read"))?;
        let rec = recover(path, &bytes)?;
        let valid = rec.valid_len;
        if valid < MAGIC.len() as u64 {
            file.set_len(0).map_err(io("truncate"))?;
            write_at_end(&mut file, MAGIC).map_err(io("write the header"))?;
        } else if valid < bytes.len() as u64 {
            file.set_len(valid).map_err(io("truncate the torn tail"))?;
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
            },
            rec,
        ))
    }

    /// Appends one record and makes it durable (`fdatasync`) before returning.
    pub fn append(&mut self, record: &Record) -> Result<(), JournalError> {
        let bytes = encode_record(&self.path, record)?;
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

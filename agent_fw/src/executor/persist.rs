//! What the executor keeps in the non-volatile store so a reboot neither repeats
//! a command nor loses a result.
//!
//! Record layout in a fixed buffer of [`PERSIST_CAPACITY`] bytes:
//! `[PERSIST_VERSION] ‖ postcard(PersistedState) ‖ CRC-32C (LE)` over everything
//! before it, so a torn or stale write is detected instead of trusted.

use core::fmt;

use heapless::Vec;
use serde::{Deserialize, Serialize};
use shared_msgs::{CommandId, MacroResult, NodeId};

use super::MAX_PENDING_RESULTS;

/// Bytes of the NV record: one `shared_msgs::nvstore` blob (`NV_BLOB_MAX`). The
/// largest possible state takes 242 bytes (see the tests).
pub const PERSIST_CAPACITY: usize = 256;
/// Newest command ids kept in the record (the runner remembers
/// [`super::RECENT_COMMANDS`] in memory).
pub const PERSIST_RECENT_COMMANDS: usize = 4;
/// Format version, first byte of the record.
pub const PERSIST_VERSION: u8 = 1;
/// Bytes of the trailing checksum.
const CRC_LEN: usize = 4;
/// Bytes of the leading version.
const VERSION_LEN: usize = 1;

const CASTAGNOLI: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// The executor's durable state.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct PersistedState {
    /// The node the agent last reached (or was placed at).
    pub node: Option<NodeId>,
    /// The newest command accepted.
    pub last_command: Option<CommandId>,
    /// The newest command ids seen (accepted or refused), oldest first, for dedup.
    pub recent_commands: Vec<CommandId, PERSIST_RECENT_COMMANDS>,
    /// The macro-action running when this was written, as a partial result
    /// (outcome `Interrupted`, its observations so far). After a reboot it becomes a
    /// pending result: the base learns the command ended and keeps its observations.
    pub running: Option<MacroResult>,
    /// Results not yet acknowledged by the base, oldest first.
    pub pending: Vec<MacroResult, MAX_PENDING_RESULTS>,
}

/// Why a record could not be written or read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PersistError {
    /// The state does not fit [`PERSIST_CAPACITY`] bytes.
    TooLarge,
    /// The record is shorter than a version byte and a checksum.
    Truncated { len: usize },
    /// The record was written by another format version.
    Version { found: u8 },
    /// The checksum does not match (torn write, erased or foreign data).
    Checksum,
    /// The checksum matched but the body is not a `PersistedState`.
    Malformed,
}

impl fmt::Display for PersistError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PersistError::TooLarge => {
                write!(
                    f,
                    "executor state exceeds the {PERSIST_CAPACITY}-byte NV record"
                )
            }
            PersistError::Truncated { len } => write!(f, "NV record of {len} bytes is truncated"),
            PersistError::Version { found } => write!(
                f,
                "NV record has format version {found}, expected {PERSIST_VERSION}"
            ),
            PersistError::Checksum => write!(f, "NV record checksum mismatch"),
            PersistError::Malformed => write!(f, "NV record body does not decode"),
        }
    }
}

impl PersistedState {
    /// Writes the record into `buf`; returns the bytes to store.
    pub fn encode<'a>(
        &self,
        buf: &'a mut [u8; PERSIST_CAPACITY],
    ) -> Result<&'a [u8], PersistError> {
        let (head, rest) = buf.split_at_mut(VERSION_LEN);
        head.fill(PERSIST_VERSION);
        let body_room = rest
            .len()
            .checked_sub(CRC_LEN)
            .ok_or(PersistError::TooLarge)?;
        let body_len = match rest.get_mut(..body_room) {
            Some(room) => postcard::to_slice(self, room)
                .map_err(|_| PersistError::TooLarge)?
                .len(),
            None => return Err(PersistError::TooLarge),
        };
        let end = VERSION_LEN + body_len;
        let crc = CASTAGNOLI.checksum(buf.get(..end).ok_or(PersistError::TooLarge)?);
        let tail = buf
            .get_mut(end..end + CRC_LEN)
            .ok_or(PersistError::TooLarge)?;
        tail.copy_from_slice(&crc.to_le_bytes());
        buf.get(..end + CRC_LEN).ok_or(PersistError::TooLarge)
    }

    /// Reads a record written by [`Self::encode`]; bytes after it (erased flash) are ignored
    /// only if `bytes` is exactly the record, so pass the stored length.
    pub fn decode(bytes: &[u8]) -> Result<PersistedState, PersistError> {
        let len = bytes.len();
        if len < VERSION_LEN + CRC_LEN {
            return Err(PersistError::Truncated { len });
        }
        let (signed, tail) = bytes.split_at(len - CRC_LEN);
        let mut crc_bytes = [0u8; CRC_LEN];
        crc_bytes.copy_from_slice(tail);
        if CASTAGNOLI.checksum(signed) != u32::from_le_bytes(crc_bytes) {
            return Err(PersistError::Checksum);
        }
        let (version, body) = signed.split_at(VERSION_LEN);
        match version.first() {
            Some(&PERSIST_VERSION) => {}
            Some(&found) => return Err(PersistError::Version { found }),
            None => return Err(PersistError::Truncated { len }),
        }
        match postcard::take_from_bytes::<PersistedState>(body) {
            Ok((state, [])) => Ok(state),
            _ => Err(PersistError::Malformed),
        }
    }
}

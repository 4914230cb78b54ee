//! A robot's install directory: two image slots, a state file that is the one
//! atomic pointer to the slot to boot, and the trusted public key.
//!
//! ```text
//! DIR/trusted.pub       Ed25519 key images must be signed with (hex)
//! DIR/state.json        current / previous slot, trial flag, tries, history
//! DIR/a/, DIR/b/        image.img, agent_fw (the payload, 0755), config.toml
//! DIR/current -> a      convenience symlink for people; never read by the tools
//! ```
//!
//! Every change is written to a temporary file, fsync'd, and renamed into place,
//! and the directory is fsync'd, so a power cut at any instant leaves either the
//! old or the new state — never a half-written one.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use ed25519_dalek::VerifyingKey;
use serde::{Deserialize, Serialize};

use crate::fwimage::{self, Image, ImageError, Policy, keys};

/// One of the two slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Slot {
    A,
    B,
}

impl Slot {
    pub fn other(self) -> Slot {
        match self {
            Slot::A => Slot::B,
            Slot::B => Slot::A,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Slot::A => "a",
            Slot::B => "b",
        }
    }
}

/// One line of the target's history.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HistoryEntry {
    pub event: String,
    pub slot: Slot,
    pub version: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// Contents of `state.json`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct State {
    /// Target triple this robot runs.
    pub target: String,
    pub current: Option<Slot>,
    pub previous: Option<Slot>,
    /// The current slot has not yet proven itself healthy.
    pub trial: bool,
    /// Boots of the trial image so far.
    pub trial_tries: u32,
    /// Anti-rollback floor: the security counter of the newest confirmed image.
    pub min_security_counter: u32,
    #[serde(default)]
    pub history: Vec<HistoryEntry>,
}

pub const STATE_FILE: &str = "state.json";
pub const TRUSTED_KEY_FILE: &str = "trusted.pub";
pub const IMAGE_FILE: &str = "image.img";
pub const BINARY_FILE: &str = "agent_fw";
pub const CONFIG_FILE: &str = "config.toml";
/// History entries kept in the state file.
pub const HISTORY_LIMIT: usize = 50;

#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: state file is unreadable: {message}")]
    State { path: PathBuf, message: String },
    #[error(
        "{0}: not an Outrider target (no state.json); deploy once with --pubkey to initialise it"
    )]
    NotInitialised(PathBuf),
    #[error(transparent)]
    Key(#[from] keys::KeyFileError),
    #[error("image refused: {0}")]
    Image(#[from] ImageError),
    #[error("slot {slot} holds an image that does not verify: {source}")]
    SlotCorrupt {
        slot: &'static str,
        source: ImageError,
    },
    #[error(
        "a trial image (slot {0}) is not confirmed yet: launch it to confirm or roll back before deploying again"
    )]
    TrialPending(&'static str),
    #[error("no slot to boot: {0}")]
    NothingToBoot(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TargetError + '_ {
    move |source| TargetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path` atomically (temp + fsync + rename + directory fsync).
pub fn write_atomic(path: &Path, bytes: &[u8], mode: u32) -> Result<(), TargetError> {
    use std::os::unix::fs::OpenOptionsExt;
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file")
    ));
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .open(&tmp)
        .map_err(io(&tmp))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(io(&tmp))?;
    drop(f);
    fs::rename(&tmp, path).map_err(io(path))?;
    sync_dir(dir)
}

pub fn sync_dir(dir: &Path) -> Result<(), TargetError> {
    fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io(dir))
}

/// An install directory on this machine.
#[derive(Clone, Debug)]
pub struct Target {
    pub dir: PathBuf,
}

impl Target {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Target { dir: dir.into() }
    }
    pub fn slot_dir(&self, s: Slot) -> PathBuf {
        self.dir.join(s.name())
    }
    pub fn binary(&self, s: Slot) -> PathBuf {
        self.slot_dir(s).join(BINARY_FILE)
    }
    pub fn config(&self, s: Slot) -> PathBuf {
        self.slot_dir(s).join(CONFIG_FILE)
    }
    pub fn is_initialised(&self) -> bool {
        self.dir.join(STATE_FILE).exists()
    }

    /// Creates the layout with a trusted key; leaves an existing target alone.
    pub fn init(&self, trusted_pub: &Path, target_triple: &str) -> Result<(), TargetError> {
        if self.is_initialised() {
            return Ok(());
        }
        let key = keys::read_public_key(trusted_pub)?;
        fs::create_dir_all(&self.dir).map_err(io(&self.dir))?;
        write_atomic(
            &self.dir.join(TRUSTED_KEY_FILE),
            format!("{}\n", hex::encode(key.to_bytes())).as_bytes(),
            0o644,
        )?;
        self.save(&State {
            target: target_triple.to_string(),
            current: None,
            previous: None,
            trial: false,
            trial_tries: 0,
            min_security_counter: 0,
            history: Vec::new(),
        })
    }

    pub fn load(&self) -> Result<State, TargetError> {
        let path = self.dir.join(STATE_FILE);
        if !path.exists() {
            return Err(TargetError::NotInitialised(self.dir.clone()));
        }
        let text = fs::read(&path).map_err(io(&path))?;
        serde_json::from_slice(&text).map_err(|e| TargetError::State {
            path,
            message: e.to_string(),
        })
    }

    /// Atomically replaces the state: this is the pointer flip.
    pub fn save(&self, state: &State) -> Result<(), TargetError> {
        let mut s = state.clone();
        if s.history.len() > HISTORY_LIMIT {
            s.history.drain(..s.history.len() - HISTORY_LIMIT);
        }
        let bytes = serde_json::to_vec_pretty(&s).map_err(|e| TargetError::State {
            path: self.dir.join(STATE_FILE),
            message: e.to_string(),
        })?;
        write_atomic(&self.dir.join(STATE_FILE), &bytes, 0o644)
    }

    pub fn trusted_key(&self) -> Result<VerifyingKey, TargetError> {
        Ok(keys::read_public_key(&self.dir.join(TRUSTED_KEY_FILE))?)
    }

    /// The policy an image must meet to be installed here.
    pub fn policy(&self, state: &State) -> Policy {
        Policy {
            target: Some(state.target.clone()),
            min_security_counter: Some(state.min_security_counter),
        }
    }

    /// Re-verifies the image stored in a slot and checks the extracted binary matches it.
    pub fn verify_slot(&self, slot: Slot) -> Result<Image, TargetError> {
        let corrupt = |source| TargetError::SlotCorrupt {
            slot: slot.name(),
            source,
        };
        let img_path = self.slot_dir(slot).join(IMAGE_FILE);
        let bytes = fs::read(&img_path).map_err(io(&img_path))?;
        let key = self.trusted_key()?;
        let image = fwimage::verify(&bytes, &key, &Policy::default()).map_err(corrupt)?;
        let bin = fs::read(self.binary(slot)).map_err(io(&self.binary(slot)))?;
        if bin != image.payload {
            return Err(corrupt(ImageError::PayloadHash {
                expected: image.header.payload_sha256.clone(),
                actual: fwimage::format::sha256_hex(&bin),
            }));
        }
        Ok(image)
    }

    /// Updates the human convenience symlink `current` (best effort).
    pub fn update_symlink(&self, slot: Slot) {
        let tmp = self.dir.join(".current.tmp");
        let _ = fs::remove_file(&tmp);
        if std::os::unix::fs::symlink(slot.name(), &tmp).is_ok() {
            let _ = fs::rename(&tmp, self.dir.join("current"));
        }
    }
}

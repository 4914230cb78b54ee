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
//! `image.img` is the truth: `agent_fw` must equal its payload, and
//! `config.toml` is a copy of its signed configuration that the launcher
//! rewrites from the image whenever it differs.
//!
//! Every change is written to a temporary file, fsync'd, and renamed into place,
//! and the directory is fsync'd, so a power cut at any instant leaves either the
//! old or the new state — never a half-written one.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use ed25519_dalek::VerifyingKey;
use serde::{Deserialize, Serialize};
use shared_msgs::files::{self, FileError, MAX_CONFIG_FILE, MAX_IMAGE_FILE};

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
    File(#[from] FileError),
    #[error(transparent)]
    Key(#[from] keys::SigningKeyError),
    #[error(
        "{given} is not the key this target trusts ({trusted}): images for it must be signed with its own key"
    )]
    KeyMismatch { given: PathBuf, trusted: PathBuf },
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
    #[error("slot {slot}: cannot hold the verified binary in a sealed memory file: {source}")]
    Memfd {
        slot: &'static str,
        source: std::io::Error,
    },
    #[error("no slot to boot: {0}")]
    NothingToBoot(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TargetError + '_ {
    move |source| TargetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The directory holding `path`: `.` for a bare file name (whose
/// [`Path::parent`] is the empty path, which cannot be opened).
pub fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `bytes` to `path` atomically (temp + fsync + rename + directory fsync).
///
/// The temporary file is created fresh (`O_EXCL`, so `mode` applies and a
/// planted symlink is not followed) beside `path`, and removed if any step fails.
pub fn write_atomic(path: &Path, bytes: &[u8], mode: u32) -> Result<(), TargetError> {
    use std::os::unix::fs::OpenOptionsExt;
    let dir = parent_dir(path);
    let name = path.file_name().ok_or_else(|| TargetError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name"),
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    let tmp = dir.join(tmp_name);
    let _ = fs::remove_file(&tmp);
    let written = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))
        .map_err(io(&tmp))
        .and_then(|()| fs::rename(&tmp, path).map_err(io(path)));
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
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

    /// Creates the layout: the directory, `trusted.pub` holding `key`, and
    /// `state` as the state file. Callers verify the first image against `key`
    /// *before* calling this, so that a refused first deploy leaves no trace.
    pub fn init(&self, key: &VerifyingKey, state: &State) -> Result<(), TargetError> {
        fs::create_dir_all(&self.dir).map_err(io(&self.dir))?;
        write_atomic(
            &self.dir.join(TRUSTED_KEY_FILE),
            format!("{}\n", hex::encode(key.to_bytes())).as_bytes(),
            0o644,
        )?;
        self.save(state)
    }

    /// The state of a target that has never held an image.
    pub fn fresh_state(target_triple: &str) -> State {
        State {
            target: target_triple.to_string(),
            current: None,
            previous: None,
            trial: false,
            trial_tries: 0,
            min_security_counter: 0,
            history: Vec::new(),
        }
    }

    pub fn load(&self) -> Result<State, TargetError> {
        let path = self.dir.join(STATE_FILE);
        if !path.exists() {
            return Err(TargetError::NotInitialised(self.dir.clone()));
        }
        let text = files::read_capped(&path, MAX_CONFIG_FILE)?;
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
    ///
    /// The returned [`Image`] holds the verified bytes themselves (payload and
    /// signed configuration): whoever runs the slot runs these, never the files
    /// again (see [`crate::deploy::launcher`]).
    pub fn verify_slot(&self, slot: Slot) -> Result<Image, TargetError> {
        let corrupt = |source| TargetError::SlotCorrupt {
            slot: slot.name(),
            source,
        };
        let img_path = self.slot_dir(slot).join(IMAGE_FILE);
        let bytes = files::read_capped(&img_path, MAX_IMAGE_FILE)?;
        let key = self.trusted_key()?;
        let image = fwimage::verify(&bytes, &key, &Policy::default()).map_err(corrupt)?;
        let bin = files::read_capped(&self.binary(slot), MAX_IMAGE_FILE)?;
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

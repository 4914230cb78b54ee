//! `tools deploy`: install a signed image into a robot's inactive slot and make
//! it the trial image; `tools launch`: boot the current slot, confirm a healthy
//! trial, roll back one that is not (MCUboot's test-then-confirm, RAUC-style A/B).
//!
//! - [`target`]: the install directory (slots, state file, trusted key);
//! - [`launcher`]: start, health check, confirm, roll back;
//! - [`remote`]: the `ssh://` form, through the system `ssh`.
//!
//! A refused deploy changes nothing on the target, a first deploy included:
//! the image is verified (against the given `--pubkey` for a new target) before
//! the directory, its trusted key or its state file are created.

pub mod launcher;
pub mod remote;
pub mod target;

use std::fs;
use std::path::Path;

use crate::fwimage::{self, keys};
pub use target::{HistoryEntry, Slot, State, Target, TargetError};

/// The steps of a deploy, in order; a power cut may stop it after any of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// The image verified in memory against the target's key and policy.
    Verified,
    /// The image and its payload are written into the inactive slot.
    Written,
    /// The written slot verified from disk.
    Reverified,
    /// The state file now points at the new slot (trial).
    Flipped,
}

impl Step {
    pub const ALL: [Step; 4] = [
        Step::Verified,
        Step::Written,
        Step::Reverified,
        Step::Flipped,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Step::Verified => "verified",
            Step::Written => "written",
            Step::Reverified => "reverified",
            Step::Flipped => "flipped",
        }
    }
    pub fn from_name(s: &str) -> Option<Step> {
        Step::ALL.into_iter().find(|x| x.name() == s)
    }
}

/// What a deploy did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Deployed {
    pub slot: Slot,
    pub version: String,
}

/// Installs `image_bytes` on `target` (see the module docs). `pubkey` initialises
/// a new target (and must match the trusted key of an existing one); `after_step`
/// is called after each step (the power-cut tests stop the process there).
pub fn deploy(
    image_bytes: &[u8],
    target: &Target,
    pubkey: Option<&Path>,
    target_triple: &str,
    mut after_step: impl FnMut(Step),
) -> Result<Deployed, TargetError> {
    // Everything up to the verification only reads.
    let initialised = target.is_initialised();
    let (key, mut state) = if initialised {
        let key = target.trusted_key()?;
        if let Some(pk) = pubkey
            && keys::read_public_key(pk)? != key
        {
            return Err(TargetError::KeyMismatch {
                given: pk.to_path_buf(),
                trusted: target.dir.join(target::TRUSTED_KEY_FILE),
            });
        }
        (key, target.load()?)
    } else {
        let pk = pubkey.ok_or_else(|| TargetError::NotInitialised(target.dir.clone()))?;
        (
            keys::read_public_key(pk)?,
            Target::fresh_state(target_triple),
        )
    };
    if state.trial
        && let Some(cur) = state.current
    {
        return Err(TargetError::TrialPending(cur.name()));
    }
    let image = fwimage::verify(image_bytes, &key, &target.policy(&state))?;
    if !initialised {
        target.init(&key, &state)?;
    }
    after_step(Step::Verified);

    let slot = state.current.map_or(Slot::A, Slot::other);
    let staging = target.dir.join(format!(".staging-{}", slot.name()));
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| TargetError::Io { path: p, source }
    };
    let _ = fs::remove_dir_all(&staging);
    fs::create_dir_all(&staging).map_err(io(&staging))?;
    target::write_atomic(&staging.join(target::IMAGE_FILE), image_bytes, 0o644)?;
    target::write_atomic(&staging.join(target::BINARY_FILE), &image.payload, 0o755)?;
    target::write_atomic(
        &staging.join(target::CONFIG_FILE),
        image.header.config.as_bytes(),
        0o644,
    )?;
    let slot_dir = target.slot_dir(slot);
    let old = target.dir.join(format!(".old-{}", slot.name()));
    let _ = fs::remove_dir_all(&old);
    if slot_dir.exists() {
        fs::rename(&slot_dir, &old).map_err(io(&slot_dir))?;
    }
    fs::rename(&staging, &slot_dir).map_err(io(&slot_dir))?;
    target::sync_dir(&target.dir)?;
    let _ = fs::remove_dir_all(&old);
    after_step(Step::Written);

    target.verify_slot(slot)?;
    after_step(Step::Reverified);

    state.previous = state.current;
    state.current = Some(slot);
    state.trial = true;
    state.trial_tries = 0;
    state.history.push(HistoryEntry {
        event: "deployed".into(),
        slot,
        version: image.header.firmware_version.clone(),
        reason: None,
    });
    target.save(&state)?;
    target.update_symlink(slot);
    after_step(Step::Flipped);
    Ok(Deployed {
        slot,
        version: image.header.firmware_version,
    })
}

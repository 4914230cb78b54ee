//! The launcher: boots the current slot; a trial image must become healthy
//! within a time limit (the firmware creates the file named by
//! `OUTRIDER_HEALTH_FILE` once the base answered its Hello), or it is retried,
//! and after `max_tries` failed boots rolled back to the previous slot with the
//! reason recorded. A healthy trial is confirmed and raises the anti-rollback floor.

use std::fs;
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use super::target::{HistoryEntry, Slot, State, Target, TargetError};

/// Environment variable naming the file the firmware creates when healthy.
pub const HEALTH_ENV: &str = "OUTRIDER_HEALTH_FILE";

#[derive(Clone, Debug, PartialEq)]
pub struct LaunchConfig {
    /// How long a trial image has to become healthy.
    pub health_timeout: Duration,
    /// Failed boots of a trial image before it is rolled back.
    pub max_tries: u32,
    /// Extra arguments for the firmware (after `--config FILE`).
    pub args: Vec<String>,
    /// Restart a confirmed image that exits (a supervisor); otherwise return its status.
    pub restart_confirmed: bool,
}

impl Default for LaunchConfig {
    fn default() -> Self {
        LaunchConfig {
            health_timeout: Duration::from_secs(60),
            max_tries: 3,
            args: Vec::new(),
            restart_confirmed: false,
        }
    }
}

/// How a launch ended.
#[derive(Debug, PartialEq)]
pub enum LaunchOutcome {
    /// A confirmed image ran and exited with this status.
    Exited { slot: Slot, status: Option<i32> },
}

fn version_of(target: &Target, slot: Slot) -> String {
    target
        .verify_slot(slot)
        .map(|i| i.header.firmware_version)
        .unwrap_or_else(|_| "unknown".into())
}

fn record(state: &mut State, event: &str, slot: Slot, version: String, reason: Option<String>) {
    state.history.push(HistoryEntry {
        event: event.into(),
        slot,
        version,
        reason,
    });
}

/// Rolls back from a failed trial; errors if there is nothing to roll back to.
fn roll_back(target: &Target, state: &mut State, reason: String) -> Result<(), TargetError> {
    let failed = state
        .current
        .ok_or_else(|| TargetError::NothingToBoot("no current slot".into()))?;
    let version = version_of(target, failed);
    record(state, "rolled-back", failed, version, Some(reason.clone()));
    match state.previous {
        Some(prev) => {
            state.current = Some(prev);
            state.previous = Some(failed);
            state.trial = false;
            state.trial_tries = 0;
            target.save(state)?;
            target.update_symlink(prev);
            Ok(())
        }
        None => {
            state.current = None;
            state.trial = false;
            target.save(state)?;
            Err(TargetError::NothingToBoot(format!(
                "the only image (slot {}) failed: {reason}",
                failed.name()
            )))
        }
    }
}

fn wait_healthy(
    child: &mut Child,
    health: &Path,
    timeout: Duration,
) -> Result<Option<ExitStatus>, String> {
    let start = Instant::now();
    loop {
        if health.exists() {
            return Ok(None);
        }
        match child.try_wait() {
            Ok(Some(status)) => {
                return Err(format!("exited with {status} before becoming healthy"));
            }
            Ok(None) => {}
            Err(e) => return Err(format!("cannot watch the process: {e}")),
        }
        if start.elapsed() >= timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("not healthy within {:.1} s", timeout.as_secs_f64()));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Boots the target until a confirmed image exits (see the module docs).
pub fn launch(
    target: &Target,
    cfg: &LaunchConfig,
    mut log: impl FnMut(&str),
) -> Result<LaunchOutcome, TargetError> {
    // Bounded: every iteration either confirms, exits, or spends one trial try.
    for _ in 0..(cfg.max_tries as usize + 2) * 4 + 1000 {
        let mut state = target.load()?;
        let slot = state
            .current
            .ok_or_else(|| TargetError::NothingToBoot("no image deployed".into()))?;
        if let Err(e) = target.verify_slot(slot) {
            if state.trial {
                log(&format!("slot {}: {e}; rolling back", slot.name()));
                roll_back(target, &mut state, e.to_string())?;
                continue;
            }
            return Err(e);
        }
        if state.trial && state.trial_tries >= cfg.max_tries {
            let reason = format!("failed {} boot(s) as a trial image", state.trial_tries);
            log(&format!("slot {}: {reason}; rolling back", slot.name()));
            roll_back(target, &mut state, reason)?;
            continue;
        }
        if state.trial {
            state.trial_tries += 1;
            target.save(&state)?;
        }
        let health = target.slot_dir(slot).join(".healthy");
        let _ = fs::remove_file(&health);
        log(&format!(
            "starting slot {} ({}){}",
            slot.name(),
            version_of(target, slot),
            if state.trial {
                format!(", trial boot {}/{}", state.trial_tries, cfg.max_tries)
            } else {
                String::new()
            }
        ));
        let mut child = Command::new(target.binary(slot))
            .arg("--config")
            .arg(target.config(slot))
            .args(&cfg.args)
            .env(HEALTH_ENV, &health)
            .spawn()
            .map_err(|source| TargetError::Io {
                path: target.binary(slot),
                source,
            })?;
        if state.trial {
            match wait_healthy(&mut child, &health, cfg.health_timeout) {
                Ok(_) => {
                    let mut st = target.load()?;
                    let image = target.verify_slot(slot)?;
                    st.trial = false;
                    st.trial_tries = 0;
                    st.min_security_counter =
                        st.min_security_counter.max(image.header.security_counter);
                    record(
                        &mut st,
                        "confirmed",
                        slot,
                        image.header.firmware_version,
                        None,
                    );
                    target.save(&st)?;
                    log(&format!("slot {} is healthy: confirmed", slot.name()));
                }
                Err(reason) => {
                    log(&format!("slot {}: {reason}", slot.name()));
                    let mut st = target.load()?;
                    let version = version_of(target, slot);
                    record(&mut st, "trial-failed", slot, version, Some(reason));
                    target.save(&st)?;
                    continue;
                }
            }
        }
        let status = child.wait().map_err(|source| TargetError::Io {
            path: target.binary(slot),
            source,
        })?;
        if cfg.restart_confirmed {
            log(&format!(
                "slot {} exited with {status}; restarting",
                slot.name()
            ));
            std::thread::sleep(Duration::from_millis(200));
            continue;
        }
        return Ok(LaunchOutcome::Exited {
            slot,
            status: status.code(),
        });
    }
    Err(TargetError::NothingToBoot(
        "launcher gave up after too many restarts".into(),
    ))
}

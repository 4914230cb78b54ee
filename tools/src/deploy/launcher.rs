//! The launcher: boots the current slot; a trial image must become healthy
//! within a time limit (the firmware creates the file named by
//! `OUTRIDER_HEALTH_FILE` once the base answered its Hello), or it is retried,
//! and after `max_tries` failed boots rolled back to the previous slot with the
//! reason recorded. A healthy trial is confirmed and raises the anti-rollback floor.
//!
//! Every boot re-verifies the slot and runs exactly the verified bytes with the
//! signed configuration ([`Boot`] says how); it needs Linux with `/proc`.

use std::fs::{self, File};
use std::io::Write;
use std::ops::{Deref, DerefMut};
use std::os::fd::{AsRawFd, BorrowedFd};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use shared_msgs::files::{self, MAX_CONFIG_FILE};

use super::target::{BINARY_FILE, HistoryEntry, Slot, State, Target, TargetError, write_atomic};
use crate::fwimage::ImageHeader;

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

/// A slot made ready to boot: what runs is exactly what was verified.
///
/// **Binary.** The verified payload (the bytes inside the signed image, already
/// compared with the slot's `agent_fw`) is copied into a memfd that is then
/// sealed against writing, growing and shrinking, and the child is started by
/// `execve("/proc/self/fd/N")` on a read-only descriptor of it — `fexecve`
/// through `Command`, so the launcher keeps `Child` for supervision (health
/// wait, kill, exit status). Executing a descriptor of the on-disk file instead
/// would stop a rename-swap but not an in-place rewrite of the same inode
/// between verification and exec; a sealed memfd cannot change at all. The
/// descriptor is close-on-exec in the launcher and inherited only by the
/// child being started (cleared in `pre_exec`), because an interpreter started
/// for a `#!` payload opens `/proc/self/fd/N` itself.
///
/// **Configuration.** The signed image is the one source of truth: the
/// configuration booted is the one in its verified header. Before each boot the
/// launcher rewrites the slot's `config.toml` from it whenever the file differs
/// (an edit, corruption, deletion) and says so, then passes that path, so
/// that an edited copy never boots — not even a confirmed image's — and a
/// damaged copy cannot keep a robot from booting. The firmware gets a path in
/// the slot directory rather than a memfd because it resolves relative
/// `key_file` and `nv_path` against the configuration file's directory; the
/// cost is that a writer racing the firmware's own read of the file is not
/// excluded (that would need the firmware to take its configuration on a
/// descriptor).
pub struct Boot {
    /// Header of the verified image.
    pub header: ImageHeader,
    /// `config.toml` did not hold the signed configuration and was rewritten.
    pub config_restored: bool,
    /// Read-only descriptor of the sealed memfd holding the verified payload.
    exe: File,
    config: PathBuf,
    /// argv[0] (the slot's binary path, for `ps` and logs).
    arg0: PathBuf,
}

/// A [`Command`] that runs a [`Boot`]'s sealed binary; borrows the boot so the
/// descriptor it names stays open until the command has been spawned.
pub struct BootCommand<'a> {
    command: Command,
    _exe: &'a File,
}

impl Deref for BootCommand<'_> {
    type Target = Command;
    fn deref(&self) -> &Command {
        &self.command
    }
}

impl DerefMut for BootCommand<'_> {
    fn deref_mut(&mut self) -> &mut Command {
        &mut self.command
    }
}

/// Copies `bytes` into a sealed memfd and returns a read-only descriptor of it.
fn sealed_copy(name: &str, bytes: &[u8]) -> std::io::Result<File> {
    use rustix::fs::{MemfdFlags, SealFlags};
    let flags = MemfdFlags::CLOEXEC | MemfdFlags::ALLOW_SEALING;
    // Since Linux 6.3 an executable memfd is asked for with MFD_EXEC (and
    // vm.memfd_noexec may refuse one without it); older kernels reject the flag.
    let fd = match rustix::fs::memfd_create(name, flags | MemfdFlags::EXEC) {
        Err(rustix::io::Errno::INVAL) => rustix::fs::memfd_create(name, flags),
        other => other,
    }?;
    let mut rw = File::from(fd);
    rw.write_all(bytes)?;
    rustix::fs::fcntl_add_seals(
        &rw,
        SealFlags::SEAL | SealFlags::SHRINK | SealFlags::GROW | SealFlags::WRITE,
    )?;
    // Older kernels refuse to execute a file that is open for writing
    // (ETXTBSY), and the copy is not to be written anyway: keep only a
    // read-only descriptor (opened close-on-exec by std).
    File::open(format!("/proc/self/fd/{}", rw.as_raw_fd()))
}

/// Verifies `slot` and makes it ready to boot (see [`Boot`]).
pub fn prepare_boot(target: &Target, slot: Slot) -> Result<Boot, TargetError> {
    let image = target.verify_slot(slot)?;
    let exe = sealed_copy(BINARY_FILE, &image.payload).map_err(|source| TargetError::Memfd {
        slot: slot.name(),
        source,
    })?;
    let config = target.config(slot);
    let signed = image.header.config.as_bytes();
    let config_restored =
        files::read_capped(&config, MAX_CONFIG_FILE).map_or(true, |on_disk| on_disk != signed);
    if config_restored {
        write_atomic(&config, signed, 0o644)?;
    }
    Ok(Boot {
        header: image.header,
        config_restored,
        exe,
        config,
        arg0: target.binary(slot),
    })
}

impl Boot {
    /// The command that starts the verified binary with the signed
    /// configuration: `--config FILE`, then `args`, with [`HEALTH_ENV`] set.
    pub fn command(&self, args: &[String], health: &Path) -> BootCommand<'_> {
        use std::os::unix::process::CommandExt;
        let fd = self.exe.as_raw_fd();
        let mut command = Command::new(format!("/proc/self/fd/{fd}"));
        command
            .arg0(&self.arg0)
            .arg("--config")
            .arg(&self.config)
            .args(args)
            .env(HEALTH_ENV, health);
        // SAFETY: the closure runs in the forked child before exec and only makes
        // one fcntl system call (async-signal-safe, no allocation). `fd` stays
        // open in the parent while the BootCommand borrows `self.exe`.
        unsafe {
            command.pre_exec(move || {
                let exe = BorrowedFd::borrow_raw(fd);
                rustix::io::fcntl_setfd(exe, rustix::io::FdFlags::empty())?;
                Ok(())
            });
        }
        BootCommand {
            command,
            _exe: &self.exe,
        }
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
        let boot = match prepare_boot(target, slot) {
            Ok(boot) => boot,
            Err(e) if state.trial => {
                log(&format!("slot {}: {e}; rolling back", slot.name()));
                roll_back(target, &mut state, e.to_string())?;
                continue;
            }
            Err(e) => return Err(e),
        };
        if boot.config_restored {
            log(&format!(
                "slot {}: {} did not hold the signed configuration; restored it from the image",
                slot.name(),
                target.config(slot).display()
            ));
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
            boot.header.firmware_version,
            if state.trial {
                format!(", trial boot {}/{}", state.trial_tries, cfg.max_tries)
            } else {
                String::new()
            }
        ));
        let mut child =
            boot.command(&cfg.args, &health)
                .spawn()
                .map_err(|source| TargetError::Io {
                    path: target.binary(slot),
                    source,
                })?;
        if state.trial {
            match wait_healthy(&mut child, &health, cfg.health_timeout) {
                Ok(_) => {
                    let mut st = target.load()?;
                    st.trial = false;
                    st.trial_tries = 0;
                    st.min_security_counter =
                        st.min_security_counter.max(boot.header.security_counter);
                    record(
                        &mut st,
                        "confirmed",
                        slot,
                        boot.header.firmware_version.clone(),
                        None,
                    );
                    target.save(&st)?;
                    log(&format!("slot {} is healthy: confirmed", slot.name()));
                }
                Err(reason) => {
                    log(&format!("slot {}: {reason}", slot.name()));
                    let mut st = target.load()?;
                    let version = boot.header.firmware_version.clone();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fwimage::{self, BuildInfo};
    use ed25519_dalek::SigningKey;

    const TRIPLE: &str = "x86_64-unknown-linux-gnu";

    /// A target in `dir` with `script` deployed (as a trial) in slot a.
    fn deployed(dir: &Path, script: &str) -> Target {
        deployed_bytes(dir, script.as_bytes())
    }

    fn deployed_bytes(dir: &Path, payload: &[u8]) -> Target {
        let sk = SigningKey::from_bytes(&[7; 32]);
        let pubkey = dir.join("signing.pub");
        fs::write(&pubkey, hex::encode(sk.verifying_key().to_bytes())).unwrap();
        let info = BuildInfo {
            firmware_version: "0.1.0".into(),
            security_counter: None,
            target: TRIPLE.into(),
            build_id: "test".into(),
            created_unix: 0,
            config: "id = \"jackal\"\n".into(),
        };
        let img = fwimage::build(payload, &info, &sk).unwrap();
        let target = Target::new(dir.join("robot"));
        crate::deploy::deploy(&img, &target, Some(&pubkey), TRIPLE, |_| {}).unwrap();
        target
    }

    #[test]
    fn a_boot_runs_the_verified_bytes_even_if_the_files_change_afterwards() {
        let dir = tempfile::tempdir().unwrap();
        let target = deployed(dir.path(), "#!/bin/sh\necho verified\n");
        let boot = prepare_boot(&target, Slot::A).unwrap();
        // After verification the binary is rewritten in place (same inode, so a
        // descriptor of the file would see it) and then replaced by a rename.
        {
            use std::io::Write;
            let mut f = fs::OpenOptions::new()
                .write(true)
                .truncate(true)
                .open(target.binary(Slot::A))
                .unwrap();
            f.write_all(b"#!/bin/sh\necho swapped\n").unwrap();
        }
        let swapped = dir.path().join("swapped");
        fs::write(&swapped, "#!/bin/sh\necho renamed\n").unwrap();
        fs::rename(&swapped, target.binary(Slot::A)).unwrap();
        let out = boot
            .command(&[], &dir.path().join("health"))
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&out.stdout), "verified\n");
    }

    #[test]
    fn the_staged_binary_is_sealed_against_writes() {
        let dir = tempfile::tempdir().unwrap();
        let target = deployed(dir.path(), "#!/bin/sh\necho verified\n");
        let boot = prepare_boot(&target, Slot::A).unwrap();
        let fd = format!("/proc/self/fd/{}", boot.exe.as_raw_fd());
        let mut f = fs::OpenOptions::new().write(true).open(&fd).unwrap();
        assert!(f.write_all(b"#!/bin/sh\necho changed\n").is_err());
        assert!(f.set_len(0).is_err());
        assert_eq!(fs::read(&fd).unwrap(), b"#!/bin/sh\necho verified\n");
    }

    #[test]
    fn an_elf_payload_runs_from_the_sealed_copy() {
        let dir = tempfile::tempdir().unwrap();
        let elf = fs::read("/bin/true").unwrap();
        let target = deployed_bytes(dir.path(), &elf);
        let boot = prepare_boot(&target, Slot::A).unwrap();
        let status = boot
            .command(&[], &dir.path().join("health"))
            .status()
            .unwrap();
        assert!(status.success(), "{status}");
    }

    #[test]
    fn an_edited_configuration_is_restored_from_the_image() {
        let dir = tempfile::tempdir().unwrap();
        let target = deployed(dir.path(), "#!/bin/sh\n");
        assert!(!prepare_boot(&target, Slot::A).unwrap().config_restored);
        fs::write(target.config(Slot::A), "agent = 7\n").unwrap();
        assert!(prepare_boot(&target, Slot::A).unwrap().config_restored);
        assert_eq!(
            fs::read_to_string(target.config(Slot::A)).unwrap(),
            "id = \"jackal\"\n"
        );
        fs::remove_file(target.config(Slot::A)).unwrap();
        assert!(prepare_boot(&target, Slot::A).unwrap().config_restored);
        assert!(target.config(Slot::A).exists());
    }
}

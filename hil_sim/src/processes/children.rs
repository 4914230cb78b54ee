//! The child processes of a process run: finding the shipped binaries, and a guard
//! that kills and reaps a child when it is dropped, so an error, a panic or Ctrl-C
//! never leaves an orphaned `base_daemon` or `agent_fw` behind; and how one
//! robot's `agent_fw` is started (its first boot and, on a `reboot` fault, the
//! next ones).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use super::ProcessError;

/// Environment variable overriding where `base_daemon` is.
pub const BASE_DAEMON_ENV: &str = "OUTRIDER_BASE_DAEMON";
/// Environment variable overriding where `agent_fw` is.
pub const AGENT_FW_ENV: &str = "OUTRIDER_AGENT_FW";

/// Finds binary `name`: `$env` if set, else next to the current executable (or in
/// its parent directory, for a test executable in `target/<profile>/deps/`).
pub fn find_binary(name: &str, env: &str) -> Result<PathBuf, ProcessError> {
    if let Some(p) = std::env::var_os(env) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(ProcessError::MissingBinary {
                name: name.into(),
                looked: format!("{env}={}", p.display()),
            })
        };
    }
    let exe = std::env::current_exe().map_err(|e| ProcessError::MissingBinary {
        name: name.into(),
        looked: format!("the current executable's directory ({e})"),
    })?;
    let mut looked = Vec::new();
    let mut dir = exe.parent();
    for _ in 0..2 {
        let Some(d) = dir else { break };
        let candidate = d.join(name);
        if candidate.is_file() {
            return Ok(candidate);
        }
        looked.push(candidate.display().to_string());
        dir = d.parent();
    }
    Err(ProcessError::MissingBinary {
        name: name.into(),
        looked: format!("{} and ${env}", looked.join(", ")),
    })
}

/// Where a cargo-built executable lives: the target directory and the profile
/// flag that builds into its directory (`target/release/hil_sim` →
/// `(target, Some("--release"))`, `target/debug/…` → `(target, None)`);
/// `None` for an installed binary.
pub fn cargo_layout(exe: &Path) -> Option<(PathBuf, Option<&'static str>)> {
    let dir = exe.parent()?;
    let profile = match dir.file_name()?.to_str()? {
        "release" => Some("--release"),
        "debug" => None,
        _ => return None,
    };
    Some((dir.parent()?.to_path_buf(), profile))
}

/// [`find_binary`] for both children; when a cargo-built simulator finds them
/// missing beside it (a fresh clone: `cargo run -p hil_sim` builds only
/// itself), builds them with the same profile into the same target directory
/// first, with cargo's progress on stderr. An installed simulator, or one
/// pointed at other binaries through the environment, never builds.
pub fn find_or_build_children() -> Result<(PathBuf, PathBuf), ProcessError> {
    let find = || {
        Ok::<_, ProcessError>((
            find_binary("base_daemon", BASE_DAEMON_ENV)?,
            find_binary("agent_fw", AGENT_FW_ENV)?,
        ))
    };
    let missing = match find() {
        Ok(found) => return Ok(found),
        Err(e) => e,
    };
    let overridden =
        std::env::var_os(BASE_DAEMON_ENV).is_some() || std::env::var_os(AGENT_FW_ENV).is_some();
    let layout = std::env::current_exe()
        .ok()
        .as_deref()
        .and_then(cargo_layout);
    let (Some((target, profile)), false) = (layout, overridden) else {
        return Err(missing);
    };
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
    if !manifest.is_file() {
        return Err(missing);
    }
    eprintln!(
        "hil_sim: base_daemon and agent_fw are not built yet; building them (cargo build{} -p base_daemon -p agent_fw)",
        profile.map_or(String::new(), |p| format!(" {p}"))
    );
    let mut cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cmd.arg("build")
        .args(profile)
        .args(["-p", "base_daemon", "-p", "agent_fw", "--manifest-path"])
        .arg(&manifest)
        .env("CARGO_TARGET_DIR", &target);
    match cmd.status() {
        Ok(s) if s.success() => find(),
        Ok(s) => Err(ProcessError::Setup(format!(
            "building base_daemon and agent_fw failed ({s}); see cargo's output above"
        ))),
        Err(e) => Err(ProcessError::Setup(format!(
            "cannot run cargo to build base_daemon and agent_fw: {e}"
        ))),
    }
}

/// Asks the kernel to SIGKILL the child when the thread that started it dies, so
/// even a SIGKILLed simulator (whose guards cannot run) leaves no orphans.
pub fn die_with_parent(cmd: &mut Command) {
    die_with_parent_by(cmd, libc::SIGKILL);
}

/// [`die_with_parent`] with `signal` instead of SIGKILL.
pub fn die_with_parent_by(cmd: &mut Command, signal: libc::c_int) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec and only calls
    // `prctl`, which is async-signal-safe; it allocates nothing and takes no locks.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, signal) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// A running child, killed and reaped on drop; its stderr goes to `log`.
pub struct ChildGuard {
    pub name: String,
    pub log: PathBuf,
    child: Option<Child>,
    /// Interrupted (SIGINT) first, and given this long to stop.
    grace: Option<Duration>,
}

/// How [`ChildGuard::spawn_with`] starts a child.
#[derive(Clone, Copy, Debug, Default)]
pub struct SpawnOptions<'a> {
    /// Its stdout piped to the caller (else discarded).
    pub pipe_stdout: bool,
    /// Append its stderr to the log after this line (else a fresh log).
    pub append_after: Option<&'a str>,
    /// Added to its environment.
    pub env: &'a [(String, String)],
    /// Stopped with SIGINT first, SIGKILL only after this long (and SIGINT
    /// as its parent-death signal): for a child that must stop children of
    /// its own (`roscore` stops the `rosmaster` and `rosout` it started, in
    /// sessions of their own, on SIGINT; a SIGKILL would orphan them).
    pub interrupt_first: Option<Duration>,
}

impl ChildGuard {
    /// Spawns `bin args…` with stdin closed, stdout piped if `pipe_stdout`, stderr to `log`.
    pub fn spawn(
        name: &str,
        bin: &Path,
        args: &[String],
        log: &Path,
        pipe_stdout: bool,
    ) -> Result<ChildGuard, ProcessError> {
        let opts = SpawnOptions {
            pipe_stdout,
            ..SpawnOptions::default()
        };
        Self::spawn_with(name, bin, args, log, &opts)
    }

    /// [`ChildGuard::spawn`] with stderr appended to `log` after a line `note`
    /// (a restarted child keeps the log of its earlier runs).
    pub fn spawn_appending(
        name: &str,
        bin: &Path,
        args: &[String],
        log: &Path,
        note: &str,
    ) -> Result<ChildGuard, ProcessError> {
        let opts = SpawnOptions {
            append_after: Some(note),
            ..SpawnOptions::default()
        };
        Self::spawn_with(name, bin, args, log, &opts)
    }

    /// Spawns `bin args…` with stdin closed and stderr to `log`, as `opts` say.
    pub fn spawn_with(
        name: &str,
        bin: &Path,
        args: &[String],
        log: &Path,
        opts: &SpawnOptions<'_>,
    ) -> Result<ChildGuard, ProcessError> {
        use std::io::Write;
        let write_err = |source| ProcessError::Write {
            path: log.to_path_buf(),
            source,
        };
        let err = match opts.append_after {
            Some(note) => {
                let mut f = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(log)
                    .map_err(write_err)?;
                writeln!(f, "{note}").map_err(write_err)?;
                f
            }
            None => std::fs::File::create(log).map_err(write_err)?,
        };
        let spawn_err = |source| ProcessError::Spawn {
            name: name.into(),
            bin: bin.to_path_buf(),
            source,
        };
        let mut cmd = Command::new(bin);
        let death = match opts.interrupt_first {
            Some(_) => libc::SIGINT,
            None => libc::SIGKILL,
        };
        die_with_parent_by(&mut cmd, death);
        let child = cmd
            .args(args)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()),
            )
            .envs(opts.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(if opts.pipe_stdout {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stderr(err)
            .spawn()
            .map_err(spawn_err)?;
        Ok(ChildGuard {
            name: name.into(),
            log: log.to_path_buf(),
            child: Some(child),
            grace: opts.interrupt_first,
        })
    }

    /// The child's exit status if it has exited.
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// Waits up to `timeout` for the child to exit; kills it after that.
    pub fn wait_or_kill(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if let Some(s) = self.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.kill();
        None
    }

    /// Takes the child's piped stdout.
    pub fn take_stdout(&mut self) -> Option<std::process::ChildStdout> {
        self.child.as_mut().and_then(|c| c.stdout.take())
    }

    /// The last `max` bytes of the child's stderr log.
    pub fn log_tail(&self, max: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let start = text.len().saturating_sub(max);
        let start = (start..text.len())
            .find(|&i| text.is_char_boundary(i))
            .unwrap_or(text.len());
        text.get(start..).unwrap_or_default().to_string()
    }

    /// CPU seconds (user + system) the running child has used so far, from
    /// `/proc/<pid>/stat`; `None` once it was reaped or off Linux.
    pub fn cpu_s(&self) -> Option<f64> {
        let pid = self.child.as_ref()?.id();
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
        let rest = stat.get(stat.rfind(')')? + 2..)?;
        let f: Vec<&str> = rest.split_whitespace().collect();
        let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
        // SAFETY: sysconf only reads a system constant.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        (hz > 0).then(|| ticks as f64 / hz as f64)
    }

    /// Kills (SIGKILL) and reaps the child if it still runs; one spawned
    /// with [`SpawnOptions::interrupt_first`] is interrupted first and given
    /// its grace to stop.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            if c.try_wait().ok().flatten().is_none() {
                if let (Some(grace), Ok(pid)) = (self.grace, libc::pid_t::try_from(c.id())) {
                    // SAFETY: kill(2) only sends a signal to our own child.
                    unsafe { libc::kill(pid, libc::SIGINT) };
                    let until = Instant::now() + grace;
                    while Instant::now() < until && c.try_wait().ok().flatten().is_none() {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
                if c.try_wait().ok().flatten().is_none() {
                    let _ = c.kill();
                }
            }
            let _ = c.wait();
        }
    }
}

/// How one robot's `agent_fw` is started: everything but its config file,
/// which differs between the first boot and a reboot.
#[derive(Clone, Debug)]
pub struct AgentLaunch {
    /// The child's name in errors, e.g. `agent_fw (husky)`.
    pub name: String,
    pub bin: PathBuf,
    /// The pseudo-terminal slave of its radio.
    pub link_port: String,
    /// Its `--robot`: `sim:ADDR` (where the simulator serves its sensors),
    /// `ros1:URL` or `ros2:DOMAIN`.
    pub robot: String,
    pub key: PathBuf,
    pub nv: PathBuf,
    /// Its stderr, over all its boots.
    pub log: PathBuf,
    /// Added to its environment (over ROS: loopback only).
    pub env: Vec<(String, String)>,
}

impl AgentLaunch {
    /// The command line with config file `config`.
    pub fn args(&self, config: &Path) -> Vec<String> {
        vec![
            "--config".to_string(),
            config.display().to_string(),
            "--link".into(),
            format!("serial:{}@{}", self.link_port, super::PTY_BAUD),
            "--robot".into(),
            self.robot.clone(),
            "--key".into(),
            self.key.display().to_string(),
            "--nv".into(),
            self.nv.display().to_string(),
        ]
    }

    /// The first boot: a fresh log.
    pub fn spawn(&self, config: &Path) -> Result<ChildGuard, ProcessError> {
        self.start(config, None)
    }

    /// A later boot: the log is appended to, after the line `note`.
    pub fn respawn(&self, config: &Path, note: &str) -> Result<ChildGuard, ProcessError> {
        self.start(config, Some(note))
    }

    fn start(&self, config: &Path, note: Option<&str>) -> Result<ChildGuard, ProcessError> {
        let opts = SpawnOptions {
            append_after: note,
            env: &self.env,
            ..SpawnOptions::default()
        };
        ChildGuard::spawn_with(&self.name, &self.bin, &self.args(config), &self.log, &opts)
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cargo_built_executable_tells_its_target_dir_and_profile() {
        assert_eq!(
            cargo_layout(Path::new("/w/target/release/hil_sim")),
            Some((PathBuf::from("/w/target"), Some("--release")))
        );
        assert_eq!(
            cargo_layout(Path::new("/w/target/debug/hil_sim")),
            Some((PathBuf::from("/w/target"), None))
        );
        assert_eq!(cargo_layout(Path::new("/usr/local/bin/hil_sim")), None);
        assert_eq!(cargo_layout(Path::new("/w/target/debug/deps/it-123")), None);
    }

    #[test]
    fn a_missing_binary_names_where_it_looked_and_how_to_build_it() {
        let e = find_binary("no_such_outrider_binary", "OUTRIDER_TEST_NEVER_SET")
            .expect_err("not there");
        let msg = e.to_string();
        assert!(msg.contains("no_such_outrider_binary"), "{msg}");
        assert!(
            msg.contains("cargo build -p base_daemon -p agent_fw"),
            "{msg}"
        );
        assert!(msg.contains("OUTRIDER_TEST_NEVER_SET"), "{msg}");
    }

    #[test]
    fn a_restarted_child_appends_to_its_log_after_a_note() {
        let dir = tempfile::tempdir().expect("tempdir");
        let log = dir.path().join("echo.log");
        let sh = Path::new("/bin/sh");
        let args = ["-c".to_string(), "echo run >&2".to_string()];
        let mut g = ChildGuard::spawn("sh", sh, &args, &log, false).expect("spawn");
        assert!(g.wait_or_kill(Duration::from_secs(10)).is_some());
        let mut g =
            ChildGuard::spawn_appending("sh", sh, &args, &log, "--- boot 2").expect("again");
        assert!(g.wait_or_kill(Duration::from_secs(10)).is_some());
        assert_eq!(read(&log), "run\n--- boot 2\nrun\n");
        let mut g = ChildGuard::spawn("sh", sh, &args, &log, false).expect("fresh");
        assert!(g.wait_or_kill(Duration::from_secs(10)).is_some());
        assert_eq!(read(&log), "run\n", "a first boot starts a fresh log");
    }

    fn read(p: &Path) -> String {
        std::fs::read_to_string(p).expect("log")
    }

    #[test]
    fn the_guard_kills_its_child_on_drop() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut g = ChildGuard::spawn(
            "sleep",
            Path::new("/bin/sleep"),
            &["30".to_string()],
            &dir.path().join("sleep.log"),
            false,
        )
        .expect("spawn sleep");
        assert!(g.try_wait().is_none(), "sleep runs");
        let pid = g.child.as_ref().map(Child::id).expect("pid");
        drop(g);
        // Reaped: the pid no longer names our child.
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        assert!(!status.contains("State:\tS"), "still sleeping: {status}");
    }

    #[test]
    fn a_child_to_interrupt_first_gets_sigint_and_its_grace_before_sigkill() {
        let dir = tempfile::tempdir().expect("tempdir");
        let log = dir.path().join("trap.log");
        // Stands in for roscore: on SIGINT it stops what it started, says so, exits.
        let script =
            "sleep 30 & trap 'kill $!; echo interrupted >&2; exit 0' INT; echo ready >&2; wait";
        let opts = SpawnOptions {
            interrupt_first: Some(Duration::from_secs(5)),
            ..SpawnOptions::default()
        };
        let mut g = ChildGuard::spawn_with(
            "trap",
            Path::new("/bin/sh"),
            &["-c".to_string(), script.to_string()],
            &log,
            &opts,
        )
        .expect("spawn sh");
        let until = Instant::now() + Duration::from_secs(10);
        while !std::fs::read_to_string(&log)
            .unwrap_or_default()
            .contains("ready")
        {
            assert!(Instant::now() < until, "the script never got ready");
            std::thread::sleep(Duration::from_millis(10));
        }
        g.kill();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(
            text.contains("interrupted"),
            "not interrupted first: {text:?}"
        );
    }
}

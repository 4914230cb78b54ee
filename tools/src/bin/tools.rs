//! `tools`: install firmware images on robots (`deploy`) and boot them with
//! confirm-or-roll-back (`launch`). See README "Deploying to a robot".
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

use clap::{Parser, Subcommand};
use shared_msgs::files::{self, MAX_IMAGE_FILE};
use tools::deploy::{self, Step, Target, launcher, remote::SshTarget};

#[derive(Parser)]
#[command(
    name = "tools",
    version,
    about = "Outrider operator tools: deploy firmware images and launch them"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Write an image into the robot's inactive slot, verify it there, and flip to it as a trial.
    ///
    /// TARGET is a directory on this machine, or ssh://user@host[:port]/DIR (uses the system ssh
    /// to stream the image and run `tools deploy` on the robot, which must have `tools` installed
    /// and a POSIX login shell). Nothing on the target changes unless the image verifies against
    /// the target's trusted key, target triple and anti-rollback floor.
    Deploy {
        #[arg(long)]
        image: PathBuf,
        #[arg(long)]
        target: String,
        /// Trusted public key: initialises a new target, must match an existing one's.
        #[arg(long)]
        pubkey: Option<PathBuf>,
        /// Target triple a new target records [default: this machine's].
        #[arg(long)]
        triple: Option<String>,
    },
    /// Boot the current slot; confirm a healthy trial, roll back a failing one.
    Launch {
        #[arg(long)]
        target: PathBuf,
        /// Seconds a trial image has to become healthy.
        #[arg(long, default_value_t = 60.0)]
        health_timeout_s: f64,
        /// Failed trial boots before rolling back.
        #[arg(long, default_value_t = 3)]
        max_tries: u32,
        /// Restart the firmware whenever a confirmed image exits (supervisor mode).
        #[arg(long)]
        supervise: bool,
        /// Arguments passed to the firmware after `--config FILE`.
        #[arg(last = true)]
        args: Vec<String>,
    },
    /// Print a target's state (current slot, trial, history).
    Status {
        #[arg(long)]
        target: PathBuf,
    },
    /// Write the shell completions and man pages of every Outrider program into OUT/PROGRAM/.
    ///
    /// Runs `PROGRAM --generate all --out-dir OUT/PROGRAM` for base_daemon, hil_sim, agent_fw,
    /// tools, fwimage and linkdump, as found in --bin-dir (default: this program's directory,
    /// i.e. the same cargo build: run `cargo build` first).
    ShellAssets {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Where the programs are [default: the directory of this `tools`].
        #[arg(long, value_name = "DIR")]
        bin_dir: Option<PathBuf>,
    },
}

fn host_triple() -> String {
    format!(
        "{}-unknown-{}-gnu",
        std::env::consts::ARCH,
        std::env::consts::OS
    )
}

/// Runs `command` with `bytes` on its stdin (the image upload over ssh).
fn upload(mut command: Command, bytes: &[u8]) -> Result<(), String> {
    let program = command.get_program().to_owned();
    let mut child = command
        .stdin(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {program:?}: {e}"))?;
    let written = child.stdin.take().map(|mut stdin| stdin.write_all(bytes));
    let status = child.wait().map_err(|e| format!("{program:?}: {e}"))?;
    if !status.success() {
        return Err(format!(
            "uploading the image with {program:?} failed with {status}"
        ));
    }
    match written {
        Some(Ok(())) => Ok(()),
        Some(Err(e)) => Err(format!("uploading the image with {program:?}: {e}")),
        None => Err(format!("{program:?}: no stdin to upload the image on")),
    }
}

fn run(cli: Cli) -> Result<i32, String> {
    match cli.cmd {
        Cmd::Deploy {
            image,
            target,
            pubkey,
            triple,
        } => {
            if target.starts_with("ssh://") {
                if pubkey.is_some() {
                    return Err("--pubkey with an ssh:// target: provision DIR/trusted.pub on the robot first".into());
                }
                let t = SshTarget::parse(&target)?;
                let bytes =
                    files::read_capped(&image, MAX_IMAGE_FILE).map_err(|e| e.to_string())?;
                upload(t.upload_command(), &bytes)?;
                let mut ssh = t.install_command(None);
                let st = ssh
                    .status()
                    .map_err(|e| format!("cannot run {:?}: {e}", ssh.get_program()))?;
                if !st.success() {
                    return Err(format!("{target}: remote `tools deploy` failed with {st}"));
                }
                return Ok(0);
            }
            let bytes = files::read_capped(&image, MAX_IMAGE_FILE).map_err(|e| e.to_string())?;
            // Power-cut tests stop the process right after a named step.
            let crash_at = std::env::var("OUTRIDER_DEPLOY_CRASH_AFTER")
                .ok()
                .and_then(|s| Step::from_name(&s));
            let t = Target::new(&target);
            let d = deploy::deploy(
                &bytes,
                &t,
                pubkey.as_deref(),
                &triple.unwrap_or_else(host_triple),
                |step| {
                    eprintln!("deploy: {}", step.name());
                    if Some(step) == crash_at {
                        std::process::abort();
                    }
                },
            )
            .map_err(|e| format!("{target}: {e}"))?;
            println!(
                "deployed firmware {} into slot {} of {target} (trial: launch to confirm)",
                d.version,
                d.slot.name()
            );
            Ok(0)
        }
        Cmd::Launch {
            target,
            health_timeout_s,
            max_tries,
            supervise,
            args,
        } => {
            let cfg = launcher::LaunchConfig {
                health_timeout: Duration::from_secs_f64(health_timeout_s.max(0.0)),
                max_tries: max_tries.max(1),
                args,
                restart_confirmed: supervise,
            };
            let t = Target::new(&target);
            let launcher::LaunchOutcome::Exited { slot, status } =
                launcher::launch(&t, &cfg, |m| eprintln!("launch: {m}"))
                    .map_err(|e| format!("{}: {e}", target.display()))?;
            eprintln!("launch: slot {} exited with {status:?}", slot.name());
            Ok(status.unwrap_or(1))
        }
        Cmd::Status { target } => {
            let s = Target::new(&target).load().map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
            Ok(0)
        }
        Cmd::ShellAssets { out, bin_dir } => {
            let bin_dir = match bin_dir {
                Some(d) => d,
                None => std::env::current_exe()
                    .map_err(|e| format!("cannot find this program's directory: {e}"))?
                    .parent()
                    .map(PathBuf::from)
                    .unwrap_or_default(),
            };
            let dirs = outrider_cli::assets::shell_assets(&bin_dir, outrider_cli::PROGRAMS, &out)
                .map_err(|e| e.to_string())?;
            for d in dirs {
                println!("wrote {}", d.display());
            }
            Ok(0)
        }
    }
}

fn main() -> ExitCode {
    let cli = outrider_cli::parse::<Cli>();
    outrider_cli::init_tracing();
    match run(cli) {
        Ok(code) => ExitCode::from(code.clamp(0, 255) as u8),
        Err(e) => {
            eprintln!("tools: {e}");
            ExitCode::FAILURE
        }
    }
}

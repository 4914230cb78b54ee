//! `fwimage`: build, inspect and verify signed Outrider firmware images, and
//! create signing keys. See README "Deploying to a robot".
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use shared_msgs::files::{self, MAX_CONFIG_FILE, MAX_IMAGE_FILE};
use tools::fwimage::{self, BuildInfo, Policy, keys};

#[derive(Parser)]
#[command(
    name = "fwimage",
    version,
    about = "Build, inspect and verify signed Outrider firmware images"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Create an Ed25519 signing key pair (private key written with mode 0600).
    Keygen {
        /// Private key file to create.
        #[arg(long, default_value = "signing.key")]
        key: PathBuf,
        /// Public key file to create.
        #[arg(long, default_value = "signing.pub")]
        pubkey: PathBuf,
    },
    /// Build and sign an image from an agent_fw binary and its agent.toml.
    Build {
        /// The agent_fw executable (e.g. target/release/agent_fw).
        #[arg(long)]
        bin: PathBuf,
        /// The robot's configuration (agent id, vehicle limits, link settings; no key).
        #[arg(long)]
        config: PathBuf,
        /// Private signing key (from `fwimage keygen`).
        #[arg(long)]
        key: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Target triple of the binary [default: this machine's].
        #[arg(long)]
        target: Option<String>,
        /// Firmware version [default: the Cargo version of this build].
        #[arg(long)]
        version: Option<String>,
        /// Anti-rollback counter [default: derived from the version].
        #[arg(long)]
        security_counter: Option<u32>,
        /// Build id [default: `git rev-parse HEAD`, or "unknown"].
        #[arg(long)]
        build_id: Option<String>,
    },
    /// Print an image's header.
    Inspect { image: PathBuf },
    /// Check an image's hash and signature; exits non-zero with the reason on any mismatch.
    Verify {
        #[arg(long)]
        pubkey: PathBuf,
        /// Also require this target triple.
        #[arg(long)]
        target: Option<String>,
        image: PathBuf,
    },
}

fn host_triple() -> String {
    format!(
        "{}-unknown-{}-gnu",
        std::env::consts::ARCH,
        std::env::consts::OS
    )
}

fn git_head() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn now_unix() -> u64 {
    if let Some(t) = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        return t;
    }
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Reads an image or a binary, bounded by the image size limit.
fn read(path: &Path) -> Result<Vec<u8>, String> {
    files::read_capped(path, MAX_IMAGE_FILE).map_err(|e| e.to_string())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.cmd {
        Cmd::Keygen { key, pubkey } => {
            let pk = keys::keygen(&key, &pubkey).map_err(|e| e.to_string())?;
            println!(
                "wrote {} (private, 0600) and {} (public {})",
                key.display(),
                pubkey.display(),
                hex::encode(pk.to_bytes())
            );
        }
        Cmd::Build {
            bin,
            config,
            key,
            out,
            target,
            version,
            security_counter,
            build_id,
        } => {
            let payload = read(&bin)?;
            let config_text =
                files::read_text_capped(&config, MAX_CONFIG_FILE).map_err(|e| e.to_string())?;
            let sk = keys::read_signing_key(&key).map_err(|e| e.to_string())?;
            let info = BuildInfo {
                firmware_version: version.unwrap_or_else(|| env!("CARGO_PKG_VERSION").to_string()),
                security_counter,
                target: target.unwrap_or_else(host_triple),
                build_id: build_id.unwrap_or_else(git_head),
                created_unix: now_unix(),
                config: config_text,
            };
            let image = fwimage::build(&payload, &info, &sk)
                .map_err(|e| format!("{}: {e}", config.display()))?;
            tools::deploy::target::write_atomic(&out, &image, 0o644).map_err(|e| e.to_string())?;
            println!(
                "wrote {} ({} bytes, firmware {} for {})",
                out.display(),
                image.len(),
                info.firmware_version,
                info.target
            );
        }
        Cmd::Inspect { image } => {
            let parsed = fwimage::Image::parse(&read(&image)?)
                .map_err(|e| format!("{}: {e}", image.display()))?;
            println!("{}", fwimage::describe(&parsed.header));
        }
        Cmd::Verify {
            pubkey,
            target,
            image,
        } => {
            let pk = keys::read_public_key(&pubkey).map_err(|e| e.to_string())?;
            let policy = Policy {
                target,
                ..Policy::default()
            };
            let v = fwimage::verify(&read(&image)?, &pk, &policy)
                .map_err(|e| format!("{}: {e}", image.display()))?;
            println!(
                "{}: OK (firmware {}, target {}, sha256 {})",
                image.display(),
                v.header.firmware_version,
                v.header.target,
                v.header.payload_sha256
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = outrider_cli::parse::<Cli>();
    outrider_cli::init_tracing();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fwimage: {e}");
            ExitCode::FAILURE
        }
    }
}

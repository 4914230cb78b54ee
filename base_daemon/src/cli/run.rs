//! `base_daemon run`: a mission over real serial/UDP links (see
//! [`crate::runtime`]). Prints status lines while running and the Table-I
//! summary at the end.
//!
//! The mission's loader warnings (`base_core::load::Warning`) are logged once
//! at start; with `--strict` any of them is a setup error.
//!
//! Exit status: 0 the mission completed, 1 a setup error (named), 2 a usage
//! error (e.g. a numeric flag outside its range, see the constants below), 3
//! the operator aborted, 4 the planner failed.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use crate::runtime::{self, LinkSpec, OPERATOR_HELP, RunConfig};
use base_core::coordinator::{CoordinatorConfig, MissionOutcome};
use base_core::load::bounds::{FloatRange, float_flag};
use base_core::monitor::{MissionMap, MonitorSink};
use base_core::speeds::SpeedModel;
use base_core::speeds::profile::SpeedProfile;
use base_recorder::McapRecorder;

/// Valid `--link-timeout-s`, seconds (a day at most).
pub const LINK_TIMEOUT_S: FloatRange = FloatRange::closed(0.0, 86_400.0);
/// Valid `--abandon-after-s`, seconds (0: never; a week at most).
pub const ABANDON_AFTER_S: FloatRange = FloatRange::closed(0.0, 604_800.0);
/// Valid `--status-interval-s`, seconds (0: only on `status`; a day at most).
pub const STATUS_INTERVAL_S: FloatRange = FloatRange::closed(0.0, 86_400.0);

/// The text after the options in `--help`: links, keys, journal, operator commands.
fn after_help() -> String {
    format!(
        "\
Links: one --link per agent of the mission, AGENT=serial:DEVICE[@BAUD] (default 115200)
or AGENT=udp:BIND_ADDR:PORT[,PEER_ADDR:PORT] (without a peer, replies go to the source of
the latest datagram). Keys: KEY_DIR/AGENT.key, 64 hex characters or 32 raw bytes (a pre-shared\n256-bit key), readable by its owner only (chmod 600).

Journal: with --journal FILE every plan, command, accepted result and operator command (a
report only if it changed the belief) is fsync'd before it is acted on; restarting with the
same FILE resumes the mission (same belief, same command ids). A last record cut short by a
crash is dropped (logged with its offset and size). A damaged record (checksum mismatch)
stops the start with an error naming the file and the byte offset, and the file is left as
it is; --journal-truncate-corrupt instead drops that record and everything after it
(logged) and resumes from the records before it.
Logs: RUST_LOG (default info), on stderr.

Recording: --record FILE.mcap writes the mission as MCAP, which Foxglove and Lichtblick open
as it is (robots on the map and as poses, the graph and the belief, plans, sense results,
the log, link and planner figures). A chunk is written at least every second, so a killed
daemon leaves a file readable up to its last second. An existing FILE is first renamed to
FILE's stem with .1 (.2, ...) before its extension, so a restart keeps the recording up to
the crash; `base_daemon journal export` makes the whole mission from its journal.

{OPERATOR_HELP}

Console: --console ADDR serves the live web console (map, team, planner, events; stop,
resume, abort, edge reports) at http://ADDR/, e.g. --console 127.0.0.1:8080. On a loopback
address it needs no token; on any other address it refuses to start without
--console-token FILE, a TOML file readable by its owner only (chmod 600) with
`read = \"TOKEN\"` (may watch) and/or `command = \"TOKEN\"` (may also command); open
http://ADDR/?token=TOKEN. Console commands go through the same path as the control socket.

Exit status: 0 completed, 1 setup error (with --strict: also a warning loading the mission),
3 aborted, 4 planner failed."
    )
}

#[derive(clap::Args, Debug)]
#[command(after_help = after_help())]
pub struct Args {
    /// Mission file (.toml).
    #[arg(long)]
    pub mission: PathBuf,
    /// `AGENT=serial:DEVICE[@BAUD]` or `AGENT=udp:BIND[,PEER]`; one per agent.
    #[arg(long = "link", required = true, value_name = "AGENT=TRANSPORT")]
    pub links: Vec<LinkSpec>,
    /// Directory holding AGENT.key files.
    #[arg(long, default_value = "keys")]
    pub key_dir: PathBuf,
    /// Journal file (created if missing; resumed if it holds a mission).
    #[arg(long)]
    pub journal: Option<PathBuf>,
    /// On a damaged journal record, drop it and everything after it (logged)
    /// and resume from the records before it, instead of refusing to start.
    #[arg(long, requires = "journal")]
    pub journal_truncate_corrupt: bool,
    /// Create a Unix control socket here for operator commands.
    #[arg(long)]
    pub control: Option<PathBuf>,
    /// Where the base's boot counter lives (default: the key directory).
    #[arg(long)]
    pub state_dir: Option<PathBuf>,
    /// Planner overriding the mission's (collab, baseline, exact).
    #[arg(long)]
    pub planner: Option<String>,
    /// Speeds the team is planned with: `learned` (each agent's effective
    /// speed, learned from its results, starting from the mission's) or
    /// `nominal` (the mission's `speed_mps` throughout).
    #[arg(long, default_value = "learned")]
    pub speeds: SpeedModel,
    /// Speed profile: each robot's effective speed learned by earlier
    /// missions, read as the priors of this one (a missing file is empty) and
    /// written back, updated, when the mission ends.
    #[arg(long, value_name = "FILE.toml")]
    pub speed_profile: Option<PathBuf>,
    /// Seconds a lost agent is waited for before the others are replanned without it.
    #[arg(long, default_value_t = 20.0, value_parser = float_flag(LINK_TIMEOUT_S))]
    pub link_timeout_s: f64,
    /// Seconds a lost agent may stay lost before it is given up (0: never).
    #[arg(long, default_value_t = 600.0, value_parser = float_flag(ABANDON_AFTER_S))]
    pub abandon_after_s: f64,
    /// Seconds between status lines (0: only on `status`).
    #[arg(long, default_value_t = 5.0, value_parser = float_flag(STATUS_INTERVAL_S))]
    pub status_interval_s: f64,
    /// Do not read operator commands from stdin.
    #[arg(long)]
    pub no_stdin: bool,
    /// Serve the live web console on this address (alone: 127.0.0.1:8080).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    pub console: Option<SocketAddr>,
    /// The console's tokens (TOML: `read = "..."` and/or `command = "..."`);
    /// required when --console is not a loopback address.
    #[arg(long, value_name = "FILE", requires = "console")]
    pub console_token: Option<PathBuf>,
    /// Record the mission as MCAP (Foxglove / Lichtblick) in this file.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Refuse to start when loading the mission gives any warning (an ignored
    /// feature or property, a parallel edge, a snapped polyline end).
    #[arg(long)]
    pub strict: bool,
}

/// Moves an existing recording at `path` aside (to `STEM.1.EXT`, or the
/// next free number), so a daemon restarted after a crash with the same
/// arguments keeps the recording up to the crash.
fn keep_previous(path: &Path) -> Result<(), String> {
    if !path.exists() {
        return Ok(());
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
    let aside = (1..10_000)
        .map(|n| path.with_file_name(format!("{stem}.{n}{ext}")))
        .find(|p| !p.exists())
        .ok_or_else(|| {
            format!(
                "recording {}: no free name to keep the old one",
                path.display()
            )
        })?;
    std::fs::rename(path, &aside).map_err(|e| {
        format!(
            "recording {}: cannot move the existing file to {}: {e}",
            path.display(),
            aside.display()
        )
    })?;
    tracing::info!(old = %aside.display(), "the previous recording was kept");
    Ok(())
}

fn secs(s: f64) -> Option<Duration> {
    Duration::try_from_secs_f64(s).ok().filter(|d| !d.is_zero())
}

fn millis(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

pub fn main(args: Args) -> ExitCode {
    let console = match args
        .console
        .map(|addr| base_console::ConsoleConfig::new(addr, args.console_token.as_deref()))
        .transpose()
    {
        Ok(c) => c,
        Err(e) => {
            eprintln!("base_daemon run: {e}");
            return ExitCode::from(1);
        }
    };
    let mission = match base_core::load::load_any_checked(&args.mission) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("base_daemon run: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = base_core::load::report_warnings(&mission.warnings, args.strict) {
        eprintln!("base_daemon run: {e}");
        return ExitCode::from(1);
    }
    let profile = match args
        .speed_profile
        .as_deref()
        .map(|p| SpeedProfile::open_for(p, &mission.value))
        .transpose()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("base_daemon run: {e}");
            return ExitCode::from(1);
        }
    };
    let mut sinks: Vec<Box<dyn MonitorSink + Send>> = Vec::new();
    if let Some(path) = &args.record {
        let recorder = keep_previous(path).and_then(|()| {
            McapRecorder::create(path, &MissionMap::new(&mission.value)).map_err(|e| e.to_string())
        });
        match recorder {
            Ok(r) => sinks.push(Box::new(r)),
            Err(e) => {
                eprintln!("base_daemon run: {e}");
                return ExitCode::from(1);
            }
        }
    }
    let cfg = RunConfig {
        mission: args.mission,
        links: args.links,
        key_dir: args.key_dir,
        journal: args.journal,
        journal_truncate_corrupt: args.journal_truncate_corrupt,
        control: args.control,
        state_dir: args.state_dir,
        planner: args.planner,
        coordinator: CoordinatorConfig {
            link_timeout_ms: secs(args.link_timeout_s).map_or(0, millis),
            abandon_after_ms: secs(args.abandon_after_s).map(millis),
            speeds: args.speeds,
            speed_priors: profile.as_ref().map_or_else(Vec::new, |p| p.1.clone()),
            ..CoordinatorConfig::default()
        },
        status_interval: secs(args.status_interval_s),
        stdin: !args.no_stdin,
        console,
        sinks,
    };
    match runtime::run_blocking(cfg) {
        Ok(summary) => {
            print!("{summary}");
            if let (Some((mut p, _)), Some(path)) = (profile, &args.speed_profile) {
                let agents = summary.agents.iter().map(|a| (a.name.as_str(), &a.speed));
                match p.learn_all_and_save(path, agents) {
                    Ok(()) => println!("speed profile updated: {}", path.display()),
                    Err(e) => eprintln!("base_daemon run: warning: {e}"),
                }
            }
            match summary.outcome {
                MissionOutcome::Completed => ExitCode::SUCCESS,
                MissionOutcome::Aborted => ExitCode::from(3),
                MissionOutcome::PlannerFailed(_) => ExitCode::from(4),
            }
        }
        Err(e) => {
            eprintln!("base_daemon run: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_existing_recording_is_kept_under_the_next_free_number() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mission.mcap");
        keep_previous(&path).unwrap();
        std::fs::write(&path, b"first").unwrap();
        keep_previous(&path).unwrap();
        std::fs::write(&path, b"second").unwrap();
        keep_previous(&path).unwrap();
        assert!(!path.exists());
        assert_eq!(
            std::fs::read(dir.path().join("mission.1.mcap")).unwrap(),
            b"first"
        );
        assert_eq!(
            std::fs::read(dir.path().join("mission.2.mcap")).unwrap(),
            b"second"
        );
    }
}

//! `base_daemon journal …`: tools for a mission's journal after the fact.
//! `journal export JOURNAL --mission MISSION --mcap OUT` writes it as an MCAP
//! recording (`base_recorder::export`: the same channels as `run --record`,
//! robots placed at their nodes as results arrive); `--geojson FILE` (with
//! or instead of `--mcap`) as a GIS export (`base_recorder::geojson`, on the
//! same replay). The journal is only read: it is never truncated or repaired
//! here, whatever it holds.
//!
//! Exit status: 0 exported (a torn last record, as a crash leaves it, is
//! dropped with a warning); 1 nothing exported (the mission does not load,
//! the journal cannot be read or is another mission's, the output cannot be
//! written); 2 usage; 3 the journal is damaged: the records before the
//! damage were exported and the error names the first bad record.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use base_core::journal::{CorruptPolicy, MAX_FILE_LEN, Recovered, Tail, recover_with};
use shared_msgs::files::read_capped;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(clap::Subcommand, Debug)]
pub enum Cmd {
    /// Convert a journal to an MCAP recording (Foxglove / Lichtblick) and/or
    /// GeoJSON (QGIS, geojson.io).
    #[command(after_help = "\
The journal holds decisions, not telemetry: each robot is shown at its last known node
(moving when a result names a new one); plans, commands, interrupts, results and their
sense observations, operator commands and finishes go to the channels `run --record`
writes, at the times the journal gives. The journal is only read.

--geojson writes one RFC 7946 FeatureCollection (WGS84 [lon, lat]), each feature with a
`kind`: `edge` (final belief: state, source prior/robot/operator, p_blocked), `node`,
`route` (the driven node sequence along the edges, arrival_s, makespan_s), `track`,
`wait`, `sense` (at the probe point, result open/blocked). Without telemetry a track runs
node to node at the results' times (`source` says so). Times: `*_s` are seconds from
the journal's first record; `coordTimes`, `start`, `time` are ISO-8601 UTC.

Exit status: 0 exported, 1 nothing exported (error named), 3 the journal is damaged:
the records before the damage were exported.")]
    Export(ExportArgs),
}

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// The journal (`base_daemon run --journal`).
    pub journal: PathBuf,
    /// The mission the journal belongs to (.toml or .graph).
    #[arg(long)]
    pub mission: PathBuf,
    /// The recording to write (replaced if it exists).
    #[arg(long, value_name = "OUT.mcap", required_unless_present = "geojson")]
    pub mcap: Option<PathBuf>,
    /// The GIS export to write (GeoJSON, replaced atomically if it exists).
    #[arg(long, value_name = "FILE.geojson")]
    pub geojson: Option<PathBuf>,
}

/// Why an export did not happen, or happened only in part.
#[derive(Debug, thiserror::Error)]
pub enum JournalCliError {
    #[error("{0}")]
    Mission(#[from] base_core::load::LoadError),
    #[error("journal {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: shared_msgs::files::FileError,
    },
    #[error(transparent)]
    Journal(#[from] base_core::journal::JournalError),
    #[error("journal {}: {source}", path.display())]
    Export {
        path: PathBuf,
        source: base_recorder::ExportError,
    },
    /// Some records were exported, then the journal is damaged.
    #[error(
        "journal {} is damaged at record {record} (byte offset {offset}): {why}. The {exported} \
         records before it were exported to {out}; the rest of the journal was not read",
        journal.display()
    )]
    Damaged {
        journal: PathBuf,
        /// The outputs written, in words.
        out: String,
        record: usize,
        offset: u64,
        why: String,
        exported: usize,
    },
}

impl JournalCliError {
    /// The exit status: 3 if something was exported, else 1.
    pub fn exit_code(&self) -> u8 {
        match self {
            JournalCliError::Damaged { .. } => 3,
            JournalCliError::Export { source, .. } if source.exported() > 0 => 3,
            _ => 1,
        }
    }
}

pub fn main(args: Args) -> ExitCode {
    match args.cmd {
        Cmd::Export(a) => match export(&a) {
            Ok(text) => {
                println!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("base_daemon journal export: {e}");
                ExitCode::from(e.exit_code())
            }
        },
    }
}

/// Reads the journal without changing it; a damaged record ends it.
fn read_journal(path: &Path) -> Result<Recovered, JournalCliError> {
    let bytes = read_capped(path, MAX_FILE_LEN).map_err(|source| JournalCliError::Read {
        path: path.into(),
        source,
    })?;
    Ok(recover_with(path, &bytes, CorruptPolicy::Truncate)?)
}

/// Runs `journal export`; the line to print on success.
pub fn export(a: &ExportArgs) -> Result<String, JournalCliError> {
    let (mission, vehicles) = load_mission(&a.mission)?;
    let rec = read_journal(&a.journal)?;
    let outs = base_recorder::Outputs {
        mcap: a.mcap.as_deref(),
        geojson: a.geojson.as_deref(),
        vehicles: &vehicles,
    };
    let done = base_recorder::export_to(&mission, &rec.records, &outs).map_err(|source| {
        JournalCliError::Export {
            path: a.journal.clone(),
            source,
        }
    })?;
    match rec.tail {
        Tail::CorruptDropped { offset, why, .. } => Err(JournalCliError::Damaged {
            journal: a.journal.clone(),
            out: outputs(a, false).join(" and "),
            record: rec.records.len() + 1,
            offset,
            why,
            exported: done.records,
        }),
        Tail::Torn {
            offset,
            bytes,
            what,
        } => {
            eprintln!(
                "base_daemon journal export: warning: journal {}: the last record was cut short \
                 by a crash ({what}; {bytes} bytes at offset {offset}) and is not exported",
                a.journal.display()
            );
            Ok(summary(a, done.records))
        }
        Tail::Clean => Ok(summary(a, done.records)),
    }
}

/// The mission and, for a mission file, each robot's vehicle class.
fn load_mission(
    path: &Path,
) -> Result<(base_core::graph::Mission, Vec<shared_msgs::VehicleClass>), JournalCliError> {
    // The journal is what it is: its mission's warnings are only logged.
    if path.extension().is_some_and(|e| e == "toml") {
        let full = base_core::load::load_mission_full(path)?;
        let _ = base_core::load::report_warnings(&full.warnings, false);
        return Ok((full.mission, full.vehicles));
    }
    let loaded = base_core::load::load_any_checked(path)?;
    let _ = base_core::load::report_warnings(&loaded.warnings, false);
    Ok((loaded.value, Vec::new()))
}

/// The outputs asked for (with their sizes once written, if `sized`).
fn outputs(a: &ExportArgs, sized: bool) -> Vec<String> {
    [&a.mcap, &a.geojson]
        .into_iter()
        .flatten()
        .map(|p| match std::fs::metadata(p) {
            Ok(m) if sized => format!("{} ({} bytes)", p.display(), m.len()),
            _ => p.display().to_string(),
        })
        .collect()
}

fn summary(a: &ExportArgs, records: usize) -> String {
    format!(
        "exported {records} records of {} to {}",
        a.journal.display(),
        outputs(a, true).join(" and ")
    )
}

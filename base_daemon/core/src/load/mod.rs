//! Loading graphs and missions from files (DESIGN.md, "File contracts").
//!
//! - [`ctp`]: the standard CTP benchmark format → a one-agent mission.
//! - [`geojson`]: the RFC 7946 navigation graph.
//! - [`mission`]: the mission TOML (graph path, agents, planner settings).
//! - [`bounds`]: the valid ranges of numbers and the error naming one outside.
//! - [`warning`]: what a loader accepted but ignored or changed.
//!
//! Every function returns a [`LoadError`] naming the file and the line or
//! feature at fault; none panics on any input. The `*_checked` functions (and
//! [`LoadedMission::warnings`]) also return the [`Warning`]s, which name the
//! file and the place the same way. Files are read through
//! `shared_msgs::files` with a size cap per kind (mission, graph), and every
//! number is checked against its documented range before anything is sized
//! from it.

pub mod bounds;
pub mod ctp;
pub mod error;
pub mod geojson;
pub mod mission;
pub mod warning;

use std::path::Path;

pub use self::ctp::{load_ctp, load_ctp_checked, parse_ctp, parse_ctp_checked};
pub use self::error::{LoadError, Location, Problem};
pub use self::geojson::{load_geojson, load_geojson_checked, parse_geojson, parse_geojson_checked};
pub use self::mission::{
    LoadedMission, load_mission, load_mission_checked, load_mission_full, parse_mission,
    parse_mission_full,
};
pub use self::warning::{Loaded, StrictError, Warning, WarningKind, report_warnings};

use crate::graph::Mission;

/// Most nodes a graph may have (`NodeId` is a `u16`).
pub const MAX_NODES: usize = u16::MAX as usize;
/// Most edges a graph may have (`EdgeId` is a `u16`).
pub const MAX_EDGES: usize = u16::MAX as usize;
/// Valid edge lengths (GeoJSON `length_m`, CTP `cost`), metres: 10 000 km at most,
/// so that sums over routes stay finite and meaningful.
pub const EDGE_LENGTH_M: bounds::FloatRange = bounds::FloatRange::above(0.0, 1.0e7);
/// Valid GeoJSON `p_blocked` (an edge blocked for sure is not an edge).
pub const P_BLOCKED: bounds::FloatRange = bounds::FloatRange::below(0.0, 1.0);
/// Valid CTP `p_open`.
pub const P_OPEN: bounds::FloatRange = bounds::FloatRange::above(0.0, 1.0);

/// Loads a mission by extension: `.toml` mission, `.graph` CTP benchmark.
pub fn load_any(path: &Path) -> Result<Mission, LoadError> {
    load_any_checked(path).map(|l| l.value)
}

/// [`load_any`] plus the warnings of the files read.
pub fn load_any_checked(path: &Path) -> Result<Loaded<Mission>, LoadError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("graph") => load_ctp_checked(path),
        Some("toml") => load_mission_checked(path),
        _ => Err(LoadError::invalid(
            &path.display().to_string(),
            Location::File,
            Problem::Other(
                "unsupported file type (expected a .toml mission or a .graph CTP file)".into(),
            ),
        )),
    }
}

/// Reads a whole file as UTF-8 text, refusing one larger than `cap` bytes.
pub(crate) fn read_text(path: &Path, cap: u64) -> Result<String, LoadError> {
    shared_msgs::files::read_text_capped(path, cap).map_err(LoadError::file)
}

/// The file stem of `origin` (the mission name of a file), or `origin` itself.
pub(crate) fn file_stem(origin: &str) -> String {
    Path::new(origin)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(origin)
        .to_string()
}

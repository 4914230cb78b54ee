//! Loading graphs and missions from files (DESIGN.md, "File contracts").
//!
//! - [`ctp`]: the standard CTP benchmark format → a one-agent mission.
//! - [`geojson`]: the RFC 7946 navigation graph.
//! - [`mission`]: the mission TOML (graph path, agents, planner settings).
//!
//! Every function returns a [`LoadError`] naming the file and the line or
//! feature at fault; none panics on any input.

pub mod ctp;
pub mod error;
pub mod geojson;
pub mod mission;

use std::path::Path;

pub use self::ctp::{load_ctp, parse_ctp};
pub use self::error::{LoadError, Location, Problem};
pub use self::geojson::{load_geojson, parse_geojson};
pub use self::mission::{
    LoadedMission, Vehicle, load_mission, load_mission_full, parse_mission, parse_mission_full,
};

use crate::graph::Mission;

/// Most nodes a graph may have (`NodeId` is a `u16`).
pub const MAX_NODES: usize = u16::MAX as usize;
/// Most edges a graph may have (`EdgeId` is a `u16`).
pub const MAX_EDGES: usize = u16::MAX as usize;

/// Loads a mission by extension: `.toml` mission, `.graph` CTP benchmark.
pub fn load_any(path: &Path) -> Result<Mission, LoadError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("graph") => load_ctp(path),
        Some("toml") => load_mission(path),
        _ => Err(LoadError::invalid(
            &path.display().to_string(),
            Location::File,
            Problem::Other(
                "unsupported file type (expected a .toml mission or a .graph CTP file)".into(),
            ),
        )),
    }
}

/// Reads a whole file as UTF-8 text.
pub(crate) fn read_text(path: &Path) -> Result<String, LoadError> {
    std::fs::read_to_string(path).map_err(|e| LoadError::io(path, e))
}

/// The file stem of `origin` (the mission name of a file), or `origin` itself.
pub(crate) fn file_stem(origin: &str) -> String {
    Path::new(origin)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(origin)
        .to_string()
}

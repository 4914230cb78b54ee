//! Outrider mission recordings: the operator's model of a mission
//! (`base_core::monitor`) written as MCAP that Foxglove and Lichtblick open
//! without configuration (JSON messages, `jsonschema` schemas under
//! Foxglove's well-known names). Used by `base_daemon run --record`,
//! `base_daemon journal export` and `hil_sim run|demo --record`.
//!
//! A crate of its own rather than a module of `base_core`: `base_core` is
//! sans-IO and holds the decisions (the fuzz targets and planners build it),
//! while a recorder owns a file; and the `mcap` crate (with its binrw,
//! bimap, crc32fast, …) stays out of everything that only plans. It has no
//! tokio either, so the lockstep simulator uses it as the daemon does.
//!
//! Channels (`NAME`: each robot of the mission):
//!
//! | topic | schema | when |
//! | --- | --- | --- |
//! | `/robots/NAME/fix` | `foxglove.LocationFix` | each update with a pose (WGS84) |
//! | `/robots/NAME/pose` | `foxglove.PoseInFrame` | the same, frame `map` (ENU, REP 103) |
//! | `/map/graph` | `foxglove.GeoJSON` | once, at the start: nodes, edges with `p_blocked` |
//! | `/map/belief` | `foxglove.GeoJSON` | at the start and on every belief change |
//! | `/plan` | `outrider.Plan` | each plan: epoch, expected makespan, one action per robot |
//! | `/sense` | `outrider.Sense` | each edge observation in a result |
//! | `/log` | `foxglove.Log` | each log line of the monitor, `name` `base` |
//! | `/links/NAME` | `outrider.LinkStats` | each update, for drivers with link sessions |
//! | `/planner` | `outrider.Planner` | each decision: decision time, expected makespan |
//!
//! Every message's log and publish time is the driver's `now` (ms → ns),
//! monotonic per channel, and so is the `timestamp` in its payload.
//!
//! - [`recorder`]: [`McapRecorder`], the [`base_core::monitor::MonitorSink`].
//! - [`export`]: a journal after the fact, through the coordinator's replay.
//! - [`geojson`]: the GIS export (RFC 7946 GeoJSON for QGIS and geojson.io):
//!   [`GeoJsonSink`], on the same feed as the recorder.
//! - [`schema`]: the JSON Schemas and their names.
//! - [`message`]: the payloads and the map's GeoJSON.
//! - [`peer`]: test support, the official Python reader as a peer.

pub mod export;
pub mod geojson;
pub mod message;
pub mod peer;
pub mod recorder;
pub mod schema;
#[cfg(test)]
mod testkit;

pub use export::{ExportError, Exported, Outputs, export, export_to};
pub use geojson::{GeoJsonError, GeoJsonSink, GisExport};
pub use recorder::{CHUNK_BYTES, CHUNK_PERIOD_MS, McapRecorder, RecordError, SYNC_PERIOD_MS};

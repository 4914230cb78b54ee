//! `hil_sim run|demo --export-geojson FILE`: each lockstep run as a GIS
//! export (`base_recorder::geojson`). A collecting `GeoJsonSink` on the run's
//! monitor feed gathers what the operator saw (sense results, the final
//! belief and who settled each edge); after the run its tracks, waits and
//! routes are replaced by the simulator's ground truth from the report (the
//! true positions every `TRACE_PERIOD_MS`, the true wait spans, the nodes the
//! firmware reached), which is better than the monitor's thinned telemetry
//! of estimated poses. Every feature carries the run's `planner`; with
//! several planners (`demo`) the first run goes to FILE and each other one
//! to `FILE-<planner>.geojson` (as `--record` names its recordings). A sink
//! never changes the run: `report.json` is the same with or without it.

use std::path::{Path, PathBuf};

use base_recorder::geojson::{self, Collected, GeoJsonError, GisExport, RouteLine, TimedPoint};
use base_recorder::geojson::{GeoJsonSink, WaitMark};

use crate::demo::{self, DemoReport};
use crate::lockstep::{RunReport, RunSettings};
use crate::setup::Setup;

/// What the tracks of a simulator export are.
pub const TRUTH_TRACKS: &str = "ground truth (simulator)";

/// The exports of one `hil_sim` invocation, one per planner's run.
pub struct GisExports {
    file: PathBuf,
    runs: Vec<(PathBuf, Collected)>,
}

impl GisExports {
    pub fn new(file: &Path) -> Self {
        GisExports {
            file: file.to_path_buf(),
            runs: Vec::new(),
        }
    }

    /// Adds the collecting sink of the `index`-th planner's run.
    pub fn attach(&mut self, setup: &Setup, index: usize, planner: &str, s: &mut RunSettings) {
        let m = &setup.loaded.mission;
        let (sink, handle) = GeoJsonSink::collecting(m, &setup.loaded.vehicles, false);
        s.sinks.push(Box::new(
            sink.with_planner(planner).with_track_source(TRUTH_TRACKS),
        ));
        self.runs
            .push((demo::recording_path(&self.file, index, planner), handle));
    }

    /// Writes each run's export with its ground truth; the files written.
    /// A run whose sink handed nothing over (it failed) is skipped.
    pub fn write(&self, setup: &Setup, report: &DemoReport) -> Result<Vec<PathBuf>, GeoJsonError> {
        let mut written = Vec::new();
        for ((path, handle), run) in self.runs.iter().zip(&report.runs) {
            let Some(mut e) = handle.take() else { continue };
            with_ground_truth(&mut e, setup, run);
            geojson::write(path, &e)?;
            written.push(path.clone());
        }
        Ok(written)
    }
}

/// Replaces the export's tracks, waits and routes by the run's ground truth.
pub fn with_ground_truth(e: &mut GisExport, setup: &Setup, run: &RunReport) {
    let g = setup.graph();
    e.track_source = TRUTH_TRACKS.to_string();
    e.tracks = run
        .agents
        .iter()
        .map(|a| {
            let mut track: Vec<TimedPoint> = Vec::with_capacity(a.trajectory.len());
            // The report starts with the start pose and the sample at 0: one vertex per time.
            for p in &a.trajectory {
                if track.last().is_none_or(|q| p.t_s > q.t_s) {
                    track.push(TimedPoint {
                        t_s: p.t_s,
                        enu: p.enu,
                    });
                }
            }
            track
        })
        .collect();
    e.waits = run
        .agents
        .iter()
        .enumerate()
        .flat_map(|(i, a)| {
            a.waits.iter().map(move |w| WaitMark {
                robot: i,
                start_s: w.start_s,
                duration_s: w.duration_s,
                enu: w.at,
            })
        })
        .collect();
    let finishes: Vec<Option<String>> = e.routes.iter().map(|r| r.finish.clone()).collect();
    e.routes = run
        .agents
        .iter()
        .zip(finishes.into_iter().chain(std::iter::repeat(None)))
        .map(|(a, finish)| RouteLine {
            nodes: a
                .route
                .iter()
                .filter_map(|n| g.node_by_name(n))
                .map(|n| n.0)
                .collect(),
            arrival_s: a.finished_at_s,
            finish,
        })
        .collect();
    e.makespan_s = run.makespan_s;
}

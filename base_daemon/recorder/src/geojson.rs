//! GIS export: a mission as one RFC 7946 GeoJSON `FeatureCollection` (WGS84
//! `[lon, lat]`, at most 7 decimals, no `crs` member) that QGIS, geojson.io
//! and any other GIS tool open as it is. It exists because an MCAP recording
//! needs Foxglove to be looked at: a mission's tracks, waits, sense results,
//! final belief and routes belong on a map beside other field data, and
//! GeoJSON is what every GIS reads.
//!
//! Two parts:
//!
//! - [`GisExport`], the data of one export (in the mission's ENU frame and
//!   mission seconds), and [`write`] / [`feature_collection`], which turn it
//!   into features. A driver with better data than the operator's model
//!   (the simulator's ground truth) fills it or replaces parts of it.
//! - [`GeoJsonSink`], a [`MonitorSink`]: it gathers a [`GisExport`] from the
//!   monitor's snapshots and events (so it serves a live driver and a
//!   journal's replay alike) and, when the feed finishes, writes the file or
//!   hands the export to its [`Collected`] handle.
//!
//! Features (every one has `kind`, and `planner` when the export names one):
//!
//! | `kind` | geometry | properties |
//! | --- | --- | --- |
//! | `edge` | LineString of the edge | `edge` (`A-B`), `index`, `from`, `to`, `length_m`, `p_blocked` (prior), `state` (final: `unknown`/`open`/`blocked`), `source` (`prior`/`robot`/`operator`), `settled_by`, `settled_s` |
//! | `node` | Point | `name`, `index` |
//! | `route` | LineString along the edges driven | `robot`, `vehicle`, `nodes` (names), `finish`, `arrival_s`, `makespan_s` |
//! | `track` | LineString of positions | `robot`, `vehicle`, `source`, `times_s` (one per vertex), `coordTimes` (ISO-8601 per vertex, Unix clocks only), `start_s`, `end_s` |
//! | `wait` | Point where it waited | `robot`, `vehicle`, `start_s`, `duration_s`, `start` (ISO-8601, Unix clocks only) |
//! | `sense` | Point: the probe point ([`SENSE_REACH_M`] along the edge from the robot's node), else the edge's midpoint | `robot`, `edge`, `edge_index`, `result` (`open`/`blocked`), `t_s`, `time` (ISO-8601, Unix clocks only), `at` (`probe`/`midpoint`) |
//!
//! Times: every `*_s` is mission seconds, from the export's first instant
//! (the simulator's clock starts at 0; a journal's at its first record).
//! `times_s` is the per-vertex array QGIS can turn into a temporal layer
//! with an expression; `coordTimes` is the per-vertex ISO-8601 array that
//! togeojson (GPX/KML → GeoJSON) writes and geojson.io users know. It is
//! written only when the driver's clock is the Unix epoch
//! ([`GisExport::unix_origin_ms`]: the daemon and its journals), since a
//! simulated clock has no date. A track or route with fewer than two points
//! (a robot that never moved) has no line.
//!
//! The file is written atomically (a temporary file beside it, synced, then
//! renamed over it): a reader never sees half a file.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use base_core::coordinator::to_wire::SENSE_REACH_M;
use base_core::graph::Mission;
use base_core::monitor::{
    EdgeView, MissionMap, Monitor, MonitorEvent, MonitorSink, Snapshot, TRACK_STEP_M,
};
use geojson::{Feature, FeatureCollection, Geometry, JsonObject, JsonValue};
use serde_json::json;
use shared_msgs::geo::LocalFrame;
use shared_msgs::{GeoPoint, NodeId, VehicleClass};

/// A GeoJSON file that could not be written (it names the file).
#[derive(Debug, thiserror::Error)]
#[error("GeoJSON {}: cannot write: {source}", path.display())]
pub struct GeoJsonError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

impl From<GeoJsonError> for std::io::Error {
    fn from(e: GeoJsonError) -> Self {
        std::io::Error::new(e.source.kind(), e)
    }
}

/// A position at a time: mission seconds, ENU metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedPoint {
    pub t_s: f64,
    pub enu: (f64, f64),
}

/// Where and how long a robot waited (or held).
#[derive(Clone, Debug, PartialEq)]
pub struct WaitMark {
    /// Index of the robot in the mission.
    pub robot: usize,
    pub start_s: f64,
    pub duration_s: f64,
    pub enu: (f64, f64),
}

/// One sense result and where it was taken.
#[derive(Clone, Debug, PartialEq)]
pub struct SenseMark {
    pub robot: usize,
    pub edge: u16,
    pub t_s: f64,
    pub traversable: bool,
    pub enu: (f64, f64),
    /// `probe` (the probe point) or `midpoint` (the robot's node is not an end of the edge).
    pub at: &'static str,
}

/// One robot's driven route: graph nodes in order, and how it ended.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RouteLine {
    pub nodes: Vec<u16>,
    /// When it finished (mission seconds), and how.
    pub arrival_s: Option<f64>,
    pub finish: Option<String>,
}

/// Everything one export holds. Per-robot vectors are in mission order.
#[derive(Clone, Debug, PartialEq)]
pub struct GisExport {
    pub map: MissionMap,
    pub datum: GeoPoint,
    /// Per robot: its vehicle class name (`scout`, `heavy`, `other`).
    pub vehicles: Vec<String>,
    /// Put on every feature when set (e.g. the simulator's planner).
    pub planner: Option<String>,
    /// The Unix time (ms) of mission second 0, when the driver's clock is
    /// the Unix epoch; `None` for a simulated clock.
    pub unix_origin_ms: Option<u64>,
    /// What the tracks are (`ground truth`, `telemetry`, `journal: nodes at result times`).
    pub track_source: String,
    pub tracks: Vec<Vec<TimedPoint>>,
    pub waits: Vec<WaitMark>,
    pub senses: Vec<SenseMark>,
    /// The final belief, per edge in graph order (`t_ms`: mission milliseconds).
    pub edges: Vec<EdgeView>,
    pub routes: Vec<RouteLine>,
    /// The mission's makespan (every robot at its goal), mission seconds.
    pub makespan_s: Option<f64>,
}

/// Degrees rounded to 1e-7 (about 1 cm): RFC 7946 §11.2's advice.
fn deg7(x: f64) -> f64 {
    (x * 1e7).round() / 1e7
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// `[lon, lat]` of an ENU point.
fn lonlat(frame: &LocalFrame, p: (f64, f64)) -> [f64; 2] {
    let (lat, lon) = frame.to_geo_deg(p.0, p.1);
    [deg7(lon), deg7(lat)]
}

/// ISO-8601 UTC (`2026-01-02T03:04:05.678Z`) of a Unix time in ms.
pub fn iso8601_ms(unix_ms: u64) -> String {
    let secs = unix_ms / 1000;
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        unix_ms % 1000
    )
}

impl GisExport {
    fn iso(&self, t_s: f64) -> Option<String> {
        self.unix_origin_ms
            .map(|o| iso8601_ms(o.saturating_add((t_s.max(0.0) * 1000.0).round() as u64)))
    }

    fn robot(&self, i: usize) -> (String, String) {
        (
            self.map
                .robots
                .get(i)
                .map_or_else(|| format!("robot {}", i + 1), |r| r.name.clone()),
            self.vehicles
                .get(i)
                .cloned()
                .unwrap_or_else(|| VehicleClass::Other.name().to_string()),
        )
    }

    /// The route's geometry: each hop along the shortest edge joining its
    /// two nodes (a straight segment if none does).
    fn route_coords(&self, nodes: &[u16]) -> Vec<[f64; 2]> {
        let mut out: Vec<[f64; 2]> = Vec::new();
        let node = |n: u16| self.map.nodes.get(n as usize).map(|x| x.lonlat);
        for w in nodes.windows(2) {
            let (u, v) = (w[0], w[1]);
            let edge = self
                .map
                .edges
                .iter()
                .filter(|e| (e.a, e.b) == (u, v) || (e.a, e.b) == (v, u))
                .min_by(|x, y| x.length_m.total_cmp(&y.length_m));
            let hop: Vec<[f64; 2]> = match edge {
                Some(e) if e.a == u => e.lonlat.clone(),
                Some(e) => e.lonlat.iter().rev().copied().collect(),
                None => node(u).into_iter().chain(node(v)).collect(),
            };
            for p in hop {
                let p = [deg7(p[0]), deg7(p[1])];
                if out.last() != Some(&p) {
                    out.push(p);
                }
            }
        }
        out
    }

    /// The features, in drawing order: edges, nodes, routes, tracks, waits, senses.
    pub fn features(&self) -> Vec<Feature> {
        let frame = LocalFrame::new(self.datum);
        let mut out = Vec::new();
        let mut push = |geometry: Geometry, kind: &str, props: JsonValue| {
            let mut p = JsonObject::new();
            p.insert("kind".into(), kind.into());
            if let JsonValue::Object(m) = props {
                p.extend(m);
            }
            if let Some(planner) = &self.planner {
                p.insert("planner".into(), planner.as_str().into());
            }
            out.push(Feature {
                geometry: Some(geometry),
                properties: Some(p),
                ..Feature::default()
            });
        };
        let node_name = |n: u16| self.map.nodes.get(n as usize).map(|x| x.name.clone());
        for (e, view) in self.map.edges.iter().zip(&self.edges) {
            let coords: Vec<[f64; 2]> = e.lonlat.iter().map(|p| [deg7(p[0]), deg7(p[1])]).collect();
            push(
                Geometry::new_line_string(coords),
                "edge",
                json!({
                    "edge": e.name, "index": e.id, "from": node_name(e.a), "to": node_name(e.b),
                    "length_m": round3(e.length_m), "p_blocked": e.p_blocked,
                    "state": view.state, "source": view.source, "settled_by": view.by,
                    "settled_s": view.t_ms.map(|t| round3(t as f64 / 1000.0)),
                }),
            );
        }
        for (i, n) in self.map.nodes.iter().enumerate() {
            push(
                Geometry::new_point([deg7(n.lonlat[0]), deg7(n.lonlat[1])]),
                "node",
                json!({"name": n.name, "index": i}),
            );
        }
        for (i, r) in self.routes.iter().enumerate() {
            let coords = self.route_coords(&r.nodes);
            if coords.len() < 2 {
                continue;
            }
            let (robot, vehicle) = self.robot(i);
            let names: Vec<Option<String>> = r.nodes.iter().map(|n| node_name(*n)).collect();
            push(
                Geometry::new_line_string(coords),
                "route",
                json!({
                    "robot": robot, "vehicle": vehicle, "nodes": names, "finish": r.finish,
                    "arrival_s": r.arrival_s.map(round3), "makespan_s": self.makespan_s.map(round3),
                }),
            );
        }
        for (i, t) in self.tracks.iter().enumerate() {
            if t.len() < 2 {
                continue;
            }
            let (robot, vehicle) = self.robot(i);
            let coords: Vec<[f64; 2]> = t.iter().map(|p| lonlat(&frame, p.enu)).collect();
            let times: Vec<f64> = t.iter().map(|p| round3(p.t_s)).collect();
            let mut props = json!({
                "robot": robot, "vehicle": vehicle, "source": self.track_source,
                "times_s": times, "start_s": times.first(), "end_s": times.last(),
            });
            if self.unix_origin_ms.is_some() {
                let iso: Vec<Option<String>> = t.iter().map(|p| self.iso(p.t_s)).collect();
                props["coordTimes"] = json!(iso);
            }
            push(Geometry::new_line_string(coords), "track", props);
        }
        for w in &self.waits {
            let (robot, vehicle) = self.robot(w.robot);
            let mut props = json!({
                "robot": robot, "vehicle": vehicle,
                "start_s": round3(w.start_s), "duration_s": round3(w.duration_s),
            });
            if let Some(iso) = self.iso(w.start_s) {
                props["start"] = iso.into();
            }
            push(Geometry::new_point(lonlat(&frame, w.enu)), "wait", props);
        }
        for s in &self.senses {
            let (robot, _) = self.robot(s.robot);
            let edge = self.map.edges.get(s.edge as usize).map(|e| e.name.clone());
            let mut props = json!({
                "robot": robot, "edge": edge, "edge_index": s.edge,
                "result": if s.traversable { "open" } else { "blocked" },
                "t_s": round3(s.t_s), "at": s.at,
            });
            if let Some(iso) = self.iso(s.t_s) {
                props["time"] = iso.into();
            }
            push(Geometry::new_point(lonlat(&frame, s.enu)), "sense", props);
        }
        out
    }
}

/// The export as one feature collection (with `mission` and `planner`
/// foreign members, which RFC 7946 §6.1 allows and readers ignore).
pub fn feature_collection(export: &GisExport) -> FeatureCollection {
    let mut fc = FeatureCollection::new(export.features());
    let mut fm = JsonObject::new();
    fm.insert("mission".into(), export.map.mission.as_str().into());
    if let Some(p) = &export.planner {
        fm.insert("planner".into(), p.as_str().into());
    }
    if let Some(o) = export.unix_origin_ms {
        fm.insert("time_origin".into(), iso8601_ms(o).into());
    }
    fc.foreign_members = Some(fm);
    fc
}

/// Writes the export to `path` atomically (`shared_msgs::files::write_atomic`).
pub fn write(path: &Path, export: &GisExport) -> Result<(), GeoJsonError> {
    let err = |source| GeoJsonError {
        path: path.into(),
        source,
    };
    let mut text = serde_json::to_vec(&feature_collection(export))
        .map_err(|e| err(std::io::Error::other(e)))?;
    text.push(b'\n');
    shared_msgs::files::write_atomic(path, &text).map_err(|e| err(e.into_io()))
}

/// Where a [`GeoJsonSink`] puts its export when the feed finishes.
enum Target {
    File(PathBuf),
    Handle(Collected),
}

/// The export a collecting [`GeoJsonSink`] handed over (for a driver that
/// completes it before writing, e.g. with ground truth).
#[derive(Clone, Default)]
pub struct Collected(Arc<Mutex<Option<GisExport>>>);

impl Collected {
    /// The export, once the feed has finished (`None` before, or taken).
    pub fn take(&self) -> Option<GisExport> {
        match self.0.lock() {
            Ok(mut g) => g.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        }
    }

    fn put(&self, e: GisExport) {
        match self.0.lock() {
            Ok(mut g) => *g = Some(e),
            Err(poisoned) => *poisoned.into_inner() = Some(e),
        }
    }
}

/// Per robot, what the sink is following.
#[derive(Clone, Debug, Default)]
struct Follow {
    last_node: Option<u16>,
    /// The command routes seen in the last two updates (the newest last).
    command_routes: Vec<Vec<u16>>,
    wait_since: Option<(f64, (f64, f64))>,
    last_pose: Option<(f64, f64)>,
}

/// A [`MonitorSink`] gathering a [`GisExport`]: tracks from the robots'
/// poses (a point every [`TRACK_STEP_M`] of travel, and the last pose),
/// waits from their phase (`wait`, `hold`), sense results at their probe
/// points, each robot's driven node sequence (the nodes the coordinator
/// places it at, the hops between filled in from its command's route), the
/// belief at the end. See the module documentation.
pub struct GeoJsonSink {
    mission: Mission,
    export: GisExport,
    follow: Vec<Follow>,
    origin_ms: Option<u64>,
    unix_clock: bool,
    target: Target,
}

impl GeoJsonSink {
    /// A sink that writes `path` when the feed finishes. `vehicles`: per
    /// robot, its class (missing ones are `other`); `unix_clock`: the
    /// driver's `now` is Unix-epoch ms (adds ISO-8601 times).
    pub fn create(
        path: &Path,
        mission: &Mission,
        vehicles: &[VehicleClass],
        unix_clock: bool,
    ) -> Self {
        Self::new(mission, vehicles, unix_clock, Target::File(path.into()))
    }

    /// A sink that hands its export to the returned handle when the feed
    /// finishes, for the driver to complete and [`write`].
    pub fn collecting(
        mission: &Mission,
        vehicles: &[VehicleClass],
        unix_clock: bool,
    ) -> (Self, Collected) {
        let handle = Collected::default();
        let sink = Self::new(
            mission,
            vehicles,
            unix_clock,
            Target::Handle(handle.clone()),
        );
        (sink, handle)
    }

    fn new(mission: &Mission, vehicles: &[VehicleClass], unix_clock: bool, target: Target) -> Self {
        let n = mission.agents.len();
        let map = MissionMap::new(mission);
        let edges = Monitor::new(mission).snapshot().edges;
        GeoJsonSink {
            export: GisExport {
                datum: mission.graph.datum,
                vehicles: (0..n)
                    .map(|i| {
                        vehicles
                            .get(i)
                            .copied()
                            .unwrap_or(VehicleClass::Other)
                            .name()
                            .to_string()
                    })
                    .collect(),
                planner: None,
                unix_origin_ms: None,
                track_source: "telemetry".into(),
                tracks: vec![Vec::new(); n],
                waits: Vec::new(),
                senses: Vec::new(),
                edges,
                routes: mission
                    .agents
                    .iter()
                    .map(|a| RouteLine {
                        nodes: vec![a.start.0],
                        ..RouteLine::default()
                    })
                    .collect(),
                makespan_s: None,
                map,
            },
            mission: mission.clone(),
            follow: vec![Follow::default(); n],
            origin_ms: None,
            unix_clock,
            target,
        }
    }

    /// Names every feature with this planner.
    pub fn with_planner(mut self, planner: &str) -> Self {
        self.export.planner = Some(planner.to_string());
        self
    }

    /// Describes the tracks (default `telemetry`).
    pub fn with_track_source(mut self, source: &str) -> Self {
        self.export.track_source = source.to_string();
        self
    }

    fn secs(&self, now: u64) -> f64 {
        now.saturating_sub(self.origin_ms.unwrap_or(now)) as f64 / 1000.0
    }

    /// Where robot `i`, standing at `node`, sensed `edge`.
    fn sense_point(&self, edge: u16, node: u16) -> ((f64, f64), &'static str) {
        let g = &self.mission.graph;
        let Some(e) = g.edges.get(edge as usize) else {
            return ((0.0, 0.0), "midpoint");
        };
        let n = NodeId(node);
        if e.a == n || e.b == n {
            let probe = e
                .point_along(n, SENSE_REACH_M)
                .unwrap_or_else(|| g.node(e.other(n)).enu);
            return (probe, "probe");
        }
        let len: f64 = e
            .polyline
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .sum();
        let mid = e
            .point_along(e.a, len / 2.0)
            .unwrap_or_else(|| g.node(e.b).enu);
        (mid, "midpoint")
    }

    /// Appends the hops from `from` to `to`: the part of a recent command's
    /// route between them, else `to` alone.
    fn extend_route(&mut self, i: usize, from: u16, to: u16) {
        let hops = self.follow[i].command_routes.iter().rev().find_map(|r| {
            let a = r.iter().position(|n| *n == from)?;
            let b = a + 1 + r[a + 1..].iter().position(|n| *n == to)?;
            Some(r[a + 1..=b].to_vec())
        });
        let route = &mut self.export.routes[i].nodes;
        route.extend(hops.unwrap_or_else(|| vec![to]));
    }

    fn observe(&mut self, now: u64, snap: &Snapshot, events: &[MonitorEvent]) {
        if self.origin_ms.is_none() {
            self.origin_ms = Some(now);
            self.export.unix_origin_ms = self.unix_clock.then_some(now);
        }
        let t = self.secs(now);
        for (i, r) in snap.robots.iter().enumerate().take(self.follow.len()) {
            if let Some(p) = r.pose {
                let track = &mut self.export.tracks[i];
                let far = track
                    .last()
                    .is_none_or(|q| (q.enu.0 - p.x).hypot(q.enu.1 - p.y) >= TRACK_STEP_M);
                if far {
                    track.push(TimedPoint {
                        t_s: t,
                        enu: (p.x, p.y),
                    });
                }
                self.follow[i].last_pose = Some((p.x, p.y));
            }
            let waiting = r.phase == "wait" || r.phase == "hold";
            let f = &mut self.follow[i];
            match (waiting, f.wait_since) {
                (true, None) => f.wait_since = Some((t, f.last_pose.unwrap_or_default())),
                (false, Some((start, at))) => {
                    f.wait_since = None;
                    self.export.waits.push(WaitMark {
                        robot: i,
                        start_s: start,
                        duration_s: t - start,
                        enu: at,
                    });
                }
                _ => {}
            }
            let f = &mut self.follow[i];
            let prev = f.last_node.unwrap_or(self.mission.agents[i].start.0);
            f.last_node = Some(r.node);
            if r.node != prev && (r.node as usize) < self.mission.graph.nodes.len() {
                self.extend_route(i, prev, r.node);
            }
            if let Some(c) = &r.command {
                let f = &mut self.follow[i];
                if f.command_routes.last() != Some(&c.route) {
                    f.command_routes.push(c.route.clone());
                    if f.command_routes.len() > 2 {
                        f.command_routes.remove(0);
                    }
                }
            }
            let route = &mut self.export.routes[i];
            if route.finish.is_none()
                && let Some(fin) = &r.finished
            {
                route.finish = Some(fin.clone());
                route.arrival_s = Some(t);
            }
        }
        for e in events {
            let MonitorEvent::Sensed(s) = e else { continue };
            let Some(i) = self.mission.agents.iter().position(|a| a.id == s.robot) else {
                continue;
            };
            let node = snap.robots.get(i).map_or(0, |r| r.node);
            let (enu, at) = self.sense_point(s.edge, node);
            self.export.senses.push(SenseMark {
                robot: i,
                edge: s.edge,
                t_s: self.secs(s.t_ms),
                traversable: s.traversable,
                enu,
                at,
            });
        }
        self.export.edges = snap.edges.clone();
    }

    /// The export as it stands at `now` (open waits closed, the last pose
    /// added to each track, the makespan if every robot is at its goal).
    fn complete(&mut self, now: u64) -> GisExport {
        let t = self.secs(now);
        let mut e = self.export.clone();
        for (i, f) in self.follow.iter().enumerate() {
            if let Some((start, at)) = f.wait_since {
                e.waits.push(WaitMark {
                    robot: i,
                    start_s: start,
                    duration_s: t - start,
                    enu: at,
                });
            }
            if let (Some(p), Some(track)) = (f.last_pose, e.tracks.get_mut(i))
                && track.last().is_none_or(|q| q.enu != p)
            {
                track.push(TimedPoint { t_s: t, enu: p });
            }
        }
        // Settling times in mission milliseconds, as the other times.
        let origin = self.origin_ms.unwrap_or(0);
        for v in &mut e.edges {
            v.t_ms = v.t_ms.map(|ms| ms.saturating_sub(origin));
        }
        let all_at_goal = e
            .routes
            .iter()
            .all(|r| r.finish.as_deref() == Some("at goal"));
        e.makespan_s = all_at_goal.then(|| {
            e.routes
                .iter()
                .filter_map(|r| r.arrival_s)
                .fold(0.0, f64::max)
        });
        e
    }
}

impl MonitorSink for GeoJsonSink {
    fn update(
        &mut self,
        now: u64,
        monitor: &Monitor,
        events: &[MonitorEvent],
    ) -> std::io::Result<()> {
        self.observe(now, &monitor.snapshot(), events);
        Ok(())
    }

    fn finish(&mut self, now: u64, _monitor: &Monitor) -> std::io::Result<()> {
        let e = self.complete(now);
        match &self.target {
            Target::File(path) => Ok(write(path, &e)?),
            Target::Handle(h) => {
                h.put(e);
                Ok(())
            }
        }
    }

    fn name(&self) -> String {
        match &self.target {
            Target::File(p) => format!("GeoJSON export {}", p.display()),
            Target::Handle(_) => "GeoJSON export".to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::str::FromStr;

    use base_core::monitor::MonitorSink;
    use geojson::{GeoJson, GeometryValue};

    use super::*;
    use crate::testkit::{drive, mission};

    fn kind(f: &Feature) -> &str {
        f.property("kind").and_then(JsonValue::as_str).unwrap_or("")
    }

    fn positions(f: &Feature) -> Vec<Vec<f64>> {
        match &f.geometry.as_ref().expect("a geometry").value {
            GeometryValue::Point { coordinates } => vec![coordinates.as_slice().to_vec()],
            GeometryValue::LineString { coordinates } => {
                coordinates.iter().map(|p| p.as_slice().to_vec()).collect()
            }
            other => panic!("unexpected geometry {}", other.type_name()),
        }
    }

    #[test]
    fn a_scripted_mission_exports_every_kind_of_feature_in_wgs84() {
        let m = mission();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mission.geojson");
        let vehicles = [VehicleClass::Scout, VehicleClass::Heavy];
        let mut sink = GeoJsonSink::create(&path, &m, &vehicles, false).with_planner("collab");
        let monitor = drive(&mut sink, &m, 40_000);
        sink.finish(40_000, &monitor).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(!text.contains("\"crs\""), "RFC 7946: no crs member");
        let fc = FeatureCollection::try_from(GeoJson::from_str(&text).unwrap()).unwrap();
        let count = |k: &str| fc.features.iter().filter(|f| kind(f) == k).count();
        assert_eq!(count("edge"), m.graph.edges.len());
        assert_eq!(count("node"), m.graph.nodes.len());
        let sensed = monitor.snapshot().sensed;
        assert!(!sensed.is_empty(), "the scripted scout senses an edge");
        assert_eq!(count("sense"), sensed.len());
        assert_eq!(count("track"), m.agents.len());
        assert_eq!(count("route"), m.agents.len());
        assert_eq!(
            fc.features.len(),
            count("edge")
                + count("node")
                + count("sense")
                + count("track")
                + count("route")
                + count("wait")
        );
        let datum = (m.graph.datum.lon_deg(), m.graph.datum.lat_deg());
        for f in &fc.features {
            assert_eq!(f.property("planner"), Some(&json!("collab")));
            for p in positions(f) {
                assert_eq!(p.len(), 2);
                // Within a few km of the datum ([lon, lat] order), 7 decimals at most.
                assert!((p[0] - datum.0).abs() < 0.05, "{p:?} lon near {datum:?}");
                assert!((p[1] - datum.1).abs() < 0.05, "{p:?} lat near {datum:?}");
                for x in p {
                    assert_eq!(deg7(x), x, "{x} has more than 7 decimals");
                }
            }
        }
        for f in fc.features.iter().filter(|f| kind(f) == "track") {
            let times: Vec<f64> =
                serde_json::from_value(f.property("times_s").unwrap().clone()).unwrap();
            assert_eq!(times.len(), positions(f).len());
            assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
            assert!(
                f.property("coordTimes").is_none(),
                "a simulated clock has no dates"
            );
            let robot = f.property("robot").unwrap().as_str().unwrap();
            let vehicle = f.property("vehicle").unwrap().as_str().unwrap();
            let i = m.agents.iter().position(|a| a.id == robot).unwrap();
            assert_eq!(vehicle, vehicles[i].name());
        }
        // Each sensed edge's final belief is the sense result, settled by that robot.
        for s in &sensed {
            let edge = fc
                .features
                .iter()
                .find(|f| kind(f) == "edge" && f.property("index") == Some(&json!(s.edge)))
                .unwrap();
            let want = if s.traversable { "open" } else { "blocked" };
            assert_eq!(edge.property("state"), Some(&json!(want)));
            assert_eq!(edge.property("source"), Some(&json!("robot")));
            assert_eq!(edge.property("settled_by"), Some(&json!(s.robot)));
            let point = fc
                .features
                .iter()
                .find(|f| kind(f) == "sense" && f.property("edge") == Some(&json!(s.edge_name)))
                .unwrap();
            assert_eq!(point.property("result"), Some(&json!(want)));
            assert_eq!(point.property("at"), Some(&json!("probe")));
        }
        // Routes run along the edges: every vertex of the route is a vertex of some edge.
        let edge_vertices: Vec<Vec<f64>> = fc
            .features
            .iter()
            .filter(|f| kind(f) == "edge")
            .flat_map(positions)
            .collect();
        for f in fc.features.iter().filter(|f| kind(f) == "route") {
            for p in positions(f) {
                assert!(edge_vertices.contains(&p), "{p:?}");
            }
            let nodes = f.property("nodes").unwrap().as_array().unwrap();
            assert!(nodes.len() >= 2, "{nodes:?}");
        }
    }

    #[test]
    fn a_collecting_sink_hands_over_its_export_and_dates_a_unix_clock() {
        let m = mission();
        let (mut sink, handle) = GeoJsonSink::collecting(&m, &[], true);
        assert!(handle.take().is_none());
        // The scripted driver starts at 0: a Unix clock at the epoch.
        let monitor = drive(&mut sink, &m, 10_000);
        sink.finish(10_000, &monitor).unwrap();
        let e = handle.take().expect("handed over at finish");
        assert_eq!(e.unix_origin_ms, Some(0));
        assert!(e.vehicles.iter().all(|v| v == "other"));
        let fc = feature_collection(&e);
        let track = fc.features.iter().find(|f| kind(f) == "track").unwrap();
        let times = track.property("coordTimes").unwrap().as_array().unwrap();
        assert_eq!(times[0], "1970-01-01T00:00:00.000Z");
        assert_eq!(times.len(), positions(track).len());
        assert_eq!(
            fc.foreign_members.unwrap()["time_origin"],
            "1970-01-01T00:00:00.000Z"
        );
    }

    #[test]
    fn iso_times_are_utc_calendar_dates() {
        assert_eq!(iso8601_ms(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso8601_ms(951_782_400_000), "2000-02-29T00:00:00.000Z");
        assert_eq!(iso8601_ms(1_700_000_000_123), "2023-11-14T22:13:20.123Z");
        assert_eq!(iso8601_ms(4_107_542_399_999), "2100-02-28T23:59:59.999Z");
    }

    #[test]
    fn an_unwritable_file_is_an_error_naming_it_and_nothing_is_left_behind() {
        let m = mission();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/out.geojson");
        let (mut sink, handle) = GeoJsonSink::collecting(&m, &[], false);
        let monitor = drive(&mut sink, &m, 1_000);
        sink.finish(1_000, &monitor).unwrap();
        let e = handle.take().unwrap();
        let err = write(&path, &e).unwrap_err();
        assert_eq!(err.source.kind(), std::io::ErrorKind::NotFound);
        assert!(err.to_string().contains("no/such/dir/out.geojson"), "{err}");
        // Over an existing file: replaced whole, no temporary file left.
        let ok = dir.path().join("out.geojson");
        std::fs::write(&ok, "old").unwrap();
        write(&ok, &e).unwrap();
        assert!(std::fs::read_to_string(&ok).unwrap().starts_with('{'));
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .map(|d| d.file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["out.geojson"]);
    }
}

//! [`McapRecorder`]: a [`MonitorSink`] that writes the mission as MCAP, one
//! channel per kind of thing an operator looks at (see the crate
//! documentation for the channel list). Poses and links come from the
//! monitor's snapshot at each update (the feed's view rate); log lines, sense
//! results, plans, planner figures and belief changes from its events, each at
//! its own time.
//!
//! Crash safety: messages go into uncompressed chunks that are built in
//! memory and written whole, one chunk at least every [`CHUNK_PERIOD_MS`] of
//! driver time or [`CHUNK_BYTES`] of messages, whichever comes first, and
//! handed to the OS at once (an `fdatasync` follows every
//! [`SYNC_PERIOD_MS`] and at the end). A killed process leaves the header,
//! every schema and channel (they are in the first chunk, written when the
//! recorder is created) and every completed chunk: a reader that reads the
//! file linearly (`mcap recover`, the Python reader's stream reader, a
//! player without an index) gets everything up to the last completed chunk,
//! at most one chunk period before the kill. Only the summary (index,
//! statistics) and footer are missing; [`MonitorSink::finish`] writes them.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base_core::monitor::{MissionMap, Monitor, MonitorEvent, MonitorSink, PlanRecord, Snapshot};
use mcap::records::MessageHeader;
use mcap::write::NoSeek;
use mcap::{WriteOptions, Writer};
use serde::Serialize;

use crate::message::{self, Time};
use crate::schema;

/// A chunk is closed once its messages pass this many bytes.
pub const CHUNK_BYTES: u64 = 256 * 1024;
/// A chunk is closed (and written) at least this often, driver time (ms).
pub const CHUNK_PERIOD_MS: u64 = 1000;
/// The file is synced to disk at least this often, driver time (ms).
pub const SYNC_PERIOD_MS: u64 = 10_000;
/// Frame of the poses: ENU metres from the mission's datum.
pub const MAP_FRAME: &str = "map";
/// The `name` of every log line.
pub const LOG_NAME: &str = "base";

/// A recording that could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("recording {path}: cannot create the file: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("recording {path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("recording {path}: cannot sync to disk: {source}")]
    Sync {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("recording {path}: a message does not serialise: {source}")]
    Encode {
        path: PathBuf,
        source: serde_json::Error,
    },
}

impl From<RecordError> for std::io::Error {
    fn from(e: RecordError) -> Self {
        let kind = match &e {
            RecordError::Create { source, .. } | RecordError::Sync { source, .. } => source.kind(),
            _ => std::io::ErrorKind::Other,
        };
        std::io::Error::new(kind, e)
    }
}

/// The channels of one recording.
#[derive(Clone, Debug)]
struct Channels {
    fix: Vec<u16>,
    pose: Vec<u16>,
    link: Vec<u16>,
    graph: u16,
    belief: u16,
    plan: u16,
    sense: u16,
    log: u16,
    planner: u16,
}

type McapWriter = Writer<NoSeek<BufWriter<File>>>;

/// Writes a mission as MCAP. See the module documentation.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<McapWriter>,
    /// The same open file, for `fdatasync`.
    file: File,
    map: MissionMap,
    ch: Channels,
    /// Per channel id: the last log time written (ms), so times never go back.
    last_ms: BTreeMap<u16, u64>,
    sequence: u32,
    messages: u64,
    started: bool,
    chunk_since: u64,
    synced_at: u64,
    /// A decision whose plan has not been seen yet: `(t_ms, decision_ms)`.
    decision: Option<(u64, f64)>,
    decisions: u32,
    decision_sum_ms: f64,
}

impl McapRecorder {
    /// Creates (or truncates) `path` and registers every schema and channel
    /// of the mission; they are on disk when this returns.
    pub fn create(path: &Path, map: &MissionMap) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.into(),
            source,
        })?;
        let sync = file.try_clone().map_err(|source| RecordError::Create {
            path: path.into(),
            source,
        })?;
        let mcap_err = |source| RecordError::Mcap {
            path: path.into(),
            source,
        };
        let opts = WriteOptions::new()
            .compression(None)
            .chunk_size(Some(CHUNK_BYTES))
            // Build each chunk in memory and write it whole: a kill never
            // leaves a chunk header with placeholder lengths on disk.
            .disable_seeking(true)
            .profile("");
        let mut w = opts
            .create(NoSeek::new(BufWriter::new(file)))
            .map_err(mcap_err)?;
        let mut ids = BTreeMap::new();
        for (name, s) in schema::all() {
            let data = serde_json::to_vec(&s).map_err(|source| RecordError::Encode {
                path: path.into(),
                source,
            })?;
            let id = w
                .add_schema(name, schema::SCHEMA_ENCODING, &data)
                .map_err(mcap_err)?;
            ids.insert(name, id);
        }
        let id_of = |n: &str| ids.get(n).copied().unwrap_or(0);
        let none = BTreeMap::new();
        let channel = |w: &mut McapWriter, topic: &str, schema: &str| {
            w.add_channel(id_of(schema), topic, schema::MESSAGE_ENCODING, &none)
                .map_err(mcap_err)
        };
        let mut fix = Vec::new();
        let mut pose = Vec::new();
        let mut link = Vec::new();
        for r in &map.robots {
            fix.push(channel(
                &mut w,
                &format!("/robots/{}/fix", r.name),
                schema::LOCATION_FIX,
            )?);
            pose.push(channel(
                &mut w,
                &format!("/robots/{}/pose", r.name),
                schema::POSE_IN_FRAME,
            )?);
        }
        for r in &map.robots {
            link.push(channel(
                &mut w,
                &format!("/links/{}", r.name),
                schema::LINK_STATS,
            )?);
        }
        let ch = Channels {
            fix,
            pose,
            link,
            graph: channel(&mut w, "/map/graph", schema::GEOJSON)?,
            belief: channel(&mut w, "/map/belief", schema::GEOJSON)?,
            plan: channel(&mut w, "/plan", schema::PLAN)?,
            sense: channel(&mut w, "/sense", schema::SENSE)?,
            log: channel(&mut w, "/log", schema::LOG)?,
            planner: channel(&mut w, "/planner", schema::PLANNER)?,
        };
        // Schemas and channels are in the open chunk: write it now.
        w.flush().map_err(mcap_err)?;
        Ok(McapRecorder {
            path: path.into(),
            writer: Some(w),
            file: sync,
            map: map.clone(),
            ch,
            last_ms: BTreeMap::new(),
            sequence: 0,
            messages: 0,
            started: false,
            chunk_since: 0,
            synced_at: 0,
            decision: None,
            decisions: 0,
            decision_sum_ms: 0.0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The log time of a message on `channel` at `t_ms`: never before the
    /// channel's previous one.
    fn stamp(&mut self, channel: u16, t_ms: u64) -> u64 {
        let last = self.last_ms.entry(channel).or_insert(0);
        *last = (*last).max(t_ms);
        *last
    }

    fn put<T: Serialize>(&mut self, channel: u16, t_ms: u64, msg: &T) -> Result<(), RecordError> {
        let data = serde_json::to_vec(msg).map_err(|source| RecordError::Encode {
            path: self.path.clone(),
            source,
        })?;
        let ns = t_ms.saturating_mul(1_000_000);
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        let path = self.path.clone();
        if let Some(w) = self.writer.as_mut() {
            w.write_to_known_channel(&header, &data)
                .map_err(|source| RecordError::Mcap { path, source })?;
            self.messages += 1;
        }
        Ok(())
    }

    fn geojson(&mut self, channel: u16, t_ms: u64, text: String) -> Result<(), RecordError> {
        let t = self.stamp(channel, t_ms);
        self.put(channel, t, &message::GeoJson { geojson: text })
    }

    fn plan(&mut self, p: &PlanRecord) -> Result<(), RecordError> {
        let t = self.stamp(self.ch.plan, p.t_ms);
        let actions = p
            .actions
            .iter()
            .map(|a| message::PlanAction {
                robot: &a.robot,
                action: &a.action,
            })
            .collect();
        let msg = message::PlanMsg {
            timestamp: Time::from_ms(t),
            epoch: p.epoch,
            expected_makespan_s: p.expected_makespan_s,
            actions,
        };
        self.put(self.ch.plan, t, &msg)
    }

    fn planner(
        &mut self,
        t_ms: u64,
        epoch: u32,
        decision_ms: Option<f64>,
        expected_makespan_s: Option<f64>,
    ) -> Result<(), RecordError> {
        if let Some(ms) = decision_ms {
            self.decisions += 1;
            self.decision_sum_ms += ms;
        }
        let t = self.stamp(self.ch.planner, t_ms);
        let msg = message::PlannerMsg {
            timestamp: Time::from_ms(t),
            epoch,
            decision_ms,
            expected_makespan_s,
            mean_decision_ms: (self.decisions > 0)
                .then(|| self.decision_sum_ms / f64::from(self.decisions)),
            decisions: self.decisions,
        };
        self.put(self.ch.planner, t, &msg)
    }

    fn event(&mut self, e: &MonitorEvent, snap: &Snapshot) -> Result<(), RecordError> {
        match e {
            MonitorEvent::Log(l) => {
                let t = self.stamp(self.ch.log, l.t_ms);
                let msg = message::Log {
                    timestamp: Time::from_ms(t),
                    level: message::log_level(l.level),
                    message: &l.text,
                    name: LOG_NAME,
                    file: "",
                    line: 0,
                };
                self.put(self.ch.log, t, &msg)
            }
            MonitorEvent::Sensed(s) => {
                let t = self.stamp(self.ch.sense, s.t_ms);
                let msg = message::SenseMsg {
                    timestamp: Time::from_ms(t),
                    robot: &s.robot,
                    edge: s.edge,
                    edge_name: &s.edge_name,
                    traversable: s.traversable,
                    state: if s.traversable { "open" } else { "blocked" },
                };
                self.put(self.ch.sense, t, &msg)
            }
            MonitorEvent::Planned(p) => {
                self.plan(p)?;
                // The decision that made this plan, if the driver timed it.
                let decision = self.decision.take();
                let at = decision.map_or(p.t_ms, |d| d.0);
                self.planner(at, p.epoch, decision.map(|d| d.1), p.expected_makespan_s)
            }
            MonitorEvent::Decision { t_ms, decision_ms } => {
                if let Some((t, ms)) = self.decision.take() {
                    // The previous decision made no plan (it was overtaken).
                    self.planner(t, 0, Some(ms), None)?;
                }
                self.decision = Some((*t_ms, *decision_ms));
                Ok(())
            }
            MonitorEvent::BeliefChanged { t_ms } => {
                let text = message::belief_geojson(&self.map, &snap.edges);
                self.geojson(self.ch.belief, *t_ms, text)
            }
        }
    }

    fn robots(&mut self, now: u64, snap: &Snapshot) -> Result<(), RecordError> {
        for (i, r) in snap.robots.iter().enumerate() {
            if let (Some(p), Some(&fix), Some(&pose)) =
                (r.pose, self.ch.fix.get(i), self.ch.pose.get(i))
            {
                let t = self.stamp(fix, now);
                let msg = message::LocationFix {
                    timestamp: Time::from_ms(t),
                    frame_id: &r.name,
                    latitude: p.lat,
                    longitude: p.lon,
                    altitude: 0.0,
                    position_covariance: [0.0; 9],
                    position_covariance_type: 0,
                    heading: (std::f64::consts::FRAC_PI_2 - p.heading_rad)
                        .rem_euclid(std::f64::consts::TAU),
                    color: message::robot_color(i),
                };
                self.put(fix, t, &msg)?;
                let t = self.stamp(pose, now);
                let msg = message::PoseInFrame {
                    timestamp: Time::from_ms(t),
                    frame_id: MAP_FRAME,
                    pose: message::Pose {
                        position: message::Vector3 {
                            x: p.x,
                            y: p.y,
                            z: 0.0,
                        },
                        orientation: message::Quaternion::from_yaw(p.heading_rad),
                    },
                };
                self.put(pose, t, &msg)?;
            }
            // Drivers without sessions (a journal export) have no link figures.
            if let Some(&link) = self.ch.link.get(i)
                && r.link.state != "none"
            {
                let t = self.stamp(link, now);
                let l = &r.link;
                let msg = message::LinkStats {
                    timestamp: Time::from_ms(t),
                    robot: &r.name,
                    state: l.state,
                    state_code: message::link_state_code(l.state),
                    established: l.established,
                    srtt_ms: l.srtt_ms,
                    loss_permille: l.loss_permille,
                    retransmits: l.retransmits,
                    rejected: l.rejected,
                    pending: l.pending,
                    heard_ago_ms: l.heard_ago_ms,
                };
                self.put(link, t, &msg)?;
            }
        }
        Ok(())
    }

    /// Writes the open chunk (and syncs when due).
    fn flush_due(&mut self, now: u64) -> Result<(), RecordError> {
        if now < self.chunk_since.saturating_add(CHUNK_PERIOD_MS) {
            return Ok(());
        }
        self.chunk_since = now;
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(|source| RecordError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        }
        if now >= self.synced_at.saturating_add(SYNC_PERIOD_MS) {
            self.synced_at = now;
            self.file.sync_data().map_err(|source| RecordError::Sync {
                path: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }

    /// Brings the recording up to `now` (what [`MonitorSink::update`] does).
    pub fn record(
        &mut self,
        now: u64,
        monitor: &Monitor,
        events: &[MonitorEvent],
    ) -> Result<(), RecordError> {
        let snap = monitor.snapshot();
        if !self.started {
            self.started = true;
            self.chunk_since = now;
            self.synced_at = now;
            let graph = message::graph_geojson(&self.map);
            self.geojson(self.ch.graph, now, graph)?;
            // The belief now (the prior for a fresh mission, the resumed
            // state otherwise); a change in this first batch is in it.
            let belief = message::belief_geojson(&self.map, &snap.edges);
            self.geojson(self.ch.belief, now, belief)?;
            for e in events {
                if !matches!(e, MonitorEvent::BeliefChanged { .. }) {
                    self.event(e, &snap)?;
                }
            }
        } else {
            for e in events {
                self.event(e, &snap)?;
            }
        }
        if let Some((t, ms)) = self.decision.take() {
            // A decision that made no plan in this update.
            self.planner(t, 0, Some(ms), None)?;
        }
        self.robots(now, &snap)?;
        self.flush_due(now)
    }

    /// Writes the summary and footer and syncs (what [`MonitorSink::finish`] does).
    pub fn close(&mut self) -> Result<(), RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(());
        };
        let path = self.path.clone();
        w.finish()
            .map_err(|source| RecordError::Mcap { path, source })?;
        // Dropping the writer flushes the buffer into the file.
        drop(w);
        self.file.sync_all().map_err(|source| RecordError::Sync {
            path: self.path.clone(),
            source,
        })
    }
}

impl MonitorSink for McapRecorder {
    fn update(
        &mut self,
        now: u64,
        monitor: &Monitor,
        events: &[MonitorEvent],
    ) -> std::io::Result<()> {
        Ok(self.record(now, monitor, events)?)
    }

    fn finish(&mut self, _now: u64, _monitor: &Monitor) -> std::io::Result<()> {
        Ok(self.close()?)
    }

    fn name(&self) -> String {
        format!("recorder {}", self.path.display())
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;

    use base_core::graph::Mission;

    use crate::testkit::drive;

    use super::*;

    fn mission() -> Mission {
        crate::testkit::mission()
    }

    /// Per topic: message count and whether log times never went back.
    fn read(bytes: &[u8]) -> (BTreeMap<String, (usize, bool)>, Option<String>) {
        let mut per: BTreeMap<String, (usize, bool, u64)> = BTreeMap::new();
        let mut error = None;
        for m in mcap::MessageStream::new(bytes).expect("magic") {
            match m {
                Ok(m) => {
                    let e = per.entry(m.channel.topic.clone()).or_insert((0, true, 0));
                    e.0 += 1;
                    e.1 &= m.log_time >= e.2;
                    e.2 = m.log_time;
                    let v: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
                    if let Some(ts) = v.get("timestamp") {
                        let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000
                            + ts["nsec"].as_u64().unwrap();
                        assert_eq!(ns, m.log_time, "payload time of {}", m.channel.topic);
                    }
                }
                Err(e) => {
                    error = Some(e.to_string());
                    break;
                }
            }
        }
        (
            per.into_iter().map(|(k, v)| (k, (v.0, v.1))).collect(),
            error,
        )
    }

    #[test]
    fn schemas_and_channels_are_registered_with_foxglove_names() {
        let m = mission();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.mcap");
        let mut rec = McapRecorder::create(&path, &MissionMap::new(&m)).unwrap();
        rec.close().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let channels: BTreeMap<String, (String, String, String)> = summary
            .channels
            .values()
            .map(|c| {
                let s = c.schema.as_ref().expect("every channel has a schema");
                (
                    c.topic.clone(),
                    (
                        s.name.clone(),
                        s.encoding.clone(),
                        c.message_encoding.clone(),
                    ),
                )
            })
            .collect();
        let mut expected = BTreeMap::new();
        for r in &m.agents {
            expected.insert(format!("/robots/{}/fix", r.id), schema::LOCATION_FIX);
            expected.insert(format!("/robots/{}/pose", r.id), schema::POSE_IN_FRAME);
            expected.insert(format!("/links/{}", r.id), schema::LINK_STATS);
        }
        for (t, s) in [
            ("/map/graph", schema::GEOJSON),
            ("/map/belief", schema::GEOJSON),
            ("/plan", schema::PLAN),
            ("/sense", schema::SENSE),
            ("/log", schema::LOG),
            ("/planner", schema::PLANNER),
        ] {
            expected.insert(t.to_string(), s);
        }
        assert_eq!(
            channels.keys().collect::<BTreeSet<_>>(),
            expected.keys().collect::<BTreeSet<_>>()
        );
        for (topic, (name, enc, msg_enc)) in &channels {
            assert_eq!(name, expected[topic], "{topic}");
            assert_eq!(enc, "jsonschema");
            assert_eq!(msg_enc, "json");
        }
        // Every schema is a JSON Schema object naming itself.
        for s in summary.schemas.values() {
            let v: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
            assert_eq!(v["title"], s.name.as_str());
            assert_eq!(v["type"], "object");
        }
    }

    #[test]
    fn a_scripted_mission_fills_every_channel_with_monotonic_times() {
        let m = mission();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let map = MissionMap::new(&m);
        let mut rec = McapRecorder::create(&path, &map).unwrap();
        drive(&mut rec, &m, 20_000);
        rec.close().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (per, error) = read(&bytes);
        assert_eq!(error, None);
        for (topic, (n, mono)) in &per {
            assert!(*mono, "{topic}: log times went back");
            assert!(*n > 0, "{topic}");
        }
        // No session links in this driver: no link channel messages.
        assert!(per.keys().all(|t| !t.starts_with("/links/")), "{per:?}");
        assert_eq!(per["/map/graph"].0, 1);
        assert!(
            per["/map/belief"].0 >= 2,
            "the prior and at least one change"
        );
        assert!(per["/plan"].0 >= 2 && per["/planner"].0 == per["/plan"].0);
        // Poses: one per robot per view (0 to 20 s every 200 ms).
        let fix = format!("/robots/{}/fix", m.agents[0].id);
        assert_eq!(per[&fix].0, 101);
        // The first fix is at the robot's start node, near the datum.
        let first = mcap::MessageStream::new(&bytes)
            .unwrap()
            .flatten()
            .find(|x| x.channel.topic == fix)
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&first.data).unwrap();
        let start = &map.nodes[m.agents[0].start.0 as usize];
        assert!((v["latitude"].as_f64().unwrap() - start.lonlat[1]).abs() < 1e-6);
        assert!((v["longitude"].as_f64().unwrap() - start.lonlat[0]).abs() < 1e-6);
        assert!((v["latitude"].as_f64().unwrap() - map.datum[1]).abs() < 0.01);
        // The statistics agree with what was read.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, rec.messages());
        assert!(summary.chunk_indexes.len() >= 20, "a chunk per second");
    }

    #[test]
    fn a_killed_recorder_leaves_its_completed_chunks_readable() {
        let m = mission();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("killed.mcap");
        let mut rec = McapRecorder::create(&path, &MissionMap::new(&m)).unwrap();
        drive(&mut rec, &m, 10_400);
        let written = rec.messages();
        // A kill: nothing more reaches the file (no summary, no footer, the
        // open chunk and the buffer are lost).
        std::mem::forget(rec);
        let bytes = std::fs::read(&path).unwrap();
        assert!(
            mcap::Summary::read(&bytes).is_err() || mcap::Summary::read(&bytes).unwrap().is_none()
        );
        let (per, error) = read(&bytes);
        assert!(error.is_some(), "a torn file ends in an error");
        let got: usize = per.values().map(|v| v.0).sum();
        // Chunks close every second: at most about a second of messages is lost.
        assert!(
            got as u64 >= written * 8 / 10 && (got as u64) < written,
            "{got} of {written}"
        );
        assert!(per.values().all(|v| v.1));
        assert_eq!(per["/map/graph"].0, 1);
        // A write torn inside a later chunk: the chunks before it still read.
        let cut = &bytes[..bytes.len() * 2 / 3];
        let (per_cut, error) = read(cut);
        assert!(error.is_some());
        let got_cut: usize = per_cut.values().map(|v| v.0).sum();
        assert!(got_cut > 0 && got_cut < got, "{got_cut}");
    }
}

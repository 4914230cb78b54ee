//! Lockstep recordings read back by the official Python MCAP reader
//! (`tests/peers/mcap_check.py`, gated by `base_recorder::peer`): a short
//! Fig. 1 run with a recorder (channels, schemas, counts, monotonic times,
//! decoded values; the run's report unchanged by the recorder), and the
//! `hil_sim` binary killed mid-recording (the completed chunks still read).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use base_core::monitor::{MissionMap, MonitorSink};
use base_recorder::McapRecorder;
use base_recorder::peer::python_mcap;
use hil_sim::lockstep::{self, RunSettings};
use hil_sim::setup::Setup;
use serde_json::Value;

/// Only ends a hung test (a recorder that never writes): a passing one sees
/// its bytes within seconds.
const HANG_GUARD: Duration = Duration::from_secs(600);

/// Simulated seconds of the short run: the first plan, the scout's sense
/// trip and its result (about 36 s in), then both driving on.
const SHORT_S: f64 = 60.0;

fn demo_setup() -> Setup {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml");
    Setup::load(Some(&scenario), None, None).expect("the demo scenario loads")
}

fn topic<'a>(summary: &'a Value, topic: &str) -> &'a Value {
    summary["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == topic)
        .unwrap_or_else(|| panic!("no channel {topic}: {summary:#}"))
}

fn channel_list(summary: &Value) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = summary["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap().to_string(),
                c["schema"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_lockstep_recording_reads_back_in_the_python_reader() {
    let Some(py) = python_mcap() else { return };
    let setup = demo_setup();
    let m = &setup.loaded.mission;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("short.mcap");
    let rec = McapRecorder::create(&file, &MissionMap::new(m)).unwrap();
    let sinks: Vec<Box<dyn MonitorSink + Send>> = vec![Box::new(rec)];
    let run = |sinks| {
        lockstep::run(
            &setup,
            RunSettings {
                planner: "collab".into(),
                max_sim_s: SHORT_S,
                sinks,
                ..RunSettings::default()
            },
        )
        .expect("the run")
    };
    let (with, timing) = run(sinks);
    let (without, _) = run(Vec::new());
    assert_eq!(with, without, "a recorder never changes the run");
    assert!(timing.sink_errors.is_empty(), "{:?}", timing.sink_errors);

    let s = py.summarize(&file);
    assert_eq!(s["indexed"], true, "{s:#}");
    let names: Vec<String> = m.agents.iter().map(|a| a.id.clone()).collect();
    assert_eq!(
        channel_list(&s),
        base_recorder::peer::expected_channels(&names)
    );
    for c in s["channels"].as_array().unwrap() {
        let t = &c["topic"];
        assert_eq!(c["message_encoding"], "json", "{t}");
        assert_eq!(c["schema_encoding"], "jsonschema", "{t}");
        assert_eq!(c["monotonic"], true, "{t}");
        assert_eq!(c["timestamps_match"], true, "{t}");
        assert_eq!(c["missing_fields"], 0, "{t}");
        assert!(c["count"].as_u64().unwrap() > 0, "{t}: {c}");
    }
    // A view every 200 ms (and one at the end): poses and links at 5 Hz.
    let views = (SHORT_S * 5.0) as u64;
    for n in &names {
        for t in [format!("/robots/{n}/fix"), format!("/links/{n}")] {
            let count = topic(&s, &t)["count"].as_u64().unwrap();
            assert!(count > views * 9 / 10 && count <= views + 2, "{t}: {count}");
        }
    }
    assert_eq!(topic(&s, "/map/graph")["count"], 1);
    // The scout sensed the shortcut: the belief changed, a sense result arrived.
    assert!(topic(&s, "/map/belief")["count"].as_u64().unwrap() >= 2);
    let sense = &s["samples"]["/sense"]["first"];
    assert_eq!(sense["robot"], "jackal", "{sense}");
    assert_eq!(sense["state"], "blocked", "{sense}");
    assert_eq!(topic(&s, "/plan")["count"], topic(&s, "/planner")["count"]);
    let plan = &s["samples"]["/plan"]["first"];
    assert_eq!(plan["epoch"], 1);
    assert_eq!(plan["actions"].as_array().unwrap().len(), names.len());
    assert_eq!(plan["actions"][0]["robot"], "jackal");
    assert!(
        plan["expected_makespan_s"].as_f64().unwrap() > 100.0,
        "{plan}"
    );
    assert!(
        s["samples"]["/planner"]["first"]["decision_ms"]
            .as_f64()
            .unwrap()
            >= 0.0
    );
    // Decoded positions: WGS84 near the mission's datum, ENU near the start.
    let datum = m.graph.datum;
    for (i, n) in names.iter().enumerate() {
        let fix = &s["samples"][format!("/robots/{n}/fix")]["first"];
        let lat = fix["latitude"].as_f64().unwrap();
        let lon = fix["longitude"].as_f64().unwrap();
        assert!((lat - datum.lat_deg()).abs() < 0.005, "{fix}");
        assert!((lon - datum.lon_deg()).abs() < 0.005, "{fix}");
        assert_eq!(fix["frame_id"], n.as_str());
        let pose = &s["samples"][format!("/robots/{n}/pose")]["first"];
        assert_eq!(pose["frame_id"], "map");
        let start = m.graph.node(m.agents[i].start).enu;
        let p = &pose["pose"]["position"];
        let d = (p["x"].as_f64().unwrap() - start.0).hypot(p["y"].as_f64().unwrap() - start.1);
        assert!(d < 3.0, "{n} starts {d:.1} m from its start node");
        let q = &pose["pose"]["orientation"];
        let norm: f64 = ["x", "y", "z", "w"]
            .iter()
            .map(|k| q[k].as_f64().unwrap().powi(2))
            .sum();
        assert!((norm - 1.0).abs() < 1e-9, "{q}");
        let link = &s["samples"][format!("/links/{n}")]["last"];
        assert_eq!(link["state"], "ok", "{link}");
        assert!(link["srtt_ms"].as_u64().unwrap() > 0, "{link}");
    }
    let log = s["log"].as_array().unwrap();
    assert!(
        log.iter()
            .any(|l| l.as_str().unwrap().contains("team replanned")),
        "{log:?}"
    );
    assert_eq!(s["samples"]["/log"]["first"]["name"], "base");
}

/// The `hil_sim` binary next to this test binary.
fn hil_sim_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_hil_sim"))
}

#[test]
fn a_killed_recording_keeps_its_completed_chunks() {
    let Some(py) = python_mcap() else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("killed.mcap");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml");
    let mut child = Command::new(hil_sim_bin())
        .arg("run")
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--record")
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn hil_sim");
    // Kill it once a good part of the recording is on disk.
    let t0 = Instant::now();
    while std::fs::metadata(&file).map_or(0, |m| m.len()) < 400_000 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "hil_sim ended before the kill"
        );
        assert!(t0.elapsed() < HANG_GUARD, "no recording");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no finish, no summary, no footer
    child.wait().unwrap();
    let s = py.summarize(&file);
    assert_eq!(s["indexed"], false, "{s:#}");
    assert_eq!(s["recovered"], true);
    assert!(s["error"].is_string());
    let setup = demo_setup();
    let names: Vec<String> = setup
        .loaded
        .mission
        .agents
        .iter()
        .map(|a| a.id.clone())
        .collect();
    // Every channel was registered before the first message.
    assert_eq!(
        channel_list(&s),
        base_recorder::peer::expected_channels(&names)
    );
    assert!(s["messages"].as_u64().unwrap() > 1000, "{}", s["messages"]);
    for c in s["channels"].as_array().unwrap() {
        assert_eq!(c["monotonic"], true, "{c}");
        assert_eq!(c["timestamps_match"], true, "{c}");
    }
    assert_eq!(topic(&s, "/map/graph")["count"], 1);
    let fix = topic(&s, &format!("/robots/{}/fix", names[0]));
    assert!(fix["count"].as_u64().unwrap() > 50, "{fix}");
}

//! Mission recordings from the daemon, read back by the official Python MCAP
//! reader (`tests/peers/mcap_check.py`, gated by `base_recorder::peer`):
//! `base_daemon run --record` over pty links, and `base_daemon journal
//! export` of that run's journal and of a harness mission with operator
//! commands; its GIS export (`--geojson`, read back with the `geojson`
//! crate); and the export's clear errors (unreadable, corrupt and foreign
//! journals, an unwritable output), which never change the journal.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use base_core::coordinator::{OperatorCommand, Record};
use base_core::journal::Journal;
use base_core::planner::baseline::Baseline;
use base_recorder::peer::python_mcap;
use serde_json::Value;

use crate::support::daemon::*;
use crate::support::exec::Weather;
use crate::support::fig7_mission;
use crate::support::files::write_mission;
use crate::support::harness::{Harness, sim_config};
use crate::support::scripted_agent::AgentThread;

fn export(journal: &Path, mission: &Path, out: &Path) -> Output {
    export_to(journal, mission, &[("--mcap", out)])
}

/// `journal export` with outputs as `(flag, file)` pairs.
fn export_to(journal: &Path, mission: &Path, outs: &[(&str, &Path)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_base_daemon"));
    c.args(["journal", "export"])
        .arg(journal)
        .arg("--mission")
        .arg(mission);
    for (flag, file) in outs {
        c.arg(flag).arg(file);
    }
    c.output().expect("run base_daemon journal export")
}

fn text(o: &Output) -> String {
    format!(
        "status {}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Per topic: (schema name, message count), checking on the way that every
/// channel is JSON with a jsonschema schema, times are monotonic and match
/// the payloads, and no required field is missing.
fn channels(summary: &Value) -> BTreeMap<String, (String, u64)> {
    assert_eq!(summary["indexed"], true, "{summary:#}");
    summary["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .map(|c| {
            let topic = c["topic"].as_str().unwrap().to_string();
            assert_eq!(c["message_encoding"], "json", "{topic}");
            assert_eq!(c["schema_encoding"], "jsonschema", "{topic}");
            assert_eq!(c["monotonic"], true, "{topic}");
            assert_eq!(c["timestamps_match"], true, "{topic}");
            assert_eq!(c["missing_fields"], 0, "{topic}");
            (
                topic,
                (
                    c["schema"].as_str().unwrap().to_string(),
                    c["count"].as_u64().unwrap(),
                ),
            )
        })
        .collect()
}

fn assert_topics(ch: &BTreeMap<String, (String, u64)>, names: &[&str]) {
    let got: Vec<(String, String)> = ch
        .iter()
        .map(|(t, (s, _))| (t.clone(), s.clone()))
        .collect();
    assert_eq!(got, base_recorder::peer::expected_channels(names));
}

fn count(ch: &BTreeMap<String, (String, u64)>, topic: &str) -> u64 {
    ch.get(topic).map_or(0, |c| c.1)
}

fn plan_records(records: &[Record]) -> u64 {
    records
        .iter()
        .filter(|r| matches!(r, Record::Plan { .. }))
        .count() as u64
}

fn observations(records: &[Record]) -> u64 {
    records
        .iter()
        .map(|r| match r {
            Record::Result { result, .. } => result.observations.len() as u64,
            _ => 0,
        })
        .sum()
}

fn log_lines(summary: &Value) -> Vec<String> {
    summary["log"]
        .as_array()
        .expect("log")
        .iter()
        .filter_map(|l| l.as_str().map(str::to_string))
        .collect()
}

#[test]
fn the_daemon_records_a_mission_and_its_journal_exports_to_the_same_channels() {
    let Some(py) = python_mcap() else { return };
    let mut f = fixture();
    let live = f.dir.path().join("live.mcap");
    let mut args = f.args();
    args.extend(["--record".to_string(), live.display().to_string()]);
    let mut d = f.daemon_with(&args);
    let agents = f.agents();
    let status = wait_exit(&mut d, HANG_GUARD);
    let logs: Vec<_> = agents.into_iter().map(AgentThread::stop).collect();
    assert!(
        status.is_some_and(|s| s.success()),
        "{status:?}\n{}",
        f.log()
    );
    assert_mission_done(&f, &logs);
    let names: Vec<&str> = f.mission.agents.iter().map(|a| a.id.as_str()).collect();
    let (_, records) = Journal::open(&f.journal).unwrap();

    let s = py.summarize(&live);
    let ch = channels(&s);
    assert_topics(&ch, &names);
    for n in &names {
        // The scripted agents send no telemetry: links yes, poses no.
        assert!(count(&ch, &format!("/links/{n}")) > 0, "{s:#}");
        let l = &s["samples"][format!("/links/{n}")]["last"];
        assert!(["ok", "degraded", "lost"].contains(&l["state"].as_str().unwrap()));
        assert!(l["srtt_ms"].is_u64(), "{l}");
    }
    assert_eq!(count(&ch, "/map/graph"), 1);
    assert!(count(&ch, "/map/belief") >= 1);
    assert_eq!(count(&ch, "/plan"), plan_records(&records));
    assert_eq!(count(&ch, "/planner"), plan_records(&records));
    assert_eq!(count(&ch, "/sense"), observations(&records));
    assert!(count(&ch, "/log") > 0);
    // Daemon times are Unix-epoch ms: a recent date, as Foxglove shows it.
    let first = s["channels"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["first_ns"].as_u64())
        .min()
        .unwrap();
    assert!(first > 1_600_000_000_000_000_000, "{first}");
    let decision = &s["samples"]["/planner"]["first"];
    assert!(decision["decision_ms"].as_f64().is_some(), "{decision}");

    // The same mission from its journal.
    let exported = f.dir.path().join("export.mcap");
    let o = export(&f.journal, &f.mission_path, &exported);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("exported"),
        "{}",
        text(&o)
    );
    let e = py.summarize(&exported);
    let ech = channels(&e);
    assert_topics(&ech, &names);
    assert_eq!(count(&ech, "/plan"), count(&ch, "/plan"));
    assert_eq!(count(&ech, "/sense"), count(&ch, "/sense"));
    assert_eq!(
        e["samples"]["/sense"]["last"]["edge"],
        s["samples"]["/sense"]["last"]["edge"]
    );
    assert_eq!(
        e["samples"]["/plan"]["last"]["actions"],
        s["samples"]["/plan"]["last"]["actions"]
    );
    // No telemetry, no link figures in a journal; robots at their nodes.
    for (i, n) in names.iter().enumerate() {
        assert_eq!(count(&ech, &format!("/links/{n}")), 0);
        let fix = &e["samples"][format!("/robots/{n}/fix")];
        let goal = f.mission.graph.node(f.mission.agents[i].goal).geo;
        assert!((fix["last"]["latitude"].as_f64().unwrap() - goal.lat_deg()).abs() < 1e-6);
        assert!((fix["last"]["longitude"].as_f64().unwrap() - goal.lon_deg()).abs() < 1e-6);
    }
    assert_eq!(
        e["samples"]["/planner"]["first"]["decision_ms"],
        Value::Null
    );
    assert!(
        log_lines(&e)
            .last()
            .is_some_and(|l| l == "mission complete"),
        "{e:#}"
    );
}

/// A harness mission with a stop and a resume (and, with `report`, the
/// operator reporting the uncertain edge C-D blocked after it), its journal
/// written to a file and its mission to files that load back to the same
/// fingerprint.
fn harness_journal_with(
    dir: &Path,
    report: bool,
) -> (PathBuf, PathBuf, Vec<Record>, base_core::graph::Mission) {
    let m = fig7_mission();
    let mission_path = write_mission(dir, &m, "baseline");
    let m = base_core::load::load_any(&mission_path).unwrap();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m.clone(), Box::new(Baseline), w, sim_config());
    for _ in 0..2 {
        assert!(h.step());
    }
    h.operator(OperatorCommand::Stop);
    h.now += 1000;
    h.operator(OperatorCommand::Resume);
    if report {
        h.operator(OperatorCommand::Observe {
            edge: shared_msgs::EdgeId(2),
            traversable: false,
        });
    }
    assert!(h.run(1000), "the mission completes");
    let journal = dir.join("mission.journal");
    let (mut j, _) = Journal::open(&journal).unwrap();
    for r in &h.journal {
        j.append(r).unwrap();
    }
    (journal, mission_path, h.journal.clone(), m)
}

fn harness_journal(dir: &Path) -> (PathBuf, PathBuf, Vec<Record>, base_core::graph::Mission) {
    harness_journal_with(dir, false)
}

#[test]
fn an_operator_edge_report_in_a_journal_shows_in_the_log_and_the_belief() {
    let Some(py) = python_mcap() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (journal, mission_path, records, _) = harness_journal_with(dir.path(), true);
    assert!(records.iter().any(|r| matches!(
        r,
        Record::Operator {
            command: OperatorCommand::Observe { .. },
            ..
        }
    )));
    let out = dir.path().join("report.mcap");
    let o = export(&journal, &mission_path, &out);
    assert!(o.status.success(), "{}", text(&o));
    let s = py.summarize(&out);
    channels(&s);
    let log = log_lines(&s);
    assert!(
        log.iter()
            .any(|l| l == "operator report: edge C-D (e2) is BLOCKED; taken into the belief"),
        "{log:#?}"
    );
    let edge = &s["samples"]["/map/belief"]["last"]["properties"][2];
    assert_eq!(edge["state"], "blocked", "{edge}");
    assert_eq!(edge["source"], "operator", "{edge}");
}

#[test]
fn a_journal_with_operator_commands_exports_every_plan_result_and_command() {
    let Some(py) = python_mcap() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (journal, mission_path, records, m) = harness_journal(dir.path());
    let out = dir.path().join("fig7.mcap");
    let o = export(&journal, &mission_path, &out);
    assert!(o.status.success(), "{}", text(&o));
    let s = py.summarize(&out);
    let ch = channels(&s);
    let names: Vec<&str> = m.agents.iter().map(|a| a.id.as_str()).collect();
    assert_topics(&ch, &names);
    assert_eq!(count(&ch, "/plan"), plan_records(&records));
    assert_eq!(count(&ch, "/sense"), observations(&records));
    assert!(count(&ch, "/map/belief") >= 2, "prior and the blocked edge");
    let sensed = &s["samples"]["/sense"];
    assert!(sensed["first"]["state"].is_string(), "{sensed}");
    for (i, n) in names.iter().enumerate() {
        assert!(count(&ch, &format!("/robots/{n}/fix")) > 1);
        let fix = &s["samples"][format!("/robots/{n}/fix")];
        // Placed at the start node first, at the goal last.
        for (k, node) in [("first", m.agents[i].start), ("last", m.agents[i].goal)] {
            let g = m.graph.node(node).geo;
            assert!(
                (fix[k]["latitude"].as_f64().unwrap() - g.lat_deg()).abs() < 1e-6,
                "{fix}"
            );
        }
        let pose = &s["samples"][format!("/robots/{n}/pose")]["last"];
        assert_eq!(pose["frame_id"], "map");
        let (x, y) = m.graph.node(m.agents[i].goal).enu;
        assert!((pose["pose"]["position"]["x"].as_f64().unwrap() - x).abs() < 0.01);
        assert!((pose["pose"]["position"]["y"].as_f64().unwrap() - y).abs() < 0.01);
    }
    // The belief at the end shows the blocked edge in red.
    let belief = &s["samples"]["/map/belief"]["last"]["properties"];
    let blocked: Vec<&Value> = belief
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["state"] == "blocked")
        .collect();
    assert_eq!(blocked.len(), 1, "{belief}");
    assert_eq!(blocked[0]["edge"], 2);
    assert_eq!(
        blocked[0]["style"]["color"],
        base_recorder::message::BLOCKED_COLOR
    );
    // The operator's commands, the results and the commands are in the log.
    let log = log_lines(&s);
    for needle in [
        "mission stopped by the operator",
        "mission resumed",
        "saw C-D BLOCKED",
        "interrupt #",
        "mission complete",
    ] {
        assert!(log.iter().any(|l| l.contains(needle)), "{needle}: {log:#?}");
    }
    assert_eq!(s["samples"]["/log"]["first"]["name"], "base");
}

#[test]
fn journal_export_errors_name_the_problem_and_leave_the_journal_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (journal, mission_path, records, _) = harness_journal(dir.path());
    let original = std::fs::read(&journal).unwrap();
    let out = dir.path().join("out.mcap");

    // No such journal.
    let o = export(&dir.path().join("missing.journal"), &mission_path, &out);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("missing.journal"), "{}", text(&o));
    assert!(!out.exists());

    // Not a journal.
    let o = export(&mission_path, &mission_path, &out);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("not an Outrider journal"), "{}", text(&o));

    // Another mission's journal: refused by fingerprint, nothing written.
    let mut other = fig7_mission();
    other.name = "other".into();
    other.graph.edges[0].p_blocked = 0.25;
    std::fs::create_dir(dir.path().join("o")).unwrap();
    let other_path = write_mission(&dir.path().join("o"), &other, "baseline");
    let o = export(&journal, &other_path, &out);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("belongs to mission"), "{}", text(&o));
    assert!(text(&o).contains("fingerprint"), "{}", text(&o));
    assert!(!out.exists(), "nothing written for a foreign journal");

    // An output that cannot be written.
    let bad_out = dir.path().join("no/such/dir/out.mcap");
    let o = export(&journal, &mission_path, &bad_out);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("no/such/dir/out.mcap"), "{}", text(&o));

    // A damaged record in the middle: the records before it are exported.
    let damaged = dir.path().join("damaged.journal");
    let mut bytes = original.clone();
    let mut at = base_core::journal::MAGIC.len();
    let half = records.len() / 2;
    for r in &records[..half] {
        at += base_core::journal::encode_record(&damaged, r)
            .unwrap()
            .len();
    }
    // A payload byte of record `half` (after its 8-byte header).
    bytes[at + 9] ^= 0x55;
    std::fs::write(&damaged, &bytes).unwrap();
    let o = export(&damaged, &mission_path, &out);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let msg = text(&o);
    assert!(
        msg.contains(&format!("damaged at record {}", half + 1))
            && msg.contains(&format!("byte offset {at}"))
            && msg.contains(&format!("The {half} records before it were exported")),
        "{msg}"
    );
    assert_eq!(
        std::fs::read(&damaged).unwrap(),
        bytes,
        "the journal is untouched"
    );
    assert_eq!(std::fs::read(&journal).unwrap(), original);
    if let Some(py) = python_mcap() {
        let s = py.summarize(&out);
        let ch = channels(&s);
        assert_eq!(count(&ch, "/plan"), plan_records(&records[..half]));
    }

    // A torn last record (a crash mid-append): exported with a warning.
    let torn = dir.path().join("torn.journal");
    std::fs::write(&torn, &original[..original.len() - 3]).unwrap();
    let o = export(&torn, &mission_path, &out);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("cut short"), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains(&format!("exported {} records", records.len() - 1)),
        "{}",
        text(&o)
    );
}

/// A feature's `kind` and its positions (`[lon, lat]`).
fn feature_points(f: &geojson::Feature) -> (String, Vec<[f64; 2]>) {
    use geojson::GeometryValue;
    let kind = f
        .property("kind")
        .and_then(Value::as_str)
        .unwrap_or("")
        .to_string();
    let pts = match f.geometry.as_ref().map(|g| &g.value) {
        Some(GeometryValue::Point { coordinates }) => vec![[coordinates[0], coordinates[1]]],
        Some(GeometryValue::LineString { coordinates }) => {
            coordinates.iter().map(|p| [p[0], p[1]]).collect()
        }
        _ => Vec::new(),
    };
    (kind, pts)
}

#[test]
fn a_journal_exports_to_geojson_alone_or_beside_the_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let (journal, mission_path, records, m) = harness_journal(dir.path());
    let gj = dir.path().join("export.geojson");
    let o = export_to(&journal, &mission_path, &[("--geojson", &gj)]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("export.geojson"),
        "{}",
        text(&o)
    );
    let fc: geojson::FeatureCollection = std::fs::read_to_string(&gj).unwrap().parse().unwrap();
    let kinds: Vec<(String, Vec<[f64; 2]>)> = fc.features.iter().map(feature_points).collect();
    let count = |k: &str| kinds.iter().filter(|(x, _)| x == k).count();
    assert_eq!(count("edge"), m.graph.edges.len());
    assert_eq!(count("node"), m.graph.nodes.len());
    assert_eq!(count("sense") as u64, observations(&records));
    assert_eq!(count("track"), m.agents.len());
    assert_eq!(count("route"), m.agents.len());
    let near = |p: [f64; 2], n: shared_msgs::NodeId| {
        let g = m.graph.node(n).geo;
        (p[0] - g.lon_deg()).abs() < 1e-6 && (p[1] - g.lat_deg()).abs() < 1e-6
    };
    for (f, (kind, pts)) in fc.features.iter().zip(&kinds) {
        let robot = f.property("robot").and_then(Value::as_str);
        let Some(i) = robot.and_then(|r| m.agents.iter().position(|a| a.id == r)) else {
            continue;
        };
        let (start, goal) = (m.agents[i].start, m.agents[i].goal);
        match kind.as_str() {
            // Node to node, from the start to the goal, at the results' times.
            "track" => {
                assert!(
                    near(pts[0], start) && near(*pts.last().unwrap(), goal),
                    "{pts:?}"
                );
                assert_eq!(
                    f.property("source"),
                    Some(&Value::from("journal: nodes at result times"))
                );
                let times = f.property("times_s").unwrap().as_array().unwrap();
                assert_eq!(times.len(), pts.len());
                let t: Vec<f64> = times.iter().map(|t| t.as_f64().unwrap()).collect();
                assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
                let iso = f.property("coordTimes").unwrap().as_array().unwrap();
                assert_eq!(iso.len(), pts.len());
                assert!(iso[0].as_str().unwrap().ends_with('Z'), "{iso:?}");
            }
            "route" => {
                assert!(
                    near(pts[0], start) && near(*pts.last().unwrap(), goal),
                    "{pts:?}"
                );
                let nodes = f.property("nodes").unwrap().as_array().unwrap();
                assert_eq!(nodes[0], m.graph.node(start).name.as_str());
                assert_eq!(*nodes.last().unwrap(), m.graph.node(goal).name.as_str());
                assert_eq!(f.property("finish"), Some(&Value::from("at goal")));
                assert!(f.property("makespan_s").unwrap().as_f64().unwrap() > 0.0);
            }
            _ => {}
        }
    }
    // The blocked edge C-D: sensed blocked by a robot, and so in the final belief.
    let edge = fc
        .features
        .iter()
        .find(|f| {
            f.property("kind") == Some(&Value::from("edge"))
                && f.property("index") == Some(&Value::from(2))
        })
        .unwrap();
    assert_eq!(edge.property("state"), Some(&Value::from("blocked")));
    assert_eq!(edge.property("source"), Some(&Value::from("robot")));
    assert_eq!(edge.property("edge"), Some(&Value::from("C-D")));
    let sensed: Vec<&geojson::Feature> = fc
        .features
        .iter()
        .filter(|f| {
            f.property("kind") == Some(&Value::from("sense"))
                && f.property("edge") == Some(&Value::from("C-D"))
        })
        .collect();
    assert!(!sensed.is_empty());
    assert!(
        sensed
            .iter()
            .all(|f| f.property("result") == Some(&Value::from("blocked")))
    );

    // Both outputs at once; and neither is a usage error.
    let mcap = dir.path().join("both.mcap");
    let both = dir.path().join("both.geojson");
    let o = export_to(
        &journal,
        &mission_path,
        &[("--mcap", &mcap), ("--geojson", &both)],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        std::fs::read(&both).unwrap(),
        std::fs::read(&gj).unwrap(),
        "the same export"
    );
    assert!(std::fs::read(&mcap).unwrap().starts_with(b"\x89MCAP"));
    let o = export_to(&journal, &mission_path, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--mcap"), "{}", text(&o));
    // An unwritable GeoJSON output: named, exit 1, no file.
    let bad = dir.path().join("no/such/dir/out.geojson");
    let o = export_to(&journal, &mission_path, &[("--geojson", &bad)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("no/such/dir/out.geojson"), "{}", text(&o));
}

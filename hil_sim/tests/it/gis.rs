//! `--export-geojson`: a short Fig. 1 lockstep run exported with its ground
//! truth and read back with the `geojson` crate (feature kinds, WGS84 near
//! the datum, increasing track times, the sensed edge's final belief, the
//! run unchanged by the sink), and the binary writing it with `report.json`
//! byte-identical to a run without the export.

use std::path::Path;
use std::process::Command;

use geojson::{Feature, FeatureCollection, GeometryValue};
use hil_sim::demo::DemoReport;
use hil_sim::gis::{GisExports, TRUTH_TRACKS};
use hil_sim::lockstep::{self, RunSettings};
use hil_sim::setup::Setup;
use serde_json::{Value, json};

/// Simulated seconds: the first plan, the scout's sense trip and its
/// result (about 36 s in), the heavy vehicle's wait, both driving on.
const SHORT_S: f64 = 60.0;

fn demo_scenario() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml")
}

fn kind(f: &Feature) -> &str {
    f.property("kind").and_then(Value::as_str).unwrap_or("")
}

fn positions(f: &Feature) -> Vec<[f64; 2]> {
    match f.geometry.as_ref().map(|g| &g.value) {
        Some(GeometryValue::Point { coordinates }) => vec![[coordinates[0], coordinates[1]]],
        Some(GeometryValue::LineString { coordinates }) => {
            coordinates.iter().map(|p| [p[0], p[1]]).collect()
        }
        _ => Vec::new(),
    }
}

fn read(path: &Path) -> FeatureCollection {
    std::fs::read_to_string(path)
        .unwrap()
        .parse()
        .expect("a GeoJSON feature collection")
}

#[test]
fn a_lockstep_run_exports_its_ground_truth_as_geojson() {
    let setup = Setup::load(Some(&demo_scenario()), None, None).expect("the demo scenario loads");
    let m = &setup.loaded.mission;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("short.geojson");
    let mut gis = GisExports::new(&file);
    let mut settings = RunSettings {
        max_sim_s: SHORT_S,
        ..RunSettings::default()
    };
    gis.attach(&setup, 0, "collab", &mut settings);
    let (with, timing) = lockstep::run(&setup, settings).expect("the run");
    let plain = RunSettings {
        max_sim_s: SHORT_S,
        ..RunSettings::default()
    };
    let (without, _) = lockstep::run(&setup, plain).expect("the run");
    assert_eq!(with, without, "the export never changes the run");
    assert!(timing.sink_errors.is_empty(), "{:?}", timing.sink_errors);
    let report = DemoReport {
        mission: m.name.clone(),
        seed: setup.scenario.seed,
        blocked: setup.blocked_names(),
        runs: vec![with.clone()],
    };
    let written = gis.write(&setup, &report).expect("written");
    assert_eq!(written, std::slice::from_ref(&file));

    let fc = read(&file);
    let count = |k: &str| fc.features.iter().filter(|f| kind(f) == k).count();
    assert_eq!(count("edge"), m.graph.edges.len());
    assert_eq!(count("node"), m.graph.nodes.len());
    assert_eq!(count("track"), m.agents.len());
    // A robot still short of its first node has no route line yet.
    let moved = with.agents.iter().filter(|a| a.route.len() >= 2).count();
    assert!(moved >= 1, "the scout reached a node");
    assert_eq!(count("route"), moved);
    let waits: usize = with.agents.iter().map(|a| a.waits.len()).sum();
    assert!(waits >= 1, "the heavy vehicle waits for the scout");
    assert_eq!(count("wait"), waits);
    assert_eq!(count("sense"), 1, "the scout senses the shortcut once");
    let datum = m.graph.datum;
    for f in &fc.features {
        assert_eq!(f.property("planner"), Some(&json!("collab")));
        for p in positions(f) {
            // [lon, lat], within a few km of the datum.
            assert!((p[0] - datum.lon_deg()).abs() < 0.05, "{p:?}");
            assert!((p[1] - datum.lat_deg()).abs() < 0.05, "{p:?}");
        }
    }
    for (i, a) in with.agents.iter().enumerate() {
        let track = fc
            .features
            .iter()
            .find(|f| kind(f) == "track" && f.property("robot") == Some(&json!(a.id)))
            .unwrap();
        assert_eq!(track.property("source"), Some(&json!(TRUTH_TRACKS)));
        let vehicle = setup.loaded.vehicles[i].name();
        assert_eq!(track.property("vehicle"), Some(&json!(vehicle)));
        let times: Vec<f64> =
            serde_json::from_value(track.property("times_s").unwrap().clone()).unwrap();
        assert_eq!(times.len(), positions(track).len());
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
        assert_eq!(times.last().copied(), Some(with.sim_time_s));
        // The true track: every sample of the report, one per time.
        assert_eq!(times.len(), a.trajectory.len() - 1);
    }
    // The sense result and the final belief of the edge agree with the run.
    let sense = fc.features.iter().find(|f| kind(f) == "sense").unwrap();
    assert_eq!(sense.property("robot"), Some(&json!("jackal")));
    assert_eq!(sense.property("result"), Some(&json!("blocked")));
    let index = sense.property("edge_index").unwrap().as_u64().unwrap() as usize;
    assert_eq!(with.belief[index], "blocked");
    let edge = fc
        .features
        .iter()
        .find(|f| kind(f) == "edge" && f.property("index") == Some(&json!(index)))
        .unwrap();
    assert_eq!(edge.property("state"), Some(&json!("blocked")));
    assert_eq!(edge.property("source"), Some(&json!("robot")));
    assert_eq!(edge.property("settled_by"), Some(&json!("jackal")));
    assert_eq!(edge.property("edge"), sense.property("edge"));
    // The wait is where the heavy vehicle stood, from when the run says.
    let husky = &with.agents[1];
    let wait = fc.features.iter().find(|f| kind(f) == "wait").unwrap();
    assert_eq!(wait.property("robot"), Some(&json!(husky.id)));
    assert_eq!(
        wait.property("duration_s"),
        Some(&json!(husky.waits[0].duration_s))
    );
    assert_eq!(
        wait.property("start_s"),
        Some(&json!(husky.waits[0].start_s))
    );
}

#[test]
fn the_binary_exports_geojson_and_leaves_report_json_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &str, export: Option<&Path>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_hil_sim"));
        c.args(["run", "--max-sim-s", "40", "--scenario"])
            .arg(demo_scenario())
            .arg("--out")
            .arg(dir.path().join(out));
        if let Some(f) = export {
            c.arg("--export-geojson").arg(f);
        }
        let o = c.output().expect("hil_sim runs");
        // 40 s is short of the mission's end: exit 3 (timed out), outputs written.
        assert_eq!(
            o.status.code(),
            Some(3),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let file = dir.path().join("run.geojson");
    let stdout = run("with", Some(&file));
    assert!(
        stdout.contains(&format!("exported {}", file.display())),
        "{stdout}"
    );
    run("without", None);
    let report = |d: &str| std::fs::read(dir.path().join(d).join("report.json")).unwrap();
    assert_eq!(
        report("with"),
        report("without"),
        "report.json is byte-identical"
    );
    let fc = read(&file);
    assert!(fc.features.iter().any(|f| kind(f) == "sense"));
    assert!(
        fc.features
            .iter()
            .all(|f| f.property("planner") == Some(&json!("collab")))
    );
    // --processes exports through the daemon's journal instead.
    let o = Command::new(env!("CARGO_BIN_EXE_hil_sim"))
        .args(["run", "--processes", "--export-geojson"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("journal export --geojson"));
}

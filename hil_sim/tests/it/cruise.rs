//! The robot drives at its speed (issue #18): in the lockstep loop (real
//! firmware: EKF, occupancy grid, A*, MPPI; simulated vehicle and sensors),
//!
//! - on a straight, clear 40 m edge, the scout (Jackal class, 2.0 m/s) and the
//!   heavy vehicle (Husky class, 0.25 m/s) each cruise at ≥ 90 % of the speed
//!   limit the mission gives them (`speed_mps` → `VehicleLimits::max_v`), over
//!   the middle 20 m of the edge (acceleration and braking excluded);
//! - in the Fig. 1 world (`examples/fig1/demo.toml`, collaborative, shortcut
//!   blocked) the first drive of each robot — the scout's SJ→N2, the heavy
//!   vehicle's SH→W1 after its wait — takes the graph model's time (edge length /
//!   `speed_mps`) within 15 %.
//!
//! Every time here is simulated time (the report's trajectory samples, every
//! `TRACE_PERIOD_MS`), never the wall clock.

use std::path::{Path, PathBuf};

use agent_fw::executor::ExecutorConfig;
use hil_sim::lockstep::{
    self, AgentReport, GOAL_TRUTH_TOLERANCE_M, RunReport, RunSettings, TrackPoint,
};
use hil_sim::scenario::Scenario;
use hil_sim::setup::{Setup, edge_by_name};
use shared_msgs::GeoPoint;
use shared_msgs::geo::LocalFrame;

/// Length of the straight test edge, m.
const EDGE_M: f64 = 40.0;
/// The cruise window: from this far along the edge …
const CRUISE_FROM_M: f64 = 10.0;
/// … to this far (the middle half).
const CRUISE_TO_M: f64 = 30.0;
/// Lowest cruise speed accepted, as a fraction of `speed_mps`.
const MIN_CRUISE_FRACTION: f64 = 0.9;
/// Largest deviation of a driven leg from the graph model's time, as a fraction.
const LEG_TOLERANCE: f64 = 0.15;
/// The datum of the test graphs (the Fig. 1 playing fields), degrees.
const LAT0: f64 = 42.3566;
const LON0: f64 = -71.1018;

/// Writes a one-robot mission on a straight, known-open edge A→B, `EDGE_M` long,
/// pointing East, into `dir`; returns the mission file.
fn straight_mission(dir: &Path, id: &str, speed_mps: f64, vehicle: &str) -> PathBuf {
    let frame = LocalFrame::new(GeoPoint::from_degrees(LAT0, LON0));
    let (lat_b, lon_b) = frame.to_geo_deg(EDGE_M, 0.0);
    let graph = format!(
        r#"{{"type": "FeatureCollection", "features": [
  {{"type": "Feature", "properties": {{"node": "A"}}, "geometry": {{"type": "Point", "coordinates": [{LON0}, {LAT0}]}}}},
  {{"type": "Feature", "properties": {{"node": "B"}}, "geometry": {{"type": "Point", "coordinates": [{lon_b}, {lat_b}]}}}},
  {{"type": "Feature", "properties": {{"from": "A", "to": "B", "p_blocked": 0.0}}, "geometry": {{"type": "LineString", "coordinates": [[{LON0}, {LAT0}], [{lon_b}, {lat_b}]]}}}}
]}}"#
    );
    std::fs::write(dir.join("straight.geojson"), graph).expect("write the graph");
    let mission = format!(
        "name = \"straight\"\ngraph = \"straight.geojson\"\n\n[[agent]]\nid = \"{id}\"\n\
         speed_mps = {speed_mps:?}\nstart = \"A\"\ngoal = \"B\"\nvehicle = \"{vehicle}\"\n"
    );
    let path = dir.join("straight.toml");
    std::fs::write(&path, mission).expect("write the mission");
    path
}

fn run(setup: &Setup, planner: &str) -> RunReport {
    let settings = RunSettings {
        planner: planner.into(),
        max_sim_s: setup.default_cap_s(),
        ..RunSettings::default()
    };
    let (report, _timing) = lockstep::run(setup, settings).expect("the lockstep run");
    assert!(
        report.complete,
        "{planner}: outcome {} (events:\n{})",
        report.outcome,
        report.events.join("\n")
    );
    report
}

fn agent<'a>(report: &'a RunReport, id: &str) -> &'a AgentReport {
    report
        .agents
        .iter()
        .find(|a| a.id == id)
        .unwrap_or_else(|| panic!("no agent `{id}` in the report"))
}

/// Mean speed along the East axis over `[from, to]` metres from `x0`: the first
/// trajectory sample at or past `from` to the last one before `to`.
fn cruise_speed(track: &[TrackPoint], x0: f64, from: f64, to: f64) -> f64 {
    let along = |p: &TrackPoint| p.enu.0 - x0;
    let a = track
        .iter()
        .find(|p| along(p) >= from)
        .expect("the robot passes the start of the cruise window");
    let b = track
        .iter()
        .rev()
        .find(|p| along(p) <= to)
        .expect("the robot is in the cruise window");
    assert!(b.t_s - a.t_s > 0.0, "no time inside the cruise window");
    (along(b) - along(a)) / (b.t_s - a.t_s)
}

/// One robot alone on the straight edge: its cruise speed, m/s.
fn straight_cruise(id: &str, speed_mps: f64, vehicle: &str) -> f64 {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let mission = straight_mission(dir.path(), id, speed_mps, vehicle);
    let setup = Setup::from_scenario(Scenario::plain(&mission, 7)).expect("the mission loads");
    let g = setup.graph();
    let a = g.node(g.node_by_name("A").expect("node A")).enu;
    let len = g.edges[0].length_m;
    assert!((len - EDGE_M).abs() < 0.05, "the test edge is {len} m long");
    let report = run(&setup, "baseline");
    let robot = agent(&report, id);
    assert!(robot.reached_goal_region, "{id} did not reach B");
    let v = cruise_speed(&robot.trajectory, a.0, CRUISE_FROM_M, CRUISE_TO_M);
    eprintln!(
        "{id} ({vehicle}, {speed_mps} m/s): cruise {v:.3} m/s = {:.1} % over {CRUISE_FROM_M}–{CRUISE_TO_M} m; \
         at B's region after {:?} s, drove {:.2} m",
        100.0 * v / speed_mps,
        robot.finished_at_s,
        robot.driven_m
    );
    v
}

/// One robot alone on the straight edge cruises within `[MIN_CRUISE_FRACTION, 1.02]` ×
/// its `speed_mps`.
fn assert_cruises_at(id: &str, speed_mps: f64, vehicle: &str) {
    let v = straight_cruise(id, speed_mps, vehicle);
    assert!(
        (MIN_CRUISE_FRACTION * speed_mps..=1.02 * speed_mps).contains(&v),
        "{id} cruised at {v:.3} m/s, not in [{MIN_CRUISE_FRACTION}, 1.02] × {speed_mps} m/s"
    );
}

#[test]
fn the_scout_cruises_at_its_speed_on_a_straight_edge() {
    assert_cruises_at("jackal", 2.0, "scout");
}

#[test]
fn the_heavy_vehicle_cruises_at_its_speed_on_a_straight_edge() {
    assert_cruises_at("husky", 0.25, "heavy");
}

/// The time from leaving `from` (the last sample still within 0.25 m of it)
/// to the first sample inside the goal region of node `to` (its radius plus
/// [`GOAL_TRUTH_TOLERANCE_M`]: the robot stops once its *estimate* is inside), s.
fn leg_time(setup: &Setup, robot: &AgentReport, from: &str, to: &str) -> f64 {
    let g = setup.graph();
    let enu = |name: &str| g.node(g.node_by_name(name).expect("node")).enu;
    let (start, goal) = (enu(from), enu(to));
    let radius = f64::from(ExecutorConfig::default().goal_radius_m) + GOAL_TRUTH_TOLERANCE_M;
    let dist = |p: &TrackPoint, q: (f64, f64)| (p.enu.0 - q.0).hypot(p.enu.1 - q.1);
    let track = &robot.trajectory;
    let arrive = track
        .iter()
        .position(|p| dist(p, goal) <= radius)
        .unwrap_or_else(|| panic!("{} never reached {to}", robot.id));
    let depart = track[..arrive]
        .iter()
        .rposition(|p| dist(p, start) <= 0.25)
        .unwrap_or_else(|| panic!("{} never was at {from}", robot.id));
    track[arrive].t_s - track[depart].t_s
}

#[test]
fn the_first_legs_of_fig1_take_the_graph_models_time() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml");
    let setup = Setup::load(Some(&path), None, None).expect("the demo scenario loads");
    let report = run(&setup, "collab");
    let g = setup.graph();
    let agents = &setup.loaded.mission.agents;
    for (id, from, to) in [("jackal", "SJ", "N2"), ("husky", "SH", "W1")] {
        let spec = agents
            .iter()
            .find(|a| a.id == id)
            .expect("agent in the mission");
        let e = edge_by_name(g, &format!("{from}-{to}")).expect("the leg is an edge");
        let model = g.edges[e].length_m / spec.speed_mps;
        let robot = agent(&report, id);
        assert_eq!(
            robot.route.get(..2),
            Some(&[from.to_string(), to.to_string()][..]),
            "{id}: route {:?}",
            robot.route
        );
        let t = leg_time(&setup, robot, from, to);
        eprintln!(
            "{id} {from}→{to}: {t:.1} s driven, graph model {model:.1} s ({:+.1} %)",
            100.0 * (t - model) / model
        );
        assert!(
            (t - model).abs() <= LEG_TOLERANCE * model,
            "{id} {from}→{to}: {t:.1} s, the graph model says {model:.1} s (± {} %)",
            100.0 * LEG_TOLERANCE
        );
    }
}

//! A run stopped by the simulation cap says so: outcome `TimedOut`, no
//! makespan, a line in the table naming the cap, and a non-zero exit; and the
//! default cap comes from the mission.

use std::path::Path;
use std::process::Command;

use hil_sim::demo;
use hil_sim::lockstep::{self, RunSettings, TIMED_OUT};
use hil_sim::setup::Setup;

const CAP_S: f64 = 20.0;

fn demo_scenario() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml")
}

#[test]
fn a_run_that_hits_the_cap_reports_timed_out() {
    let setup = Setup::load(Some(&demo_scenario()), None, None).expect("the demo scenario loads");
    let (report, timing) = lockstep::run(
        &setup,
        RunSettings {
            max_sim_s: CAP_S,
            ..RunSettings::default()
        },
    )
    .expect("the run");
    assert_eq!(report.outcome, TIMED_OUT);
    assert!(!report.complete);
    assert_eq!(report.makespan_s, None);
    assert!(report.sim_time_s >= CAP_S && report.sim_time_s < CAP_S + 1.0);
    let table = demo::table(
        &demo::DemoReport {
            mission: setup.loaded.mission.name.clone(),
            seed: setup.scenario.seed,
            blocked: setup.blocked_names(),
            runs: vec![report],
        },
        &[timing],
    );
    assert!(
        table.contains("TIMED OUT") && table.contains("cap of 20 s"),
        "{table}"
    );
}

#[test]
fn the_binary_exits_non_zero_at_the_cap() {
    let out = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_hil_sim"))
        .args(["run", "--max-sim-s", "20", "--scenario"])
        .arg(demo_scenario())
        .arg("--out")
        .arg(out.path())
        .output()
        .expect("hil_sim runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.code(), Some(3), "{stdout}");
    assert!(stdout.contains("TIMED OUT"), "{stdout}");
    let report = std::fs::read_to_string(out.path().join("report.json")).unwrap();
    assert!(report.contains("\"outcome\": \"TimedOut\""), "{report}");
}

#[test]
fn the_default_cap_comes_from_the_mission() {
    use hil_sim::setup::{CAP_FACTOR, CAP_FLOOR_S};
    let setup = Setup::load(Some(&demo_scenario()), None, None).expect("the demo scenario loads");
    let m = &setup.loaded.mission;
    // fig1: the husky's guaranteed route (the detour) at 0.25 m/s is the longest.
    let husky = m.agents.iter().position(|a| a.id == "husky").unwrap();
    let detour_m = m.route_bounds()[husky].guaranteed_m.unwrap();
    assert!((detour_m - 158.6).abs() < 0.1, "{detour_m}");
    assert_eq!(setup.default_cap_s(), CAP_FACTOR * detour_m / 0.25);
    // A mission whose routes are short gets the floor.
    let mut short = setup.clone();
    for a in &mut short.loaded.mission.agents {
        a.speed_mps = 100.0;
    }
    assert_eq!(short.default_cap_s(), CAP_FLOOR_S);
}

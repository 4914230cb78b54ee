//! A run stopped by the simulation cap says so: outcome `TimedOut`, no
//! makespan, a line in the table naming the cap, and a non-zero exit.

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

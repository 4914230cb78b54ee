//! The mission's loader warnings at `hil_sim run`/`demo` start: logged once
//! each, or with `--strict` an error naming them (exit 1, as a bad mission).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hil_sim::setup::{Setup, SetupError};

/// The fig1 mission in `dir` with a Polygon added to its graph (feature #18);
/// returns the mission and the warning's text.
fn fig1_with_a_polygon(dir: &Path) -> (PathBuf, String) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1");
    let mut graph: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("fig1.geojson")).unwrap()).unwrap();
    graph["features"].as_array_mut().unwrap().push(serde_json::json!({
        "type": "Feature", "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [[[-71.1015, 42.3569], [-71.1014, 42.3569], [-71.1014, 42.3570], [-71.1015, 42.3569]]]}}));
    std::fs::write(dir.join("fig1.geojson"), graph.to_string()).unwrap();
    std::fs::copy(src.join("fig1.toml"), dir.join("fig1.toml")).unwrap();
    let warning = format!(
        "{}: feature #18: ignored a feature with Polygon (only Point nodes and LineString edges are read)",
        dir.join("fig1.geojson").display()
    );
    (dir.join("fig1.toml"), warning)
}

fn hil_sim(args: &[&str], mission: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hil_sim"))
        .args(args)
        .arg("--mission")
        .arg(mission)
        .arg("--out")
        .arg(out)
        .env_remove("RUST_LOG")
        .output()
        .expect("hil_sim runs")
}

#[test]
fn strict_setup_refuses_a_mission_with_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let (mission, warning) = fig1_with_a_polygon(dir.path());
    let setup = Setup::load_checked(None, Some(&mission), None, false).unwrap();
    assert_eq!(setup.loaded.warnings.len(), 1);
    assert_eq!(setup.loaded.warnings[0].to_string(), warning);
    match Setup::load_checked(None, Some(&mission), None, true) {
        Err(SetupError::Strict(e)) => assert_eq!(e.warnings, setup.loaded.warnings),
        other => panic!("{other:?}"),
    }
}

#[test]
fn run_and_demo_with_strict_exit_1_naming_the_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (mission, warning) = fig1_with_a_polygon(dir.path());
    for cmd in ["run", "demo"] {
        let out = hil_sim(&[cmd, "--strict"], &mission, &dir.path().join("out"));
        assert_eq!(out.status.code(), Some(1), "{cmd}");
        assert_eq!(
            String::from_utf8_lossy(&out.stderr),
            format!("hil_sim: --strict: warning: {warning}\n"),
            "{cmd}"
        );
        assert!(out.stdout.is_empty(), "{cmd}");
    }
}

#[test]
fn run_logs_each_warning_once_on_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let (mission, warning) = fig1_with_a_polygon(dir.path());
    let out = hil_sim(
        &["run", "--max-sim-s", "1"],
        &mission,
        &dir.path().join("out"),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Stopped by the cap: exit 3 (see `cap`), after logging the warning once.
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    let logged: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("feature #18"))
        .collect();
    assert_eq!(logged.len(), 1, "{stderr}");
    assert!(
        logged[0].contains(" WARN ") && logged[0].ends_with(&warning),
        "{}",
        logged[0]
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("feature #18"));
}

//! The mission's loader warnings at `hil_sim run`/`demo` start: logged once
//! each, or with `--strict` an error naming them (exit 1, as a bad mission).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use base_core::load::WarningKind;
use hil_sim::setup::{Setup, SetupError};

/// The loader-warning fixture (shared with base_daemon's tests): a valid
/// mission whose graph holds one Polygon.
fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/warnings/mission.toml")
}

/// The fixture's one warning, as the library words it.
fn warning() -> String {
    let setup = Setup::load(None, Some(&fixture()), None).unwrap();
    assert_eq!(setup.loaded.warnings.len(), 1);
    setup.loaded.warnings[0].to_string()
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
    let (mission, warning) = (fixture(), warning());
    let setup = Setup::load_checked(None, Some(&mission), None, false).unwrap();
    assert_eq!(
        setup.loaded.warnings[0].kind,
        WarningKind::IgnoredFeature {
            geometry: "Polygon".into()
        }
    );
    assert!(warning.ends_with(": feature #3: ignored a feature with Polygon (only Point nodes and LineString edges are read)"), "{warning}");
    match Setup::load_checked(None, Some(&mission), None, true) {
        Err(SetupError::Strict(e)) => assert_eq!(e.warnings, setup.loaded.warnings),
        other => panic!("{other:?}"),
    }
}

#[test]
fn run_and_demo_with_strict_exit_1_naming_the_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (mission, warning) = (fixture(), warning());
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
    let (mission, warning) = (fixture(), warning());
    let out = hil_sim(
        &["run", "--max-sim-s", "1"],
        &mission,
        &dir.path().join("out"),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Stopped by the cap: exit 3 (see `cap`), after logging the warning once.
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    let warn_lines: Vec<&str> = stderr.lines().filter(|l| l.contains(" WARN ")).collect();
    assert_eq!(warn_lines.len(), 1, "{stderr}");
    assert!(warn_lines[0].ends_with(&warning), "{stderr}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("Polygon"));
}

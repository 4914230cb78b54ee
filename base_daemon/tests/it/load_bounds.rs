//! Numbers and file sizes a file or a flag asks for are bounded before
//! anything is allocated: the real `base_daemon` binary (`validate`, `eval`)
//! refuses an out-of-range field or flag, or an endless graph file, with a
//! message naming the field (or file), its value and the valid range, and a
//! normal non-zero exit (never an abort on a failed allocation).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Longest a refused run may take; a regression that reads or allocates
/// without bound is killed after it instead of hanging the test run.
const DEADLINE: Duration = Duration::from_secs(60);

fn fig1_geojson() -> PathBuf {
    crate::load_common::fig1_dir()
        .join("fig1.geojson")
        .canonicalize()
        .unwrap()
}

/// `base_daemon ARGS`, killed after [`DEADLINE`].
fn daemon(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run base_daemon");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if t0.elapsed() > DEADLINE {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A clean refusal of a file: exit status 1 (not a signal, not success) and
/// a message on stderr containing every one of `needles`.
fn assert_refused(out: &Output, needles: &[&str]) {
    assert_refused_with(out, 1, needles);
}

/// A clean refusal with exit status `code` (2: a usage error of a flag).
fn assert_refused_with(out: &Output, code: i32, needles: &[&str]) {
    let err = text(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(code),
        "expected exit {code}, got {:?}\nstderr: {err}",
        out.status
    );
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from stderr:\n{err}");
    }
}

/// The fig1 mission with `planner` as its `[planner]` body and `agent_extra`
/// replacing the jackal's speed line; the graph given by absolute path.
fn mission(dir: &Path, graph: &Path, planner: &str, jackal_speed: &str) -> PathBuf {
    let toml = format!(
        "name = \"bounds\"\ngraph = \"{}\"\n\n[planner]\n{planner}\n\n\
         [[agent]]\nid = \"jackal\"\nspeed_mps = {jackal_speed}\nstart = \"SJ\"\ngoal = \"GJ\"\n\n\
         [[agent]]\nid = \"husky\"\nspeed_mps = 0.25\nstart = \"SH\"\ngoal = \"GH\"\n",
        graph.display()
    );
    let path = dir.join("bounds.toml");
    std::fs::write(&path, toml).unwrap();
    path
}

fn mission_with_planner(dir: &Path, planner: &str) -> PathBuf {
    mission(dir, &fig1_geojson(), planner, "2.0")
}

#[test]
fn in_range_mission_still_validates() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission_with_planner(dir.path(), "rollouts = 64\nbudget_ms = 200");
    let out = daemon(&["validate", m.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

#[test]
fn validate_refuses_rollouts_beyond_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission_with_planner(dir.path(), "rollouts = 4294967295");
    let out = daemon(&["validate", m.to_str().unwrap()]);
    assert_refused(
        &out,
        &["rollouts", "4294967295", "[1, 4096]", "bounds.toml:"],
    );
}

#[test]
fn eval_refuses_rollouts_beyond_the_range_without_aborting() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission_with_planner(dir.path(), "rollouts = 4294967295");
    let out = daemon(&[
        "eval",
        "--mission",
        m.to_str().unwrap(),
        "--planners",
        "collab",
        "--trials",
        "1",
    ]);
    assert_refused(&out, &["rollouts", "4294967295", "[1, 4096]"]);
}

#[test]
fn validate_refuses_a_budget_and_a_rollouts_count_below_and_above() {
    let dir = tempfile::tempdir().unwrap();
    for (planner, field, value) in [
        ("rollouts = 0", "rollouts", "0"),
        ("rollouts = -3", "rollouts", "-3"),
        ("rollouts = 4294967296", "rollouts", "4294967296"),
        ("budget_ms = 0", "budget_ms", "0"),
        (
            "budget_ms = 9223372036854775807",
            "budget_ms",
            "9223372036854775807",
        ),
    ] {
        let m = mission_with_planner(dir.path(), planner);
        let out = daemon(&["validate", m.to_str().unwrap()]);
        assert_refused(&out, &[field, value]);
    }
}

#[test]
fn validate_refuses_non_finite_and_absurd_speeds() {
    let dir = tempfile::tempdir().unwrap();
    for speed in ["nan", "inf", "1e300", "1e-300", "-2.0"] {
        let m = mission(dir.path(), &fig1_geojson(), "", speed);
        let out = daemon(&["validate", m.to_str().unwrap()]);
        assert_refused(&out, &["speed_mps", "jackal"]);
    }
}

#[test]
fn eval_flags_out_of_range_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission_with_planner(dir.path(), "rollouts = 8");
    let m = m.to_str().unwrap();
    for (flag, value, range) in [
        ("--rollouts", "4294967295", "[1, 4096]"),
        ("--rollouts", "0", "[1, 4096]"),
        ("--trials", "18446744073709551615", "[1, 100000]"),
        ("--trials", "0", "[1, 100000]"),
        ("--threads", "1000000", "[0, 256]"),
        ("--budget-ms", "18446744073709551615", "[1, 600000]"),
    ] {
        let mut args = vec!["eval", "--mission", m, "--planners", "baseline"];
        if flag != "--trials" {
            args.extend(["--trials", "2"]);
        }
        args.extend([flag, value]);
        let out = daemon(&args);
        assert_refused_with(&out, 2, &[flag, value, range]);
    }
}

#[test]
fn graph_that_never_ends_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission(dir.path(), Path::new("/dev/zero"), "", "2.0");
    let out = daemon(&["validate", m.to_str().unwrap()]);
    assert_refused(&out, &["/dev/zero", "limit"]);
    let out = daemon(&[
        "eval",
        "--mission",
        m.to_str().unwrap(),
        "--planners",
        "baseline",
        "--trials",
        "1",
    ]);
    assert_refused(&out, &["/dev/zero", "limit"]);
}

#[test]
fn ctp_and_mission_files_that_never_end_are_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let ctp = dir.path().join("endless.graph");
    let toml = dir.path().join("endless.toml");
    std::os::unix::fs::symlink("/dev/zero", &ctp).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &toml).unwrap();
    let out = daemon(&["eval", "--ctp", ctp.to_str().unwrap(), "--trials", "1"]);
    assert_refused(&out, &["endless.graph", "limit"]);
    let out = daemon(&["validate", toml.to_str().unwrap()]);
    assert_refused(&out, &["endless.toml", "limit"]);
}

#[test]
fn ctp_cost_beyond_the_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ctp = dir.path().join("huge.graph");
    std::fs::write(&ctp, "p 2 1\ne 1 2 1.0 1e300\n").unwrap();
    let out = daemon(&["validate", ctp.to_str().unwrap()]);
    assert_refused(&out, &["huge.graph:2", "cost", "1e300"]);
}

#[test]
fn eval_speed_flags_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let m = mission_with_planner(dir.path(), "rollouts = 8");
    let m = m.to_str().unwrap();
    let base = [
        "eval",
        "--mission",
        m,
        "--planners",
        "baseline",
        "--trials",
        "2",
    ];
    let with = |extra: &[&str]| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        daemon(&args)
    };
    let out = with(&["--true-speed", "nobody=0.5"]);
    assert_refused(
        &out,
        &["--true-speed: the mission has no agent `nobody` (agents: "],
    );
    let out = with(&["--true-speed", "jackal"]);
    assert_refused_with(&out, 2, &["`jackal`: expected AGENT=FACTOR"]);
    let out = with(&["--true-speed", "jackal=fast"]);
    assert_refused_with(&out, 2, &["the factor `fast` is not a number"]);
    let out = with(&["--speed-noise", "3"]);
    assert_refused(
        &out,
        &["speed noise = 3.0 is out of range (valid: [0.0, 1.0])"],
    );
    let out = with(&["--speeds", "fast"]);
    assert_refused_with(
        &out,
        2,
        &["unknown speed model `fast` (known: nominal, learned)"],
    );
    let out = with(&["--speeds", "learned", "--true-speed", "jackal=0.5"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
}

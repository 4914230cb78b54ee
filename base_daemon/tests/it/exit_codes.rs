//! The exit statuses the real binary documents, each with the exact text a
//! user reads: `run` exits 4 when the planner fails (after printing its
//! summary), `eval` exits 0 with its report, 1 on a file or setup error and 2
//! on a usage error (`--strict` refusals: `load_validate`).

use std::path::Path;
use std::process::{Command, Output};

use crate::support::daemon::*;

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn eval(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .arg("eval")
        .args(args)
        .output()
        .expect("run base_daemon eval")
}

/// `exact` solves single-agent problems only; on the two-agent test mission its
/// first decision fails, the daemon prints the summary with the reason and
/// exits 4 (not 1: the setup was fine, and the agents are told to hold).
#[test]
fn run_exits_4_when_the_planner_fails() {
    let mut f = fixture();
    let mut args = f.args();
    args.extend(["--planner".into(), "exact".into()]);
    let mut d = f.daemon_with(&args);
    let agents = f.agents();
    let status = wait_exit(&mut d, HANG_GUARD);
    let out = stdout_of(&mut d);
    for a in agents {
        a.stop();
    }
    let log = f.log();
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(4),
        "{status:?}\n{out}\n{log}"
    );
    let why = "planner `exact` cannot handle this problem: \
               it solves single-agent problems; this one has 2 agents";
    assert!(out.contains(why), "the summary names the failure:\n{out}");
}

fn shipped_fig1() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/fig1/fig1.toml")
        .canonicalize()
        .expect("examples/fig1/fig1.toml")
}

#[test]
fn eval_exits_0_with_its_report() {
    let m = shipped_fig1();
    let o = eval(&[
        "--mission",
        m.to_str().unwrap(),
        "--planners",
        "baseline",
        "--trials",
        "2",
        "--threads",
        "1",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let report: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
    assert_eq!(report["planners"][0]["name"], "baseline", "{report:#}");
    assert_eq!(report["per_trial"].as_array().map(Vec::len), Some(2));
}

#[test]
fn eval_exits_1_on_a_missing_file_naming_it() {
    let o = eval(&["--mission", "/nonexistent/mission.toml"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(
        stderr(&o).trim_end(),
        "eval: /nonexistent/mission.toml: cannot read: No such file or directory (os error 2)"
    );
}

#[test]
fn eval_exits_1_on_an_unknown_planner_naming_the_known_ones() {
    let m = shipped_fig1();
    let o = eval(&["--mission", m.to_str().unwrap(), "--planners", "greedy"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(
        stderr(&o).trim_end(),
        "eval: unknown planner `greedy` (known: collab, baseline, baseline-sync, clairvoyant, clairvoyant-sync, exact)"
    );
}

#[test]
fn eval_exits_1_on_a_true_speed_for_an_unknown_agent() {
    let m = shipped_fig1();
    let o = eval(&[
        "--mission",
        m.to_str().unwrap(),
        "--true-speed",
        "rover=0.9",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(
        stderr(&o).trim_end(),
        "eval: --true-speed: the mission has no agent `rover` (agents: jackal, husky)"
    );
}

#[test]
fn eval_exits_2_on_a_usage_error() {
    // No input at all.
    let o = eval(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        stderr(&o).contains("the following required arguments were not provided"),
        "{}",
        text(&o)
    );
    // A number out of its range, named with the range.
    let m = shipped_fig1();
    let o = eval(&["--mission", m.to_str().unwrap(), "--trials", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        stderr(&o).starts_with(
            "error: invalid value '0' for '--trials <TRIALS>': out of range (valid: [1, 100000])"
        ),
        "{}",
        text(&o)
    );
    // The help says what each status means.
    let o = eval(&["--help"]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("Exit status: 0 the report was printed"),
        "{}",
        text(&o)
    );
}

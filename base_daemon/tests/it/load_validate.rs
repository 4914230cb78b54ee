//! `base_daemon validate` as an operator runs it: the summary of the shipped
//! example, and exit code 1 with a message naming the problem otherwise.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use base_core::load::load_mission;
use base_core::paths::{dijkstra, lengths_where};

fn fig1() -> PathBuf {
    crate::load_common::fig1_dir().join("fig1.toml")
}

fn validate(path: &Path) -> Output {
    validate_with(path, &[])
}

fn validate_with(path: &Path, flags: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .arg("validate")
        .args(flags)
        .arg(path)
        .env_remove("RUST_LOG")
        .output()
        .expect("run base_daemon")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn fig1_summary_lists_agents_routes_and_the_unknown_edge() {
    let out = validate(&fig1());
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    assert!(
        stdout.contains("graph: 9 nodes, 9 edges, 1 unknown"),
        "{stdout}"
    );
    assert!(stdout.contains("  N1 -- N2  p_blocked 0.600"), "{stdout}");
    // With the index an operator's `report e<N>` names it by.
    let m = load_mission(&fig1()).unwrap();
    let n1_n2 = m
        .graph
        .edges_between(
            m.graph.node_by_name("N1").unwrap(),
            m.graph.node_by_name("N2").unwrap(),
        )
        .first()
        .copied()
        .unwrap();
    let listed = format!(" m  (e{n1_n2})");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("  N1 -- N2") && l.ends_with(&listed)),
        "{stdout}"
    );
    // Route lengths as the library computes them, over known edges and over all.
    let g = &m.graph;
    for a in &m.agents {
        let known = dijkstra(g, a.start, lengths_where(g, |e| !g.edge(e).is_uncertain()))
            .distance(a.goal)
            .unwrap();
        let all = dijkstra(g, a.start, lengths_where(g, |_| true))
            .distance(a.goal)
            .unwrap();
        let line = format!(
            "  {}  speed {:.2} m/s  {} -> {}  guaranteed route {known:.1} m  optimistic {all:.1} m",
            a.id,
            a.speed_mps,
            g.node(a.start).name,
            g.node(a.goal).name
        );
        assert!(stdout.contains(&line), "missing `{line}` in\n{stdout}");
    }
    assert!(
        stdout.contains("  jackal  speed 2.00 m/s  SJ -> GJ"),
        "{stdout}"
    );
    assert!(
        stdout.contains("  husky  speed 0.25 m/s  SH -> GH"),
        "{stdout}"
    );
    assert!(stdout.trim_end().ends_with("valid"), "{stdout}");
}

#[test]
fn ctp_benchmark_validates_without_guaranteed_route() {
    let out = validate(&crate::load_common::ctp_dir().join("small/test00_5.graph"));
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("graph: 5 nodes, 8 edges, 8 unknown"),
        "{stdout}"
    );
    assert!(
        stdout.contains("  agent  speed 1.00 m/s  1 -> 5  no guaranteed route  optimistic"),
        "{stdout}"
    );
}

#[test]
fn bad_mission_exits_1_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let graph = crate::load_common::fig1_dir().join("fig1.geojson");
    let bad = std::fs::read_to_string(fig1())
        .unwrap()
        .replace("fig1.geojson", graph.to_str().unwrap())
        .replace("start = \"SH\"", "start = \"SX\"");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, bad).unwrap();
    let out = validate(&path);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(stderr.contains("bad.toml:"), "{stderr}");
    assert!(
        stderr.contains("agent `husky`: start node `SX` is not in the graph"),
        "{stderr}"
    );
}

#[test]
fn unreachable_goal_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("g.graph");
    std::fs::write(&graph, "p 4 2\ne 1 2 0.5 3\ne 3 4 1.0 2\n").unwrap();
    let out = validate(&graph);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("agent `agent`: goal `4` is unreachable from `1`"),
        "{stderr}"
    );
}

#[test]
fn unreadable_and_unsupported_files_exit_1() {
    let out = validate(Path::new("/nonexistent/m.toml"));
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("/nonexistent/m.toml: cannot read"));
    let out = validate(Path::new("m.yaml"));
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("m.yaml"));
}

/// The loader-warning fixture shared with hil_sim's tests
/// (`tests/fixtures/warnings/`): a valid mission whose graph holds a Polygon;
/// returns the mission and the warning's text.
fn mission_with_a_polygon() -> (PathBuf, String) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/warnings");
    let warning = format!(
        "{}: feature #3: ignored a feature with Polygon (only Point nodes and LineString edges are read)",
        dir.join("graph.geojson").display()
    );
    (dir.join("mission.toml"), warning)
}

#[test]
fn validate_prints_each_warning_and_exits_0() {
    let (mission, warning) = mission_with_a_polygon();
    let out = validate(&mission);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), format!("warning: {warning}\n"));
    assert!(stdout.trim_end().ends_with("valid"), "{stdout}");
    assert!(!stdout.contains("warning"), "{stdout}");
}

#[test]
fn validate_strict_exits_1_naming_the_warning() {
    let (mission, warning) = mission_with_a_polygon();
    let out = validate_with(&mission, &["--strict"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    assert_eq!(
        text(&out.stderr),
        format!("invalid: {warning} (--strict)\n")
    );
    assert_eq!(text(&out.stdout), "");
    // The shipped example has none, so --strict accepts it.
    let out = validate_with(&fig1(), &["--strict"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), "");
}

/// Every mission (a `.toml` with a `graph` key) and graph under `examples/`.
fn shipped_inputs() -> Vec<PathBuf> {
    let root = crate::load_common::fig1_dir().join("..");
    let mut found = Vec::new();
    for sub in ["fig1", "scenarios"] {
        for entry in std::fs::read_dir(root.join(sub)).unwrap() {
            let p = entry.unwrap().path();
            let is_mission = p.extension().is_some_and(|e| e == "toml")
                && std::fs::read_to_string(&p)
                    .unwrap()
                    .lines()
                    .any(|l| l.starts_with("graph ="));
            if is_mission || p.extension().is_some_and(|e| e == "geojson") {
                found.push(p);
            }
        }
    }
    found.sort();
    found
}

#[test]
fn shipped_examples_load_without_warnings() {
    let inputs = shipped_inputs();
    let names: Vec<_> = inputs
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["fig1.geojson", "fig1.toml", "bush_mission.toml"]);
    for p in &inputs {
        let warnings = if p.extension().is_some_and(|e| e == "geojson") {
            base_core::load::load_geojson_checked(p).unwrap().warnings
        } else {
            base_core::load::load_mission_full(p).unwrap().warnings
        };
        assert_eq!(warnings, [], "{}", p.display());
    }
    let mut benchmarks = 0;
    for size in ["small", "aaai"] {
        for entry in std::fs::read_dir(crate::load_common::ctp_dir().join(size)).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "graph") {
                let loaded = base_core::load::load_ctp_checked(&p).unwrap();
                assert_eq!(loaded.warnings, [], "{}", p.display());
                benchmarks += 1;
            }
        }
    }
    assert!(benchmarks >= 20, "{benchmarks}");
}

fn eval(mission: &Path, flags: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .arg("eval")
        .arg("--mission")
        .arg(mission)
        .args([
            "--planners",
            "baseline",
            "--trials",
            "1",
            "--threads",
            "1",
            "--json",
        ])
        .args(flags)
        .env_remove("RUST_LOG")
        .output()
        .expect("run base_daemon")
}

#[test]
fn eval_logs_each_warning_once_on_stderr_and_strict_refuses() {
    let (mission, warning) = mission_with_a_polygon();
    let out = eval(&mission, &[]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    // Logged once, as a tracing warning.
    assert_eq!(stderr.matches("feature #3").count(), 1, "{stderr}");
    assert!(
        stderr
            .lines()
            .any(|l| l.contains(" WARN ") && l.ends_with(&warning)),
        "{stderr}"
    );
    // Stdout is the report alone.
    serde_json::from_str::<serde_json::Value>(stdout.trim()).unwrap();

    let out = eval(&mission, &["--strict"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        text(&out.stderr),
        format!("eval: --strict: warning: {warning}\n")
    );
    assert_eq!(text(&out.stdout), "");
}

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
    Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .arg("validate")
        .arg(path)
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

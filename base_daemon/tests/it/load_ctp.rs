//! The CTP benchmark loader: every shipped benchmark loads with the counts its
//! header declares, and every malformed input is rejected with its line.

use std::path::{Path, PathBuf};

use base_core::load::{LoadError, Location, Problem, load_any, load_ctp, parse_ctp};
use shared_msgs::NodeId;

fn graph_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let p = entry.path();
        if p.is_dir() {
            graph_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "graph") {
            out.push(p);
        }
    }
}

fn header(text: &str) -> (usize, usize) {
    let line = text.lines().find(|l| l.starts_with("p ")).expect("header");
    let t: Vec<usize> = line
        .split_whitespace()
        .skip(1)
        .map(|x| x.parse().unwrap())
        .collect();
    (t[0], t[1])
}

#[test]
fn every_shipped_benchmark_loads_with_header_counts() {
    let mut files = Vec::new();
    graph_files(&crate::load_common::ctp_dir(), &mut files);
    assert!(
        files.len() >= 180,
        "found only {} benchmark files",
        files.len()
    );
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let (n, m) = header(&text);
        let mission = load_ctp(f).unwrap_or_else(|e| panic!("{e}"));
        let g = &mission.graph;
        assert_eq!(g.nodes.len(), n, "{}", f.display());
        assert_eq!(g.edges.len(), m, "{}", f.display());
        assert_eq!(g.adjacency.len(), n);
        for e in &g.edges {
            assert!(
                (0.0..1.0).contains(&e.p_blocked),
                "{}: p {}",
                f.display(),
                e.p_blocked
            );
            assert!(e.length_m > 0.0 && e.length_m.is_finite());
            assert_eq!(e.polyline.len(), 2);
        }
        assert_eq!(mission.agents.len(), 1);
        let a = &mission.agents[0];
        assert_eq!(a.id, "agent");
        assert_eq!(a.speed_mps, 1.0);
        assert_eq!(g.node(a.start).name, "1");
        assert_eq!(g.node(a.goal).name, n.to_string());
        assert_eq!(mission.name, f.file_stem().unwrap().to_str().unwrap());
    }
}

#[test]
fn edge_values_are_converted() {
    let m = parse_ctp("p 3 2\ne 1 2 0.25 7\ne 3 2 1.0 4.5\n", "x/tiny.graph").unwrap();
    assert_eq!(m.name, "tiny");
    let g = &m.graph;
    assert_eq!(
        g.nodes.iter().map(|n| n.name.as_str()).collect::<Vec<_>>(),
        ["1", "2", "3"]
    );
    assert_eq!((g.edges[0].a, g.edges[0].b), (NodeId(0), NodeId(1)));
    assert!((g.edges[0].p_blocked - 0.75).abs() < 1e-12);
    assert_eq!(g.edges[0].length_m, 7.0);
    assert_eq!((g.edges[1].a, g.edges[1].b), (NodeId(2), NodeId(1)));
    assert_eq!(g.edges[1].p_blocked, 0.0);
    assert_eq!(g.incident(NodeId(1)).len(), 2);
    assert_eq!(m.agents[0].goal, NodeId(2));
    // Synthetic positions: distinct points on the documented circle.
    for n in &g.nodes {
        let r = n.enu.0.hypot(n.enu.1);
        assert!((r - base_core::load::ctp::CIRCLE_RADIUS_M).abs() < 1e-9);
    }
    assert_ne!(g.nodes[0].enu, g.nodes[1].enu);
}

#[test]
fn comments_and_blank_lines_are_skipped() {
    let m = parse_ctp(
        "c a comment\n\n# another\np 2 1\n\ne 1 2 0.5 3\n",
        "c.graph",
    )
    .unwrap();
    assert_eq!(m.graph.edges.len(), 1);
}

fn err_of(text: &str) -> LoadError {
    parse_ctp(text, "bad.graph").expect_err("input must be rejected")
}

fn assert_err(text: &str, line: usize, needle: &str) -> LoadError {
    let e = err_of(text);
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("bad.graph:{line}:")), "{msg}");
    assert!(msg.contains(needle), "`{needle}` not in: {msg}");
    assert_eq!(e.location(), Some(&Location::Line(line)));
    e
}

#[test]
fn fewer_edges_than_header_names_counts_and_header_line() {
    let e = assert_err(
        "c x\np 3 3\ne 1 2 0.5 1\ne 2 3 0.5 1\n",
        2,
        "declares 3 edges but the file has 2",
    );
    assert!(matches!(
        e.problem(),
        Some(Problem::CountMismatch {
            declared: 3,
            found: 2,
            ..
        })
    ));
}

#[test]
fn more_edges_than_header_is_rejected() {
    assert_err(
        "p 3 1\ne 1 2 0.5 1\ne 2 3 0.5 1\n",
        1,
        "declares 1 edges but the file has 2",
    );
}

#[test]
fn unknown_node_names_the_node_and_line() {
    let e = assert_err("p 3 2\ne 1 2 0.5 1\ne 2 4 0.5 1\n", 3, "unknown node `4`");
    assert!(matches!(e.problem(), Some(Problem::UnknownNode(n)) if n == "4"));
    assert_err("p 3 1\ne 0 2 0.5 1\n", 2, "unknown node `0`");
}

#[test]
fn self_loop_is_rejected() {
    assert_err("p 3 1\ne 2 2 0.5 1\n", 2, "self-loop");
}

#[test]
fn probability_out_of_range_is_rejected() {
    assert_err("p 3 1\ne 1 2 1.5 1\n", 2, "p_open = 1.5");
    assert_err("p 3 1\ne 1 2 0 1\n", 2, "p_open = 0");
    assert_err("p 3 1\ne 1 2 -0.1 1\n", 2, "out of range");
    // Found by fuzzing: 1 - 1e-17 rounds to 1.0, a certainly blocked edge.
    assert_err("p 3 1\ne 1 2 1e-17 1\n", 2, "p_blocked (1 - p_open)");
}

#[test]
fn non_finite_numbers_are_rejected() {
    assert_err("p 3 1\ne 1 2 NaN 1\n", 2, "p_open is not a finite number");
    assert_err("p 3 1\ne 1 2 0.5 inf\n", 2, "cost is not a finite number");
    assert_err("p 3 1\ne 1 2 0.5 -3\n", 2, "cost = -3");
}

#[test]
fn malformed_lines_are_rejected() {
    assert_err("e 1 2 0.5 1\n", 1, "before the `p N M` header");
    assert_err("p 3\n", 1, "`p N M`");
    assert_err("p 3 1\ne 1 2 0.5\n", 2, "`e u v p_open cost`");
    assert_err("p 3 1\nx 1 2\n", 2, "unknown line type `x`");
    assert_err("p 3 1\np 3 1\n", 2, "second `p` header");
    assert_err("p 0 0\n", 1, "0 nodes");
    assert_err("p 70000 0\n", 1, "too many nodes");
    assert_err("p 3 1\ne 1 2 abc 1\n", 2, "`abc` is not a number");
    let e = parse_ctp("", "empty.graph").unwrap_err();
    assert!(
        e.to_string()
            .contains("empty.graph: syntax error: no `p N M` header"),
        "{e}"
    );
}

#[test]
fn unreadable_file_names_the_path() {
    let e = load_ctp(Path::new("/nonexistent/dir/x.graph")).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(
        e.to_string()
            .contains("/nonexistent/dir/x.graph: cannot read"),
        "{e}"
    );
}

#[test]
fn load_any_dispatches_graph_files() {
    let f = crate::load_common::ctp_dir().join("small/test00_5.graph");
    assert_eq!(load_any(&f).unwrap().graph.nodes.len(), 5);
    let e = load_any(Path::new("mission.txt")).unwrap_err();
    assert!(e.to_string().contains("mission.txt"), "{e}");
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn arbitrary_text(s in "(?s).{0,400}") {
            let _ = parse_ctp(&s, "fuzz.graph");
        }

        #[test]
        fn ctp_shaped_text(lines in proptest::collection::vec(
            prop_oneof![
                (0usize..6, 0usize..8).prop_map(|(n, m)| format!("p {n} {m}")),
                (0usize..7, 0usize..7, -1.0f64..2.0, -5.0f64..50.0)
                    .prop_map(|(u, v, p, c)| format!("e {u} {v} {p} {c}")),
                "[a-z0-9 .-]{0,12}",
            ], 0..12)) {
            let text = lines.join("\n");
            if let Ok(m) = parse_ctp(&text, "fuzz.graph") {
                for e in &m.graph.edges {
                    prop_assert!((0.0..1.0).contains(&e.p_blocked));
                    prop_assert!(e.a != e.b);
                }
            }
        }
    }
}

#[test]
fn a_second_edge_between_two_nodes_is_kept_with_a_warning() {
    let text = "p 3 3\ne 1 2 0.5 7\ne 2 3 1.0 4\ne 2 1 1.0 9\n";
    let loaded = base_core::load::parse_ctp_checked(text, "d.graph").unwrap();
    assert_eq!(loaded.value.graph.edges.len(), 3);
    let texts: Vec<String> = loaded.warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(
        texts,
        ["d.graph:4: a second edge between `1` and `2` (the first is line 2); both are kept"]
    );
    assert_eq!(loaded.warnings[0].location, Location::Line(4));
}

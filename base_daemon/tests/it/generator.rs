//! The seeded mission generator: what it writes loads back as generated (the
//! loader's view is the generator's, to a centimetre), has exactly the asked
//! number of uncertain edges on a known-open spanning tree, mixed speeds, and
//! the same bytes for the same seed; `base_daemon gen` refuses what it cannot
//! make with the reason.

use std::process::Command;

use base_core::generator::{self, CLASSES, GenError, GenSpec};
use base_core::load;
use base_core::paths::{dijkstra, lengths_where};

fn spec() -> GenSpec {
    GenSpec::new(60, 5, 12, 3)
}

#[test]
fn a_generated_mission_loads_back_as_generated() {
    let s = spec();
    let m = generator::generate(&s).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = generator::write(dir.path(), &m, Some(&s)).unwrap();
    assert_eq!(path, dir.path().join("team5-60n-s3.toml"));
    let loaded = load::load_any_checked(&path).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let l = loaded.value;
    assert_eq!(l.name, m.name);
    assert_eq!(l.graph.nodes.len(), 60);
    assert_eq!(l.graph.edges.len(), m.graph.edges.len());
    for (a, b) in l.graph.nodes.iter().zip(&m.graph.nodes) {
        assert_eq!(a.name, b.name);
        let d = (a.enu.0 - b.enu.0).hypot(a.enu.1 - b.enu.1);
        assert!(d < 0.01, "{} moved {d} m through the file", a.name);
    }
    for (a, b) in l.graph.edges.iter().zip(&m.graph.edges) {
        assert_eq!(
            (a.a, a.b, a.p_blocked, a.length_m),
            (b.a, b.b, b.p_blocked, b.length_m)
        );
    }
    assert_eq!(l.agents, m.agents);
}

#[test]
fn exactly_the_asked_unknown_edges_on_a_known_open_tree_and_mixed_speeds() {
    for seed in 1..=5 {
        let mut s = spec();
        s.seed = seed;
        let m = generator::generate(&s).unwrap();
        let unknown: Vec<_> = m.graph.edges.iter().filter(|e| e.p_blocked > 0.0).collect();
        assert_eq!(unknown.len(), 12, "seed {seed}");
        assert!(unknown.iter().all(|e| (0.2..0.8).contains(&e.p_blocked)));
        // Every agent reaches its goal over known-open edges: every weather is good.
        for a in &m.agents {
            let sp = dijkstra(
                &m.graph,
                a.start,
                lengths_where(&m.graph, |e| m.graph.edges[e.0 as usize].p_blocked == 0.0),
            );
            assert!(sp.reachable(a.goal), "seed {seed}: {} cut off", a.id);
            assert_ne!(a.start, a.goal);
        }
        // The uncertainty matters: some agent's optimistic route takes an
        // uncertain shortcut.
        let shortcut = m.agents.iter().any(|a| {
            let sp = dijkstra(&m.graph, a.start, lengths_where(&m.graph, |_| true));
            sp.edges_to(a.goal)
                .unwrap_or_default()
                .iter()
                .any(|e| m.graph.edges[e.0 as usize].p_blocked > 0.0)
        });
        assert!(
            shortcut,
            "seed {seed}: no agent's route meets an uncertain edge"
        );
        let speeds: Vec<f64> = m.agents.iter().map(|a| a.speed_mps).collect();
        let classes: Vec<f64> = (0..5).map(|k| CLASSES[k % CLASSES.len()].0).collect();
        assert_eq!(speeds, classes);
        let starts: std::collections::HashSet<_> = m.agents.iter().map(|a| a.start).collect();
        assert_eq!(starts.len(), 5, "seed {seed}: starts shared");
    }
}

#[test]
fn the_same_seed_writes_the_same_bytes_and_another_seed_other_ones() {
    let files = |seed: u64| {
        let mut s = spec();
        s.seed = seed;
        s.name = Some("m".into());
        let m = generator::generate(&s).unwrap();
        (
            generator::to_geojson(&m),
            generator::to_toml(&m, "m.geojson", Some(&s)),
        )
    };
    assert_eq!(files(4), files(4));
    assert_ne!(files(4).0, files(5).0);
}

#[test]
fn impossible_specs_are_refused_with_the_reason() {
    let mut s = GenSpec::new(10, 2, 500, 1);
    let e = generator::generate(&s).unwrap_err();
    let GenError::Unknown { available, .. } = e else {
        panic!("{e:?}");
    };
    assert_eq!(
        e.to_string(),
        format!(
            "--unknown 500: this 10-node graph has only {available} roads off its spanning tree that can be uncertain"
        )
    );
    s.unknown = 0;
    s.nodes = 1;
    assert_eq!(generator::generate(&s), Err(GenError::Nodes(1)));
    s.nodes = 10;
    s.agents = 0;
    assert_eq!(generator::generate(&s), Err(GenError::Agents(0)));
    s.agents = 2;
    s.name = Some("../x".into());
    assert_eq!(
        generator::generate(&s).unwrap_err().to_string(),
        "--name `../x`: use letters, digits, `-`, `_` and `.` only"
    );
}

#[test]
fn the_gen_command_writes_loads_and_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("large");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_base_daemon"))
            .arg("gen")
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run(&[
        "--nodes",
        "30",
        "--agents",
        "3",
        "--unknown",
        "6",
        "--seed",
        "2",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let toml = out.join("team3-30n-s2.toml");
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim_end(),
        format!(
            "{}: 30 nodes, {} edges (6 uncertain), 3 agents",
            toml.display(),
            { load::load_any(&toml).unwrap().graph.edges.len() }
        )
    );
    assert!(out.join("team3-30n-s2.geojson").is_file());
    let o = run(&["--nodes", "5", "--agents", "2", "--unknown", "99"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr)
            .starts_with("gen: --unknown 99: this 5-node graph has only "),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&["--nodes", "5"]);
    assert_eq!(o.status.code(), Some(2));
}

/// The shipped large missions are what the command in their README makes.
#[test]
fn the_shipped_large_missions_are_regenerated_byte_for_byte() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/large");
    for (nodes, agents, unknown, seed) in crate::generator::SHIPPED {
        let s = GenSpec::new(nodes, agents, unknown, seed);
        let m = generator::generate(&s).unwrap();
        let name = s.name();
        let toml = std::fs::read_to_string(dir.join(format!("{name}.toml")))
            .unwrap_or_else(|e| panic!("examples/large/{name}.toml: {e}"));
        assert_eq!(
            toml,
            generator::to_toml(&m, &format!("{name}.geojson"), Some(&s))
        );
        let geo = std::fs::read_to_string(dir.join(format!("{name}.geojson"))).unwrap();
        assert_eq!(geo, generator::to_geojson(&m), "{name}.geojson");
    }
}

/// The larger missions shipped in `examples/large/` (nodes, agents, unknown, seed).
pub const SHIPPED: [(usize, usize, usize, u64); 3] =
    [(60, 5, 12, 1), (60, 6, 15, 2), (100, 8, 20, 3)];

/// The writer quotes names as JSON and TOML strings: a node or agent name
/// with a quote or a backslash survives the round trip.
#[test]
fn names_with_quotes_survive_the_writer() {
    let mut m = generator::generate(&GenSpec::new(6, 1, 0, 1)).unwrap();
    m.graph.nodes[0].name = "gate \"A\"".into();
    m.graph.nodes[1].name = r"C:\yard".into();
    m.agents[0].id = "scout \"one\"".into();
    let dir = tempfile::tempdir().unwrap();
    let path = generator::write(dir.path(), &m, None).unwrap();
    let l = load::load_any(&path).unwrap();
    assert_eq!(l.graph.nodes[0].name, "gate \"A\"");
    assert_eq!(l.graph.nodes[1].name, r"C:\yard");
    assert_eq!(l.agents[0].id, "scout \"one\"");
}

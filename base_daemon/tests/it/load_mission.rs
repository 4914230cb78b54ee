//! The mission TOML loader: the fig1 example loads as designed, and every
//! malformed mission is rejected with its file, line and the offending item.

use std::path::{Path, PathBuf};

use base_core::graph::PlannerSettings;
use base_core::load::{
    LoadError, Location, Problem, load_any, load_mission, load_mission_full, parse_mission,
};
use base_core::paths::{dijkstra, lengths_where};

fn examples() -> PathBuf {
    crate::load_common::fig1_dir()
}

const GOOD: &str = r#"graph = "fig1.geojson"

[[agent]]
id = "jackal"
speed_mps = 2.0
start = "SJ"
goal = "GJ"

[[agent]]
id = "husky"
speed_mps = 0.25
start = "SH"
goal = "GH"
"#;

fn parse(text: &str) -> Result<base_core::graph::Mission, LoadError> {
    parse_mission(text, "m.toml", &examples())
}

/// Asserts the error names `m.toml`, `line` and `needle`.
fn assert_err(text: &str, line: usize, needle: &str) -> LoadError {
    let e = parse(text).expect_err("mission must be rejected");
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("m.toml:{line}:")), "{msg}");
    assert!(msg.contains(needle), "`{needle}` not in: {msg}");
    e
}

#[test]
fn fig1_mission_loads_as_designed() {
    let path = examples().join("fig1.toml");
    let full = load_mission_full(&path).unwrap_or_else(|e| panic!("{e}"));
    let m = &full.mission;
    assert_eq!(m.name, "fig1");
    assert_eq!(
        full.vehicles,
        [
            shared_msgs::VehicleClass::Scout,
            shared_msgs::VehicleClass::Heavy
        ]
    );
    assert_eq!(m.agents.len(), 2);
    let (j, h) = (&m.agents[0], &m.agents[1]);
    assert_eq!((j.id.as_str(), h.id.as_str()), ("jackal", "husky"));
    assert_eq!(j.speed_mps / h.speed_mps, 8.0);
    let g = &m.graph;
    assert_eq!(
        (g.node(j.start).name.as_str(), g.node(j.goal).name.as_str()),
        ("SJ", "GJ")
    );
    assert_eq!(
        (g.node(h.start).name.as_str(), g.node(h.goal).name.as_str()),
        ("SH", "GH")
    );
    assert_eq!(m.planner, PlannerSettings::default());
    assert_eq!(load_any(&path).unwrap(), *m);
    assert_eq!(load_mission(&path).unwrap(), *m);
}

/// The example keeps the shape of the paper's Fig. 1: one unknown shortcut on
/// the Husky's optimistic route, a long known detour, the Jackal's own route
/// clear of the shortcut, and the Jackal able to sense the shortcut so early
/// that waiting for it beats both the baseline and the Husky's best solo plan
/// (the hand computation of `examples/fig1/README.md`).
#[test]
fn fig1_shape_makes_collaboration_pay() {
    let m = load_mission(&examples().join("fig1.toml")).unwrap();
    let g = &m.graph;
    let (jackal, husky) = (&m.agents[0], &m.agents[1]);
    let unknown: Vec<_> = (0..g.edges.len())
        .filter(|&i| g.edges[i].is_uncertain())
        .collect();
    assert_eq!(unknown.len(), 1);
    let shortcut = &g.edges[unknown[0]];
    let p = shortcut.p_blocked;
    assert!((0.5..=0.7).contains(&p), "p = {p}");
    let known = lengths_where(g, |e: shared_msgs::EdgeId| !g.edge(e).is_uncertain());

    // Husky: optimistic route through the shortcut, known detour otherwise.
    let h_opt = dijkstra(g, husky.start, lengths_where(g, |_| true));
    let h_path = h_opt.edges_to(husky.goal).unwrap();
    assert!(h_path.iter().any(|e| e.0 as usize == unknown[0]));
    let detour = dijkstra(g, husky.start, &known)
        .distance(husky.goal)
        .unwrap();
    let short = h_opt.distance(husky.goal).unwrap();
    assert!(
        detour > 1.4 * short,
        "detour {detour} vs shortcut route {short}"
    );
    // Where the baseline Husky senses: the shortcut end on its optimistic path.
    let near = h_opt
        .path_to(husky.goal)
        .unwrap()
        .into_iter()
        .find(|n| *n == shortcut.a || *n == shortcut.b)
        .unwrap();
    let far = shortcut.other(near);
    let to_near = h_opt.distance(near).unwrap();

    // Jackal: its own route avoids both shortcut ends; it reaches the far end fast.
    let j_known = dijkstra(g, jackal.start, &known);
    let j_path = j_known.path_to(jackal.goal).unwrap();
    assert!(!j_path.contains(&shortcut.a) && !j_path.contains(&shortcut.b));
    let t_sense = j_known.distance(far).unwrap() / jackal.speed_mps;
    assert!(t_sense < 0.2 * to_near / husky.speed_mps);

    let (vh, q) = (husky.speed_mps, 1.0 - p);
    let baseline = q * short / vh + p * (2.0 * to_near + detour) / vh;
    let collab = t_sense + q * short / vh + p * detour / vh;
    let solo_best = (detour / vh).min(baseline);
    assert!(
        collab < 0.8 * baseline,
        "collab {collab} vs baseline {baseline}"
    );
    assert!(
        collab < solo_best,
        "collab {collab} vs best solo {solo_best}"
    );
}

#[test]
fn defaults_apply() {
    let m = parse(GOOD).unwrap();
    assert_eq!(m.name, "m");
    assert_eq!(m.planner, PlannerSettings::default());
    let m = parse(&format!(
        "{GOOD}\n[planner]\nkind = \"baseline\"\nseed = 9\n"
    ))
    .unwrap();
    assert_eq!(m.planner.kind, "baseline");
    assert_eq!(m.planner.seed, 9);
    assert_eq!(m.planner.rollouts, PlannerSettings::default().rollouts);
}

#[test]
fn ctp_graph_can_back_a_mission() {
    let graph = crate::load_common::ctp_dir().join("small/test00_5.graph");
    let text = format!(
        "graph = {:?}\n[[agent]]\nid = \"a\"\nspeed_mps = 3.0\nstart = \"2\"\ngoal = \"4\"\n",
        graph.display().to_string()
    );
    let text = text.as_str();
    let m = parse(text).unwrap();
    assert_eq!(m.graph.nodes.len(), 5);
    assert_eq!(m.graph.node(m.agents[0].goal).name, "4");
}

#[test]
fn unknown_key_is_rejected_with_line() {
    let e = assert_err(
        &GOOD.replace("goal = \"GH\"", "goal = \"GH\"\ncolour = \"red\""),
        14,
        "unknown field `colour`",
    );
    assert!(matches!(e.problem(), Some(Problem::Syntax(_))));
    assert_err(
        &format!("{GOOD}[planner]\nrolouts = 3\n"),
        15,
        "unknown field `rolouts`",
    );
    assert_err(&format!("top = 1\n{GOOD}"), 1, "unknown field `top`");
}

#[test]
fn unknown_start_or_goal_names_agent_and_node() {
    let e = assert_err(
        &GOOD.replace("start = \"SH\"", "start = \"XX\""),
        12,
        "agent `husky`: start node `XX`",
    );
    assert!(matches!(
        e.problem(),
        Some(Problem::UnknownAgentNode { .. })
    ));
    assert_err(
        &GOOD.replace("goal = \"GJ\"", "goal = \"Nowhere\""),
        7,
        "agent `jackal`: goal node `Nowhere`",
    );
}

#[test]
fn duplicate_agent_is_rejected() {
    let e = assert_err(
        &GOOD.replace("id = \"husky\"", "id = \"jackal\""),
        10,
        "duplicate agent id `jackal`",
    );
    assert!(matches!(e.problem(), Some(Problem::DuplicateAgent(a)) if a == "jackal"));
}

#[test]
fn bad_speed_is_rejected() {
    for bad in ["0.0", "-1.0", "nan", "inf"] {
        assert_err(
            &GOOD.replace("speed_mps = 0.25", &format!("speed_mps = {bad}")),
            11,
            "agent `husky`: speed_mps",
        );
    }
}

#[test]
fn other_field_problems() {
    assert_err(
        &GOOD.replace("speed_mps = 2.0\n", ""),
        3,
        "missing field `speed_mps`",
    );
    assert_err(
        &format!("{GOOD}[planner]\nkind = \"magic\"\n"),
        15,
        "unknown planner `magic`",
    );
    assert_err(
        &format!("{GOOD}[planner]\nrollouts = 0\n"),
        15,
        "rollouts = 0",
    );
    assert_err(
        &GOOD.replace("goal = \"GJ\"", "goal = \"GJ\"\nvehicle = \"tank\""),
        8,
        "tank",
    );
    assert_err(
        &GOOD.replace("id = \"jackal\"", "id = \"\""),
        4,
        "agent id is empty",
    );
    assert_err("graph = \"fig1.geojson\"\nname = [", 2, "syntax error");
    let e = parse("graph = \"fig1.geojson\"\n").unwrap_err();
    assert!(e.to_string().contains("no agents"), "{e}");
}

#[test]
fn graph_errors_are_wrapped_with_the_graph_line() {
    let e = assert_err(
        &GOOD.replace("fig1.geojson", "missing.geojson"),
        1,
        "in the graph it names",
    );
    let LoadError::InGraph { inner, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(matches!(**inner, LoadError::Io { .. }));
    assert!(
        e.to_string().contains("missing.geojson: cannot read"),
        "{e}"
    );

    // An invalid graph: the inner error keeps its feature location.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("g.geojson"),
        r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"node":"A"},"geometry":{"type":"Point","coordinates":[1,2]}},{"type":"Feature","properties":{"node":"A"},"geometry":{"type":"Point","coordinates":[1,3]}}]}"#,
    )
    .unwrap();
    let e = parse_mission(
        &GOOD.replace("fig1.geojson", "g.geojson"),
        "m.toml",
        dir.path(),
    )
    .unwrap_err();
    assert!(
        matches!(e.problem(), Some(Problem::DuplicateNode(n)) if n == "A"),
        "{e}"
    );
    assert!(
        matches!(e.location(), Some(Location::Feature { index: 1, .. })),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("g.geojson: feature #1 (`A`): duplicate node id `A`"),
        "{e}"
    );
}

#[test]
fn unreadable_mission_names_the_path() {
    let e = load_mission(Path::new("/nonexistent/m.toml")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/m.toml: cannot read"),
        "{e}"
    );
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn arbitrary_text(s in "(?s).{0,300}") {
            let _ = parse(&s);
        }

        #[test]
        fn mutated_good_mission(cut in 0usize..400, insert in "[a-z =\"\\[\\]\n0-9.-]{0,10}") {
            let mut s = GOOD.to_string();
            let at = (0..=cut.min(s.len())).rev().find(|i| s.is_char_boundary(*i)).unwrap_or(0);
            s.insert_str(at, &insert);
            let _ = parse(&s);
        }
    }
}

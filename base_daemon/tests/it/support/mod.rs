//! Test support shared by the coordinator, journal and run tests: small
//! graphs, scripted planners, scripted macro-action execution under a given
//! weather (the paper's interrupt rule included), and a virtual-time harness
//! that drives a `Coordinator` with scripted agents.
#![allow(dead_code)]

pub mod exec;
pub mod fig7;
pub mod harness;
pub mod planners;

use base_core::graph::{AgentSpec, Edge, Graph, Mission, Node, PlannerSettings};
use shared_msgs::geo::LocalFrame;
use shared_msgs::{Enu, GeoPoint, NodeId};

/// The datum every test graph uses.
pub fn datum() -> GeoPoint {
    GeoPoint::from_degrees(42.0, -71.0)
}

/// Builds a graph from named ENU nodes and `(a, b, p_blocked)` straight edges.
pub fn graph(nodes: &[(&str, f64, f64)], edges: &[(usize, usize, f64)]) -> Graph {
    let frame = LocalFrame::new(datum());
    let ns: Vec<Node> = nodes
        .iter()
        .map(|(name, e, n)| Node {
            name: name.to_string(),
            geo: frame.to_geo(Enu::new(*e as f32, *n as f32)),
            enu: (*e, *n),
        })
        .collect();
    let es: Vec<Edge> = edges
        .iter()
        .map(|&(a, b, p)| {
            let pa = ns[a].enu;
            let pb = ns[b].enu;
            Edge {
                a: NodeId(a as u16),
                b: NodeId(b as u16),
                length_m: ((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt(),
                p_blocked: p,
                polyline: vec![pa, pb],
            }
        })
        .collect();
    Graph::new(datum(), ns, es)
}

/// A mission over `graph` with `(id, speed, start, goal)` agents.
pub fn mission(name: &str, graph: Graph, agents: &[(&str, f64, usize, usize)]) -> Mission {
    Mission {
        name: name.into(),
        graph,
        agents: agents
            .iter()
            .map(|&(id, speed, s, g)| AgentSpec {
                id: id.into(),
                speed_mps: speed,
                start: NodeId(s as u16),
                goal: NodeId(g as u16),
            })
            .collect(),
        planner: PlannerSettings::default(),
    }
}

/// The paper's Fig. 7 line: A—B—C (known open, 100 m each), C—D unknown,
/// D—G open, a known-open detour C—H—G (about 283 m); plus the Jackal's short
/// route J0—J1 (20 m).
///
/// Nodes: 0 A, 1 B, 2 C, 3 D, 4 G, 5 J0, 6 J1, 7 H. Edges: 0 A-B, 1 B-C,
/// 2 C-D (ρ 0.5), 3 D-G, 4 J0-J1, 5 C-H, 6 H-G. Jackal (8 m/s) J0 → J1,
/// Husky (1 m/s) A → G.
pub fn fig7_mission() -> Mission {
    let g = graph(
        &[
            ("A", 0.0, 0.0),
            ("B", 100.0, 0.0),
            ("C", 200.0, 0.0),
            ("D", 300.0, 0.0),
            ("G", 400.0, 0.0),
            ("J0", 0.0, 50.0),
            ("J1", 20.0, 50.0),
            ("H", 300.0, 100.0),
        ],
        &[
            (0, 1, 0.0),
            (1, 2, 0.0),
            (2, 3, 0.5),
            (3, 4, 0.0),
            (5, 6, 0.0),
            (2, 7, 0.0),
            (7, 4, 0.0),
        ],
    );
    mission("fig7", g, &[("jackal", 8.0, 5, 6), ("husky", 1.0, 0, 4)])
}

pub mod daemon;
pub mod files;
pub mod scripted_agent;

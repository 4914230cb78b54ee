//! Small graphs and missions built in code for the planner tests.
#![allow(dead_code)]

use base_core::graph::{AgentSpec, Edge, Graph, Mission, Node, PlannerSettings};
use shared_msgs::{GeoPoint, NodeId};

/// A graph of `n` nodes named "0".."n-1" and edges `(a, b, length_m, p_blocked)`.
pub fn graph(n: usize, edges: &[(u16, u16, f64, f64)]) -> Graph {
    let nodes = (0..n)
        .map(|i| Node {
            name: i.to_string(),
            geo: GeoPoint::default(),
            enu: (i as f64, 0.0),
        })
        .collect();
    let edges = edges
        .iter()
        .map(|&(a, b, length_m, p_blocked)| Edge {
            a: NodeId(a),
            b: NodeId(b),
            length_m,
            p_blocked,
            polyline: vec![(a as f64, 0.0), (b as f64, 0.0)],
        })
        .collect();
    Graph::new(GeoPoint::default(), nodes, edges)
}

pub fn agent(id: &str, speed_mps: f64, start: u16, goal: u16) -> AgentSpec {
    AgentSpec {
        id: id.into(),
        speed_mps,
        start: NodeId(start),
        goal: NodeId(goal),
    }
}

pub fn mission(name: &str, graph: Graph, agents: Vec<AgentSpec>, rollouts: u32) -> Mission {
    Mission {
        name: name.into(),
        graph,
        agents,
        planner: PlannerSettings {
            kind: "collab".into(),
            rollouts,
            budget_ms: 60_000,
            seed: 3,
        },
    }
}

/// A path to a benchmark instance shipped in the shared directory.
pub fn benchmark(rel: &str) -> std::path::PathBuf {
    if let Some(d) = std::env::var_os("OUTRIDER_CTP_DIR") {
        return std::path::PathBuf::from(d).join(rel);
    }
    // `shared/` sits beside the repository checkout.
    let beside =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/benchmarks/ctp");
    if beside.is_dir() {
        return beside.join(rel);
    }
    std::path::Path::new("/work/shared/benchmarks/ctp").join(rel)
}

/// The example missions of the repository.
pub fn example(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("examples")
        .join(rel)
}

/// Asserts that no planner of `r` beats the clairvoyant bound on any trial.
/// An evaluation of `planners` over `trials` weathers from `seed`: 8 rollouts,
/// one thread, the mission's budget, nominal speeds, no pace noise.
pub fn eval_config(planners: &[&str], trials: usize, seed: u64) -> base_core::eval::EvalConfig {
    base_core::eval::EvalConfig {
        planners: planners.iter().map(|s| s.to_string()).collect(),
        trials,
        seed,
        budget_ms: None,
        rollouts: Some(8),
        threads: 1,
        pace: None,
        speeds: base_core::speeds::SpeedModel::Nominal,
    }
}

pub fn assert_never_below_clairvoyant(r: &base_core::eval::EvalReport) {
    for (i, t) in r.per_trial.iter().enumerate() {
        let c = t.makespan.get("clairvoyant").unwrap();
        for (name, v) in &t.makespan.0 {
            assert!(
                *v >= c - 1e-9 * (1.0 + c),
                "{}, trial {i}: {name} {v} beats clairvoyant {c}",
                r.instance
            );
        }
    }
}

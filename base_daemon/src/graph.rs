//! The stochastic navigation graph and the mission, as loaded from files.
//!
//! Nodes and edges are dense indices (`shared_msgs::NodeId` / `EdgeId` on the wire);
//! the human names of nodes are kept for files, reports and errors.

use shared_msgs::{EdgeId, GeoPoint, NodeId};

/// A node: a GPS location.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// The `node` property of the GeoJSON feature (or the CTP index as a string).
    pub name: String,
    pub geo: GeoPoint,
    /// Position in the local ENU frame of the graph's datum, metres.
    pub enu: (f64, f64),
}

/// An undirected edge: a possible route between two nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    pub a: NodeId,
    pub b: NodeId,
    pub length_m: f64,
    /// Probability the edge is impassable in a trial (the paper's ρ); 0 = known open.
    pub p_blocked: f64,
    /// The polyline in ENU metres, from `a` to `b` (at least the two end points).
    pub polyline: Vec<(f64, f64)>,
}

impl Edge {
    /// The end of the edge opposite `n` (`n` must be an end).
    pub fn other(&self, n: NodeId) -> NodeId {
        if self.a == n { self.b } else { self.a }
    }
    pub fn is_uncertain(&self) -> bool {
        self.p_blocked > 0.0
    }
}

/// The navigation graph with adjacency lists.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Graph {
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
    /// Per node: incident edges.
    pub adjacency: Vec<Vec<EdgeId>>,
    /// The datum of the ENU frame.
    pub datum: GeoPoint,
}

impl Graph {
    /// Builds a graph (and its adjacency) from nodes and edges.
    pub fn new(datum: GeoPoint, nodes: Vec<Node>, edges: Vec<Edge>) -> Self {
        let mut adjacency = vec![Vec::new(); nodes.len()];
        for (i, e) in edges.iter().enumerate() {
            adjacency[e.a.0 as usize].push(EdgeId(i as u16));
            if e.b != e.a {
                adjacency[e.b.0 as usize].push(EdgeId(i as u16));
            }
        }
        Graph {
            nodes,
            edges,
            adjacency,
            datum,
        }
    }
    pub fn node(&self, n: NodeId) -> &Node {
        &self.nodes[n.0 as usize]
    }
    pub fn edge(&self, e: EdgeId) -> &Edge {
        &self.edges[e.0 as usize]
    }
    pub fn incident(&self, n: NodeId) -> &[EdgeId] {
        &self.adjacency[n.0 as usize]
    }
    pub fn node_by_name(&self, name: &str) -> Option<NodeId> {
        self.nodes
            .iter()
            .position(|n| n.name == name)
            .map(|i| NodeId(i as u16))
    }
}

/// One robot of the mission.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSpec {
    pub id: String,
    pub speed_mps: f64,
    pub start: NodeId,
    pub goal: NodeId,
}

/// Planner settings of a mission.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Planner name, as `planner::by_name` takes it.
    pub kind: String,
    pub rollouts: u32,
    pub budget_ms: u64,
    pub seed: u64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            kind: "collab".into(),
            rollouts: 64,
            budget_ms: 200,
            seed: 1,
        }
    }
}

/// A loaded mission: graph, agents, planner settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub name: String,
    pub graph: Graph,
    pub agents: Vec<AgentSpec>,
    pub planner: PlannerSettings,
}

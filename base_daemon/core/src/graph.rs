//! The stochastic navigation graph and the mission, as loaded from files.
//!
//! Nodes and edges are dense indices (`shared_msgs::NodeId` / `EdgeId` on the wire);
//! the human names of nodes are kept for files, reports and errors.
//!
//! An operator names an edge (the control socket's `report`, the console's
//! edge report) with [`Graph::find_edge`], the one parser of edge names.

use shared_msgs::{EdgeId, GeoPoint, NodeId};

use crate::load::bounds::{FloatRange, IntRange, OutOfRange};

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

    /// The point `dist_m` along the polyline from end `from` (ENU metres),
    /// or `None` past the far end.
    pub fn point_along(&self, from: NodeId, dist_m: f64) -> Option<(f64, f64)> {
        let mut pts: Vec<(f64, f64)> = self.polyline.clone();
        if self.a != from {
            pts.reverse();
        }
        let mut left = dist_m;
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = (b.0 - a.0).hypot(b.1 - a.1);
            if !len.is_finite() || len <= 0.0 {
                continue;
            }
            if left <= len {
                let k = left / len;
                return Some((a.0 + k * (b.0 - a.0), a.1 + k * (b.1 - a.1)));
            }
            left -= len;
        }
        None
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
    /// A node's name, or its id if it is not in the graph (for messages
    /// about input that may be wrong).
    pub fn node_label(&self, n: NodeId) -> String {
        self.nodes
            .get(n.0 as usize)
            .map_or_else(|| n.to_string(), |x| x.name.clone())
    }

    /// `A-B` by the names of an edge's ends, or its id if it is not in the graph.
    pub fn edge_label(&self, e: EdgeId) -> String {
        self.edges.get(e.0 as usize).map_or_else(
            || e.to_string(),
            |x| format!("{}-{}", self.node_label(x.a), self.node_label(x.b)),
        )
    }

    /// Every edge joining `u` and `v` (either way round), whatever is known
    /// of it, in id order: more than one where the graph has parallel edges.
    /// Empty if they are not adjacent or either is not in the graph.
    pub fn edges_between(&self, u: NodeId, v: NodeId) -> Vec<EdgeId> {
        self.adjacency
            .get(u.0 as usize)
            .into_iter()
            .flatten()
            .copied()
            .filter(|e| {
                self.edges
                    .get(e.0 as usize)
                    .is_some_and(|x| (x.a == u && x.b == v) || (x.a == v && x.b == u))
            })
            .collect()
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
    /// Within [`AgentSpec::SPEED_MPS`].
    pub speed_mps: f64,
    pub start: NodeId,
    pub goal: NodeId,
}

impl AgentSpec {
    /// Valid speeds, m/s: from a crawl (1 mm/s; slower makes every time
    /// astronomically large) to 100 m/s.
    pub const SPEED_MPS: FloatRange = FloatRange::closed(1.0e-3, 100.0);

    /// Checks the speed against [`AgentSpec::SPEED_MPS`]; the error names the agent.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        Self::SPEED_MPS
            .check(&format!("agent `{}`: speed_mps", self.id), self.speed_mps)
            .map(|_| ())
    }
}

/// Planner settings of a mission.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Planner name, as `planner::by_name` takes it.
    pub kind: String,
    /// Within [`PlannerSettings::ROLLOUTS`].
    pub rollouts: u32,
    /// Within [`PlannerSettings::BUDGET_MS`].
    pub budget_ms: u64,
    /// Any value.
    pub seed: u64,
}

impl PlannerSettings {
    /// Valid rollouts per candidate: `collab` keeps that many sampled weathers
    /// and runs 16 to 32 times as many iterations per decision, so the count
    /// sizes memory and time (256 already beats the published CTP figures).
    pub const ROLLOUTS: IntRange = IntRange::new(1, 4096);
    /// Valid planning wall-time caps per decision, ms (10 minutes at most).
    pub const BUDGET_MS: IntRange = IntRange::new(1, 600_000);

    /// Checks every number against its range; the error names the field as
    /// the mission file writes it.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        Self::ROLLOUTS.check("rollouts", self.rollouts)?;
        Self::BUDGET_MS.check("budget_ms", self.budget_ms)?;
        Ok(())
    }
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

/// An agent's route lengths before anything is sensed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteBounds {
    /// Shortest route over edges known open (`p_blocked` 0), if there is one.
    pub guaranteed_m: Option<f64>,
    /// Shortest route if every edge is open (`None`: unreachable in any weather).
    pub optimistic_m: Option<f64>,
}

impl Mission {
    /// Each agent's [`RouteBounds`], in mission order.
    pub fn route_bounds(&self) -> Vec<RouteBounds> {
        use crate::paths::{dijkstra, lengths_where};
        let g = &self.graph;
        self.agents
            .iter()
            .map(|a| RouteBounds {
                guaranteed_m: dijkstra(g, a.start, lengths_where(g, |e| !g.edge(e).is_uncertain()))
                    .distance(a.goal),
                optimistic_m: dijkstra(g, a.start, lengths_where(g, |_| true)).distance(a.goal),
            })
            .collect()
    }
}

/// How an operator names an edge (in [`Graph::find_edge`]'s errors).
pub const EDGE_NAME_USAGE: &str = "`A B` or `A-B` by its two nodes, or `e<N>` by its index";

impl Graph {
    /// The edge an operator names: `[A, B]` (two node names, either order),
    /// `[A-B]`, or `[e<N>]` (the edge with index N). Node names match
    /// exactly, or else the one node whose name matches in ASCII case; a
    /// `-` inside node names is allowed as long as `A-B` splits one way
    /// only. Errors say what is wrong (unknown node, no edge, parallel edges:
    /// name one by its index).
    pub fn find_edge(&self, words: &[&str]) -> Result<EdgeId, String> {
        match words {
            [one] => match edge_index(one) {
                Some(n) => self.edge_by_index(one, n),
                None => {
                    let (a, b) = self.dashed_pair(one)?;
                    self.edge_joining(a, b)
                }
            },
            [a, b] => self.edge_joining(self.resolve_node(a)?, self.resolve_node(b)?),
            [] => Err(format!("no edge named: give {EDGE_NAME_USAGE}")),
            _ => Err(format!(
                "too many words for an edge: give {EDGE_NAME_USAGE} (a node name with spaces in it: use e<N>)"
            )),
        }
    }

    /// The edge with index `n`; `word` names it in the error.
    pub fn edge_by_index(&self, word: &str, n: u64) -> Result<EdgeId, String> {
        match u16::try_from(n) {
            Ok(i) if usize::from(i) < self.edges.len() => Ok(EdgeId(i)),
            _ if self.edges.is_empty() => {
                Err(format!("no edge {word}: the mission graph has no edges"))
            }
            _ => Err(format!(
                "no edge {word} in the mission graph (its edges are e0 to e{})",
                self.edges.len() - 1
            )),
        }
    }

    /// A node by its name: exact, or else the one node whose name matches in ASCII case.
    fn resolve_node(&self, name: &str) -> Result<NodeId, String> {
        if let Some(n) = self.node_by_name(name) {
            return Ok(n);
        }
        let mut matches = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| n.name.eq_ignore_ascii_case(name));
        match (matches.next(), matches.next()) {
            (Some((i, _)), None) => Ok(NodeId(i as u16)),
            (Some(_), Some(_)) => Err(format!(
                "`{name}` names more than one node when case is ignored: type it exactly as in the mission graph"
            )),
            (None, _) => Err(format!("unknown node `{name}` (not in the mission graph)")),
        }
    }

    /// `A-B`: the one way of splitting at a `-` into two node names (node
    /// names may hold `-` themselves).
    fn dashed_pair(&self, word: &str) -> Result<(NodeId, NodeId), String> {
        let splits: Vec<(&str, &str)> = word
            .match_indices('-')
            .map(|(i, _)| (&word[..i], &word[i + 1..]))
            .filter(|(a, b)| !a.is_empty() && !b.is_empty())
            .collect();
        let pairs: Vec<(NodeId, NodeId)> = splits
            .iter()
            .filter_map(|(a, b)| Some((self.resolve_node(a).ok()?, self.resolve_node(b).ok()?)))
            .collect();
        match pairs.as_slice() {
            [one] => Ok(*one),
            [] if self.resolve_node(word).is_ok() => Err(format!(
                "`{word}` is one node: name both ends of the edge or its index ({EDGE_NAME_USAGE})"
            )),
            [] => match splits.as_slice() {
                [(a, b)] => Err([a, b]
                    .iter()
                    .find_map(|n| self.resolve_node(n).err())
                    .unwrap_or_else(|| format!("`{word}` is not two node names joined by `-`"))),
                [] => Err(format!(
                    "unknown node `{word}`; name both ends of the edge or its index ({EDGE_NAME_USAGE})"
                )),
                _ => Err(format!(
                    "`{word}` is not two node names joined by `-` ({EDGE_NAME_USAGE})"
                )),
            },
            _ => Err(format!(
                "`{word}` splits into node names more than one way: separate them with a space"
            )),
        }
    }

    /// The one edge joining `a` and `b`.
    fn edge_joining(&self, a: NodeId, b: NodeId) -> Result<EdgeId, String> {
        match self.edges_between(a, b).as_slice() {
            [one] => Ok(*one),
            [] => Err(format!(
                "no edge between `{}` and `{}` in the mission graph",
                self.node_label(a),
                self.node_label(b)
            )),
            many => Err(format!(
                "`{}` and `{}` are joined by {} edges ({}): name one by its index",
                self.node_label(a),
                self.node_label(b),
                many.len(),
                many.iter()
                    .map(|e| format!("e{e}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }
}

/// `e<N>` / `E<N>` (ASCII digits only): `Some(N)`, saturated at `u64::MAX`.
fn edge_index(word: &str) -> Option<u64> {
    let digits = word.strip_prefix(['e', 'E'])?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(digits.parse().unwrap_or(u64::MAX))
}

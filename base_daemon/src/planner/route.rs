//! Shortest paths for the planners, with the edge costs each planner needs
//! (optimistic with tie-breaking toward known-open edges, known-open only, the
//! true weather). Kept inside the planner module so the planners do not depend
//! on how the loaders' general-purpose `paths` module evolves.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use shared_msgs::{EdgeId, NodeId};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;

/// Extra cost of an unknown edge in the optimistic metric: breaks ties between
/// an unknown and a known-open route of equal length toward the known one
/// (Eyerich et al. 2010: the optimistic policy is sensitive to this).
pub const UNKNOWN_TIE_EPS: f64 = 1e-6;

/// A shortest-path tree rooted at `root`; undirected, so it serves both
/// "from the root" and "to the root" queries.
#[derive(Clone, Debug)]
pub struct Tree {
    pub root: NodeId,
    /// Distance from the root per node (`f64::INFINITY` when unreachable).
    pub dist: Vec<f64>,
    /// Per node: the edge and node one step closer to the root.
    pub prev: Vec<Option<(EdgeId, NodeId)>>,
}

#[derive(PartialEq)]
struct Entry(f64, u16);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on distance, ties on the node index for determinism.
        o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
    }
}

/// Dijkstra from `root`. `cost(e)` is `None` for an unusable edge. Nodes for
/// which `expand(n)` is false are reached but not expanded through (the root
/// is always expanded).
pub fn dijkstra_limited(
    graph: &Graph,
    root: NodeId,
    cost: impl Fn(EdgeId) -> Option<f64>,
    expand: impl Fn(NodeId) -> bool,
) -> Tree {
    let n = graph.nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![None; n];
    let mut heap = BinaryHeap::new();
    if (root.0 as usize) < n {
        dist[root.0 as usize] = 0.0;
        heap.push(Entry(0.0, root.0));
    }
    while let Some(Entry(d, u)) = heap.pop() {
        let ui = u as usize;
        if d > dist[ui] {
            continue;
        }
        let un = NodeId(u);
        if un != root && !expand(un) {
            continue;
        }
        for &e in graph.incident(un) {
            let Some(c) = cost(e) else { continue };
            let v = graph.edge(e).other(un);
            let nd = d + c;
            let vi = v.0 as usize;
            if nd < dist[vi] {
                dist[vi] = nd;
                prev[vi] = Some((e, un));
                heap.push(Entry(nd, v.0));
            }
        }
    }
    Tree { root, dist, prev }
}

/// Dijkstra from `root` over all usable edges.
pub fn dijkstra(graph: &Graph, root: NodeId, cost: impl Fn(EdgeId) -> Option<f64>) -> Tree {
    dijkstra_limited(graph, root, cost, |_| true)
}

impl Tree {
    pub fn dist(&self, n: NodeId) -> f64 {
        self.dist
            .get(n.0 as usize)
            .copied()
            .unwrap_or(f64::INFINITY)
    }
    pub fn reachable(&self, n: NodeId) -> bool {
        self.dist(n).is_finite()
    }
    /// The node path from `n` to the root (`[n, ..., root]`).
    pub fn path_from(&self, n: NodeId) -> Option<Vec<NodeId>> {
        if !self.reachable(n) {
            return None;
        }
        let mut path = vec![n];
        let mut cur = n;
        while cur != self.root {
            let (_, p) = self.prev.get(cur.0 as usize).copied().flatten()?;
            path.push(p);
            cur = p;
            if path.len() > self.dist.len() {
                return None;
            }
        }
        Some(path)
    }
    /// The node path from the root to `n` (`[root, ..., n]`).
    pub fn path_to(&self, n: NodeId) -> Option<Vec<NodeId>> {
        let mut p = self.path_from(n)?;
        p.reverse();
        Some(p)
    }
    /// The edges of the path from `n` to the root, in walking order.
    pub fn edges_from(&self, n: NodeId) -> Vec<EdgeId> {
        let mut out = Vec::new();
        let mut cur = n;
        while cur != self.root {
            let Some((e, p)) = self.prev.get(cur.0 as usize).copied().flatten() else {
                break;
            };
            out.push(e);
            cur = p;
            if out.len() > self.dist.len() {
                break;
            }
        }
        out
    }
}

/// Optimistic metric: unknown edges assumed open (plus [`UNKNOWN_TIE_EPS`]),
/// known-blocked edges unusable.
pub fn optimistic_cost<'a>(
    graph: &'a Graph,
    belief: &'a Belief,
) -> impl Fn(EdgeId) -> Option<f64> + 'a {
    move |e| match belief.state(e) {
        EdgeState::Open => Some(graph.edge(e).length_m),
        EdgeState::Unknown => Some(graph.edge(e).length_m + UNKNOWN_TIE_EPS),
        EdgeState::Blocked => None,
    }
}

/// The optimistic metric with unknown edges made dearer by their risk:
/// `length · (1 + risk · p_blocked)` (`risk = 0` is [`optimistic_cost`]).
pub fn risk_cost<'a>(
    graph: &'a Graph,
    belief: &'a Belief,
    risk: f64,
) -> impl Fn(EdgeId) -> Option<f64> + 'a {
    move |e| match belief.state(e) {
        EdgeState::Open => Some(graph.edge(e).length_m),
        EdgeState::Unknown => {
            let ed = graph.edge(e);
            Some(ed.length_m * (1.0 + risk * ed.p_blocked) + UNKNOWN_TIE_EPS)
        }
        EdgeState::Blocked => None,
    }
}

/// Known-open edges only.
pub fn known_cost<'a>(graph: &'a Graph, belief: &'a Belief) -> impl Fn(EdgeId) -> Option<f64> + 'a {
    move |e| (belief.state(e) == EdgeState::Open).then(|| graph.edge(e).length_m)
}

/// The true metric of a weather (`blocked[e]` true = impassable).
pub fn weather_cost<'a>(
    graph: &'a Graph,
    blocked: &'a [bool],
) -> impl Fn(EdgeId) -> Option<f64> + 'a {
    move |e| (!blocked.get(e.0 as usize).copied().unwrap_or(true)).then(|| graph.edge(e).length_m)
}

/// True if `n` has an unknown incident edge (standing there would reveal something).
pub fn is_frontier(graph: &Graph, belief: &Belief, n: NodeId) -> bool {
    graph
        .incident(n)
        .iter()
        .any(|&e| belief.state(e) == EdgeState::Unknown)
}

/// The edge a walker takes between adjacent nodes `u` and `v`: the shortest one
/// not known blocked (known-open preferred on ties).
pub fn edge_between(graph: &Graph, belief: &Belief, u: NodeId, v: NodeId) -> Option<EdgeId> {
    graph
        .incident(u)
        .iter()
        .copied()
        .filter(|&e| graph.edge(e).other(u) == v && belief.state(e) != EdgeState::Blocked)
        .min_by(|&a, &b| {
            let key = |e: EdgeId| {
                let extra = if belief.state(e) == EdgeState::Unknown {
                    UNKNOWN_TIE_EPS
                } else {
                    0.0
                };
                graph.edge(e).length_m + extra
            };
            key(a).total_cmp(&key(b)).then(a.0.cmp(&b.0))
        })
}

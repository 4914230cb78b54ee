//! Shortest paths on the navigation graph over a chosen subset of edges.
//!
//! `validate` asks for the guaranteed route (only `p_blocked = 0` edges) and the
//! optimistic one (every edge not known blocked); planners ask the same
//! questions of a belief. One Dijkstra serves them all: the caller says which
//! edges are usable (or what each costs), the result holds distances and the
//! shortest-path tree.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use shared_msgs::{EdgeId, NodeId};

use crate::graph::Graph;

/// Distances from one source and the shortest-path tree.
#[derive(Clone, Debug, PartialEq)]
pub struct ShortestPaths {
    /// The source node.
    pub from: NodeId,
    /// Per node: distance from the source (`f64::INFINITY` when unreachable).
    pub dist: Vec<f64>,
    /// Per node: the previous node and the edge used to reach it (`None` for
    /// the source and for unreachable nodes).
    pub prev: Vec<Option<(NodeId, EdgeId)>>,
}

impl ShortestPaths {
    /// Distance to `to`, `None` if unreachable (or not a node).
    pub fn distance(&self, to: NodeId) -> Option<f64> {
        self.dist
            .get(to.0 as usize)
            .copied()
            .filter(|d| d.is_finite())
    }

    /// The node sequence from the source to `to` (both included), `None` if
    /// unreachable.
    pub fn path_to(&self, to: NodeId) -> Option<Vec<NodeId>> {
        let mut nodes = vec![to];
        self.walk_back(to, |n, _| nodes.push(n))?;
        nodes.reverse();
        Some(nodes)
    }

    /// The edge sequence from the source to `to`, `None` if unreachable.
    pub fn edges_to(&self, to: NodeId) -> Option<Vec<EdgeId>> {
        let mut edges = Vec::new();
        self.walk_back(to, |_, e| edges.push(e))?;
        edges.reverse();
        Some(edges)
    }

    /// Calls `visit(prev_node, edge)` for each tree step from `to` back to the
    /// source. Bounded by the node count, so a corrupted tree cannot loop.
    fn walk_back(&self, to: NodeId, mut visit: impl FnMut(NodeId, EdgeId)) -> Option<()> {
        self.distance(to)?;
        let mut at = to;
        for _ in 0..=self.dist.len() {
            if at == self.from {
                return Some(());
            }
            let (p, e) = (*self.prev.get(at.0 as usize)?)?;
            visit(p, e);
            at = p;
        }
        None
    }
}

/// Dijkstra from `from` over the edges for which `usable` is true, weighted by
/// `length_m`.
pub fn dijkstra(graph: &Graph, from: NodeId, usable: impl Fn(EdgeId) -> bool) -> ShortestPaths {
    dijkstra_weighted(graph, from, |e| {
        if usable(e) {
            graph.edges.get(e.0 as usize).map(|edge| edge.length_m)
        } else {
            None
        }
    })
}

/// Dijkstra from `from` with caller-chosen edge weights: `weight(e)` is the cost
/// of traversing `e`, or `None` if it is not usable. Negative or NaN weights are
/// treated as unusable. Ties are broken deterministically (lower node index
/// settles first; the first edge found keeps a tied distance).
pub fn dijkstra_weighted(
    graph: &Graph,
    from: NodeId,
    weight: impl Fn(EdgeId) -> Option<f64>,
) -> ShortestPaths {
    let n = graph.nodes.len();
    let mut sp = ShortestPaths {
        from,
        dist: vec![f64::INFINITY; n],
        prev: vec![None; n],
    };
    let Some(d0) = sp.dist.get_mut(from.0 as usize) else {
        return sp;
    };
    *d0 = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push(Queued {
        dist: 0.0,
        node: from,
    });
    while let Some(Queued { dist, node }) = heap.pop() {
        if dist > sp.dist[node.0 as usize] {
            continue;
        }
        let Some(incident) = graph.adjacency.get(node.0 as usize) else {
            continue;
        };
        for &e in incident {
            let Some(edge) = graph.edges.get(e.0 as usize) else {
                continue;
            };
            let Some(w) = weight(e).filter(|w| *w >= 0.0) else {
                continue;
            };
            let next = edge.other(node);
            let nd = dist + w;
            if let Some(slot) = sp.dist.get_mut(next.0 as usize)
                && nd < *slot
            {
                *slot = nd;
                sp.prev[next.0 as usize] = Some((node, e));
                heap.push(Queued {
                    dist: nd,
                    node: next,
                });
            }
        }
    }
    sp
}

/// A heap entry ordered so the smallest distance (then node index) pops first.
#[derive(Clone, Copy, PartialEq)]
struct Queued {
    dist: f64,
    node: NodeId,
}

impl Eq for Queued {}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .dist
            .total_cmp(&self.dist)
            .then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Edge, Node};
    use shared_msgs::GeoPoint;

    fn graph(n: usize, edges: &[(u16, u16, f64, f64)]) -> Graph {
        let nodes = (0..n)
            .map(|i| Node {
                name: i.to_string(),
                geo: GeoPoint::default(),
                enu: (0.0, 0.0),
            })
            .collect();
        let edges = edges
            .iter()
            .map(|&(a, b, l, p)| Edge {
                a: NodeId(a),
                b: NodeId(b),
                length_m: l,
                p_blocked: p,
                polyline: vec![(0.0, 0.0), (0.0, 0.0)],
            })
            .collect();
        Graph::new(GeoPoint::default(), nodes, edges)
    }

    #[test]
    fn shortest_path_and_filter() {
        // 0-1-3 costs 2 via an uncertain edge; 0-2-3 costs 10 over known edges.
        let g = graph(
            5,
            &[
                (0, 1, 1.0, 0.5),
                (1, 3, 1.0, 0.0),
                (0, 2, 5.0, 0.0),
                (2, 3, 5.0, 0.0),
            ],
        );
        let all = dijkstra(&g, NodeId(0), |_| true);
        assert_eq!(all.distance(NodeId(3)), Some(2.0));
        assert_eq!(
            all.path_to(NodeId(3)),
            Some(vec![NodeId(0), NodeId(1), NodeId(3)])
        );
        assert_eq!(all.edges_to(NodeId(3)), Some(vec![EdgeId(0), EdgeId(1)]));
        let known = dijkstra(&g, NodeId(0), |e| !g.edge(e).is_uncertain());
        assert_eq!(known.distance(NodeId(3)), Some(10.0));
        assert_eq!(
            known.path_to(NodeId(3)),
            Some(vec![NodeId(0), NodeId(2), NodeId(3)])
        );
        assert_eq!(known.path_to(NodeId(4)), None);
        assert_eq!(known.distance(NodeId(4)), None);
        assert_eq!(known.path_to(NodeId(0)), Some(vec![NodeId(0)]));
        assert_eq!(known.edges_to(NodeId(0)), Some(vec![]));
    }

    #[test]
    fn out_of_range_source_reaches_nothing() {
        let g = graph(2, &[(0, 1, 1.0, 0.0)]);
        let sp = dijkstra(&g, NodeId(9), |_| true);
        assert_eq!(sp.distance(NodeId(1)), None);
        assert_eq!(sp.path_to(NodeId(9)), None);
    }

    #[test]
    fn weighted_variant_breaks_ties_by_weight() {
        // Two equal-length routes; a tiny penalty on the uncertain one picks the known one.
        let g = graph(3, &[(0, 2, 2.0, 0.3), (0, 1, 1.0, 0.0), (1, 2, 1.0, 0.0)]);
        let sp = dijkstra_weighted(&g, NodeId(0), |e| {
            let edge = g.edge(e);
            Some(edge.length_m + if edge.is_uncertain() { 1e-9 } else { 0.0 })
        });
        assert_eq!(
            sp.path_to(NodeId(2)),
            Some(vec![NodeId(0), NodeId(1), NodeId(2)])
        );
    }
}

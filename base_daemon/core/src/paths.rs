//! Shortest paths on the navigation graph: the one Dijkstra of the base
//! station, and the one rule for which of several parallel edges a walker
//! takes between two adjacent nodes.
//!
//! Callers say what each edge costs (`None`: unusable): `validate` asks for the
//! guaranteed route (only `p_blocked = 0` edges) and the optimistic one; the
//! planners ask with the metrics of `planner::route` (optimistic with a tie
//! break toward known-open edges, known-open only, the true weather). Ties are
//! broken deterministically: the lower node index settles first, and the first
//! edge found keeps a tied distance.

use shared_msgs::{EdgeId, NodeId};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;

/// Extra cost of an unknown edge over a known-open one of the same length:
/// breaks ties toward the known edge (Eyerich et al. 2010: the optimistic
/// policy is sensitive to this). Used by [`edge_between`] and the planners'
/// optimistic metrics alike.
pub const UNKNOWN_TIE_EPS: f64 = 1e-6;

/// Distances from one root and the shortest-path tree. The graph is
/// undirected, so the tree serves "from the root" and "to the root" alike.
#[derive(Clone, Debug, PartialEq)]
pub struct ShortestPaths {
    /// The root node.
    pub root: NodeId,
    /// Per node: distance from the root (`f64::INFINITY` when unreachable).
    pub dist: Vec<f64>,
    /// Per node: the edge and node one step closer to the root (`None` for
    /// the root and for unreachable nodes).
    pub prev: Vec<Option<(EdgeId, NodeId)>>,
}

impl ShortestPaths {
    /// Distance to `n` (`f64::INFINITY` if unreachable or not a node).
    pub fn dist(&self, n: NodeId) -> f64 {
        self.dist
            .get(n.0 as usize)
            .copied()
            .unwrap_or(f64::INFINITY)
    }

    /// Distance to `n`, `None` if unreachable (or not a node).
    pub fn distance(&self, n: NodeId) -> Option<f64> {
        Some(self.dist(n)).filter(|d| d.is_finite())
    }

    pub fn reachable(&self, n: NodeId) -> bool {
        self.dist(n).is_finite()
    }

    /// The node path from `n` to the root (`[n, ..., root]`), `None` if unreachable.
    pub fn path_from(&self, n: NodeId) -> Option<Vec<NodeId>> {
        let mut path = vec![n];
        self.walk_back(n, |_, p| path.push(p))?;
        Some(path)
    }

    /// [`ShortestPaths::path_from`] into `path` (cleared first, its capacity
    /// reused); false (and `path` empty) if unreachable.
    pub fn path_from_into(&self, n: NodeId, path: &mut Vec<NodeId>) -> bool {
        path.clear();
        path.push(n);
        if self.walk_back(n, |_, p| path.push(p)).is_some() {
            true
        } else {
            path.clear();
            false
        }
    }

    /// The node path from the root to `n` (`[root, ..., n]`), `None` if unreachable.
    pub fn path_to(&self, n: NodeId) -> Option<Vec<NodeId>> {
        let mut p = self.path_from(n)?;
        p.reverse();
        Some(p)
    }

    /// The edges from `n` to the root, in walking order (empty if unreachable).
    pub fn edges_from(&self, n: NodeId) -> Vec<EdgeId> {
        let mut edges = Vec::new();
        let _ = self.walk_back(n, |e, _| edges.push(e));
        edges
    }

    /// The edges from the root to `n`, `None` if unreachable.
    pub fn edges_to(&self, n: NodeId) -> Option<Vec<EdgeId>> {
        let mut edges = Vec::new();
        self.walk_back(n, |e, _| edges.push(e))?;
        edges.reverse();
        Some(edges)
    }

    /// Calls `visit(edge, node)` for each tree step from `n` back to the root.
    /// Bounded by the node count, so a corrupted tree cannot loop.
    fn walk_back(&self, n: NodeId, mut visit: impl FnMut(EdgeId, NodeId)) -> Option<()> {
        self.distance(n)?;
        let mut at = n;
        for _ in 0..=self.dist.len() {
            if at == self.root {
                return Some(());
            }
            let (e, p) = (*self.prev.get(at.0 as usize)?)?;
            visit(e, p);
            at = p;
        }
        None
    }
}

/// Dijkstra from `root`: `cost(e)` is the cost of traversing `e`, `None` if it
/// is not usable (negative and NaN costs count as unusable).
pub fn dijkstra(
    graph: &Graph,
    root: NodeId,
    cost: impl Fn(EdgeId) -> Option<f64>,
) -> ShortestPaths {
    dijkstra_limited(graph, root, cost, |_| true)
}

/// [`dijkstra`] that reaches nodes for which `expand(n)` is false but does not
/// expand through them (the root is always expanded).
pub fn dijkstra_limited(
    graph: &Graph,
    root: NodeId,
    cost: impl Fn(EdgeId) -> Option<f64>,
    expand: impl Fn(NodeId) -> bool,
) -> ShortestPaths {
    let mut sp = ShortestPaths {
        root,
        dist: Vec::new(),
        prev: Vec::new(),
    };
    dijkstra_into(
        graph,
        root,
        cost,
        expand,
        &[],
        &mut DijkstraScratch::default(),
        &mut sp,
    );
    sp
}

/// The buffers of one Dijkstra run, kept between runs so that a caller that
/// runs many (the planners' rollouts) allocates nothing once they are warm:
/// an indexed binary heap of node indices ordered by (distance, node index),
/// with each node's heap position for decrease-key.
#[derive(Clone, Debug, Default)]
pub struct DijkstraScratch {
    heap: Vec<u32>,
    /// Per node: its index in `heap`, [`NOT_QUEUED`] when not queued.
    pos: Vec<u32>,
}

const NOT_QUEUED: u32 = u32::MAX;

impl DijkstraScratch {
    /// True if node `a` pops before node `b`: smaller distance, then lower index.
    #[inline]
    fn before(dist: &[f64], a: u32, b: u32) -> bool {
        dist[a as usize]
            .total_cmp(&dist[b as usize])
            .then(a.cmp(&b))
            .is_lt()
    }

    #[inline]
    fn place(&mut self, i: usize, v: u32) {
        self.heap[i] = v;
        self.pos[v as usize] = i as u32;
    }

    fn sift_up(&mut self, dist: &[f64], mut i: usize) {
        let v = self.heap[i];
        while i > 0 {
            let parent = (i - 1) / 2;
            let p = self.heap[parent];
            if !Self::before(dist, v, p) {
                break;
            }
            self.place(i, p);
            i = parent;
        }
        self.place(i, v);
    }

    fn sift_down(&mut self, dist: &[f64], mut i: usize) {
        let n = self.heap.len();
        let v = self.heap[i];
        loop {
            let l = 2 * i + 1;
            if l >= n {
                break;
            }
            let r = l + 1;
            let c = if r < n && Self::before(dist, self.heap[r], self.heap[l]) {
                r
            } else {
                l
            };
            let cv = self.heap[c];
            if !Self::before(dist, cv, v) {
                break;
            }
            self.place(i, cv);
            i = c;
        }
        self.place(i, v);
    }

    /// Queues `v` or, if queued, moves it up after its distance fell.
    fn push_or_decrease(&mut self, dist: &[f64], v: u32) {
        let at = self.pos[v as usize];
        if at == NOT_QUEUED {
            self.heap.push(v);
            let i = self.heap.len() - 1;
            self.sift_up(dist, i);
        } else {
            self.sift_up(dist, at as usize);
        }
    }

    fn pop(&mut self, dist: &[f64]) -> Option<u32> {
        let top = *self.heap.first()?;
        self.pos[top as usize] = NOT_QUEUED;
        let last = self.heap.pop()?;
        if !self.heap.is_empty() {
            self.heap[0] = last;
            self.sift_down(dist, 0);
        }
        Some(top)
    }
}

/// [`dijkstra_limited`] into `sp`, reusing its vectors and `scratch` (no
/// allocation once they have the graph's size). Settles nodes in the same
/// order (distance, then node index) and keeps the first edge found on a
/// tied distance, so the tree is the one [`dijkstra_limited`] returns.
///
/// With `targets` not empty the search stops once every target is settled:
/// their distances and paths (and those of every node settled before) are
/// final and the same as a full run's; other nodes may be left unreached or
/// with a tentative distance.
pub fn dijkstra_into(
    graph: &Graph,
    root: NodeId,
    cost: impl Fn(EdgeId) -> Option<f64>,
    expand: impl Fn(NodeId) -> bool,
    targets: &[NodeId],
    scratch: &mut DijkstraScratch,
    sp: &mut ShortestPaths,
) {
    let n = graph.nodes.len();
    sp.root = root;
    sp.dist.clear();
    sp.dist.resize(n, f64::INFINITY);
    sp.prev.clear();
    sp.prev.resize(n, None);
    let Some(d0) = sp.dist.get_mut(root.0 as usize) else {
        return;
    };
    *d0 = 0.0;
    scratch.heap.clear();
    scratch.pos.clear();
    scratch.pos.resize(n, NOT_QUEUED);
    scratch.push_or_decrease(&sp.dist, root.0 as u32);
    let mut unsettled = targets.len();
    while let Some(u) = scratch.pop(&sp.dist) {
        let node = NodeId(u as u16);
        if unsettled > 0 {
            // Each target counts once: a node is settled (popped) once.
            unsettled -= targets.iter().filter(|&&t| t == node).count().min(1);
            if unsettled == 0 {
                break;
            }
        }
        if node != root && !expand(node) {
            continue;
        }
        let dist = sp.dist[u as usize];
        let Some(incident) = graph.adjacency.get(u as usize) else {
            continue;
        };
        for &e in incident {
            let Some(edge) = graph.edges.get(e.0 as usize) else {
                continue;
            };
            let Some(w) = cost(e).filter(|w| *w >= 0.0) else {
                continue;
            };
            let next = edge.other(node);
            let nd = dist + w;
            if let Some(slot) = sp.dist.get_mut(next.0 as usize)
                && nd < *slot
            {
                *slot = nd;
                if let Some(p) = sp.prev.get_mut(next.0 as usize) {
                    *p = Some((e, node));
                }
                scratch.push_or_decrease(&sp.dist, next.0 as u32);
            }
        }
    }
}

/// Edge lengths over the edges for which `usable` is true (a cost for [`dijkstra`]).
pub fn lengths_where<'a>(
    graph: &'a Graph,
    usable: impl Fn(EdgeId) -> bool + 'a,
) -> impl Fn(EdgeId) -> Option<f64> + 'a {
    move |e| {
        if usable(e) {
            graph.edges.get(e.0 as usize).map(|edge| edge.length_m)
        } else {
            None
        }
    }
}

/// The edge a walker takes between adjacent nodes `u` and `v`: the shortest one
/// not known blocked, known-open preferred on ties (by [`UNKNOWN_TIE_EPS`]),
/// then the lower edge id. The planners cost paths the same way, and the
/// coordinator and the team simulator both walk paths with this rule.
pub fn edge_between(graph: &Graph, belief: &Belief, u: NodeId, v: NodeId) -> Option<EdgeId> {
    let key = |e: EdgeId| {
        let extra = if belief.state(e) == EdgeState::Unknown {
            UNKNOWN_TIE_EPS
        } else {
            0.0
        };
        graph
            .edges
            .get(e.0 as usize)
            .map_or(f64::INFINITY, |x| x.length_m)
            + extra
    };
    graph
        .adjacency
        .get(u.0 as usize)?
        .iter()
        .copied()
        .filter(|&e| {
            graph
                .edges
                .get(e.0 as usize)
                .is_some_and(|x| x.other(u) == v)
                && belief
                    .edges
                    .get(e.0 as usize)
                    .is_some_and(|s| *s != EdgeState::Blocked)
        })
        .min_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.0.cmp(&b.0)))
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
        let all = dijkstra(&g, NodeId(0), lengths_where(&g, |_| true));
        assert_eq!(all.distance(NodeId(3)), Some(2.0));
        assert_eq!(
            all.path_to(NodeId(3)),
            Some(vec![NodeId(0), NodeId(1), NodeId(3)])
        );
        assert_eq!(all.edges_to(NodeId(3)), Some(vec![EdgeId(0), EdgeId(1)]));
        let known = dijkstra(
            &g,
            NodeId(0),
            lengths_where(&g, |e| !g.edge(e).is_uncertain()),
        );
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
        let sp = dijkstra(&g, NodeId(9), lengths_where(&g, |_| true));
        assert_eq!(sp.distance(NodeId(1)), None);
        assert_eq!(sp.path_to(NodeId(9)), None);
    }

    #[test]
    fn weighted_variant_breaks_ties_by_weight() {
        // Two equal-length routes; a tiny penalty on the uncertain one picks the known one.
        let g = graph(3, &[(0, 2, 2.0, 0.3), (0, 1, 1.0, 0.0), (1, 2, 1.0, 0.0)]);
        let sp = dijkstra(&g, NodeId(0), |e| {
            let edge = g.edge(e);
            Some(edge.length_m + if edge.is_uncertain() { 1e-9 } else { 0.0 })
        });
        assert_eq!(
            sp.path_to(NodeId(2)),
            Some(vec![NodeId(0), NodeId(1), NodeId(2)])
        );
    }

    /// The lazy-deletion `BinaryHeap` Dijkstra this module had before the
    /// indexed heap: the reference the new one must match node for node.
    fn reference(
        graph: &Graph,
        root: NodeId,
        cost: impl Fn(EdgeId) -> Option<f64>,
    ) -> ShortestPaths {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        #[derive(PartialEq)]
        struct Q(f64, u16);
        impl Eq for Q {}
        impl PartialOrd for Q {
            fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Q {
            fn cmp(&self, o: &Self) -> std::cmp::Ordering {
                self.0.total_cmp(&o.0).then(self.1.cmp(&o.1))
            }
        }
        let n = graph.nodes.len();
        let mut sp = ShortestPaths {
            root,
            dist: vec![f64::INFINITY; n],
            prev: vec![None; n],
        };
        sp.dist[root.0 as usize] = 0.0;
        let mut heap = BinaryHeap::new();
        heap.push(Reverse(Q(0.0, root.0)));
        while let Some(Reverse(Q(d, u))) = heap.pop() {
            if d > sp.dist[u as usize] {
                continue;
            }
            for &e in &graph.adjacency[u as usize] {
                let Some(w) = cost(e).filter(|w| *w >= 0.0) else {
                    continue;
                };
                let v = graph.edge(e).other(NodeId(u));
                if d + w < sp.dist[v.0 as usize] {
                    sp.dist[v.0 as usize] = d + w;
                    sp.prev[v.0 as usize] = Some((e, NodeId(u)));
                    heap.push(Reverse(Q(d + w, v.0)));
                }
            }
        }
        sp
    }

    #[test]
    fn the_indexed_heap_builds_the_lazy_heaps_tree_and_stops_at_its_targets() {
        let mut scratch = DijkstraScratch::default();
        let mut sp = ShortestPaths {
            root: NodeId(0),
            dist: Vec::new(),
            prev: Vec::new(),
        };
        for seed in 0..20 {
            let m = crate::sim::random::random_mission(40, 1, 0.5, seed);
            let g = &m.graph;
            // Integral lengths make ties common: the tie-break is tested too.
            let cost = |e: EdgeId| Some(g.edge(e).length_m.round() / 50.0).filter(|_| e.0 % 7 != 3);
            for root in [0u16, 5, 39] {
                let want = reference(g, NodeId(root), cost);
                dijkstra_into(g, NodeId(root), cost, |_| true, &[], &mut scratch, &mut sp);
                assert_eq!(sp, want, "seed {seed} root {root}");
                let targets = [NodeId(17), NodeId(3)];
                dijkstra_into(
                    g,
                    NodeId(root),
                    cost,
                    |_| true,
                    &targets,
                    &mut scratch,
                    &mut sp,
                );
                for t in targets {
                    assert_eq!(sp.dist(t).to_bits(), want.dist(t).to_bits());
                    assert_eq!(sp.path_from(t), want.path_from(t));
                }
            }
        }
    }
}

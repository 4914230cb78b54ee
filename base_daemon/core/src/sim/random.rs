//! Seeded random missions on planar-ish graphs, for benchmarks and tests:
//! nodes uniform in a square, each joined to its nearest neighbours; a known-open
//! spanning tree (so every weather is good) plus uncertain shortcuts.

use shared_msgs::{GeoPoint, NodeId};

use super::weather::{rng, uniform};
use crate::graph::{AgentSpec, Edge, Graph, Mission, Node, PlannerSettings};

/// Nodes in a square and the roads between them: a spanning tree of
/// nearest-neighbour candidates (every weather is good when these are open)
/// and the other candidates (the ones that can be uncertain).
pub struct Layout {
    /// Node positions, metres, in `[0, SIDE_M)²`.
    pub pts: Vec<(f64, f64)>,
    /// Spanning-tree edges (node index pairs), shortest first.
    pub tree: Vec<(usize, usize)>,
    /// The remaining candidate edges, shortest first.
    pub extra: Vec<(usize, usize)>,
}

impl Layout {
    /// `nodes` uniform in the square, each joined to its [`NEAREST`]
    /// neighbours; Kruskal over the candidates, plus a chain joining any
    /// components left.
    pub fn random(nodes: usize, r: &mut super::SimRng) -> Layout {
        let pts: Vec<(f64, f64)> = (0..nodes)
            .map(|_| (uniform(r) * SIDE_M, uniform(r) * SIDE_M))
            .collect();
        let d = |i: usize, j: usize| dist(pts[i], pts[j]);
        let mut cand: Vec<(usize, usize)> = Vec::new();
        for i in 0..nodes {
            let mut others: Vec<usize> = (0..nodes).filter(|&j| j != i).collect();
            others.sort_by(|&a, &b| d(i, a).total_cmp(&d(i, b)));
            for &j in others.iter().take(NEAREST) {
                let e = (i.min(j), i.max(j));
                if !cand.contains(&e) {
                    cand.push(e);
                }
            }
        }
        cand.sort_by(|a, b| d(a.0, a.1).total_cmp(&d(b.0, b.1)));
        let mut comp: Vec<usize> = (0..nodes).collect();
        fn find(c: &mut [usize], x: usize) -> usize {
            let mut x = x;
            while c[x] != x {
                c[x] = c[c[x]];
                x = c[x];
            }
            x
        }
        let (mut tree, mut extra) = (Vec::new(), Vec::new());
        for &(a, b) in &cand {
            let (ra, rb) = (find(&mut comp, a), find(&mut comp, b));
            if ra != rb {
                comp[ra] = rb;
                tree.push((a, b));
            } else {
                extra.push((a, b));
            }
        }
        for i in 1..nodes {
            let (ra, rb) = (find(&mut comp, i - 1), find(&mut comp, i));
            if ra != rb {
                comp[ra] = rb;
                tree.push((i - 1, i));
            }
        }
        Layout { pts, tree, extra }
    }

    /// The straight edge between nodes `a` and `b` (at least 1 m long).
    pub fn edge(&self, a: usize, b: usize, p_blocked: f64) -> Edge {
        Edge {
            a: NodeId(a as u16),
            b: NodeId(b as u16),
            length_m: dist(self.pts[a], self.pts[b]).max(1.0),
            p_blocked,
            polyline: vec![self.pts[a], self.pts[b]],
        }
    }
}

fn dist(p: (f64, f64), q: (f64, f64)) -> f64 {
    (p.0 - q.0).hypot(p.1 - q.1)
}

/// Neighbours each node is joined to.
pub const NEAREST: usize = 3;
/// Side of the square the nodes lie in, metres.
pub const SIDE_M: f64 = 1000.0;

/// A random mission: `nodes` nodes, `agents` agents with distinct random
/// starts and goals (speeds alternate 1.0 and 0.5 m/s, so teams are
/// heterogeneous), and about `unknown_fraction` of the non-tree edges
/// uncertain with `p_blocked` in [0.2, 0.8).
pub fn random_mission(nodes: usize, agents: usize, unknown_fraction: f64, seed: u64) -> Mission {
    let nodes = nodes.max(2);
    let mut r = rng(seed);
    let layout = Layout::random(nodes, &mut r);
    let pts = &layout.pts;
    let mut edges: Vec<Edge> = layout
        .tree
        .iter()
        .map(|&(a, b)| layout.edge(a, b, 0.0))
        .collect();
    for &(a, b) in &layout.extra {
        let p = if uniform(&mut r) < unknown_fraction {
            0.2 + 0.6 * uniform(&mut r)
        } else {
            0.0
        };
        edges.push(layout.edge(a, b, p));
    }
    let graph = Graph::new(
        GeoPoint::default(),
        (0..nodes)
            .map(|i| Node {
                name: i.to_string(),
                geo: GeoPoint::default(),
                enu: pts[i],
            })
            .collect(),
        edges,
    );
    let pick = |r: &mut super::SimRng| (uniform(r) * nodes as f64) as usize % nodes;
    let agents = (0..agents)
        .map(|k| {
            let start = pick(&mut r);
            let mut goal = pick(&mut r);
            if goal == start {
                goal = (start + nodes / 2).max(1) % nodes;
            }
            AgentSpec {
                id: format!("a{k}"),
                speed_mps: if k % 2 == 0 { 1.0 } else { 0.5 },
                start: NodeId(start as u16),
                goal: NodeId(goal as u16),
            }
        })
        .collect();
    Mission {
        name: format!("random-{nodes}n-s{seed}"),
        graph,
        agents,
        planner: PlannerSettings::default(),
    }
}

//! The exact optimum for small single-agent CTP instances, as a test oracle:
//! memoised expectimax over belief states (node, known edges, open edges),
//! conditioned on good weather.
//!
//! With `W(b) = E[cost · 1_good | b]` and `R(b) = P(good | b)`, a move to a
//! frontier node `f` at known-open distance `d` has
//! `Q = d · R(b) + Σ_o P(o) W(f, b_o)` over the outcomes `o` of `f`'s unknown
//! edges, and the conditional value is `V = W / R`. Only frontier nodes reached
//! through non-frontier nodes are considered (stopping at a frontier node on
//! the way can only help), and the goal is terminal. `R` is computed by
//! factoring on an unknown edge of an optimistic path, memoised too.

use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};

use shared_msgs::{EdgeId, NodeId};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;
use crate::paths::dijkstra_limited;
use crate::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};

/// Largest graph `exact` accepts.
pub const MAX_EXACT_NODES: usize = 10;
/// Edges are bits of a `u64`.
pub const MAX_EXACT_EDGES: usize = 64;

/// The memo of one (graph, goal).
#[derive(Default)]
struct Memo {
    fingerprint: u64,
    w: HashMap<(u16, u64, u64), f64>,
    r: HashMap<(u64, u64), f64>,
}

/// The `exact` planner. Its memo survives across trials of the same instance.
#[derive(Default)]
pub struct Exact {
    memo: Memo,
}

fn masks(belief: &Belief) -> (u64, u64) {
    let (mut known, mut open) = (0u64, 0u64);
    for (i, s) in belief.edges.iter().enumerate() {
        match s {
            EdgeState::Open => {
                known |= 1 << i;
                open |= 1 << i;
            }
            EdgeState::Blocked => known |= 1 << i,
            EdgeState::Unknown => {}
        }
    }
    (known, open)
}

fn fingerprint(graph: &Graph, goal: NodeId) -> u64 {
    let mut h = DefaultHasher::new();
    goal.hash(&mut h);
    graph.nodes.len().hash(&mut h);
    for e in &graph.edges {
        (e.a, e.b, e.length_m.to_bits(), e.p_blocked.to_bits()).hash(&mut h);
    }
    h.finish()
}

/// The solver for one instance, borrowing the memo.
struct Solver<'a> {
    graph: &'a Graph,
    goal: NodeId,
    memo: &'a mut Memo,
}

impl Solver<'_> {
    fn incident_mask(&self, n: NodeId) -> u64 {
        self.graph.incident(n).iter().fold(0, |m, e| m | 1 << e.0)
    }

    fn is_frontier(&self, n: NodeId, known: u64) -> bool {
        self.incident_mask(n) & !known != 0
    }

    /// Goal reachable from `from` over edges in `usable`? Returns the path's
    /// edges when it is.
    fn path(&self, from: NodeId, usable: u64) -> Option<Vec<EdgeId>> {
        let tree = dijkstra_limited(
            self.graph,
            from,
            |e| (usable >> e.0 & 1 == 1).then_some(1.0),
            |_| true,
        );
        tree.reachable(self.goal)
            .then(|| tree.edges_from(self.goal))
    }

    fn reach(&mut self, from: NodeId, known: u64, open: u64) -> f64 {
        if let Some(&r) = self.memo.r.get(&(known, open)) {
            return r;
        }
        let all = if self.graph.edges.len() == 64 {
            u64::MAX
        } else {
            (1u64 << self.graph.edges.len()) - 1
        };
        let r = if self.path(from, open).is_some() {
            1.0
        } else {
            match self.path(from, open | (all & !known)) {
                None => 0.0,
                Some(edges) => match edges.into_iter().find(|e| known >> e.0 & 1 == 0) {
                    None => 1.0,
                    Some(e) => {
                        let bit = 1u64 << e.0;
                        let p_open = 1.0 - self.graph.edge(e).p_blocked;
                        p_open * self.reach(from, known | bit, open | bit)
                            + (1.0 - p_open) * self.reach(from, known | bit, open)
                    }
                },
            }
        };
        self.memo.r.insert((known, open), r);
        r
    }

    /// The moves from `node`: (target, known-open distance). The goal is
    /// terminal; frontier nodes are leaves.
    fn moves(&self, node: NodeId, known: u64, open: u64) -> Vec<(NodeId, f64)> {
        let tree = dijkstra_limited(
            self.graph,
            node,
            |e| (open >> e.0 & 1 == 1).then(|| self.graph.edge(e).length_m),
            |n| n != self.goal && !self.is_frontier(n, known),
        );
        (0..self.graph.nodes.len())
            .map(|i| NodeId(i as u16))
            .filter(|&n| {
                n != node && tree.reachable(n) && (n == self.goal || self.is_frontier(n, known))
            })
            .map(|n| (n, tree.dist(n)))
            .collect()
    }

    /// `Q` of moving to `f` at distance `d`, given `r = R(b)`.
    fn q(&mut self, f: NodeId, d: f64, r: f64, known: u64, open: u64) -> f64 {
        if f == self.goal {
            return d * r;
        }
        let unknown: Vec<EdgeId> = self
            .graph
            .incident(f)
            .iter()
            .copied()
            .filter(|e| known >> e.0 & 1 == 0)
            .collect();
        let revealed = unknown.iter().fold(0u64, |m, e| m | 1 << e.0);
        let mut total = d * r;
        for pattern in 0u64..(1 << unknown.len()) {
            let mut p = 1.0;
            let mut o = open;
            for (k, e) in unknown.iter().enumerate() {
                let pb = self.graph.edge(*e).p_blocked;
                if pattern >> k & 1 == 1 {
                    p *= 1.0 - pb;
                    o |= 1 << e.0;
                } else {
                    p *= pb;
                }
            }
            if p > 0.0 {
                total += p * self.w(f, known | revealed, o);
            }
        }
        total
    }

    fn w(&mut self, node: NodeId, known: u64, open: u64) -> f64 {
        if node == self.goal {
            return 0.0;
        }
        if let Some(&v) = self.memo.w.get(&(node.0, known, open)) {
            return v;
        }
        let r = self.reach(node, known, open);
        let mut best = if r == 0.0 { 0.0 } else { f64::INFINITY };
        if r > 0.0 {
            for (f, d) in self.moves(node, known, open) {
                best = best.min(self.q(f, d, r, known, open));
            }
        }
        self.memo.w.insert((node.0, known, open), best);
        best
    }
}

impl Exact {
    pub fn new() -> Self {
        Self::default()
    }

    /// The optimal expected cost from `at` under `belief`, conditioned on good weather.
    pub fn value(
        &mut self,
        graph: &Graph,
        goal: NodeId,
        at: NodeId,
        belief: &Belief,
    ) -> Result<f64, PlanError> {
        check(graph)?;
        let mut s = self.solver(graph, goal);
        let (k, o) = masks(belief);
        let r = s.reach(at, k, o);
        Ok(if r > 0.0 {
            s.w(at, k, o) / r
        } else {
            f64::INFINITY
        })
    }

    fn solver<'a>(&'a mut self, graph: &'a Graph, goal: NodeId) -> Solver<'a> {
        let fp = fingerprint(graph, goal);
        if self.memo.fingerprint != fp {
            self.memo = Memo {
                fingerprint: fp,
                ..Memo::default()
            };
        }
        Solver {
            graph,
            goal,
            memo: &mut self.memo,
        }
    }
}

/// Whether `exact` can solve a problem of this graph and team size.
pub fn supports(graph: &Graph, agents: usize) -> Result<(), PlanError> {
    check(graph)?;
    if agents != 1 {
        return Err(PlanError::Unsupported {
            planner: "exact",
            why: format!("it solves single-agent problems; this one has {agents} agents"),
        });
    }
    Ok(())
}

fn check(graph: &Graph) -> Result<(), PlanError> {
    if graph.nodes.len() > MAX_EXACT_NODES {
        return Err(PlanError::Unsupported {
            planner: "exact",
            why: format!(
                "the graph has {} nodes; the exact solver is limited to {MAX_EXACT_NODES} (its belief space grows exponentially)",
                graph.nodes.len()
            ),
        });
    }
    if graph.edges.len() > MAX_EXACT_EDGES {
        return Err(PlanError::Unsupported {
            planner: "exact",
            why: format!(
                "the graph has {} edges; at most {MAX_EXACT_EDGES} fit the solver",
                graph.edges.len()
            ),
        });
    }
    Ok(())
}

impl TeamPlanner for Exact {
    fn name(&self) -> &'static str {
        "exact"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        check(req.graph)?;
        let [agent] = req.agents else {
            return Err(PlanError::Unsupported {
                planner: "exact",
                why: format!(
                    "it solves single-agent problems; this one has {} agents",
                    req.agents.len()
                ),
            });
        };
        if agent.finished {
            return Ok(Plan {
                actions: vec![PlannedAction::Idle {
                    goal_unreachable: false,
                }],
                expected_makespan_s: Some(0.0),
            });
        }
        let goal = agent.spec.goal;
        let mut s = self.solver(req.graph, goal);
        let (k, o) = masks(req.belief);
        let r = s.reach(agent.at, k, o);
        if r == 0.0 {
            return Ok(Plan {
                actions: vec![PlannedAction::Idle {
                    goal_unreachable: true,
                }],
                expected_makespan_s: None,
            });
        }
        let mut best: Option<(f64, NodeId)> = None;
        for (f, d) in s.moves(agent.at, k, o) {
            let q = s.q(f, d, r, k, o);
            if best.is_none_or(|(bq, _)| q < bq) {
                best = Some((q, f));
            }
        }
        let Some((q, f)) = best else {
            return Ok(Plan {
                actions: vec![PlannedAction::Idle {
                    goal_unreachable: true,
                }],
                expected_makespan_s: None,
            });
        };
        let tree = dijkstra_limited(
            req.graph,
            agent.at,
            |e| (o >> e.0 & 1 == 1).then(|| req.graph.edge(e).length_m),
            |n| n != goal && !s.is_frontier(n, k),
        );
        let path = tree.path_to(f).unwrap_or_else(|| vec![agent.at]);
        let action = if f == goal {
            PlannedAction::GoToGoal { path }
        } else {
            let edge = req
                .graph
                .incident(f)
                .iter()
                .copied()
                .find(|e| k >> e.0 & 1 == 0);
            match edge {
                Some(edge) => PlannedAction::Sense { path, edge },
                None => PlannedAction::GoToGoal { path },
            }
        };
        Ok(Plan {
            actions: vec![action],
            expected_makespan_s: Some(q / r),
        })
    }
}

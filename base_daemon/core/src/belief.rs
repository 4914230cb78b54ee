//! What the team knows of each edge: known open, known blocked, or unknown.

use shared_msgs::{EdgeId, NodeId};

use crate::graph::Graph;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EdgeState {
    Open,
    Blocked,
    Unknown,
}

/// Per-edge knowledge. Edges with `p_blocked == 0` start known open.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Belief {
    pub edges: Vec<EdgeState>,
}

impl Belief {
    /// The prior belief: certain edges open, uncertain edges unknown.
    pub fn prior(graph: &Graph) -> Self {
        Belief {
            edges: graph
                .edges
                .iter()
                .map(|e| {
                    if e.is_uncertain() {
                        EdgeState::Unknown
                    } else {
                        EdgeState::Open
                    }
                })
                .collect(),
        }
    }
    pub fn state(&self, e: EdgeId) -> EdgeState {
        self.edges[e.0 as usize]
    }
    /// Records an observation; returns true if it changed the belief.
    pub fn observe(&mut self, e: EdgeId, traversable: bool) -> bool {
        let new = if traversable {
            EdgeState::Open
        } else {
            EdgeState::Blocked
        };
        let slot = &mut self.edges[e.0 as usize];
        let changed = *slot != new;
        *slot = new;
        changed
    }
    /// Makes an edge unknown again (a failure that is no evidence either way);
    /// returns true if it changed the belief.
    pub fn forget(&mut self, e: EdgeId) -> bool {
        let slot = &mut self.edges[e.0 as usize];
        let changed = *slot != EdgeState::Unknown;
        *slot = EdgeState::Unknown;
        changed
    }
    /// Unknown edges incident to `n` (revealed when an agent stands at `n`).
    pub fn unknown_at<'g>(
        &'g self,
        graph: &'g Graph,
        n: NodeId,
    ) -> impl Iterator<Item = EdgeId> + 'g {
        graph
            .incident(n)
            .iter()
            .copied()
            .filter(move |e| self.state(*e) == EdgeState::Unknown)
    }
    pub fn unknown_count(&self) -> usize {
        self.edges
            .iter()
            .filter(|s| **s == EdgeState::Unknown)
            .count()
    }
}

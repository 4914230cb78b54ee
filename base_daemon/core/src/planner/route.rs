//! The edge metrics the planners plan with (optimistic with a tie break
//! toward known-open edges, risk-weighted, known-open only, the true weather),
//! for the one Dijkstra in [`crate::paths`].

use shared_msgs::{EdgeId, NodeId};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;
use crate::paths::UNKNOWN_TIE_EPS;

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

//! Turning a graph-level [`PlannedAction`] into the wire [`MacroAction`] an agent executes.
//!
//! The planner speaks node sequences; the agent needs, per path node, its GPS
//! position, the edge driven to reach it and the unknown edges to sense on
//! arrival (each with a point to probe toward). This module fills those in
//! from the graph and the belief, and enforces the wire limits.
//!
//! **Long paths are truncated, never refused.** A path with more than
//! [`MAX_PATH_NODES`] nodes is cut at a node boundary (its first
//! `MAX_PATH_NODES` nodes) and sent as a `GoToGoal` ("follow this path")
//! macro-action. The agent reports success at the last node it was given; that
//! result interrupts the team like any other and the replan continues the
//! journey from there. Splitting one plan into a queue of macro-actions was
//! rejected: it would need a second, base-side sequencing state per agent,
//! while a truncated path keeps "every agent is at a graph node when the team
//! replans" true with no new state.
//!
//! A path that crosses an edge still unknown to the belief is also cut, at the
//! node before that edge, and the edge is sensed there (the optimistic
//! baseline's "sense on the way"); a path over a known-blocked edge or between
//! non-adjacent nodes is an error (a planner bug).

use shared_msgs::geo::LocalFrame;
use shared_msgs::limits::{MAX_PATH_NODES, MAX_SENSE_PER_NODE};
use shared_msgs::{CommandId, EdgeId, Enu, Epoch, GeoPoint, MacroAction, MacroKind, NodeId};
use shared_msgs::{PathNode, SenseTarget};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;
use crate::paths::edge_between;
use crate::plan::PlannedAction;

/// Why a planned action cannot be sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("planned path is empty")]
    EmptyPath,
    #[error("planned path starts at node {found} but the agent is at node {expected}")]
    StartsElsewhere { expected: NodeId, found: NodeId },
    #[error("planned path names node {0}, which is not in the graph")]
    UnknownNode(NodeId),
    #[error("planned path steps from node {from} to node {to} over no edge believed traversable")]
    NoEdge { from: NodeId, to: NodeId },
    #[error("sense target edge {0} is not in the graph")]
    UnknownEdge(EdgeId),
    #[error("sense target edge {edge} is not incident to the path's last node {node}")]
    SenseNotAtNode { edge: EdgeId, node: NodeId },
}

/// A converted macro-action and what the conversion had to change.
#[derive(Debug, Clone, PartialEq)]
pub struct WireAction {
    pub action: MacroAction,
    /// The path was cut (too long, or through an unknown edge).
    pub truncated: bool,
    /// Unknown edges that did not fit a node's sense list.
    pub sense_dropped: usize,
}

/// Converts `planned` for an agent standing at `at`. `Ok(None)` for `Idle`
/// and for an action with nothing to do (a zero wait, a one-node path with
/// nothing to sense).
pub fn to_wire(
    graph: &Graph,
    belief: &Belief,
    at: NodeId,
    planned: &PlannedAction,
    command: CommandId,
    epoch: Epoch,
) -> Result<Option<WireAction>, WireError> {
    let frame = LocalFrame::new(graph.datum);
    let (kind, nodes, target, wait_ms): (MacroKind, &[NodeId], Option<EdgeId>, u32) = match planned
    {
        PlannedAction::Idle { .. } => return Ok(None),
        PlannedAction::Wait { max_s } => (
            MacroKind::Wait,
            std::slice::from_ref(&at),
            None,
            seconds_to_ms(*max_s),
        ),
        PlannedAction::GoToGoal { path } => (MacroKind::GoToGoal, path.as_slice(), None, 0),
        PlannedAction::Sense { path, edge } => (MacroKind::Sense, path.as_slice(), Some(*edge), 0),
    };
    let first = *nodes.first().ok_or(WireError::EmptyPath)?;
    if first != at {
        return Err(WireError::StartsElsewhere {
            expected: at,
            found: first,
        });
    }
    for n in nodes {
        graph
            .nodes
            .get(n.0 as usize)
            .ok_or(WireError::UnknownNode(*n))?;
    }
    if let Some(e) = target {
        let edge = graph
            .edges
            .get(e.0 as usize)
            .ok_or(WireError::UnknownEdge(e))?;
        let last = nodes.last().copied().unwrap_or(at);
        if edge.a != last && edge.b != last {
            return Err(WireError::SenseNotAtNode {
                edge: e,
                node: last,
            });
        }
    }

    // Resolve the edges driven; cut before an unknown edge, at the wire limit.
    let mut vias: Vec<Option<EdgeId>> = vec![None];
    let mut cut_unknown: Option<EdgeId> = None;
    for w in nodes.windows(2) {
        if vias.len() >= MAX_PATH_NODES {
            break;
        }
        let edge = edge_between(graph, belief, w[0], w[1]).map(|e| (e, belief.state(e)));
        match edge {
            Some((e, EdgeState::Open)) => vias.push(Some(e)),
            Some((e, EdgeState::Unknown)) => {
                cut_unknown = Some(e);
                break;
            }
            _ => {
                return Err(WireError::NoEdge {
                    from: w[0],
                    to: w[1],
                });
            }
        }
    }
    let kept = &nodes[..vias.len()];
    let truncated = kept.len() < nodes.len();
    let (kind, target) = if truncated {
        // Cut paths mean "follow this path"; the cut edge (if unknown) is sensed at its end.
        (MacroKind::GoToGoal, None)
    } else {
        (kind, target)
    };

    let mut listed: Vec<EdgeId> = Vec::new();
    let mut sense_dropped = 0usize;
    let mut path: heapless::Vec<PathNode, MAX_PATH_NODES> = heapless::Vec::new();
    let last_index = kept.len() - 1;
    for (i, (node, via)) in kept.iter().zip(vias.iter()).enumerate() {
        let mut wanted: Vec<EdgeId> = Vec::new();
        if i == last_index {
            wanted.extend(target);
            wanted.extend(cut_unknown);
        }
        if kind != MacroKind::Wait {
            wanted.extend(belief.unknown_at(graph, *node));
        }
        let mut sense: heapless::Vec<SenseTarget, MAX_SENSE_PER_NODE> = heapless::Vec::new();
        for e in wanted {
            if listed.contains(&e) {
                continue;
            }
            let toward = toward_point(graph, &frame, e, *node);
            if sense.push(SenseTarget { edge: e, toward }).is_err() {
                sense_dropped += 1;
                continue;
            }
            listed.push(e);
        }
        let pos = graph
            .nodes
            .get(node.0 as usize)
            .map(|n| n.geo)
            .unwrap_or_default();
        // `kept.len() <= MAX_PATH_NODES` by construction of `vias`.
        let _ = path.push(PathNode {
            node: *node,
            via: *via,
            pos,
            sense,
        });
    }
    // A macro-action with nothing to do (no wait, no move, nothing to sense) is
    // not sent: it would complete at once and replan the same thing forever.
    let idle = match kind {
        MacroKind::Wait => wait_ms == 0,
        _ => path.len() == 1 && path.first().is_none_or(|p| p.sense.is_empty()),
    };
    if idle {
        return Ok(None);
    }
    Ok(Some(WireAction {
        action: MacroAction {
            command,
            epoch,
            kind,
            path,
            sense_target: target,
            wait_ms,
        },
        truncated,
        sense_dropped,
    }))
}

/// The graph length (m) of the part of `action`'s path driven to reach `final_node`
/// (its first occurrence on the path); 0 when it is not on the path.
pub fn driven_length(graph: &Graph, action: &MacroAction, final_node: NodeId) -> f64 {
    let Some(k) = action.path.iter().position(|p| p.node == final_node) else {
        return 0.0;
    };
    action.path[1..=k]
        .iter()
        .filter_map(|p| p.via)
        .filter_map(|e| graph.edges.get(e.0 as usize))
        .map(|e| e.length_m)
        .sum()
}

/// How far along an unknown edge its probe point lies (the paper's 20 m).
pub const SENSE_REACH_M: f64 = 20.0;

/// The point [`SENSE_REACH_M`] along edge `e`'s polyline from node `n`, or the far
/// node if the edge is shorter: the agent probes toward it, never past it (a probe
/// beyond the far node of a short edge would test terrain off the edge).
fn toward_point(graph: &Graph, frame: &LocalFrame, e: EdgeId, n: NodeId) -> GeoPoint {
    let Some(edge) = graph.edges.get(e.0 as usize) else {
        return GeoPoint::default();
    };
    match edge.point_along(n, SENSE_REACH_M) {
        Some(p) => frame.to_geo(Enu::new(p.0 as f32, p.1 as f32)),
        None => graph
            .nodes
            .get(edge.other(n).0 as usize)
            .map(|x| x.geo)
            .unwrap_or_default(),
    }
}

fn seconds_to_ms(s: f64) -> u32 {
    if s.is_finite() && s > 0.0 {
        (s * 1000.0).round().min(u32::MAX as f64) as u32
    } else {
        0
    }
}

//! Macro-action → primitive sequence.
//!
//! A `MacroAction` arrives from the link and is untrusted. [`Expansion::expand`]
//! checks its structure (never panicking: every defect is a [`Reject`]) and converts
//! it into a compact [`Expansion`] in the local ENU frame: per path node, the
//! navigation goal and the sense probes ([`crate::primitives::probe_point`]:
//! `sense_distance_m` from the node toward each listed unknown edge, never past its
//! `toward` point). [`Expansion::next`] then names the next primitive for a
//! [`Cursor`]: for each path node after the first, Navigate(node) then Sense(edge)
//! for each listed edge; the first node (where the agent already stands) only senses.

use heapless::Vec;
use shared_msgs::geo::LocalFrame;
use shared_msgs::limits::{MAX_PATH_NODES, MAX_SENSE_PER_NODE};
use shared_msgs::{CommandId, EdgeId, Enu, Epoch, GeoPoint, MacroAction, MacroKind, NodeId};

use super::{ExecutorConfig, Reject};
use crate::primitives::probe_point;

/// Largest |latitude| in 1e-7 degree.
const LAT_E7_MAX: i32 = 900_000_000;
/// Largest |longitude| in 1e-7 degree.
const LON_E7_MAX: i32 = 1_800_000_000;

/// One sense primitive: the edge and the probe point in ENU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SenseProbe {
    pub edge: EdgeId,
    pub probe: Enu,
}

/// One path node, ready to drive to.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpansionNode {
    pub node: NodeId,
    /// The edge from the previous path node (`PathNode::via`).
    pub via: Option<EdgeId>,
    /// Centre of the navigation goal region.
    pub goal: Enu,
    pub senses: Vec<SenseProbe, MAX_SENSE_PER_NODE>,
}

/// A macro-action expanded for the runner: validated, in the local frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Expansion {
    pub command: CommandId,
    pub epoch: Epoch,
    pub kind: MacroKind,
    pub nodes: Vec<ExpansionNode, MAX_PATH_NODES>,
    pub wait_ms: u32,
}

/// Position in a plan: at (or driving to) `node`, next sense index `sense` there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Cursor {
    pub node: usize,
    pub sense: usize,
}

/// The primitive that follows a cursor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Next {
    Sense(SenseProbe),
    Navigate { index: usize, goal: Enu },
    Done,
}

fn position_in_range(p: GeoPoint) -> bool {
    (-LAT_E7_MAX..=LAT_E7_MAX).contains(&p.lat_e7) && (-LON_E7_MAX..=LON_E7_MAX).contains(&p.lon_e7)
}

fn finite(p: Enu) -> bool {
    p.e.is_finite() && p.n.is_finite()
}

fn to_local(frame: &LocalFrame, p: GeoPoint, node: NodeId) -> Result<Enu, Reject> {
    if !position_in_range(p) {
        return Err(Reject::BadPosition { node });
    }
    let q = frame.to_enu(p);
    if finite(q) {
        Ok(q)
    } else {
        Err(Reject::BadPosition { node })
    }
}

impl Expansion {
    /// Checks the command's structure and converts it (the start-node check needs the
    /// runner's state and is done by [`super::MacroRunner::accept`]).
    pub fn expand(
        action: &MacroAction,
        frame: &LocalFrame,
        cfg: &ExecutorConfig,
    ) -> Result<Expansion, Reject> {
        match action.kind {
            MacroKind::Wait if action.path.len() > 1 => return Err(Reject::WaitWithPath),
            MacroKind::GoToGoal | MacroKind::Sense if action.path.is_empty() => {
                return Err(Reject::EmptyPath);
            }
            _ => {}
        }
        if action.kind == MacroKind::Sense {
            let target = action.sense_target.ok_or(Reject::MissingSenseTarget)?;
            let listed = action
                .path
                .iter()
                .any(|n| n.sense.iter().any(|s| s.edge == target));
            if !listed {
                return Err(Reject::SenseTargetNotListed { edge: target });
            }
        }
        let mut nodes: Vec<ExpansionNode, MAX_PATH_NODES> = Vec::new();
        for (i, pn) in action.path.iter().enumerate() {
            let goal = to_local(frame, pn.pos, pn.node)?;
            let mut senses: Vec<SenseProbe, MAX_SENSE_PER_NODE> = Vec::new();
            // A Wait holds still: whatever is listed at its node is not its business.
            if action.kind != MacroKind::Wait {
                for st in pn.sense.iter() {
                    let toward = to_local(frame, st.toward, pn.node)?;
                    let probe = probe_point(goal, toward, cfg.sense_distance_m).ok_or(
                        Reject::DegenerateSense {
                            node: pn.node,
                            edge: st.edge,
                        },
                    )?;
                    // Both vectors have the same capacity, so this cannot overflow.
                    let _ = senses.push(SenseProbe {
                        edge: st.edge,
                        probe,
                    });
                }
            }
            let _ = nodes.push(ExpansionNode {
                node: pn.node,
                via: if i == 0 { None } else { pn.via },
                goal,
                senses,
            });
        }
        Ok(Expansion {
            command: action.command,
            epoch: action.epoch,
            kind: action.kind,
            nodes,
            wait_ms: action.wait_ms,
        })
    }

    /// The primitive after `cursor`.
    pub fn next(&self, cursor: Cursor) -> Next {
        if let Some(sp) = self
            .nodes
            .get(cursor.node)
            .and_then(|n| n.senses.get(cursor.sense))
        {
            return Next::Sense(*sp);
        }
        let index = cursor.node.saturating_add(1);
        match self.nodes.get(index) {
            Some(n) => Next::Navigate {
                index,
                goal: n.goal,
            },
            None => Next::Done,
        }
    }

    /// The edge the path drives next from the cursor's node, when the command named it.
    pub fn next_edge(&self, cursor: Cursor) -> Option<EdgeId> {
        self.nodes
            .get(cursor.node.saturating_add(1))
            .and_then(|n| n.via)
    }

    pub fn node(&self, index: usize) -> Option<&ExpansionNode> {
        self.nodes.get(index)
    }
}

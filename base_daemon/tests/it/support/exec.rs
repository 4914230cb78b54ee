//! Scripted macro-action execution: what an agent following the paper's
//! executor would report for a macro-action under a given weather, when it
//! is interrupted (or not) a given time after starting.
//!
//! Navigation takes `length / speed`; sensing takes no time. The interrupt
//! rule (paper III-G, Fig. 7): at the end state of a primitive the agent stops
//! at once; otherwise it finishes the current navigation and the sense
//! primitives right after it, then stops.

use base_core::graph::Graph;
use shared_msgs::{
    Failure, FailureReason, MacroAction, MacroKind, MacroResult, NodeId, Observation, Outcome,
};

/// True state of every edge for one trial: `true` = traversable.
#[derive(Clone, Debug, PartialEq)]
pub struct Weather(pub Vec<bool>);

impl Weather {
    pub fn all_open(graph: &Graph) -> Self {
        Weather(vec![true; graph.edges.len()])
    }
    pub fn with_blocked(graph: &Graph, blocked: &[u16]) -> Self {
        let mut w = Self::all_open(graph);
        for b in blocked {
            w.0[*b as usize] = false;
        }
        w
    }
    pub fn open(&self, e: shared_msgs::EdgeId) -> bool {
        self.0.get(e.0 as usize).copied().unwrap_or(false)
    }
}

/// The result of executing `action` from its start, and how long it took (ms).
/// `interrupt_at_ms`: when (after the start) an interrupt arrived, if it did.
pub fn execute(
    graph: &Graph,
    weather: &Weather,
    action: &MacroAction,
    speed_mps: f64,
    interrupt_at_ms: Option<u64>,
) -> (MacroResult, u64) {
    let mut r = MacroResult {
        command: action.command,
        epoch: action.epoch,
        outcome: Outcome::Succeeded,
        final_node: action.path.first().map(|p| p.node).unwrap_or(NodeId(0)),
        observations: heapless::Vec::new(),
        elapsed_ms: 0,
        waited_ms: 0,
        distance_dm: 0,
        failure: None,
    };
    if action.kind == MacroKind::Wait {
        let t = match interrupt_at_ms {
            Some(i) if i < u64::from(action.wait_ms) => {
                r.outcome = Outcome::Interrupted;
                i
            }
            _ => u64::from(action.wait_ms),
        };
        r.elapsed_ms = t as u32;
        r.waited_ms = t as u32;
        return (r, t);
    }
    let mut t_ms: f64 = 0.0;
    let mut dist_m: f64 = 0.0;
    let sense = |r: &mut MacroResult, k: usize| {
        for s in &action.path[k].sense {
            let _ = r.observations.push(Observation {
                edge: s.edge,
                traversable: weather.open(s.edge),
            });
        }
    };
    sense(&mut r, 0);
    for k in 1..action.path.len() {
        if interrupt_at_ms.is_some_and(|i| (i as f64) <= t_ms) {
            r.outcome = Outcome::Interrupted;
            break;
        }
        let Some(via) = action.path[k].via else {
            break;
        };
        if !weather.open(via) {
            r.outcome = Outcome::Failed;
            r.failure = Some(Failure {
                reason: FailureReason::PathBlocked,
                edge: Some(via),
            });
            break;
        }
        let len = graph.edges[via.0 as usize].length_m;
        t_ms += len / speed_mps * 1000.0;
        dist_m += len;
        r.final_node = action.path[k].node;
        sense(&mut r, k);
    }
    r.elapsed_ms = t_ms.round() as u32;
    r.distance_dm = (dist_m * 10.0).round() as u32;
    (r, t_ms.round() as u64)
}

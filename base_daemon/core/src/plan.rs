//! The planning vocabulary: what a team planner is asked ([`PlanRequest`]),
//! what it answers ([`Plan`] of [`PlannedAction`]s) and the [`TeamPlanner`]
//! trait. A leaf: the concrete planners (`planner`), the team simulator (`sim`)
//! and the coordinator all import it, and it imports none of them.

use shared_msgs::{EdgeId, NodeId};

use crate::belief::Belief;
use crate::graph::{AgentSpec, Graph};

/// An agent as the planner sees it at a decision point.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentView {
    pub spec: AgentSpec,
    /// The node the agent stands at.
    pub at: NodeId,
    /// True once the agent is at its goal (or reported it unreachable).
    pub finished: bool,
}

/// A decision point.
#[derive(Clone, Copy, Debug)]
pub struct PlanRequest<'a> {
    pub graph: &'a Graph,
    pub belief: &'a Belief,
    pub agents: &'a [AgentView],
    /// Mission time of the decision, seconds.
    pub now_s: f64,
}

/// A planned macro-action for one agent (graph level; the coordinator turns it
/// into a `shared_msgs::MacroAction`).
#[derive(Clone, Debug, PartialEq)]
pub enum PlannedAction {
    /// Follow `path` (node sequence starting at the agent's node) to the goal.
    GoToGoal { path: Vec<NodeId> },
    /// Follow `path` to its last node and sense `edge` there (plus any unknown
    /// edges met on the way, which arriving at a node reveals anyway).
    Sense { path: Vec<NodeId>, edge: EdgeId },
    /// Hold position for a teammate's observation, at most `max_s` seconds.
    Wait { max_s: f64 },
    /// Nothing to do: at the goal, or the goal is unreachable.
    Idle { goal_unreachable: bool },
}

/// A joint decision plus what the planner knows of its quality.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// One action per agent, in the order of `PlanRequest::agents`.
    pub actions: Vec<PlannedAction>,
    /// The planner's estimate of the expected remaining makespan, seconds.
    pub expected_makespan_s: Option<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    #[error("unknown planner `{name}` (known: {known})")]
    UnknownPlanner { name: String, known: &'static str },
    #[error("planner `{planner}` cannot handle this problem: {why}")]
    Unsupported { planner: &'static str, why: String },
}

/// A team planner.
pub trait TeamPlanner: Send {
    fn name(&self) -> &'static str;
    /// Decides one macro-action per agent. Deterministic given the planner's seed
    /// and the sequence of requests it has seen.
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError>;
    /// Starts a new, independent trial (evaluation calls it before each one):
    /// planners with random choices reseed from their own seed and `seed`, and
    /// drop any search state. Planners without state ignore it.
    fn new_trial(&mut self, _seed: u64) {}
}

//! The coordinator's API vocabulary: its configuration, what it reports
//! ([`Action`], [`MissionEvent`], the console's [`TeamStatus`]), what it
//! refuses ([`CoordError`], [`ResumeError`]) and the planning effect
//! ([`PlanJob`]): a plan is asked for with [`Action::Plan`] and answered with
//! `Coordinator::handle_plan`, so a long plan never blocks the caller's IO.

use std::sync::Arc;

use shared_msgs::schema::HandshakeError;
use shared_msgs::{
    AgentId, CommandId, EdgeId, Epoch, FailureReason, MacroKind, Message, NodeId, Telemetry,
};

use super::record::{FinishReason, Record};
use super::summary::MissionSummary;
use crate::belief::Belief;
use crate::graph::Graph;
use crate::plan::{AgentView, Plan, PlanError, PlanRequest, TeamPlanner};
use crate::speeds::{SpeedModel, SpeedPrior};

/// Tunables of the coordinator.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinatorConfig {
    /// How long a lost (or never heard) agent is waited for before the team plans without it.
    pub link_timeout_ms: u64,
    /// How long an agent may stay lost before it is given up (finished as `LinkLost`).
    pub abandon_after_ms: Option<u64>,
    /// Wait for every agent's Hello before the first plan (the daemon). Simulators
    /// that drive the coordinator directly set `false`: every agent starts connected.
    pub wait_for_hello: bool,
    /// Consecutive failures that name no edge before an agent is finished as failed.
    pub max_consecutive_failures: u32,
    /// The speeds plans are made with: the mission's, or each agent's learned one.
    pub speeds: SpeedModel,
    /// Priors for the learned speeds, per agent in mission order (`None` or
    /// missing: the nominal speed), e.g. from a speed profile. A new mission
    /// journals them; a resumed one keeps its journal's.
    pub speed_priors: Vec<Option<SpeedPrior>>,
}

impl Default for CoordinatorConfig {
    fn default() -> Self {
        CoordinatorConfig {
            link_timeout_ms: 20_000,
            abandon_after_ms: Some(600_000),
            wait_for_hello: true,
            max_consecutive_failures: 3,
            speeds: SpeedModel::default(),
            speed_priors: Vec::new(),
        }
    }
}

/// What the coordinator knows of a link (the runtime maps the session's link state onto it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LinkStatus {
    /// Not heard from since the coordinator started.
    Unknown,
    Up,
    Degraded,
    Lost,
}

impl From<shared_msgs::session::LinkState> for LinkStatus {
    fn from(s: shared_msgs::session::LinkState) -> Self {
        use shared_msgs::session::LinkState;
        match s {
            LinkState::Ok => LinkStatus::Up,
            LinkState::Degraded => LinkStatus::Degraded,
            LinkState::Lost => LinkStatus::Lost,
        }
    }
}

/// Where the team is in the interrupt round.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Phase {
    /// Before the first plan (waiting for Hellos).
    Starting,
    /// Macro-actions are executing.
    Executing,
    /// Interrupts are out; waiting for every present agent's result.
    Gathering,
    /// The mission is over.
    Complete,
}

/// Notable events for the operator's console and logs.
#[derive(Clone, Debug, PartialEq)]
pub enum MissionEvent {
    AgentFinished {
        agent: AgentId,
        reason: FinishReason,
    },
    AgentAbsent {
        agent: AgentId,
    },
    AgentReturned {
        agent: AgentId,
    },
    EdgeBlocked {
        agent: AgentId,
        edge: EdgeId,
    },
    /// A failure on an edge that is no evidence of a blockage (a stall, a
    /// timeout): the edge is unknown again, planned with a higher `p_blocked`.
    EdgeSuspect {
        agent: AgentId,
        edge: EdgeId,
        reason: FailureReason,
        p_blocked: f64,
    },
    StaleResult {
        agent: AgentId,
        command: CommandId,
    },
    /// A stale result saw edges the team did not know yet: they are settled.
    LateObservations {
        agent: AgentId,
        command: CommandId,
        edges: Vec<EdgeId>,
    },
    DuplicateResult {
        agent: AgentId,
        command: CommandId,
    },
    /// A result named a node or edge not in the graph; the bad parts were dropped.
    InvalidResult {
        agent: AgentId,
        command: CommandId,
    },
    /// A planned path was cut (too long for one macro-action, or through an unknown edge).
    PathTruncated {
        agent: AgentId,
        command: CommandId,
    },
    Stopped,
    Resumed,
    /// The operator reported an edge blocked or open, and that changed the belief.
    OperatorObserved {
        edge: EdgeId,
        traversable: bool,
    },
}

/// What the caller must do, in order.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Action {
    /// Append (and fsync) this record before performing any later action.
    Journal(Record),
    /// Run this plan and answer with `Coordinator::handle_plan` (in order:
    /// the actions before it are performed first).
    Plan(PlanJob),
    /// Send a message to an agent over its link.
    Send {
        agent: AgentId,
        message: Message,
    },
    /// A new plan was made for the whole team.
    Replanned {
        epoch: Epoch,
        plan: Plan,
    },
    MissionStatus(MissionEvent),
    /// The mission is over (emitted once).
    MissionComplete {
        summary: MissionSummary,
    },
}

/// A refused event.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoordError {
    #[error("agent id {0} is not in the mission (agents are 1..={1})")]
    UnknownAgent(AgentId, usize),
    #[error("the link of agent {link} carries a Hello from agent {claimed}")]
    AgentMismatch { link: AgentId, claimed: AgentId },
    #[error("Hello from agent `{agent}` refused: {error}")]
    Handshake {
        agent: String,
        error: HandshakeError,
    },
    #[error("{0} was not asked for (or was already answered)")]
    UnexpectedPlan(PlanTicket),
    #[error("edge e{0} is not in the mission graph, which has {1} edges (e0 is the first)")]
    UnknownEdge(EdgeId, usize),
}

/// Why a journal cannot be resumed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResumeError {
    #[error("journal does not start with a mission record")]
    NoStart,
    #[error(
        "journal belongs to mission `{journal}` (fingerprint {journal_fp:#018x}), not `{mission}` ({mission_fp:#018x})"
    )]
    OtherMission {
        journal: String,
        journal_fp: u64,
        mission: String,
        mission_fp: u64,
    },
    #[error("journal record {index} names agent {agent}, which is not in the mission")]
    UnknownAgent { index: usize, agent: AgentId },
}

/// An agent as the console shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentStatus {
    pub id: AgentId,
    pub name: String,
    pub link: LinkStatus,
    /// Lost for longer than the link timeout: the team plans without it.
    pub absent: bool,
    pub node: NodeId,
    pub node_name: String,
    /// The outstanding command: id, kind, path length.
    pub command: Option<(CommandId, MacroKind, usize)>,
    /// Latest telemetry: pose (ENU m), heading, speed, the primitive, the
    /// path index being driven to, estimator health.
    pub telemetry: Option<Telemetry>,
    pub finished: Option<FinishReason>,
}

/// The team as the console shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamStatus {
    pub epoch: Epoch,
    pub phase: Phase,
    pub stopped: bool,
    /// Since the first plan.
    pub elapsed_ms: u64,
    /// The planner's expected makespan at the last replan, minus the time since.
    pub expected_remaining_ms: Option<u64>,
    pub agents: Vec<AgentStatus>,
}

/// How a result was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResultDisposition {
    Accepted,
    Duplicate,
    Stale,
}

/// Names one plan request; an answer to any other request is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PlanTicket(pub u64);

impl std::fmt::Display for PlanTicket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plan #{}", self.0)
    }
}

/// A plan the coordinator needs: everything a planner reads, owned, so the
/// caller may run it on another thread while the links stay served.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanJob {
    pub ticket: PlanTicket,
    pub graph: Arc<Graph>,
    pub belief: Belief,
    pub agents: Vec<AgentView>,
    /// Mission time of the decision, seconds.
    pub now_s: f64,
}

impl PlanJob {
    /// The request a [`TeamPlanner`] is given.
    pub fn request(&self) -> PlanRequest<'_> {
        PlanRequest {
            graph: &self.graph,
            belief: &self.belief,
            agents: &self.agents,
            now_s: self.now_s,
        }
    }

    /// Runs `planner` on this job (the synchronous drivers do just this).
    pub fn run(&self, planner: &mut dyn TeamPlanner) -> Result<Plan, PlanError> {
        planner.plan(&self.request())
    }
}

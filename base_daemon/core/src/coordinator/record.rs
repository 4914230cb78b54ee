//! The coordinator's decisions as journal records.
//!
//! Every state change of the [`super::Coordinator`] is one [`Record`], applied
//! by one function (`Coordinator::apply`) both live and on replay, so a
//! coordinator rebuilt from its journal is the coordinator that wrote it. The
//! planner is never re-run on replay: commands come back with their ids.

use crate::speeds::SpeedPrior;
use serde::{Deserialize, Serialize};
use shared_msgs::{
    AgentId, CommandId, EdgeId, Epoch, FailureReason, MacroAction, MacroResult, NodeId, Observation,
};

/// Why an agent takes no further part in the mission.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FinishReason {
    /// At its goal.
    AtGoal,
    /// Its goal is unreachable (the agent or the planner said so).
    GoalUnreachable,
    /// The planner had nothing for it to do while it was away from its goal.
    NoPlan,
    /// Too many consecutive failures that named no edge.
    Failed(FailureReason),
    /// Its link was lost for longer than the abandon timeout.
    LinkLost,
    /// The operator aborted the mission.
    Aborted,
}

impl std::fmt::Display for FinishReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FinishReason::AtGoal => f.write_str("at goal"),
            FinishReason::GoalUnreachable => f.write_str("goal unreachable"),
            FinishReason::NoPlan => f.write_str("no plan"),
            FinishReason::Failed(r) => write!(f, "failed ({r:?})"),
            FinishReason::LinkLost => f.write_str("link lost"),
            FinishReason::Aborted => f.write_str("aborted"),
        }
    }
}

/// Operator commands (stdin or the control socket).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OperatorCommand {
    /// Every agent finishes its current primitive and holds; no replanning.
    Stop,
    /// Continue after a stop.
    Resume,
    /// End the mission now.
    Abort,
    /// The operator reports an edge blocked (`traversable: false`) or open.
    /// It overrides the belief; if that changes it, the team is interrupted
    /// and replanned as for an agent's news. (Appended last: the variants
    /// before it keep their postcard tags, so older journals still decode.)
    Observe { edge: EdgeId, traversable: bool },
}

/// One journal record. Times are the caller's `now_ms`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Record {
    /// First record of a journal: which mission it belongs to, and the first
    /// command id it uses.
    Started {
        mission: String,
        fingerprint: u64,
        now_ms: u64,
        first_command: u32,
    },
    /// A new planning round, atomically: its epoch, the macro-actions issued
    /// (journaled before they are sent) and the agents it finished (goal
    /// unreachable, or nothing to do).
    Plan {
        epoch: Epoch,
        now_ms: u64,
        expected_makespan_ms: Option<u64>,
        commands: Vec<(AgentId, MacroAction)>,
        finished: Vec<(AgentId, FinishReason)>,
    },
    /// Interrupts went out for the current epoch: the team is gathering results.
    InterruptsSent { epoch: Epoch, now_ms: u64 },
    /// An accepted macro result (its observations and failure included).
    Result {
        agent: AgentId,
        result: MacroResult,
        now_ms: u64,
    },
    /// An idle agent said (in a Hello) it stands at another node.
    AgentAt { agent: AgentId, node: NodeId },
    /// A lost agent is no longer waited for; the team plans without it.
    AgentAbsent { agent: AgentId, now_ms: u64 },
    /// An absent agent is back.
    AgentPresent { agent: AgentId, now_ms: u64 },
    /// An agent takes no further part.
    AgentFinished {
        agent: AgentId,
        reason: FinishReason,
        now_ms: u64,
    },
    /// An operator command that changed something (a stop, a resume, an
    /// abort, or a report that changed the belief).
    Operator {
        command: OperatorCommand,
        now_ms: u64,
    },
    /// The planner failed; the mission ends.
    PlannerFailed { message: String, now_ms: u64 },
    /// The mission is over.
    Completed { now_ms: u64 },
    /// Speed priors other than the agents' nominal speeds (learned by earlier
    /// missions: `crate::speeds::profile`), right after `Started`, so a
    /// resumed mission starts its estimates from the same priors. (Appended
    /// last: older journals still decode.)
    SpeedPriors { priors: Vec<(AgentId, SpeedPrior)> },
    /// What a late result saw: a result of a command this mission gave the
    /// agent but no longer waits for (superseded, or answered after an
    /// interrupt round moved on). The command stays unanswered; its
    /// observations of edges still unknown settle them. (Appended last.)
    Observed {
        agent: AgentId,
        command: CommandId,
        observations: Vec<Observation>,
        now_ms: u64,
    },
}

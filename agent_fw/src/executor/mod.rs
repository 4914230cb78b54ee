//! Level 2 of the planning hierarchy (DESIGN.md, "Three planning levels"): the
//! onboard macro-action runner.
//!
//! A [`MacroRunner`] is a sans-IO state machine. The caller feeds it macro-actions,
//! interrupts, operator controls, link state and the current time and pose; it
//! drives the [`crate::primitives::Primitives`] and hands back a motor command,
//! the primitive it is executing and, once per macro-action, the folded
//! [`shared_msgs::MacroResult`]. It owns no IO, no clock and no heap.
//!
//! - [`expand`]: validation of a `MacroAction` and its expansion into a plan of
//!   primitives (navigate to a node, sense its listed edges, wait).
//! - [`goal_adjust`]: the original goal and the four alternative goals (paper III-F).
//! - [`result`]: folding primitive outcomes into one `MacroResult`.
//! - [`persist`]: what survives a reboot in the non-volatile store.
//! - [`runner`]: the state machine itself.

pub mod expand;
pub mod goal_adjust;
pub mod persist;
pub mod result;
pub mod runner;

use core::fmt;

use shared_msgs::{CommandId, EdgeId, NodeId};

pub use persist::PersistedState;
pub use runner::{MacroRunner, RunnerOutput};

/// Command ids remembered for deduplication (the newest ones, in memory and in the NV store).
pub const RECENT_COMMANDS: usize = 16;
/// Finished macro-action results kept until the base acknowledges them. Two suffice
/// for the coordination contract (the base replans only after every result, so one
/// result is unacknowledged at most while the next command runs) and keep the NV
/// record within one `shared_msgs::nvstore` blob (see [`persist::PERSIST_CAPACITY`]).
pub const MAX_PENDING_RESULTS: usize = 2;
/// `final_node` of a result produced before the agent ever knew which node it is at
/// (fresh boot, no persisted state, and a command it could not place on the graph).
pub const NODE_UNKNOWN: NodeId = NodeId(u16::MAX);

/// Every number of the executor (DESIGN.md level 2; paper III-D, III-F).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExecutorConfig {
    /// Radius of a navigation goal region around a node, metres (paper: 3 m). Also how
    /// close the agent must be to a path's first node for a command to be accepted
    /// when it does not already know it stands on that node.
    pub goal_radius_m: f32,
    /// δ of the alternative goals (x ± δ, y), (x, y ± δ), metres (paper: 0.5 m).
    pub goal_offset_m: f32,
    /// Distance from the node along an unknown edge to the sense probe, metres (paper: 20 m).
    pub sense_distance_m: f32,
    /// A pose change larger than this between two steps is an estimator jump, not
    /// driving, and is left out of the driven distance, metres.
    pub max_pose_jump_m: f32,
    /// How long a driven macro-action holds on a lost pose estimate before it
    /// fails with `EstimatorUnhealthy`, ms.
    pub estimator_grace_ms: u64,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        ExecutorConfig {
            goal_radius_m: 3.0,
            goal_offset_m: 0.5,
            sense_distance_m: 20.0,
            max_pose_jump_m: 5.0,
            estimator_grace_ms: 30_000,
        }
    }
}

/// Why [`MacroRunner::accept`] did not start a command.
///
/// For every variant except [`Reject::Duplicate`] the runner has queued a
/// `MacroResult` for the command (outcome `Failed`, reason `InvalidCommand`), which
/// the next [`MacroRunner::step`] emits: the base always learns what became of a
/// command ([`Reject::reported`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// The command id was already accepted or finished: not executed again. A result
    /// still unacknowledged is re-reported; re-sending the active command resumes it
    /// after a Stop or link loss.
    Duplicate(CommandId),
    /// Every result slot is taken by unacknowledged results. The command is not
    /// remembered; its refusal is a one-shot result (not kept for acknowledgement or
    /// persisted, and replaced by a newer refusal before the next step), so the base
    /// may send the command again after acknowledging.
    Backlog,
    /// Another command is mid-primitive (driving, or sensing on arrival); the base
    /// must interrupt it first.
    Busy { active: CommandId },
    /// A `GoToGoal` or `Sense` command with no path.
    EmptyPath,
    /// The path does not start at the agent's node (nor within the goal radius of it).
    NotAtStart { first: NodeId },
    /// A `Wait` command whose path has more than the current node.
    WaitWithPath,
    /// A `Sense` command without `sense_target`.
    MissingSenseTarget,
    /// The `sense_target` of a `Sense` command is listed at no path node.
    SenseTargetNotListed { edge: EdgeId },
    /// A path node's position is outside the WGS84 range or maps to no finite ENU point.
    BadPosition { node: NodeId },
    /// A sense target's `toward` point coincides with its node: no direction to probe.
    DegenerateSense { node: NodeId, edge: EdgeId },
}

impl Reject {
    /// Whether an `InvalidCommand` result was queued for the command.
    pub fn reported(&self) -> bool {
        !matches!(self, Reject::Duplicate(_))
    }
}

impl fmt::Display for Reject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reject::Duplicate(c) => write!(f, "command {c} was already accepted"),
            Reject::Backlog => write!(
                f,
                "{MAX_PENDING_RESULTS} results await acknowledgement: no slot for another command"
            ),
            Reject::Busy { active } => write!(f, "command {active} is mid-primitive"),
            Reject::EmptyPath => write!(f, "the macro-action has an empty path"),
            Reject::NotAtStart { first } => {
                write!(f, "the path starts at node {first}, not where the agent is")
            }
            Reject::WaitWithPath => write!(f, "a Wait macro-action carries a path to drive"),
            Reject::MissingSenseTarget => write!(f, "a Sense macro-action without sense_target"),
            Reject::SenseTargetNotListed { edge } => {
                write!(f, "sense target edge {edge} is listed at no path node")
            }
            Reject::BadPosition { node } => write!(f, "node {node} has an invalid position"),
            Reject::DegenerateSense { node, edge } => write!(
                f,
                "edge {edge} at node {node}: the toward point coincides with the node"
            ),
        }
    }
}

//! The coordinator's durable state: what a journal replay must rebuild.
//!
//! Invariant: this state changes only in [`MissionState::apply`], one
//! [`Record`] at a time. The coordinator holds it behind [`Journaled`], which
//! hands out shared references only, so the event handlers and the round logic
//! cannot change it except by committing a record (which is journaled before
//! anything that depends on it is sent). Link health, telemetry and counters
//! of ignored results are not durable: they live beside it.

use std::collections::HashSet;

use shared_msgs::{
    AgentId, CommandId, Epoch, FailureReason, MacroAction, MacroKind, MacroResult, NodeId, Outcome,
};

use super::api::Phase;
use super::record::{FinishReason, OperatorCommand, Record};
use super::to_wire::driven_length;
use crate::belief::{Belief, EdgeState};
use crate::graph::Mission;
use crate::speeds::SpeedEstimate;

/// One agent's durable state.
#[derive(Clone, Debug)]
pub struct AgentRecord {
    /// Last known node.
    pub node: NodeId,
    /// The command it is executing (as the coordinator believes).
    pub current: Option<MacroAction>,
    pub finished: Option<FinishReason>,
    pub finished_ms: Option<u64>,
    /// Lost beyond the link timeout: planned without.
    pub absent: bool,
    pub graph_distance_m: f64,
    pub waited_ms: u64,
    pub driven_dm: u64,
    pub commands: u32,
    /// Consecutive failures that named no edge.
    pub failures: u32,
    /// Its effective speed, from its accepted results.
    pub speed: SpeedEstimate,
    /// Time it stood between a result and its next command (the team
    /// gathering, the planner thinking), ms: waiting no macro-action reports.
    pub idle_ms: u64,
    /// Since when it stands without a command (set by a result, cleared by a command).
    pub idle_since: Option<u64>,
    /// The Wait durations the planner gave it, ms (the paper's planned waits).
    pub planned_wait_ms: u64,
}

/// The durable state of a mission.
#[derive(Clone, Debug)]
pub struct MissionState {
    pub belief: Belief,
    pub agents: Vec<AgentRecord>,
    pub epoch: Epoch,
    pub phase: Phase,
    /// Something happened this epoch that calls for a new round.
    pub dirty: bool,
    pub stopped: bool,
    pub aborted: bool,
    pub planner_failed: Option<String>,
    pub next_command: u32,
    pub accepted: HashSet<CommandId>,
    /// Every command this mission issued, with its agent.
    pub issued: HashSet<(AgentId, CommandId)>,
    /// Per edge: failures on it that were no evidence of a blockage (a stall,
    /// a timeout). Each makes it unknown again and raises the probability the
    /// planner gives it ([`suspect_p_blocked`]).
    pub suspect: Vec<u8>,
    pub start_ms: Option<u64>,
    pub plan_ms: u64,
    pub expected_makespan_ms: Option<u64>,
    /// The planner's expected makespan at the first decision.
    pub first_expected_makespan_ms: Option<u64>,
}

/// Read-only access to a [`MissionState`]; [`Journaled::apply`] is the one
/// way to change it.
pub struct Journaled(MissionState);

impl std::ops::Deref for Journaled {
    type Target = MissionState;
    fn deref(&self) -> &MissionState {
        &self.0
    }
}

impl Journaled {
    /// The state of a mission before its first record.
    pub fn new(mission: &Mission, now_ms: u64) -> Self {
        Journaled(MissionState {
            belief: Belief::prior(&mission.graph),
            agents: mission
                .agents
                .iter()
                .map(|a| AgentRecord {
                    node: a.start,
                    current: None,
                    finished: None,
                    finished_ms: None,
                    absent: false,
                    graph_distance_m: 0.0,
                    waited_ms: 0,
                    driven_dm: 0,
                    commands: 0,
                    failures: 0,
                    speed: SpeedEstimate::new(a.speed_mps),
                    idle_ms: 0,
                    idle_since: None,
                    planned_wait_ms: 0,
                })
                .collect(),
            epoch: Epoch(0),
            phase: Phase::Starting,
            dirty: false,
            stopped: false,
            aborted: false,
            planner_failed: None,
            next_command: 1,
            accepted: HashSet::new(),
            issued: HashSet::new(),
            suspect: vec![0; mission.graph.edges.len()],
            start_ms: None,
            plan_ms: now_ms,
            expected_makespan_ms: None,
            first_expected_makespan_ms: None,
        })
    }

    /// Applies one record.
    pub fn apply(&mut self, mission: &Mission, max_failures: u32, rec: &Record) {
        self.0.apply(mission, max_failures, rec);
    }
}

/// The mission's index of an agent address (`AgentId(i + 1)`).
pub fn index_of(agents: usize, agent: AgentId) -> Option<usize> {
    let i = usize::from(agent.0).checked_sub(1)?;
    (i < agents).then_some(i)
}

impl MissionState {
    fn agent_mut(&mut self, agent: AgentId) -> Option<&mut AgentRecord> {
        let i = index_of(self.agents.len(), agent)?;
        self.agents.get_mut(i)
    }

    fn apply(&mut self, mission: &Mission, max_failures: u32, rec: &Record) {
        match rec {
            Record::Started {
                now_ms,
                first_command,
                ..
            } => {
                self.plan_ms = *now_ms;
                self.next_command = self.next_command.max(*first_command);
            }
            Record::Plan {
                epoch,
                now_ms,
                expected_makespan_ms,
                commands,
                finished,
            } => {
                self.epoch = *epoch;
                self.phase = Phase::Executing;
                self.dirty = false;
                self.plan_ms = *now_ms;
                if self.start_ms.is_none() {
                    self.start_ms = Some(*now_ms);
                    self.first_expected_makespan_ms = *expected_makespan_ms;
                }
                self.expected_makespan_ms = *expected_makespan_ms;
                for (agent, action) in commands {
                    self.next_command = self.next_command.max(action.command.0.saturating_add(1));
                    self.issued.insert((*agent, action.command));
                    if let Some(a) = self.agent_mut(*agent) {
                        a.current = Some(action.clone());
                        a.commands += 1;
                        if let Some(since) = a.idle_since.take() {
                            a.idle_ms += now_ms.saturating_sub(since);
                        }
                        if action.kind == MacroKind::Wait {
                            a.planned_wait_ms += u64::from(action.wait_ms);
                        }
                    }
                }
                for (agent, reason) in finished {
                    if let Some(a) = self.agent_mut(*agent)
                        && a.finished.is_none()
                    {
                        a.finished = Some(*reason);
                        a.finished_ms = Some(*now_ms);
                        a.idle_since = None;
                    }
                }
            }
            Record::InterruptsSent { epoch, .. } => {
                if *epoch == self.epoch && self.phase == Phase::Executing {
                    self.phase = Phase::Gathering;
                }
            }
            Record::Result {
                agent,
                result,
                now_ms,
            } => self.apply_result(mission, max_failures, *agent, result, *now_ms),
            Record::AgentAt { agent, node } => {
                if let Some(a) = self.agent_mut(*agent) {
                    a.node = *node;
                }
            }
            Record::AgentAbsent { agent, .. } => {
                if let Some(a) = self.agent_mut(*agent) {
                    a.absent = true;
                    self.dirty = true;
                }
            }
            Record::AgentPresent { agent, .. } => {
                if let Some(a) = self.agent_mut(*agent) {
                    a.absent = false;
                    self.dirty = true;
                }
            }
            Record::AgentFinished {
                agent,
                reason,
                now_ms,
            } => {
                if let Some(a) = self.agent_mut(*agent)
                    && a.finished.is_none()
                {
                    a.finished = Some(*reason);
                    a.finished_ms = Some(*now_ms);
                    a.idle_since = None;
                }
            }
            Record::Operator { command, .. } => match command {
                OperatorCommand::Stop => self.stopped = true,
                OperatorCommand::Resume => self.stopped = false,
                OperatorCommand::Abort => self.aborted = true,
                OperatorCommand::Observe { edge, traversable } => {
                    // An edge not in the graph (only a damaged journal can
                    // hold one: the coordinator refuses it live) changes nothing.
                    if (edge.0 as usize) < self.belief.edges.len()
                        && self.belief.observe(*edge, *traversable)
                    {
                        self.dirty = true;
                    }
                }
            },
            Record::PlannerFailed { message, .. } => {
                self.planner_failed = Some(message.clone());
            }
            Record::Completed { .. } => {
                self.phase = Phase::Complete;
            }
            Record::Observed { observations, .. } => {
                for o in observations {
                    if (o.edge.0 as usize) < self.belief.edges.len()
                        && self.belief.state(o.edge) == EdgeState::Unknown
                    {
                        self.belief.observe(o.edge, o.traversable);
                        self.dirty = true;
                    }
                }
            }
            Record::SpeedPriors { priors } => {
                for (agent, prior) in priors {
                    let nominal = index_of(mission.agents.len(), *agent)
                        .and_then(|i| mission.agents.get(i))
                        .map(|a| a.speed_mps);
                    if let (Some(a), Some(nominal)) = (self.agent_mut(*agent), nominal)
                        && a.speed.samples() == 0
                    {
                        a.speed = SpeedEstimate::with_prior(nominal, *prior);
                    }
                }
            }
        }
    }

    fn apply_result(
        &mut self,
        mission: &Mission,
        max_failures: u32,
        agent: AgentId,
        res: &MacroResult,
        now_ms: u64,
    ) {
        self.accepted.insert(res.command);
        let Some(i) = index_of(self.agents.len(), agent) else {
            return;
        };
        for o in &res.observations {
            if (o.edge.0 as usize) < self.belief.edges.len() {
                self.belief.observe(o.edge, o.traversable);
            }
        }
        // A failure on an edge: a barrier in the map blocks it for good; a
        // stall or a timeout only makes it suspect (unknown again, likelier
        // blocked), to be sensed and retried later or by another agent.
        let mut suspect_failure = false;
        if let (Outcome::Failed, Some(f)) = (res.outcome, res.failure)
            && !matches!(
                f.reason,
                FailureReason::GoalUnreachable | FailureReason::Aborted
            )
            && let Some(e) = f.edge
            && (e.0 as usize) < self.belief.edges.len()
        {
            if f.reason.is_blockage() {
                self.belief.observe(e, false);
            } else {
                suspect_failure = true;
                if let Some(k) = self.suspect.get_mut(e.0 as usize) {
                    *k = k.saturating_add(1);
                }
                if self.belief.state(e) != EdgeState::Blocked {
                    self.belief.forget(e);
                }
            }
        }
        let goal = mission.agents.get(i).map(|s| s.goal);
        let graph = &mission.graph;
        let Some(a) = self.agents.get_mut(i) else {
            return;
        };
        if let Some(o) = a.current.take_if(|o| o.command == res.command) {
            let covered_m = driven_length(graph, &o, res.final_node);
            a.graph_distance_m += covered_m;
            // Only a macro that went as commanded shows the vehicle's pace.
            if matches!(res.outcome, Outcome::Succeeded | Outcome::Interrupted)
                && res.failure.is_none()
            {
                let moving_ms = res.elapsed_ms.saturating_sub(res.waited_ms);
                a.speed.observe(covered_m, f64::from(moving_ms) / 1000.0);
            }
        }
        if graph.nodes.get(res.final_node.0 as usize).is_some() {
            a.node = res.final_node;
        }
        a.waited_ms += u64::from(res.waited_ms);
        a.driven_dm += u64::from(res.distance_dm);
        a.absent = false;
        self.dirty = true;
        let finish = match (res.outcome, res.failure) {
            (_, _) if Some(a.node) == goal => Some(FinishReason::AtGoal),
            (Outcome::Failed, Some(f)) => match f.reason {
                FailureReason::GoalUnreachable => Some(FinishReason::GoalUnreachable),
                FailureReason::Aborted => Some(FinishReason::Aborted),
                // A blockage found is progress; a suspect edge still counts
                // as a failure (an agent that stalls everywhere is broken).
                _ if f.edge.is_some() && !suspect_failure => {
                    a.failures = 0;
                    None
                }
                reason => {
                    a.failures += 1;
                    (a.failures >= max_failures).then_some(FinishReason::Failed(reason))
                }
            },
            (Outcome::Failed, None) => {
                a.failures += 1;
                (a.failures >= max_failures)
                    .then_some(FinishReason::Failed(FailureReason::NavigationFailed))
            }
            _ => {
                a.failures = 0;
                None
            }
        };
        if let Some(r) = finish
            && a.finished.is_none()
        {
            a.finished = Some(r);
            a.finished_ms = Some(now_ms);
        }
        a.idle_since = (a.finished.is_none() && a.current.is_none()).then_some(now_ms);
    }
}

/// How much a suspect failure keeps of an edge's chance to be open.
pub const SUSPECT_KEEP: f64 = 0.5;
/// The highest `p_blocked` suspicion gives an edge (below 1: it stays worth
/// sensing, and the graph's bound on `p_blocked` holds).
pub const MAX_SUSPECT_P: f64 = 0.95;

/// The `p_blocked` the planner gives an edge with prior `p0` after `k`
/// suspect failures: `1 − (1 − p0) · SUSPECT_KEEP^k`, at most
/// [`MAX_SUSPECT_P`] (and never below `p0`).
pub fn suspect_p_blocked(p0: f64, k: u8) -> f64 {
    if k == 0 {
        return p0;
    }
    (1.0 - (1.0 - p0) * SUSPECT_KEEP.powi(i32::from(k)))
        .min(MAX_SUSPECT_P)
        .max(p0)
}

/// The agents a record names.
pub fn record_agents(r: &Record) -> Vec<AgentId> {
    match r {
        Record::Result { agent, .. }
        | Record::AgentAt { agent, .. }
        | Record::AgentAbsent { agent, .. }
        | Record::AgentPresent { agent, .. }
        | Record::AgentFinished { agent, .. }
        | Record::Observed { agent, .. } => vec![*agent],
        Record::SpeedPriors { priors } => priors.iter().map(|p| p.0).collect(),
        Record::Plan {
            commands, finished, ..
        } => commands
            .iter()
            .map(|c| c.0)
            .chain(finished.iter().map(|f| f.0))
            .collect(),
        _ => Vec::new(),
    }
}

/// The first command id of a mission started at `now_ms` (Unix ms in the
/// daemon): the start time in seconds, so a later mission's ids are larger
/// than an earlier one's (agents that keep their last command id across
/// missions do not mistake new commands for old ones). At least 1.
pub fn first_command_id(now_ms: u64) -> u32 {
    u32::try_from(now_ms / 1000).unwrap_or(u32::MAX / 2).max(1)
}
/// FNV-1a (64-bit) over what makes a mission the same mission: graph shape,
/// edge lengths and priors, agents, starts and goals.
pub fn mission_fingerprint(m: &Mission) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(&(m.graph.nodes.len() as u64).to_le_bytes());
    for n in &m.graph.nodes {
        eat(n.name.as_bytes());
        eat(&[0]);
    }
    for e in &m.graph.edges {
        eat(&e.a.0.to_le_bytes());
        eat(&e.b.0.to_le_bytes());
        eat(&e.length_m.to_bits().to_le_bytes());
        eat(&e.p_blocked.to_bits().to_le_bytes());
    }
    for a in &m.agents {
        eat(a.id.as_bytes());
        eat(&[0]);
        eat(&a.start.0.to_le_bytes());
        eat(&a.goal.0.to_le_bytes());
    }
    h
}

//! The mission coordinator: the paper's interrupt scheme (III-G) as a sans-IO
//! state machine (DESIGN.md, "Interrupts — the coordination contract").
//!
//! It owns the belief, every agent's state, the epoch, the outstanding
//! commands and the team planner. Events go in (`handle_*`, each with the
//! caller's `now_ms`), [`Action`]s come out of [`Coordinator::poll_action`]
//! in the order they must be performed. No IO, no clock: the same code runs
//! under tokio in `base_daemon run`, in the simulators and in unit tests.
//!
//! The round: when any agent reports a finished macro-action its observations
//! are folded into the belief and every other agent still executing gets an
//! [`Interrupt`]; once every present agent has reported (interrupted results
//! included) the whole team is replanned and new macro-actions go out under a
//! new epoch. A result that does not answer an agent's outstanding command is
//! stale (ignored, counted); a repeated one is a duplicate (ignored, counted).
//! A failed macro-action marks the edge it failed on blocked for the trial; a
//! "goal unreachable" failure (or a planner's `Idle { goal_unreachable }`)
//! finishes that agent while the rest carry on. Operator `Stop` holds the
//! replan (results are still taken), `Resume` releases it, `Abort` ends.
//!
//! Link loss: an agent whose link is lost keeps its last known node; after
//! [`CoordinatorConfig::link_timeout_ms`] it is *absent*: the round stops
//! waiting for it and the others are replanned with it shown to the planner as
//! finished (holding at its node, relied on by no one). Its outstanding
//! command stays outstanding, so its result, whenever it arrives (through the
//! session or as the `pending_result` of a Hello), is folded in exactly once
//! and starts a new round. Agents are addressed `AgentId(i + 1)` for the
//! mission's `i`-th agent (0 is the base).
//!
//! Durability: every state change is a [`Record`] emitted as
//! [`Action::Journal`] *before* any `Send` that depends on it (a planning
//! round, with all its commands, is one record); applying the
//! same records ([`Coordinator::open`]) rebuilds the same coordinator, and
//! outstanding commands are re-sent with their original ids (agents
//! deduplicate by command id; an agent that already finished a re-sent command
//! must answer with its stored result). Command ids start at the mission's
//! start time in seconds ([`first_command_id`]), so they grow across missions.

pub mod record;
pub mod summary;
pub mod to_wire;

use std::collections::{HashSet, VecDeque};

use shared_msgs::schema::{HandshakeError, SCHEMA_HASH, check_hello};
use shared_msgs::{
    AgentId, CommandId, Control, ControlKind, EdgeId, Epoch, FailureReason, Hello, Interrupt,
    MacroAction, MacroKind, MacroResult, Message, NodeId, Outcome, PROTOCOL_VERSION, PrimitiveKind,
    Telemetry, Welcome,
};

use crate::belief::Belief;
use crate::graph::Mission;
use crate::planner::{AgentView, Plan, PlanRequest, PlannedAction, TeamPlanner};

pub use record::{FinishReason, OperatorCommand, Record};
pub use summary::{AgentSummary, MissionOutcome, MissionSummary};
pub use to_wire::{WireAction, WireError, driven_length, to_wire};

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
}

impl Default for CoordinatorConfig {
    fn default() -> Self {
        CoordinatorConfig {
            link_timeout_ms: 20_000,
            abandon_after_ms: Some(600_000),
            wait_for_hello: true,
            max_consecutive_failures: 3,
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
    StaleResult {
        agent: AgentId,
        command: CommandId,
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
}

/// What the caller must do, in order.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Action {
    /// Append (and fsync) this record before performing any later action.
    Journal(Record),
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
    /// Latest telemetry: the primitive and the path index being driven to.
    pub primitive: Option<PrimitiveKind>,
    pub path_index: Option<u8>,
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

#[derive(Clone, Debug)]
struct Outstanding {
    action: MacroAction,
}

#[derive(Clone, Debug)]
struct AgentRt {
    node: NodeId,
    current: Option<Outstanding>,
    finished: Option<FinishReason>,
    finished_ms: Option<u64>,
    absent: bool,
    link: LinkStatus,
    lost_since: Option<u64>,
    telemetry: Option<Telemetry>,
    graph_distance_m: f64,
    waited_ms: u64,
    driven_dm: u64,
    commands: u32,
    failures: u32,
}

/// How a result was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResultDisposition {
    Accepted,
    Duplicate,
    Stale,
}

/// The mission coordinator. See the module documentation.
pub struct Coordinator {
    mission: Mission,
    planner: Box<dyn TeamPlanner>,
    config: CoordinatorConfig,
    fingerprint: u64,
    belief: Belief,
    agents: Vec<AgentRt>,
    epoch: Epoch,
    phase: Phase,
    /// Something happened this epoch that calls for a new round.
    dirty: bool,
    stopped: bool,
    aborted: bool,
    planner_failed: Option<String>,
    next_command: u32,
    accepted: HashSet<CommandId>,
    start_ms: Option<u64>,
    plan_ms: u64,
    expected_makespan_ms: Option<u64>,
    stale_results: u32,
    duplicate_results: u32,
    completion_sent: bool,
    out: VecDeque<Action>,
}

impl Coordinator {
    /// A fresh mission.
    pub fn new(
        mission: Mission,
        planner: Box<dyn TeamPlanner>,
        config: CoordinatorConfig,
        now_ms: u64,
    ) -> Self {
        let mut c = Self::blank(mission, planner, config, now_ms);
        let rec = Record::Started {
            mission: c.mission.name.clone(),
            fingerprint: c.fingerprint,
            now_ms,
            first_command: first_command_id(now_ms),
        };
        c.commit(rec);
        c.step(now_ms);
        c
    }

    /// A fresh mission if `records` is empty, otherwise the mission the records
    /// describe, resumed: same belief, same agents, same outstanding commands
    /// (re-sent with their ids), no record re-journaled.
    pub fn open(
        mission: Mission,
        planner: Box<dyn TeamPlanner>,
        config: CoordinatorConfig,
        records: &[Record],
        now_ms: u64,
    ) -> Result<Self, ResumeError> {
        let Some(first) = records.first() else {
            return Ok(Self::new(mission, planner, config, now_ms));
        };
        let mut c = Self::blank(mission, planner, config, now_ms);
        match first {
            Record::Started {
                mission,
                fingerprint,
                ..
            } if *fingerprint == c.fingerprint => {}
            Record::Started {
                mission,
                fingerprint,
                ..
            } => {
                return Err(ResumeError::OtherMission {
                    journal: mission.clone(),
                    journal_fp: *fingerprint,
                    mission: c.mission.name.clone(),
                    mission_fp: c.fingerprint,
                });
            }
            _ => return Err(ResumeError::NoStart),
        }
        for (index, r) in records.iter().enumerate() {
            if let Some(agent) = record_agents(r).into_iter().find(|a| c.index(*a).is_none()) {
                return Err(ResumeError::UnknownAgent { index, agent });
            }
            c.apply(r);
        }
        if c.phase == Phase::Complete {
            c.completion_sent = false;
            c.emit_completion();
            return Ok(c);
        }
        // Re-send what the agents should hold: stop, commands, interrupts.
        if c.stopped {
            c.broadcast_control(ControlKind::Stop);
        }
        for i in 0..c.agents.len() {
            c.resend_outstanding(i);
        }
        c.step(now_ms);
        Ok(c)
    }

    fn blank(
        mission: Mission,
        planner: Box<dyn TeamPlanner>,
        config: CoordinatorConfig,
        now_ms: u64,
    ) -> Self {
        let link = if config.wait_for_hello {
            LinkStatus::Unknown
        } else {
            LinkStatus::Up
        };
        let lost_since = config.wait_for_hello.then_some(now_ms);
        let agents = mission
            .agents
            .iter()
            .map(|a| AgentRt {
                node: a.start,
                current: None,
                finished: None,
                finished_ms: None,
                absent: false,
                link,
                lost_since,
                telemetry: None,
                graph_distance_m: 0.0,
                waited_ms: 0,
                driven_dm: 0,
                commands: 0,
                failures: 0,
            })
            .collect();
        Coordinator {
            belief: Belief::prior(&mission.graph),
            fingerprint: mission_fingerprint(&mission),
            mission,
            planner,
            config,
            agents,
            epoch: Epoch(0),
            phase: Phase::Starting,
            dirty: false,
            stopped: false,
            aborted: false,
            planner_failed: None,
            next_command: 1,
            accepted: HashSet::new(),
            start_ms: None,
            plan_ms: now_ms,
            expected_makespan_ms: None,
            stale_results: 0,
            duplicate_results: 0,
            completion_sent: false,
            out: VecDeque::new(),
        }
    }

    // ----- accessors -------------------------------------------------------

    pub fn mission(&self) -> &Mission {
        &self.mission
    }
    pub fn belief(&self) -> &Belief {
        &self.belief
    }
    pub fn epoch(&self) -> Epoch {
        self.epoch
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn is_complete(&self) -> bool {
        self.phase == Phase::Complete
    }
    pub fn stale_results(&self) -> u32 {
        self.stale_results
    }
    pub fn duplicate_results(&self) -> u32 {
        self.duplicate_results
    }
    /// The link address of the mission's `index`-th agent.
    pub fn agent_id(index: usize) -> AgentId {
        AgentId(u8::try_from(index + 1).unwrap_or(u8::MAX))
    }
    /// The link address of the agent named `name` in the mission.
    pub fn agent_by_name(&self, name: &str) -> Option<AgentId> {
        self.mission
            .agents
            .iter()
            .position(|a| a.id == name)
            .map(Self::agent_id)
    }
    /// The mission name of an agent.
    pub fn agent_name(&self, agent: AgentId) -> Option<&str> {
        self.index(agent)
            .and_then(|i| self.mission.agents.get(i))
            .map(|a| a.id.as_str())
    }
    /// The command an agent is executing (as the coordinator believes).
    pub fn outstanding(&self, agent: AgentId) -> Option<&MacroAction> {
        let i = self.index(agent)?;
        self.agents.get(i)?.current.as_ref().map(|o| &o.action)
    }
    /// The node an agent is at (last known).
    pub fn agent_node(&self, agent: AgentId) -> Option<NodeId> {
        Some(self.agents.get(self.index(agent)?)?.node)
    }
    pub fn agent_finished(&self, agent: AgentId) -> Option<FinishReason> {
        self.agents.get(self.index(agent)?)?.finished
    }

    fn index(&self, agent: AgentId) -> Option<usize> {
        let i = usize::from(agent.0).checked_sub(1)?;
        (i < self.agents.len()).then_some(i)
    }

    /// The next action to perform, in order.
    pub fn poll_action(&mut self) -> Option<Action> {
        self.out.pop_front()
    }

    /// The next time [`Self::handle_timeout`] must be called, if any.
    pub fn poll_timeout(&self) -> Option<u64> {
        if self.phase == Phase::Complete {
            return None;
        }
        self.agents
            .iter()
            .filter(|a| a.finished.is_none())
            .filter_map(|a| {
                let since = a.lost_since?;
                if !a.absent {
                    Some(since.saturating_add(self.config.link_timeout_ms))
                } else {
                    self.config
                        .abandon_after_ms
                        .map(|t| since.saturating_add(t))
                }
            })
            .min()
    }

    // ----- events ------------------------------------------------------------

    /// A Hello from `agent`'s link. Answers with a Welcome, folds in the
    /// pending result, re-sends what the agent should hold.
    pub fn handle_hello(
        &mut self,
        now_ms: u64,
        agent: AgentId,
        hello: Hello,
    ) -> Result<(), CoordError> {
        let i = self
            .index(agent)
            .ok_or(CoordError::UnknownAgent(agent, self.agents.len()))?;
        if hello.agent != agent {
            return Err(CoordError::AgentMismatch {
                link: agent,
                claimed: hello.agent,
            });
        }
        check_hello(&hello).map_err(|error| CoordError::Handshake {
            agent: self.name_of(i),
            error,
        })?;
        self.mark_heard(now_ms, i, LinkStatus::Up);
        let mut result_accepted = None;
        if let Some(state) = hello.state {
            if let Some(res) = state.pending_result {
                let cmd = res.command;
                // Accepted, duplicate and stale results are all settled: the agent may forget them.
                self.take_result(now_ms, i, res);
                result_accepted = Some(cmd);
            }
            let known_node = self
                .mission
                .graph
                .nodes
                .get(state.node.0 as usize)
                .is_some();
            if let Some(a) = self.agents.get(i)
                && a.current.is_none()
                && a.finished.is_none()
                && self.phase != Phase::Complete
                && known_node
                && a.node != state.node
            {
                self.commit(Record::AgentAt {
                    agent,
                    node: state.node,
                });
            }
        }
        self.push_send(
            i,
            Message::Welcome(Welcome {
                protocol_version: PROTOCOL_VERSION,
                schema_hash: SCHEMA_HASH,
                epoch: self.epoch,
                result_accepted,
            }),
        );
        if self.phase != Phase::Complete {
            if self.stopped {
                self.push_send(
                    i,
                    Message::Control(Control {
                        kind: ControlKind::Stop,
                    }),
                );
            }
            self.resend_outstanding(i);
        }
        self.step(now_ms);
        Ok(())
    }

    /// A macro result from `agent`.
    pub fn handle_result(
        &mut self,
        now_ms: u64,
        agent: AgentId,
        result: MacroResult,
    ) -> Result<ResultDisposition, CoordError> {
        let i = self
            .index(agent)
            .ok_or(CoordError::UnknownAgent(agent, self.agents.len()))?;
        self.mark_heard(now_ms, i, LinkStatus::Up);
        let d = self.take_result(now_ms, i, result);
        self.step(now_ms);
        Ok(d)
    }

    /// The latest telemetry of `agent` (console only).
    pub fn handle_telemetry(&mut self, agent: AgentId, t: Telemetry) -> Result<(), CoordError> {
        let i = self
            .index(agent)
            .ok_or(CoordError::UnknownAgent(agent, self.agents.len()))?;
        if let Some(a) = self.agents.get_mut(i) {
            a.telemetry = Some(t);
        }
        Ok(())
    }

    /// A link state change of `agent`'s link.
    pub fn handle_link_state(
        &mut self,
        now_ms: u64,
        agent: AgentId,
        link: LinkStatus,
    ) -> Result<(), CoordError> {
        let i = self
            .index(agent)
            .ok_or(CoordError::UnknownAgent(agent, self.agents.len()))?;
        match link {
            LinkStatus::Lost | LinkStatus::Unknown => {
                if let Some(a) = self.agents.get_mut(i) {
                    a.link = link;
                    a.lost_since.get_or_insert(now_ms);
                }
            }
            LinkStatus::Up | LinkStatus::Degraded => self.mark_heard(now_ms, i, link),
        }
        self.step(now_ms);
        Ok(())
    }

    /// An operator command.
    pub fn handle_operator(&mut self, now_ms: u64, command: OperatorCommand) {
        if self.phase == Phase::Complete {
            return;
        }
        match command {
            OperatorCommand::Stop if !self.stopped => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Stop);
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::Stopped));
            }
            OperatorCommand::Resume if self.stopped => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Resume);
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::Resumed));
            }
            OperatorCommand::Abort => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Abort);
            }
            _ => {}
        }
        self.step(now_ms);
    }

    /// Time has passed: lost agents become absent, then abandoned.
    pub fn handle_timeout(&mut self, now_ms: u64) {
        if self.phase == Phase::Complete {
            return;
        }
        for i in 0..self.agents.len() {
            let Some(a) = self.agents.get(i) else {
                continue;
            };
            let Some(since) = a.lost_since else { continue };
            if a.finished.is_some() {
                continue;
            }
            let agent = Self::agent_id(i);
            if !a.absent && now_ms >= since.saturating_add(self.config.link_timeout_ms) {
                self.commit(Record::AgentAbsent { agent, now_ms });
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::AgentAbsent { agent }));
            }
            if let Some(t) = self.config.abandon_after_ms
                && now_ms >= since.saturating_add(t)
            {
                self.finish(i, FinishReason::LinkLost, now_ms);
            }
        }
        self.step(now_ms);
    }

    // ----- status --------------------------------------------------------------

    /// A snapshot for the console.
    pub fn status(&self, now_ms: u64) -> TeamStatus {
        let elapsed_ms = self.start_ms.map_or(0, |s| now_ms.saturating_sub(s));
        let expected_remaining_ms = self
            .expected_makespan_ms
            .map(|m| m.saturating_sub(now_ms.saturating_sub(self.plan_ms)));
        TeamStatus {
            epoch: self.epoch,
            phase: self.phase,
            stopped: self.stopped,
            elapsed_ms,
            expected_remaining_ms,
            agents: self
                .agents
                .iter()
                .enumerate()
                .map(|(i, a)| AgentStatus {
                    id: Self::agent_id(i),
                    name: self.name_of(i),
                    link: a.link,
                    absent: a.absent,
                    node: a.node,
                    node_name: self.node_name(a.node),
                    command: a
                        .current
                        .as_ref()
                        .map(|o| (o.action.command, o.action.kind, o.action.path.len())),
                    primitive: a.telemetry.map(|t| t.primitive),
                    path_index: a.telemetry.map(|t| t.path_index),
                    finished: a.finished,
                })
                .collect(),
        }
    }

    /// The summary so far (final once the mission is complete).
    pub fn summary(&self) -> MissionSummary {
        let start = self.start_ms.unwrap_or(0);
        let secs = |t: u64| t.saturating_sub(start) as f64 / 1000.0;
        let agents: Vec<AgentSummary> = self
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| AgentSummary {
                id: Self::agent_id(i),
                name: self.name_of(i),
                graph_distance_m: a.graph_distance_m,
                wait_s: a.waited_ms as f64 / 1000.0,
                driven_m: a.driven_dm as f64 / 10.0,
                node: a.node,
                finish: a.finished,
                finished_at_s: a.finished_ms.map(secs),
                commands: a.commands,
            })
            .collect();
        let makespan_s = self
            .agents
            .iter()
            .filter(|a| a.finished == Some(FinishReason::AtGoal))
            .filter_map(|a| a.finished_ms)
            .max()
            .map(secs);
        let outcome = if let Some(m) = &self.planner_failed {
            MissionOutcome::PlannerFailed(m.clone())
        } else if self.aborted {
            MissionOutcome::Aborted
        } else {
            MissionOutcome::Completed
        };
        MissionSummary {
            mission: self.mission.name.clone(),
            planner: self.planner.name().to_string(),
            outcome,
            agents,
            makespan_s,
            epochs: self.epoch.0,
            stale_results: self.stale_results,
            duplicate_results: self.duplicate_results,
            belief: self.belief.clone(),
        }
    }

    // ----- internals ------------------------------------------------------------

    fn name_of(&self, i: usize) -> String {
        self.mission
            .agents
            .get(i)
            .map(|a| a.id.clone())
            .unwrap_or_else(|| format!("agent{}", i + 1))
    }

    fn node_name(&self, n: NodeId) -> String {
        self.mission
            .graph
            .nodes
            .get(n.0 as usize)
            .map(|x| x.name.clone())
            .unwrap_or_else(|| n.to_string())
    }

    fn push_send(&mut self, i: usize, message: Message) {
        self.out.push_back(Action::Send {
            agent: Self::agent_id(i),
            message,
        });
    }

    fn commit(&mut self, rec: Record) {
        self.apply(&rec);
        self.out.push_back(Action::Journal(rec));
    }

    fn mark_heard(&mut self, now_ms: u64, i: usize, link: LinkStatus) {
        let Some(a) = self.agents.get_mut(i) else {
            return;
        };
        a.link = link;
        a.lost_since = None;
        if a.absent && a.finished.is_none() && self.phase != Phase::Complete {
            let agent = Self::agent_id(i);
            self.commit(Record::AgentPresent { agent, now_ms });
            self.out
                .push_back(Action::MissionStatus(MissionEvent::AgentReturned { agent }));
        }
    }

    fn resend_outstanding(&mut self, i: usize) {
        let Some(o) = self.agents.get(i).and_then(|a| a.current.as_ref()) else {
            return;
        };
        let action = o.action.clone();
        let command = action.command;
        self.push_send(i, Message::MacroAction(action));
        if self.phase == Phase::Gathering {
            self.push_send(
                i,
                Message::Interrupt(Interrupt {
                    epoch: self.epoch,
                    command,
                }),
            );
        }
    }

    fn broadcast_control(&mut self, kind: ControlKind) {
        for i in 0..self.agents.len() {
            self.push_send(i, Message::Control(Control { kind }));
        }
    }

    fn finish(&mut self, i: usize, reason: FinishReason, now_ms: u64) {
        if self.agents.get(i).is_some_and(|a| a.finished.is_none()) {
            let agent = Self::agent_id(i);
            self.commit(Record::AgentFinished {
                agent,
                reason,
                now_ms,
            });
            self.out
                .push_back(Action::MissionStatus(MissionEvent::AgentFinished {
                    agent,
                    reason,
                }));
        }
    }

    /// Dedupe, classify, sanitise and commit one result.
    fn take_result(&mut self, now_ms: u64, i: usize, mut res: MacroResult) -> ResultDisposition {
        let agent = Self::agent_id(i);
        let command = res.command;
        if self.accepted.contains(&command) {
            self.duplicate_results += 1;
            self.out
                .push_back(Action::MissionStatus(MissionEvent::DuplicateResult {
                    agent,
                    command,
                }));
            return ResultDisposition::Duplicate;
        }
        let Some(a) = self.agents.get(i) else {
            return ResultDisposition::Stale;
        };
        let outstanding = a.current.as_ref().map(|o| o.action.command);
        let (was_finished, last_node) = (a.finished, a.node);
        if outstanding != Some(command) || self.phase == Phase::Complete {
            self.stale_results += 1;
            self.out
                .push_back(Action::MissionStatus(MissionEvent::StaleResult {
                    agent,
                    command,
                }));
            return ResultDisposition::Stale;
        }
        // Sanitise: a node or edge not in the graph is dropped, never indexed.
        let graph = &self.mission.graph;
        let mut invalid = false;
        if graph.nodes.get(res.final_node.0 as usize).is_none() {
            res.final_node = last_node;
            invalid = true;
        }
        let n_edges = graph.edges.len();
        let before = res.observations.len();
        res.observations.retain(|o| (o.edge.0 as usize) < n_edges);
        invalid |= res.observations.len() != before;
        if let Some(f) = &mut res.failure
            && f.edge.is_some_and(|e| (e.0 as usize) >= n_edges)
        {
            f.edge = None;
            invalid = true;
        }
        if invalid {
            self.out
                .push_back(Action::MissionStatus(MissionEvent::InvalidResult {
                    agent,
                    command,
                }));
        }
        let blocked = match (res.outcome, res.failure) {
            (Outcome::Failed, Some(f)) if f.reason != FailureReason::GoalUnreachable => f.edge,
            _ => None,
        };
        self.commit(Record::Result {
            agent,
            result: res,
            now_ms,
        });
        if let Some(edge) = blocked {
            self.out
                .push_back(Action::MissionStatus(MissionEvent::EdgeBlocked {
                    agent,
                    edge,
                }));
        }
        if let Some(reason) = self.agents.get(i).and_then(|a| a.finished)
            && was_finished.is_none()
        {
            self.out
                .push_back(Action::MissionStatus(MissionEvent::AgentFinished {
                    agent,
                    reason,
                }));
        }
        ResultDisposition::Accepted
    }

    /// Applies one record to the state: the single place state changes.
    fn apply(&mut self, rec: &Record) {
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
                self.start_ms.get_or_insert(*now_ms);
                self.expected_makespan_ms = *expected_makespan_ms;
                for (agent, action) in commands {
                    self.next_command = self.next_command.max(action.command.0.saturating_add(1));
                    if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i)) {
                        a.current = Some(Outstanding {
                            action: action.clone(),
                        });
                        a.commands += 1;
                    }
                }
                for (agent, reason) in finished {
                    if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i))
                        && a.finished.is_none()
                    {
                        a.finished = Some(*reason);
                        a.finished_ms = Some(*now_ms);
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
            } => self.apply_result(*agent, result, *now_ms),
            Record::AgentAt { agent, node } => {
                if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i)) {
                    a.node = *node;
                }
            }
            Record::AgentAbsent { agent, now_ms } => {
                if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i)) {
                    a.absent = true;
                    a.lost_since.get_or_insert(*now_ms);
                    self.dirty = true;
                }
            }
            Record::AgentPresent { agent, .. } => {
                if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i)) {
                    a.absent = false;
                    self.dirty = true;
                }
            }
            Record::AgentFinished {
                agent,
                reason,
                now_ms,
            } => {
                if let Some(a) = self.index(*agent).and_then(|i| self.agents.get_mut(i))
                    && a.finished.is_none()
                {
                    a.finished = Some(*reason);
                    a.finished_ms = Some(*now_ms);
                }
            }
            Record::Operator { command, .. } => match command {
                OperatorCommand::Stop => self.stopped = true,
                OperatorCommand::Resume => self.stopped = false,
                OperatorCommand::Abort => self.aborted = true,
            },
            Record::PlannerFailed { message, .. } => {
                self.planner_failed = Some(message.clone());
            }
            Record::Completed { .. } => {
                self.phase = Phase::Complete;
            }
        }
    }

    fn apply_result(&mut self, agent: AgentId, res: &MacroResult, now_ms: u64) {
        self.accepted.insert(res.command);
        let Some(i) = self.index(agent) else { return };
        for o in &res.observations {
            if (o.edge.0 as usize) < self.belief.edges.len() {
                self.belief.observe(o.edge, o.traversable);
            }
        }
        if let (Outcome::Failed, Some(f)) = (res.outcome, res.failure)
            && f.reason != FailureReason::GoalUnreachable
            && let Some(e) = f.edge
            && (e.0 as usize) < self.belief.edges.len()
        {
            self.belief.observe(e, false);
        }
        let goal = self.mission.agents.get(i).map(|s| s.goal);
        let max_failures = self.config.max_consecutive_failures;
        let graph = &self.mission.graph;
        let Some(a) = self.agents.get_mut(i) else {
            return;
        };
        if let Some(o) = a.current.take_if(|o| o.action.command == res.command) {
            a.graph_distance_m += driven_length(graph, &o.action, res.final_node);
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
                _ if f.edge.is_some() => {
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
    }

    fn present_waiting(&self) -> bool {
        self.agents.iter().any(|a| a.current.is_some() && !a.absent)
    }

    /// Drives the round forward after any event.
    fn step(&mut self, now_ms: u64) {
        if self.phase == Phase::Complete {
            return;
        }
        if self.aborted || self.planner_failed.is_some() {
            self.complete(now_ms);
            return;
        }
        if self.agents.iter().all(|a| a.finished.is_some()) {
            self.complete(now_ms);
            return;
        }
        match self.phase {
            Phase::Starting => {
                let ready = self
                    .agents
                    .iter()
                    .all(|a| a.finished.is_some() || a.absent || a.lost_since.is_none());
                if ready && !self.stopped {
                    self.replan(now_ms);
                }
            }
            Phase::Executing => {
                if self.dirty {
                    self.commit(Record::InterruptsSent {
                        epoch: self.epoch,
                        now_ms,
                    });
                    for i in 0..self.agents.len() {
                        let Some(cmd) = self
                            .agents
                            .get(i)
                            .and_then(|a| a.current.as_ref())
                            .map(|o| o.action.command)
                        else {
                            continue;
                        };
                        self.push_send(
                            i,
                            Message::Interrupt(Interrupt {
                                epoch: self.epoch,
                                command: cmd,
                            }),
                        );
                    }
                    self.step(now_ms);
                }
            }
            Phase::Gathering => {
                if !self.present_waiting() && !self.stopped {
                    self.replan(now_ms);
                }
            }
            Phase::Complete => {}
        }
    }

    fn complete(&mut self, now_ms: u64) {
        if self.phase != Phase::Complete {
            self.commit(Record::Completed { now_ms });
        }
        self.emit_completion();
    }

    fn emit_completion(&mut self) {
        if !self.completion_sent {
            self.completion_sent = true;
            let summary = self.summary();
            self.out.push_back(Action::MissionComplete { summary });
        }
    }

    /// Plans the whole team and issues the new macro-actions.
    fn replan(&mut self, now_ms: u64) {
        // Agents already at their goal are finished before anyone plans.
        for i in 0..self.agents.len() {
            let at_goal = self
                .agents
                .get(i)
                .zip(self.mission.agents.get(i))
                .is_some_and(|(a, s)| {
                    a.finished.is_none() && a.current.is_none() && a.node == s.goal
                });
            if at_goal {
                self.finish(i, FinishReason::AtGoal, now_ms);
            }
        }
        if self.agents.iter().all(|a| a.finished.is_some()) {
            self.complete(now_ms);
            return;
        }
        let views: Vec<AgentView> = self
            .mission
            .agents
            .iter()
            .zip(&self.agents)
            .map(|(spec, a)| AgentView {
                spec: spec.clone(),
                at: a.node,
                finished: a.finished.is_some() || a.absent || a.current.is_some(),
            })
            .collect();
        if views.iter().all(|v| v.finished) {
            // Only absent agents are left: wait for one to come back (or be abandoned).
            return;
        }
        let start_s = self.start_ms.unwrap_or(now_ms);
        let req = PlanRequest {
            graph: &self.mission.graph,
            belief: &self.belief,
            agents: &views,
            now_s: now_ms.saturating_sub(start_s) as f64 / 1000.0,
        };
        let plan = match self.planner.plan(&req) {
            Ok(p) if p.actions.len() == views.len() => p,
            Ok(p) => {
                let message = format!(
                    "planner `{}` returned {} actions for {} agents",
                    self.planner.name(),
                    p.actions.len(),
                    views.len()
                );
                return self.fail_planner(message, now_ms);
            }
            Err(e) => return self.fail_planner(e.to_string(), now_ms),
        };
        // Convert everything before committing anything: a bad plan issues nothing.
        let epoch = Epoch(self.epoch.0.saturating_add(1));
        let mut issued: Vec<(usize, WireAction)> = Vec::new();
        let mut unreachable: Vec<usize> = Vec::new();
        let mut next = self.next_command;
        for (i, (view, planned)) in views.iter().zip(&plan.actions).enumerate() {
            if view.finished {
                continue;
            }
            if let PlannedAction::Idle {
                goal_unreachable: true,
            } = planned
            {
                unreachable.push(i);
                continue;
            }
            match to_wire(
                &self.mission.graph,
                &self.belief,
                view.at,
                planned,
                CommandId(next),
                epoch,
            ) {
                Ok(Some(w)) => {
                    issued.push((i, w));
                    next = next.saturating_add(1);
                }
                Ok(None) => {}
                Err(e) => {
                    let message = format!(
                        "planner `{}` gave agent `{}` an action that cannot be sent: {e}",
                        self.planner.name(),
                        view.spec.id
                    );
                    return self.fail_planner(message, now_ms);
                }
            }
        }
        // Nobody can move and nobody will report: the rest have no plan.
        let nobody_away = !self
            .agents
            .iter()
            .any(|a| a.finished.is_none() && (a.absent || a.current.is_some()));
        let mut finished: Vec<(AgentId, FinishReason)> = unreachable
            .iter()
            .map(|i| (Self::agent_id(*i), FinishReason::GoalUnreachable))
            .collect();
        if issued.is_empty() && nobody_away {
            for (i, v) in views.iter().enumerate() {
                if !v.finished && !unreachable.contains(&i) {
                    finished.push((Self::agent_id(i), FinishReason::NoPlan));
                }
            }
        }
        for (i, w) in &issued {
            if w.truncated {
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::PathTruncated {
                        agent: Self::agent_id(*i),
                        command: w.action.command,
                    }));
            }
        }
        self.commit(Record::Plan {
            epoch,
            now_ms,
            expected_makespan_ms: plan
                .expected_makespan_s
                .filter(|s| s.is_finite() && *s >= 0.0)
                .map(|s| (s * 1000.0).round() as u64),
            commands: issued
                .iter()
                .map(|(i, w)| (Self::agent_id(*i), w.action.clone()))
                .collect(),
            finished: finished.clone(),
        });
        for (agent, reason) in finished {
            self.out
                .push_back(Action::MissionStatus(MissionEvent::AgentFinished {
                    agent,
                    reason,
                }));
        }
        for (i, w) in issued {
            self.push_send(i, Message::MacroAction(w.action));
        }
        self.out.push_back(Action::Replanned { epoch, plan });
        self.step(now_ms);
    }

    fn fail_planner(&mut self, message: String, now_ms: u64) {
        self.commit(Record::PlannerFailed { message, now_ms });
        self.broadcast_control(ControlKind::Stop);
        self.complete(now_ms);
    }
}

/// The first command id of a mission started at `now_ms` (Unix ms in the
/// daemon): the start time in seconds, so a later mission's ids are larger
/// than an earlier one's (agents that keep their last command id across
/// missions do not mistake new commands for old ones). At least 1.
pub fn first_command_id(now_ms: u64) -> u32 {
    u32::try_from(now_ms / 1000).unwrap_or(u32::MAX / 2).max(1)
}

/// The agents a record names.
fn record_agents(r: &Record) -> Vec<AgentId> {
    match r {
        Record::Result { agent, .. }
        | Record::AgentAt { agent, .. }
        | Record::AgentAbsent { agent, .. }
        | Record::AgentPresent { agent, .. }
        | Record::AgentFinished { agent, .. } => vec![*agent],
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

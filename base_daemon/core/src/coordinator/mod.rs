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
//! An operator's report of an edge (`Observe`) overrides the belief; when it
//! is news it starts a round as an agent's result does (interrupts, then a
//! replan), otherwise it changes nothing and is not journaled.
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

mod api;
mod events;
pub mod record;
mod replay;
mod round;
mod state;
pub mod summary;
pub mod to_wire;

use std::collections::VecDeque;
use std::sync::Arc;

use shared_msgs::{AgentId, ControlKind, MacroAction, NodeId, Telemetry};

use crate::belief::Belief;
use crate::graph::{Graph, Mission};
use crate::plan::AgentView;

pub use api::{
    Action, AgentStatus, CoordError, CoordinatorConfig, LinkStatus, MissionEvent, Phase, PlanJob,
    PlanTicket, ResultDisposition, ResumeError, TeamStatus,
};
pub use record::{FinishReason, OperatorCommand, Record};
pub use replay::Replay;
pub use state::{first_command_id, mission_fingerprint};
pub use summary::{AgentSummary, MissionOutcome, MissionSummary};
pub use to_wire::{WireAction, WireError, driven_length, to_wire};

use state::{Journaled, index_of, record_agents};

/// What is known of an agent's link and latest telemetry: not durable.
#[derive(Clone, Debug)]
struct AgentLive {
    link: LinkStatus,
    /// Lost (or never heard) since.
    lost_since: Option<u64>,
    /// Said Hello since the coordinator started (the first plan waits for it).
    hello: bool,
    telemetry: Option<Telemetry>,
}

/// The plan asked for and not yet answered.
#[derive(Clone, Debug)]
struct InFlight {
    ticket: PlanTicket,
    /// The agents as the planner was shown them.
    views: Vec<AgentView>,
    /// A record was committed since the request: the plan answers an old question.
    stale: bool,
}

/// The mission coordinator. See the module documentation.
pub struct Coordinator {
    mission: Mission,
    /// The mission's graph, shared with plan jobs.
    graph: Arc<Graph>,
    /// The name of the planner the caller runs jobs with (for summaries and errors).
    planner: String,
    config: CoordinatorConfig,
    fingerprint: u64,
    state: Journaled,
    live: Vec<AgentLive>,
    stale_results: u32,
    duplicate_results: u32,
    completion_sent: bool,
    planning: Option<InFlight>,
    next_ticket: u64,
    out: VecDeque<Action>,
}

impl Coordinator {
    /// A fresh mission; plans go out as [`Action::Plan`] for the caller to run
    /// with the planner named `planner`.
    pub fn new(mission: Mission, planner: &str, config: CoordinatorConfig, now_ms: u64) -> Self {
        let mut c = Self::blank(mission, planner, config, now_ms);
        let rec = Record::Started {
            mission: c.mission.name.clone(),
            fingerprint: c.fingerprint,
            now_ms,
            first_command: first_command_id(now_ms),
        };
        c.commit(rec);
        let priors: Vec<_> = c
            .config
            .speed_priors
            .iter()
            .take(c.mission.agents.len())
            .enumerate()
            .filter_map(|(i, p)| Some((Self::agent_id(i), (*p)?)))
            .collect();
        if !priors.is_empty() {
            c.commit(Record::SpeedPriors { priors });
        }
        c.step(now_ms);
        c
    }

    /// A fresh mission if `records` is empty, otherwise the mission the records
    /// describe, resumed: same belief, same agents, same outstanding commands
    /// (re-sent with their ids), no record re-journaled.
    pub fn open(
        mission: Mission,
        planner: &str,
        config: CoordinatorConfig,
        records: &[Record],
        now_ms: u64,
    ) -> Result<Self, ResumeError> {
        if records.is_empty() {
            return Ok(Self::new(mission, planner, config, now_ms));
        }
        let mut c = Self::blank(mission, planner, config, now_ms);
        for (index, r) in records.iter().enumerate() {
            c.check_record(index, r)?;
            c.apply(r);
        }
        if c.state.phase == Phase::Complete {
            c.completion_sent = false;
            c.emit_completion();
            return Ok(c);
        }
        // Re-send what the agents should hold: stop, commands, interrupts.
        if c.state.stopped {
            c.broadcast_control(ControlKind::Stop);
        }
        for i in 0..c.state.agents.len() {
            c.resend_outstanding(i);
        }
        c.step(now_ms);
        Ok(c)
    }

    fn blank(mission: Mission, planner: &str, config: CoordinatorConfig, now_ms: u64) -> Self {
        let link = if config.wait_for_hello {
            LinkStatus::Unknown
        } else {
            LinkStatus::Up
        };
        let live = vec![
            AgentLive {
                link,
                lost_since: config.wait_for_hello.then_some(now_ms),
                hello: !config.wait_for_hello,
                telemetry: None,
            };
            mission.agents.len()
        ];
        Coordinator {
            state: Journaled::new(&mission, now_ms),
            graph: Arc::new(mission.graph.clone()),
            fingerprint: mission_fingerprint(&mission),
            mission,
            planner: planner.to_string(),
            config,
            live,
            stale_results: 0,
            duplicate_results: 0,
            completion_sent: false,
            planning: None,
            next_ticket: 1,
            out: VecDeque::new(),
        }
    }

    // ----- accessors -------------------------------------------------------

    pub fn mission(&self) -> &Mission {
        &self.mission
    }
    pub fn belief(&self) -> &Belief {
        &self.state.belief
    }
    pub fn epoch(&self) -> shared_msgs::Epoch {
        self.state.epoch
    }
    pub fn phase(&self) -> Phase {
        self.state.phase
    }
    pub fn is_complete(&self) -> bool {
        self.state.phase == Phase::Complete
    }
    /// Whether a plan was asked for and not yet answered.
    pub fn is_planning(&self) -> bool {
        self.planning.is_some()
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
        self.state.agents.get(self.index(agent)?)?.current.as_ref()
    }
    /// The node an agent is at (last known).
    pub fn agent_node(&self, agent: AgentId) -> Option<NodeId> {
        Some(self.state.agents.get(self.index(agent)?)?.node)
    }
    pub fn agent_finished(&self, agent: AgentId) -> Option<FinishReason> {
        self.state.agents.get(self.index(agent)?)?.finished
    }

    pub(super) fn index(&self, agent: AgentId) -> Option<usize> {
        index_of(self.state.agents.len(), agent)
    }

    /// The next action to perform, in order.
    pub fn poll_action(&mut self) -> Option<Action> {
        self.out.pop_front()
    }

    /// The next time [`Self::handle_timeout`] must be called, if any.
    pub fn poll_timeout(&self) -> Option<u64> {
        if self.state.phase == Phase::Complete {
            return None;
        }
        self.state
            .agents
            .iter()
            .zip(&self.live)
            .filter(|(a, _)| a.finished.is_none())
            .filter_map(|(a, l)| {
                let since = l.lost_since?;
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

    // ----- status --------------------------------------------------------------

    /// A snapshot for the console.
    pub fn status(&self, now_ms: u64) -> TeamStatus {
        let st = &self.state;
        let elapsed_ms = st.start_ms.map_or(0, |s| now_ms.saturating_sub(s));
        let expected_remaining_ms = st
            .expected_makespan_ms
            .map(|m| m.saturating_sub(now_ms.saturating_sub(st.plan_ms)));
        TeamStatus {
            epoch: st.epoch,
            phase: st.phase,
            stopped: st.stopped,
            elapsed_ms,
            expected_remaining_ms,
            agents: st
                .agents
                .iter()
                .zip(&self.live)
                .enumerate()
                .map(|(i, (a, l))| AgentStatus {
                    id: Self::agent_id(i),
                    name: self.name_of(i),
                    link: l.link,
                    absent: a.absent,
                    node: a.node,
                    node_name: self.node_name(a.node),
                    command: a
                        .current
                        .as_ref()
                        .map(|o| (o.command, o.kind, o.path.len())),
                    telemetry: l.telemetry,
                    finished: a.finished,
                })
                .collect(),
        }
    }

    /// The summary so far (final once the mission is complete).
    pub fn summary(&self) -> MissionSummary {
        let st = &self.state;
        let start = st.start_ms.unwrap_or(0);
        let secs = |t: u64| t.saturating_sub(start) as f64 / 1000.0;
        let agents: Vec<AgentSummary> = st
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| AgentSummary {
                id: Self::agent_id(i),
                name: self.name_of(i),
                graph_distance_m: a.graph_distance_m,
                wait_s: (a.waited_ms + a.idle_ms) as f64 / 1000.0,
                planned_wait_s: a.planned_wait_ms as f64 / 1000.0,
                driven_m: a.driven_dm as f64 / 10.0,
                node: a.node,
                finish: a.finished,
                finished_at_s: a.finished_ms.map(secs),
                commands: a.commands,
                speed: a.speed,
            })
            .collect();
        let makespan_s = st
            .agents
            .iter()
            .filter(|a| a.finished == Some(FinishReason::AtGoal))
            .filter_map(|a| a.finished_ms)
            .max()
            .map(secs);
        let outcome = if let Some(m) = &st.planner_failed {
            MissionOutcome::PlannerFailed(m.clone())
        } else if st.aborted {
            MissionOutcome::Aborted
        } else {
            MissionOutcome::Completed
        };
        MissionSummary {
            mission: self.mission.name.clone(),
            planner: self.planner.clone(),
            outcome,
            agents,
            makespan_s,
            first_expected_makespan_s: st.first_expected_makespan_ms.map(|m| m as f64 / 1000.0),
            epochs: st.epoch.0,
            stale_results: self.stale_results,
            duplicate_results: self.duplicate_results,
            belief: st.belief.clone(),
        }
    }

    // ----- internals ------------------------------------------------------------

    /// Whether `rec` may be the `index`-th record of a journal of this
    /// mission: the first must be this mission's `Started` (same
    /// fingerprint), and no record may name an agent the mission lacks.
    pub(super) fn check_record(&self, index: usize, rec: &Record) -> Result<(), ResumeError> {
        if index == 0 {
            match rec {
                Record::Started { fingerprint, .. } if *fingerprint == self.fingerprint => {}
                Record::Started {
                    mission,
                    fingerprint,
                    ..
                } => {
                    return Err(ResumeError::OtherMission {
                        journal: mission.clone(),
                        journal_fp: *fingerprint,
                        mission: self.mission.name.clone(),
                        mission_fp: self.fingerprint,
                    });
                }
                _ => return Err(ResumeError::NoStart),
            }
        }
        if let Some(agent) = record_agents(rec)
            .into_iter()
            .find(|a| self.index(*a).is_none())
        {
            return Err(ResumeError::UnknownAgent { index, agent });
        }
        Ok(())
    }

    pub(super) fn name_of(&self, i: usize) -> String {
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

    /// Applies a record to the durable state (and what follows from it for the
    /// link bookkeeping). Used by [`Self::commit`] and by journal replay.
    pub(super) fn apply(&mut self, rec: &Record) {
        self.state
            .apply(&self.mission, self.config.max_consecutive_failures, rec);
        if let Record::AgentAbsent { agent, now_ms } = rec
            && let Some(l) = self.index(*agent).and_then(|i| self.live.get_mut(i))
        {
            l.lost_since.get_or_insert(*now_ms);
        }
        if let Some(p) = &mut self.planning {
            p.stale = true;
        }
    }

    /// Applies a record and journals it: the one way durable state changes.
    pub(super) fn commit(&mut self, rec: Record) {
        self.apply(&rec);
        self.out.push_back(Action::Journal(rec));
    }
}

//! The coordinator's event handlers: a Hello, a result, telemetry, a link
//! state change, an operator command, the passing of time. Each checks its
//! input, commits what it changes as records, and lets the round move on.

use shared_msgs::schema::{SCHEMA_HASH, check_hello};
use shared_msgs::{
    AgentId, Control, ControlKind, EdgeId, FailureReason, Hello, Interrupt, MacroResult, Message,
    Observation, Outcome, PROTOCOL_VERSION, Telemetry, Welcome,
};

use super::{
    Action, CoordError, Coordinator, FinishReason, LinkStatus, MissionEvent, OperatorCommand,
    Phase, Record, ResultDisposition,
};
use crate::belief::EdgeState;

impl Coordinator {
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
            .ok_or(CoordError::UnknownAgent(agent, self.state.agents.len()))?;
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
        if let Some(l) = self.live.get_mut(i) {
            l.hello = true;
        }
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
            if let Some(a) = self.state.agents.get(i)
                && a.current.is_none()
                && a.finished.is_none()
                && self.state.phase != Phase::Complete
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
                epoch: self.state.epoch,
                result_accepted,
            }),
        );
        if self.state.phase != Phase::Complete {
            if self.state.stopped {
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
            .ok_or(CoordError::UnknownAgent(agent, self.state.agents.len()))?;
        self.mark_heard(now_ms, i, LinkStatus::Up);
        let d = self.take_result(now_ms, i, result);
        self.step(now_ms);
        Ok(d)
    }

    /// The latest telemetry of `agent` (console only).
    pub fn handle_telemetry(&mut self, agent: AgentId, t: Telemetry) -> Result<(), CoordError> {
        let i = self
            .index(agent)
            .ok_or(CoordError::UnknownAgent(agent, self.state.agents.len()))?;
        if let Some(l) = self.live.get_mut(i) {
            l.telemetry = Some(t);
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
            .ok_or(CoordError::UnknownAgent(agent, self.state.agents.len()))?;
        match link {
            LinkStatus::Lost | LinkStatus::Unknown => {
                if let Some(l) = self.live.get_mut(i) {
                    l.link = link;
                    l.lost_since.get_or_insert(now_ms);
                }
            }
            LinkStatus::Up | LinkStatus::Degraded => self.mark_heard(now_ms, i, link),
        }
        self.step(now_ms);
        Ok(())
    }

    /// An operator command. A stop, resume or abort that changes nothing (a
    /// second stop, a resume while running) is ignored, as is every command
    /// once the mission is over. A report ([`OperatorCommand::Observe`])
    /// overrides the belief: it is committed (and announced as
    /// [`MissionEvent::OperatorObserved`]) only if it changes what the team
    /// knows, which makes the epoch dirty, so executing agents are interrupted
    /// and the team replanned as for an agent's news; a report of what is
    /// already known is a no-op. A report naming an edge not in the graph is
    /// refused ([`CoordError::UnknownEdge`]) and changes nothing.
    pub fn handle_operator(
        &mut self,
        now_ms: u64,
        command: OperatorCommand,
    ) -> Result<(), CoordError> {
        if let OperatorCommand::Observe { edge, .. } = command
            && (edge.0 as usize) >= self.mission.graph.edges.len()
        {
            return Err(CoordError::UnknownEdge(
                edge,
                self.mission.graph.edges.len(),
            ));
        }
        if self.state.phase == Phase::Complete {
            return Ok(());
        }
        match command {
            OperatorCommand::Stop if !self.state.stopped => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Stop);
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::Stopped));
            }
            OperatorCommand::Resume if self.state.stopped => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Resume);
                self.out
                    .push_back(Action::MissionStatus(MissionEvent::Resumed));
            }
            OperatorCommand::Abort => {
                self.commit(Record::Operator { command, now_ms });
                self.broadcast_control(ControlKind::Abort);
            }
            OperatorCommand::Observe { edge, traversable } => {
                let new = if traversable {
                    EdgeState::Open
                } else {
                    EdgeState::Blocked
                };
                if self.state.belief.edges.get(edge.0 as usize) != Some(&new) {
                    self.commit(Record::Operator { command, now_ms });
                    self.out
                        .push_back(Action::MissionStatus(MissionEvent::OperatorObserved {
                            edge,
                            traversable,
                        }));
                }
            }
            _ => {}
        }
        self.step(now_ms);
        Ok(())
    }

    /// Time has passed: lost agents become absent, then abandoned.
    pub fn handle_timeout(&mut self, now_ms: u64) {
        if self.state.phase == Phase::Complete {
            return;
        }
        for i in 0..self.state.agents.len() {
            let (Some(a), Some(l)) = (self.state.agents.get(i), self.live.get(i)) else {
                continue;
            };
            let Some(since) = l.lost_since else { continue };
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

    pub(super) fn push_send(&mut self, i: usize, message: Message) {
        self.out.push_back(Action::Send {
            agent: Self::agent_id(i),
            message,
        });
    }

    pub(super) fn mark_heard(&mut self, now_ms: u64, i: usize, link: LinkStatus) {
        let Some(l) = self.live.get_mut(i) else {
            return;
        };
        l.link = link;
        l.lost_since = None;
        let returned = self
            .state
            .agents
            .get(i)
            .is_some_and(|a| a.absent && a.finished.is_none());
        if returned && self.state.phase != Phase::Complete {
            let agent = Self::agent_id(i);
            self.commit(Record::AgentPresent { agent, now_ms });
            self.out
                .push_back(Action::MissionStatus(MissionEvent::AgentReturned { agent }));
        }
    }

    pub(super) fn resend_outstanding(&mut self, i: usize) {
        let Some(o) = self.state.agents.get(i).and_then(|a| a.current.as_ref()) else {
            return;
        };
        let action = o.clone();
        let command = action.command;
        self.push_send(i, Message::MacroAction(action));
        if self.state.phase == Phase::Gathering {
            self.push_send(
                i,
                Message::Interrupt(Interrupt {
                    epoch: self.state.epoch,
                    command,
                }),
            );
        }
    }

    pub(super) fn broadcast_control(&mut self, kind: ControlKind) {
        for i in 0..self.state.agents.len() {
            self.push_send(i, Message::Control(Control { kind }));
        }
    }

    pub(super) fn finish(&mut self, i: usize, reason: FinishReason, now_ms: u64) {
        if self
            .state
            .agents
            .get(i)
            .is_some_and(|a| a.finished.is_none())
        {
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

    /// A stale result's news: if the command is one this mission gave this
    /// agent and the mission is not over, its observations of edges still
    /// unknown are journaled (`Record::Observed`) and settle them, which
    /// calls for a new round as any news does. Observations of edges already
    /// known are older than what the belief holds and change nothing; edges
    /// not in the graph are dropped.
    fn take_late_observations(&mut self, now_ms: u64, agent: AgentId, res: &MacroResult) {
        if self.state.phase == Phase::Complete || !self.state.issued.contains(&(agent, res.command))
        {
            return;
        }
        let belief = &self.state.belief;
        let news: Vec<Observation> = res
            .observations
            .iter()
            .filter(|o| {
                (o.edge.0 as usize) < belief.edges.len()
                    && belief.state(o.edge) == EdgeState::Unknown
            })
            .copied()
            .collect();
        if news.is_empty() {
            return;
        }
        let edges = news.iter().map(|o| o.edge).collect();
        self.commit(Record::Observed {
            agent,
            command: res.command,
            observations: news,
            now_ms,
        });
        self.out
            .push_back(Action::MissionStatus(MissionEvent::LateObservations {
                agent,
                command: res.command,
                edges,
            }));
    }

    /// The `p_blocked` the planner now gives `edge`.
    fn suspect_p(&self, edge: EdgeId) -> f64 {
        let p0 = self
            .mission
            .graph
            .edges
            .get(edge.0 as usize)
            .map_or(0.0, |e| e.p_blocked);
        let k = self
            .state
            .suspect
            .get(edge.0 as usize)
            .copied()
            .unwrap_or(0);
        super::state::suspect_p_blocked(p0, k)
    }

    /// Dedupe, classify, sanitise and commit one result.
    pub(super) fn take_result(
        &mut self,
        now_ms: u64,
        i: usize,
        mut res: MacroResult,
    ) -> ResultDisposition {
        let agent = Self::agent_id(i);
        let command = res.command;
        if self.state.accepted.contains(&command) {
            self.duplicate_results += 1;
            self.out
                .push_back(Action::MissionStatus(MissionEvent::DuplicateResult {
                    agent,
                    command,
                }));
            return ResultDisposition::Duplicate;
        }
        let Some(a) = self.state.agents.get(i) else {
            return ResultDisposition::Stale;
        };
        let outstanding = a.current.as_ref().map(|o| o.command);
        let (was_finished, last_node) = (a.finished, a.node);
        if outstanding != Some(command) || self.state.phase == Phase::Complete {
            self.stale_results += 1;
            self.out
                .push_back(Action::MissionStatus(MissionEvent::StaleResult {
                    agent,
                    command,
                }));
            self.take_late_observations(now_ms, agent, &res);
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
        let failed_on = match (res.outcome, res.failure) {
            (Outcome::Failed, Some(f))
                if !matches!(
                    f.reason,
                    FailureReason::GoalUnreachable | FailureReason::Aborted
                ) =>
            {
                f.edge.map(|e| (e, f.reason))
            }
            _ => None,
        };
        self.commit(Record::Result {
            agent,
            result: res,
            now_ms,
        });
        if let Some((edge, reason)) = failed_on {
            let event = if reason.is_blockage() {
                MissionEvent::EdgeBlocked { agent, edge }
            } else {
                MissionEvent::EdgeSuspect {
                    agent,
                    edge,
                    reason,
                    p_blocked: self.suspect_p(edge),
                }
            };
            self.out.push_back(Action::MissionStatus(event));
        }
        if let Some(reason) = self.state.agents.get(i).and_then(|a| a.finished)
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
}

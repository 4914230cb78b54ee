//! The round: interrupts once the epoch is dirty, a team plan once every
//! present agent has reported, completion once every agent is finished.

use std::sync::Arc;

use shared_msgs::{AgentId, CommandId, ControlKind, Epoch, Interrupt, Message};

use super::state::suspect_p_blocked;
use super::{
    Action, CoordError, Coordinator, FinishReason, InFlight, MissionEvent, Phase, PlanJob,
    PlanTicket, Record, WireAction, to_wire,
};
use crate::graph::Graph;
use crate::plan::{AgentView, Plan, PlanError, PlannedAction};

impl Coordinator {
    pub(super) fn present_waiting(&self) -> bool {
        self.state
            .agents
            .iter()
            .any(|a| a.current.is_some() && !a.absent)
    }

    /// Drives the round forward after any event.
    pub(super) fn step(&mut self, now_ms: u64) {
        if self.state.phase == Phase::Complete {
            return;
        }
        if self.state.aborted || self.state.planner_failed.is_some() {
            self.complete(now_ms);
            return;
        }
        if self.state.agents.iter().all(|a| a.finished.is_some()) {
            self.complete(now_ms);
            return;
        }
        match self.state.phase {
            Phase::Starting => {
                let ready = self
                    .state
                    .agents
                    .iter()
                    .zip(&self.live)
                    .all(|(a, l)| a.finished.is_some() || a.absent || l.hello);
                if ready && !self.state.stopped {
                    self.replan(now_ms);
                }
            }
            Phase::Executing => {
                if self.state.dirty {
                    self.commit(Record::InterruptsSent {
                        epoch: self.state.epoch,
                        now_ms,
                    });
                    for i in 0..self.state.agents.len() {
                        let Some(cmd) = self
                            .state
                            .agents
                            .get(i)
                            .and_then(|a| a.current.as_ref())
                            .map(|o| o.command)
                        else {
                            continue;
                        };
                        self.push_send(
                            i,
                            Message::Interrupt(Interrupt {
                                epoch: self.state.epoch,
                                command: cmd,
                            }),
                        );
                    }
                    self.step(now_ms);
                }
            }
            Phase::Gathering => {
                if !self.present_waiting() && !self.state.stopped {
                    self.replan(now_ms);
                }
            }
            Phase::Complete => {}
        }
    }

    pub(super) fn complete(&mut self, now_ms: u64) {
        if self.state.phase != Phase::Complete {
            self.commit(Record::Completed { now_ms });
        }
        self.emit_completion();
    }

    pub(super) fn emit_completion(&mut self) {
        if !self.completion_sent {
            self.completion_sent = true;
            let summary = self.summary();
            self.out.push_back(Action::MissionComplete { summary });
        }
    }

    /// Asks for a plan of the whole team ([`Action::Plan`]); the answer comes
    /// back through [`Self::handle_plan`]. One plan at a time.
    fn replan(&mut self, now_ms: u64) {
        if self.planning.is_some() {
            return;
        }
        // Agents already at their goal are finished before anyone plans.
        for i in 0..self.state.agents.len() {
            let at_goal = self
                .state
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
        if self.state.agents.iter().all(|a| a.finished.is_some()) {
            self.complete(now_ms);
            return;
        }
        let views: Vec<AgentView> = self
            .mission
            .agents
            .iter()
            .zip(&self.state.agents)
            .map(|(spec, a)| AgentView {
                spec: self.config.speeds.planned(spec, &a.speed),
                at: a.node,
                finished: a.finished.is_some() || a.absent || a.current.is_some(),
            })
            .collect();
        if views.iter().all(|v| v.finished) {
            // Only absent agents are left: wait for one to come back (or be abandoned).
            return;
        }
        let start_s = self.state.start_ms.unwrap_or(now_ms);
        let ticket = PlanTicket(self.next_ticket);
        self.next_ticket += 1;
        self.out.push_back(Action::Plan(PlanJob {
            ticket,
            graph: self.planning_graph(),
            belief: self.state.belief.clone(),
            agents: views.clone(),
            now_s: now_ms.saturating_sub(start_s) as f64 / 1000.0,
        }));
        self.planning = Some(InFlight {
            ticket,
            views,
            stale: false,
        });
    }

    /// The answer to an [`Action::Plan`]: the new macro-actions go out under a
    /// new epoch (or the mission ends if the planner failed). A plan whose
    /// question changed meanwhile (a record was committed since) is dropped and
    /// asked for again; one after the mission ended is ignored.
    pub fn handle_plan(
        &mut self,
        now_ms: u64,
        ticket: PlanTicket,
        outcome: Result<Plan, PlanError>,
    ) -> Result<(), CoordError> {
        let Some(flight) = self.planning.take_if(|p| p.ticket == ticket) else {
            return Err(CoordError::UnexpectedPlan(ticket));
        };
        if self.state.phase == Phase::Complete {
            return Ok(());
        }
        if flight.stale {
            self.step(now_ms);
            return Ok(());
        }
        let views = flight.views;
        let plan = match outcome {
            Ok(p) if p.actions.len() == views.len() => p,
            Ok(p) => {
                let message = format!(
                    "planner `{}` returned {} actions for {} agents",
                    self.planner,
                    p.actions.len(),
                    views.len()
                );
                self.fail_planner(message, now_ms);
                return Ok(());
            }
            Err(e) => {
                self.fail_planner(e.to_string(), now_ms);
                return Ok(());
            }
        };
        // Convert everything before committing anything: a bad plan issues nothing.
        let epoch = Epoch(self.state.epoch.0.saturating_add(1));
        let mut issued: Vec<(usize, WireAction)> = Vec::new();
        let mut unreachable: Vec<usize> = Vec::new();
        let mut next = self.state.next_command;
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
                &self.state.belief,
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
                        self.planner, view.spec.id
                    );
                    self.fail_planner(message, now_ms);
                    return Ok(());
                }
            }
        }
        // Nobody can move and nobody will report: the rest have no plan.
        let nobody_away = !self
            .state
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
        Ok(())
    }

    /// The graph plans are made on: the mission's, with each suspect edge's
    /// `p_blocked` raised (`state::suspect_p_blocked`).
    fn planning_graph(&self) -> Arc<Graph> {
        if self.state.suspect.iter().all(|&k| k == 0) {
            return self.graph.clone();
        }
        let mut g = (*self.graph).clone();
        for (e, &k) in g.edges.iter_mut().zip(&self.state.suspect) {
            e.p_blocked = suspect_p_blocked(e.p_blocked, k);
        }
        Arc::new(g)
    }

    pub(super) fn fail_planner(&mut self, message: String, now_ms: u64) {
        self.commit(Record::PlannerFailed { message, now_ms });
        self.broadcast_control(ControlKind::Stop);
        self.complete(now_ms);
    }
}

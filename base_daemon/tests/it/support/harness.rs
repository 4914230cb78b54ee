//! A virtual-time harness: the base station (`base_core::station::Station`,
//! driven as the daemon and the simulator drive it, without sessions) and
//! scripted agents that execute its macro-actions under a weather (see
//! `exec`), with links that can be cut and restored. Messages to a
//! disconnected agent are lost; a result produced while disconnected is held
//! and offered in the Hello on reconnection. Plans run at once, on the
//! harness's planner.

use base_core::coordinator::{CoordError, Coordinator, CoordinatorConfig, OperatorCommand, Record};
use base_core::graph::{Graph, Mission};
use base_core::plan::TeamPlanner;
use base_core::station::{Input, Output, Station, StationError};
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::LinkState;
use shared_msgs::{
    AgentId, AgentState, CommandId, EdgeId, Failure, FailureReason, Hello, MacroAction,
    MacroResult, Message, NodeId, Outcome, PROTOCOL_VERSION, VehicleClass,
};

use super::exec::{Weather, execute};

#[derive(Clone, Debug)]
pub struct Running {
    pub action: MacroAction,
    pub started_ms: u64,
    /// Time after the start at which the interrupt arrived.
    pub interrupt_at: Option<u64>,
}

#[derive(Clone, Debug)]
pub struct ScriptedAgent {
    pub id: AgentId,
    pub speed: f64,
    pub node: NodeId,
    pub connected: bool,
    pub running: Option<Running>,
    /// Commands started, in order (a repeat would be a duplicate execution).
    pub executed: Vec<CommandId>,
    /// Every MacroAction delivered, in order, duplicates (re-sends) included.
    pub delivered: Vec<CommandId>,
    pub results: Vec<MacroResult>,
    /// A result produced while disconnected.
    pub held: Option<MacroResult>,
    /// Every message received.
    pub inbox: Vec<Message>,
}

pub struct Harness {
    pub station: Station,
    planner: Box<dyn TeamPlanner>,
    pub now: u64,
    pub agents: Vec<ScriptedAgent>,
    pub weather: Weather,
    pub graph: Graph,
    /// Every output of the station, in order.
    pub actions: Vec<Output>,
    /// Every journal record, in order (what a journal file would hold).
    pub journal: Vec<Record>,
    /// Simulated crash: once the journal holds this many records, every later
    /// action is lost (neither journaled nor sent) and `crashed` is set.
    pub crash_after: Option<usize>,
    pub crashed: bool,
    /// Results agents re-send for re-sent commands they already finished.
    redeliver: Vec<(usize, MacroResult)>,
    mission: Mission,
    config: CoordinatorConfig,
}

/// More outputs than any event causes (a livelock if reached).
pub const MAX_OUTPUTS_PER_PUMP: usize = 10_000;

/// The harness's default: agents start connected (no Hello round).
pub fn sim_config() -> CoordinatorConfig {
    CoordinatorConfig {
        wait_for_hello: false,
        link_timeout_ms: 5_000,
        abandon_after_ms: None,
        ..CoordinatorConfig::default()
    }
}

pub fn hello(agent: AgentId, state: Option<AgentState>) -> Hello {
    Hello {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: SCHEMA_HASH,
        agent,
        vehicle: VehicleClass::Other,
        boot: 1,
        state,
    }
}

impl Harness {
    pub fn new(
        mission: Mission,
        planner: Box<dyn TeamPlanner>,
        weather: Weather,
        config: CoordinatorConfig,
    ) -> Self {
        Self::new_at(mission, planner, weather, config, 0)
    }

    /// A harness whose mission starts at `now` (ms).
    pub fn new_at(
        mission: Mission,
        planner: Box<dyn TeamPlanner>,
        weather: Weather,
        config: CoordinatorConfig,
        now: u64,
    ) -> Self {
        let agents = mission
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| ScriptedAgent {
                id: Coordinator::agent_id(i),
                speed: a.speed_mps,
                node: a.start,
                connected: true,
                running: None,
                executed: Vec::new(),
                delivered: Vec::new(),
                results: Vec::new(),
                held: None,
                inbox: Vec::new(),
            })
            .collect();
        let graph = mission.graph.clone();
        let mission_copy = mission.clone();
        let config_copy = config.clone();
        let coord = Coordinator::new(mission, planner.name(), config, now);
        let mut h = Harness {
            station: Station::new(coord, Vec::new()),
            planner,
            now,
            agents,
            weather,
            graph,
            actions: Vec::new(),
            journal: Vec::new(),
            crash_after: None,
            crashed: false,
            redeliver: Vec::new(),
            mission: mission_copy,
            config: config_copy,
        };
        h.pump();
        h
    }

    /// The coordinator inside the station.
    pub fn coord(&self) -> &Coordinator {
        self.station.coordinator()
    }

    /// Drains the station's outputs (delivering sends, running plans); returns them.
    pub fn pump(&mut self) -> Vec<Output> {
        let mut drained = Vec::new();
        let mut polled = 0usize;
        loop {
            while let Some(o) = self.station.poll_output() {
                // One event causes a handful of outputs; a station that never
                // settles is a bug to report, not a test to hang.
                polled += 1;
                assert!(
                    polled <= MAX_OUTPUTS_PER_PUMP,
                    "the station produced {polled} outputs without settling (last: {o:?})"
                );
                if self.crashed {
                    continue;
                }
                match &o {
                    Output::Sent { agent, message } => self.deliver(*agent, message.clone()),
                    Output::Journal(r) => {
                        self.journal.push(r.clone());
                        if self.crash_after == Some(self.journal.len()) {
                            self.crashed = true;
                        }
                    }
                    Output::Plan(job) => {
                        let outcome = job.run(self.planner.as_mut());
                        self.station
                            .handle_plan(self.now, job.ticket, outcome)
                            .expect("the plan just asked for");
                    }
                    _ => {}
                }
                drained.push(o);
            }
            if self.crashed || self.redeliver.is_empty() {
                break;
            }
            for (i, res) in std::mem::take(&mut self.redeliver) {
                let id = self.agents[i].id;
                self.station.handle_input(self.now, id, Input::Result(res));
            }
        }
        self.actions.extend(drained.iter().cloned());
        drained
    }

    /// Restarts the coordinator from the journal (after a simulated crash), with
    /// a fresh planner, as `base_daemon run` does on restart.
    pub fn restart(&mut self, planner: Box<dyn TeamPlanner>) {
        let coord = Coordinator::open(
            self.mission.clone(),
            planner.name(),
            self.config.clone(),
            &self.journal,
            self.now,
        )
        .expect("resume from journal");
        self.station = Station::new(coord, Vec::new());
        self.planner = planner;
        self.crashed = false;
        self.crash_after = None;
        self.redeliver.clear();
        self.pump();
    }

    fn deliver(&mut self, agent: AgentId, msg: Message) {
        let now = self.now;
        let Some(idx) = self.agents.iter().position(|a| a.id == agent) else {
            return;
        };
        let a = &mut self.agents[idx];
        if !a.connected {
            return;
        }
        a.inbox.push(msg.clone());
        match msg {
            Message::MacroAction(m) => {
                a.delivered.push(m.command);
                let idle = a
                    .running
                    .as_ref()
                    .is_none_or(|r| r.action.command != m.command);
                if a.executed.contains(&m.command) {
                    // Deduplicated; a finished command is answered with its stored result.
                    if idle && let Some(r) = a.results.iter().find(|r| r.command == m.command) {
                        self.redeliver.push((idx, r.clone()));
                    }
                } else {
                    a.executed.push(m.command);
                    a.running = Some(Running {
                        action: m,
                        started_ms: now,
                        interrupt_at: None,
                    });
                }
            }
            Message::Interrupt(i) => {
                if let Some(r) = &mut a.running
                    && r.action.command == i.command
                    && r.interrupt_at.is_none()
                {
                    r.interrupt_at = Some(now - r.started_ms);
                }
            }
            _ => {}
        }
    }

    /// When agent `i`'s running action ends, and its result.
    pub fn finish_of(&self, i: usize) -> Option<(u64, MacroResult)> {
        let a = &self.agents[i];
        let r = a.running.as_ref()?;
        let (res, dur) = execute(
            &self.graph,
            &self.weather,
            &r.action,
            a.speed,
            r.interrupt_at,
        );
        Some((r.started_ms + dur, res))
    }

    /// Advances to the next event (an agent finishing or a coordinator timeout).
    /// Returns false when nothing is left to happen.
    pub fn step(&mut self) -> bool {
        let next_finish = (0..self.agents.len())
            .filter_map(|i| self.finish_of(i).map(|(t, r)| (t, i, r)))
            .min_by_key(|(t, i, _)| (*t, *i));
        let timeout = self.station.poll_timeout();
        match (next_finish, timeout) {
            (None, None) => false,
            (f, Some(t)) if f.as_ref().is_none_or(|(ft, _, _)| t < *ft) => {
                self.now = self.now.max(t);
                self.station.poll(self.now);
                self.pump();
                true
            }
            (Some((t, i, res)), _) => {
                self.now = self.now.max(t);
                self.finish_agent(i, res);
                true
            }
            (None, Some(_)) => unreachable!(),
        }
    }

    /// Agent `i`'s running action as a failure at `at` for `failure`, with
    /// what it would have seen on the way.
    pub fn failed_result(&self, i: usize, at: NodeId, failure: Option<Failure>) -> MacroResult {
        let (_, mut res) = self.finish_of(i).expect("driving");
        res.outcome = Outcome::Failed;
        res.final_node = at;
        res.failure = failure;
        res
    }

    /// Agent `i`'s running action fails at `at`, stopped by `reason` on `edge`.
    pub fn fail_on(&mut self, i: usize, at: NodeId, reason: FailureReason, edge: EdgeId) {
        let res = self.failed_result(
            i,
            at,
            Some(Failure {
                reason,
                edge: Some(edge),
            }),
        );
        self.finish_agent(i, res);
    }

    /// Agent `i` reports `res` (or holds it while disconnected).
    pub fn finish_agent(&mut self, i: usize, res: MacroResult) {
        let a = &mut self.agents[i];
        a.running = None;
        a.node = res.final_node;
        a.results.push(res.clone());
        if !a.connected {
            a.held = Some(res);
            return;
        }
        let id = a.id;
        self.station.handle_input(self.now, id, Input::Result(res));
        self.pump();
    }

    /// An input from agent `i` as its link would deliver it.
    pub fn input(&mut self, i: usize, input: Input) {
        let id = self.agents[i].id;
        self.station.handle_input(self.now, id, input);
        self.pump();
    }

    /// A result from agent `i` (connected or not); returns what it caused.
    pub fn result(&mut self, i: usize, res: MacroResult) -> Vec<Output> {
        let id = self.agents[i].id;
        self.station.handle_input(self.now, id, Input::Result(res));
        self.pump()
    }

    /// A Hello on `link`'s link; returns the coordinator's refusal, if any.
    pub fn hello_on(&mut self, link: AgentId, hello: Hello) -> Option<CoordError> {
        self.station
            .handle_input(self.now, link, Input::Hello(hello));
        self.pump().into_iter().find_map(|o| match o {
            Output::Refused { error, .. } => Some(error),
            _ => None,
        })
    }

    /// An operator command (panics if the station refuses it).
    pub fn operator(&mut self, command: OperatorCommand) {
        self.try_operator(command)
            .expect("the station takes the operator command");
    }

    /// An operator command; the station's refusal, if any.
    pub fn try_operator(&mut self, command: OperatorCommand) -> Result<(), StationError> {
        let r = self.station.handle_operator(self.now, command);
        self.pump();
        r
    }

    /// Runs until the mission completes (or `max_steps`); true if it completed.
    pub fn run(&mut self, max_steps: usize) -> bool {
        for _ in 0..max_steps {
            if self.coord().is_complete() {
                return true;
            }
            if !self.step() {
                break;
            }
        }
        self.coord().is_complete()
    }

    pub fn disconnect(&mut self, i: usize) {
        self.agents[i].connected = false;
        self.input(i, Input::State(LinkState::Lost));
    }

    /// Restores agent `i`'s link and sends its Hello (with any held result).
    pub fn reconnect(&mut self, i: usize) {
        let a = &mut self.agents[i];
        a.connected = true;
        let state = AgentState {
            node: a.node,
            last_command: a.executed.last().copied(),
            pending_result: a.held.take(),
        };
        let id = a.id;
        self.input(i, Input::Hello(hello(id, Some(state))));
    }

    /// Commands an agent started whose result the coordinator never accepted
    /// (no `Record::Result` in the journal), by agent index: work done twice if
    /// the coordinator re-sent it under a new id (must be empty once a mission
    /// completes).
    pub fn unanswered_executions(&self) -> Vec<(usize, CommandId)> {
        let accepted: std::collections::HashSet<CommandId> = self
            .journal
            .iter()
            .filter_map(|r| match r {
                Record::Result { result, .. } => Some(result.command),
                _ => None,
            })
            .collect();
        self.agents
            .iter()
            .enumerate()
            .flat_map(|(i, a)| a.executed.iter().map(move |c| (i, *c)))
            .filter(|(_, c)| !accepted.contains(c))
            .collect()
    }

    /// Every command id started by any agent more than once (must be empty).
    pub fn duplicate_executions(&self) -> Vec<CommandId> {
        let mut all: Vec<CommandId> = self
            .agents
            .iter()
            .flat_map(|a| a.executed.iter().copied())
            .collect();
        all.sort();
        let mut dups: Vec<CommandId> = all
            .windows(2)
            .filter(|w| w[0] == w[1])
            .map(|w| w[0])
            .collect();
        dups.dedup();
        dups
    }
}

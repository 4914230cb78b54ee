//! A virtual-time harness: a `Coordinator` and scripted agents that execute its
//! macro-actions under a weather (see `exec`), with links that can be cut and
//! restored. Messages to a disconnected agent are lost; a result produced while
//! disconnected is held and offered in the Hello on reconnection.

use base_daemon::coordinator::{
    Action, Coordinator, CoordinatorConfig, LinkStatus, Record, ResultDisposition,
};
use base_daemon::graph::{Graph, Mission};
use base_daemon::planner::TeamPlanner;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::{
    AgentId, AgentState, CommandId, Hello, MacroAction, MacroResult, Message, NodeId,
    PROTOCOL_VERSION, VehicleClass,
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
pub struct SimAgent {
    pub id: AgentId,
    pub speed: f64,
    pub node: NodeId,
    pub connected: bool,
    pub running: Option<Running>,
    /// Commands started, in order (a repeat would be a duplicate execution).
    pub executed: Vec<CommandId>,
    pub results: Vec<MacroResult>,
    /// A result produced while disconnected.
    pub held: Option<MacroResult>,
    /// Every message received.
    pub inbox: Vec<Message>,
}

pub struct Harness {
    pub coord: Coordinator,
    pub now: u64,
    pub agents: Vec<SimAgent>,
    pub weather: Weather,
    pub graph: Graph,
    /// Every action the coordinator produced, in order.
    pub actions: Vec<Action>,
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
        let agents = mission
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| SimAgent {
                id: Coordinator::agent_id(i),
                speed: a.speed_mps,
                node: a.start,
                connected: true,
                running: None,
                executed: Vec::new(),
                results: Vec::new(),
                held: None,
                inbox: Vec::new(),
            })
            .collect();
        let graph = mission.graph.clone();
        let mission_copy = mission.clone();
        let config_copy = config.clone();
        let coord = Coordinator::new(mission, planner, config, 0);
        let mut h = Harness {
            coord,
            now: 0,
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

    /// Drains the coordinator's actions, delivering sends; returns them.
    pub fn pump(&mut self) -> Vec<Action> {
        let mut drained = Vec::new();
        loop {
            while let Some(a) = self.coord.poll_action() {
                if self.crashed {
                    continue;
                }
                match &a {
                    Action::Send { agent, message } => self.deliver(*agent, message.clone()),
                    Action::Journal(r) => {
                        self.journal.push(r.clone());
                        if self.crash_after == Some(self.journal.len()) {
                            self.crashed = true;
                        }
                    }
                    _ => {}
                }
                drained.push(a);
            }
            if self.crashed || self.redeliver.is_empty() {
                break;
            }
            for (i, res) in std::mem::take(&mut self.redeliver) {
                let id = self.agents[i].id;
                let _ = self.coord.handle_result(self.now, id, res);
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
            planner,
            self.config.clone(),
            &self.journal,
            self.now,
        )
        .expect("resume from journal");
        self.coord = coord;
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
        let timeout = self.coord.poll_timeout();
        match (next_finish, timeout) {
            (None, None) => false,
            (f, Some(t)) if f.as_ref().is_none_or(|(ft, _, _)| t < *ft) => {
                self.now = self.now.max(t);
                self.coord.handle_timeout(self.now);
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

    /// Agent `i` reports `res` (or holds it while disconnected).
    pub fn finish_agent(&mut self, i: usize, res: MacroResult) -> Option<ResultDisposition> {
        let a = &mut self.agents[i];
        a.running = None;
        a.node = res.final_node;
        a.results.push(res.clone());
        if !a.connected {
            a.held = Some(res);
            return None;
        }
        let d = self.coord.handle_result(self.now, a.id, res).ok();
        self.pump();
        d
    }

    /// Runs until the mission completes (or `max_steps`); true if it completed.
    pub fn run(&mut self, max_steps: usize) -> bool {
        for _ in 0..max_steps {
            if self.coord.is_complete() {
                return true;
            }
            if !self.step() {
                break;
            }
        }
        self.coord.is_complete()
    }

    pub fn disconnect(&mut self, i: usize) {
        self.agents[i].connected = false;
        let id = self.agents[i].id;
        self.coord
            .handle_link_state(self.now, id, LinkStatus::Lost)
            .unwrap();
        self.pump();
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
        self.coord
            .handle_hello(self.now, id, hello(id, Some(state)))
            .unwrap();
        self.pump();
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

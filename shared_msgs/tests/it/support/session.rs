//! Shared fixtures for the session tests: keys, realistic messages, and a
//! transfer application for the link simulator that records every delivery.

use heapless::Vec as HVec;
use shared_msgs::fault::FaultConfig;
use shared_msgs::frame::LinkKey;
use shared_msgs::linksim::{LinkSim, Side, SimApp};
use shared_msgs::session::{Event, LINK_WINDOW, LinkState, Session, SessionConfig};
use shared_msgs::{
    AgentId, CommandId, EdgeId, Enu, Epoch, EstimatorHealth, GeoPoint, Interrupt, MacroAction,
    MacroKind, MacroResult, Message, NodeId, Observation, Outcome, PathNode, PrimitiveKind,
    SenseTarget, Telemetry,
};

/// The deployed window.
pub const WINDOW: usize = LINK_WINDOW;
pub type Sim = LinkSim<WINDOW, 64>;
pub const AGENT: AgentId = AgentId(1);

pub fn key() -> LinkKey {
    LinkKey::new([0x42; 32])
}

/// Boot entropy for test endpoint `who` in its boot `boot` (distinct per boot).
pub fn entropy(who: u8, boot: u32) -> [u8; 32] {
    let mut e = [who; 32];
    e[..4].copy_from_slice(&boot.to_le_bytes());
    e
}

pub fn base_config() -> SessionConfig {
    SessionConfig::new(AgentId::BASE, AGENT)
}

pub fn agent_config() -> SessionConfig {
    SessionConfig::new(AGENT, AgentId::BASE)
}

pub fn base(session: u32, now: u64) -> Session<WINDOW> {
    Session::new(base_config(), key(), entropy(0xBA, session), now)
}

pub fn agent(session: u32, now: u64) -> Session<WINDOW> {
    Session::new(agent_config(), key(), entropy(0xA6, session), now)
}

/// Every frame `s` wants to send at `now`.
pub fn drain_tx(s: &mut Session<WINDOW>, now: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut buf = [0u8; shared_msgs::limits::MAX_WIRE_FRAME];
    while let Some(n) = s.poll_transmit(now, &mut buf) {
        out.push(buf[..n].to_vec());
        assert!(out.len() < 1000, "poll_transmit never ran dry");
    }
    out
}

/// Runs the handshake (and the first heartbeats) between `base` and `agent`
/// at `now` over a perfect line; panics if it does not complete.
pub fn handshake(base: &mut Session<WINDOW>, agent: &mut Session<WINDOW>, now: u64) {
    let mut buf = [0u8; shared_msgs::limits::MAX_WIRE_FRAME];
    for _ in 0..8 {
        while let Some(n) = agent.poll_transmit(now, &mut buf) {
            base.handle_bytes(now, &buf[..n]);
        }
        while let Some(n) = base.poll_transmit(now, &mut buf) {
            agent.handle_bytes(now, &buf[..n]);
        }
    }
    assert!(
        base.is_established() && agent.is_established(),
        "handshake did not complete"
    );
    while base.poll_event().is_some() {}
    while agent.poll_event().is_some() {}
}

/// Base (A) ⇄ agent (B), the same faults both ways (different seeds).
pub fn sim(faults: &FaultConfig) -> Sim {
    sim_with(faults)
}

/// [`sim`] with sessions of any window `W` (comparisons with the deployed one).
pub fn sim_with<const W: usize>(faults: &FaultConfig) -> LinkSim<W, 64> {
    let mut back = faults.clone();
    back.seed = faults.seed ^ 0x9e37_79b9_7f4a_7c15;
    let base = Session::new(base_config(), key(), entropy(0xBA, 1), 0);
    let agent = Session::new(agent_config(), key(), entropy(0xA6, 1), 0);
    LinkSim::new(0, base, agent, faults.clone(), back)
}

/// A 4-node GoToGoal macro-action with one sense target (a typical size).
pub fn action(cmd: u32) -> Message {
    let mut path = HVec::new();
    for i in 0..4u16 {
        let mut sense = HVec::new();
        if i == 2 {
            let _ = sense.push(SenseTarget {
                edge: EdgeId(40 + i),
                toward: GeoPoint::from_degrees(42.36 + 0.001, -71.09),
            });
        }
        let _ = path.push(PathNode {
            node: NodeId(i),
            via: i.checked_sub(1).map(|p| EdgeId(10 + p)),
            pos: GeoPoint::from_degrees(42.36 + f64::from(i) * 1e-4, -71.09),
            sense,
        });
    }
    Message::MacroAction(MacroAction {
        command: CommandId(cmd),
        epoch: Epoch(1),
        kind: MacroKind::GoToGoal,
        path,
        sense_target: None,
        wait_ms: 0,
    })
}

pub fn result(cmd: u32) -> Message {
    let mut observations = HVec::new();
    let _ = observations.push(Observation {
        edge: EdgeId(3),
        traversable: cmd.is_multiple_of(2),
    });
    Message::MacroResult(MacroResult {
        command: CommandId(cmd),
        epoch: Epoch(1),
        outcome: Outcome::Succeeded,
        final_node: NodeId(3),
        observations,
        elapsed_ms: 61_000,
        waited_ms: 0,
        distance_dm: 1_234,
        failure: None,
    })
}

pub fn interrupt(cmd: u32) -> Message {
    Message::Interrupt(Interrupt {
        epoch: Epoch(2),
        command: CommandId(cmd),
    })
}

pub fn telemetry(i: u32) -> Message {
    Message::Telemetry(Telemetry {
        pos: Enu::new(i as f32, 0.5),
        heading: 0.1,
        speed_mps: 1.2,
        primitive: PrimitiveKind::Navigate,
        command: Some(CommandId(1)),
        path_index: 1,
        health: EstimatorHealth::Ok,
    })
}

/// The command id a reliable test message carries.
pub fn command_of(msg: &Message) -> Option<u32> {
    match msg {
        Message::MacroAction(m) => Some(m.command.0),
        Message::MacroResult(m) => Some(m.command.0),
        Message::Interrupt(m) => Some(m.command.0 | 0x8000_0000),
        _ => None,
    }
}

/// Sends `n` macro-actions A→B and `n` results B→A as fast as the windows
/// allow, optionally telemetry every `telemetry_every_ms` both ways, and
/// records what each side delivered.
pub struct Transfer {
    pub n: u32,
    pub sent: [u32; 2],
    pub delivered: [std::vec::Vec<u32>; 2],
    pub telemetry_every_ms: Option<u64>,
    pub next_telemetry: [u64; 2],
    pub telemetry_delivered: [u32; 2],
    pub link_states: [std::vec::Vec<(u64, LinkState)>; 2],
    pub restarts: [std::vec::Vec<u32>; 2],
    pub finished_at: Option<u64>,
}

pub fn idx(side: Side) -> usize {
    match side {
        Side::A => 0,
        Side::B => 1,
    }
}

impl Transfer {
    pub fn new(n: u32) -> Self {
        Transfer {
            n,
            sent: [0; 2],
            delivered: [std::vec::Vec::new(), std::vec::Vec::new()],
            telemetry_every_ms: None,
            next_telemetry: [0; 2],
            telemetry_delivered: [0; 2],
            link_states: [std::vec::Vec::new(), std::vec::Vec::new()],
            restarts: [std::vec::Vec::new(), std::vec::Vec::new()],
            finished_at: None,
        }
    }

    pub fn with_telemetry(mut self, every_ms: u64) -> Self {
        self.telemetry_every_ms = Some(every_ms);
        self
    }

    /// Asserts both directions got 0..n exactly once, in order.
    pub fn assert_exactly_once_in_order(&self) {
        let want: std::vec::Vec<u32> = (0..self.n).collect();
        assert_eq!(self.delivered[1], want, "A→B deliveries");
        assert_eq!(self.delivered[0], want, "B→A deliveries");
    }
}

impl SimApp<WINDOW> for Transfer {
    fn on_event(&mut self, side: Side, _now: u64, event: Event, _s: &mut Session<WINDOW>) {
        let i = idx(side);
        match event {
            Event::Message(m) => {
                if let Some(c) = command_of(&m) {
                    self.delivered[i].push(c);
                }
            }
            Event::Telemetry(_) => self.telemetry_delivered[i] += 1,
            Event::LinkState(s) => self.link_states[i].push((_now, s)),
            Event::PeerRestarted { session } => self.restarts[i].push(session),
            Event::PeerHeartbeat(_) => {}
        }
    }

    fn poll(&mut self, side: Side, now: u64, s: &mut Session<WINDOW>) {
        let i = idx(side);
        while self.sent[i] < self.n && s.can_send() {
            let c = self.sent[i];
            let msg = if side == Side::A {
                action(c)
            } else {
                result(c)
            };
            assert_eq!(s.send(now, msg), Ok(()));
            self.sent[i] += 1;
        }
        if let Some(every) = self.telemetry_every_ms
            && now >= self.next_telemetry[i]
        {
            assert_eq!(s.send(now, telemetry(now as u32)), Ok(()));
            self.next_telemetry[i] = now + every;
        }
        if self.finished_at.is_none()
            && self.delivered[0].len() as u32 >= self.n
            && self.delivered[1].len() as u32 >= self.n
        {
            self.finished_at = Some(now);
        }
    }

    fn next_wakeup(&self) -> Option<u64> {
        self.telemetry_every_ms
            .map(|_| self.next_telemetry[0].min(self.next_telemetry[1]))
    }

    fn done(&self) -> bool {
        self.finished_at.is_some() && self.telemetry_every_ms.is_none()
    }
}

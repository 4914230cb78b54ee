//! One agent's link as the base station holds it: the `shared_msgs` session,
//! the ordered backlog of messages the session's window cannot take yet
//! (interrupts first), the accounting of refused frames, and the mapping from
//! session events to what the coordinator hears ([`Input`]) or the operator
//! should know ([`LinkNote`]).

use std::collections::VecDeque;

use shared_msgs::frame::{LinkKey, RejectReason};
use shared_msgs::session::{
    Event, FrameKind, LinkState, Received, SendError, Session, SessionConfig, SessionStats,
};
use shared_msgs::{AgentId, Hello, MacroResult, Message, MessageTag, Telemetry};

/// Messages to one agent not yet acknowledged beyond which new ones are
/// dropped (and reported) instead of queued. The coordinator sends at most a
/// command, an interrupt and a control per agent and round, so only an agent
/// that acknowledges nothing for a whole mission gets here; a returning agent
/// is re-sent its current command by the coordinator.
pub const LINK_SEND_LIMIT: usize = 1024;
/// Least time between two reports of the same kind of refused frame on one link.
pub const WARN_INTERVAL_MS: u64 = 5_000;

/// What the coordinator hears from an agent's link.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Input {
    Hello(Hello),
    Result(MacroResult),
    Telemetry(Telemetry),
    State(LinkState),
}

/// Why a message to an agent was not queued.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DropReason {
    #[error("{LINK_SEND_LIMIT} messages are waiting for the agent's acknowledgement")]
    Backlog,
    #[error("the session refused it: {0}")]
    Refused(SendError),
}

/// What the operator should know of a link.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkNote {
    State(LinkState),
    /// The agent rebooted (a new session): it will say Hello again.
    Restarted {
        session: u32,
    },
    /// A message an agent never sends the base (ignored).
    Unexpected(MessageTag),
    /// Frames failed authentication (`total` so far): a wrong key?
    AuthFailures {
        total: u32,
    },
    /// Frames on this link name another agent as their source: a wrong `--link`?
    Misaddressed {
        total: u32,
    },
    /// Frames of an older session of the agent were refused.
    StaleSession {
        total: u32,
    },
    Dropped {
        tag: MessageTag,
        why: DropReason,
    },
}

/// A rate-limited report for one rejection counter.
#[derive(Clone, Debug)]
struct RejectWatch {
    reason: RejectReason,
    note: fn(u32) -> LinkNote,
    seen: u32,
    last_note_ms: Option<u64>,
}

impl RejectWatch {
    fn new(reason: RejectReason, note: fn(u32) -> LinkNote) -> Self {
        RejectWatch {
            reason,
            note,
            seen: 0,
            last_note_ms: None,
        }
    }

    /// The report, if the counter grew and none was given recently.
    fn check(&mut self, now: u64, stats: &SessionStats) -> Option<LinkNote> {
        let count = stats.rejects.get(self.reason);
        if count <= self.seen {
            return None;
        }
        self.seen = count;
        let due = self
            .last_note_ms
            .is_none_or(|t| now.saturating_sub(t) >= WARN_INTERVAL_MS);
        if due {
            self.last_note_ms = Some(now);
        }
        due.then(|| (self.note)(count))
    }
}

/// One mapped session event.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum LinkEvent {
    Input(Input),
    Note(LinkNote),
}

/// One agent's link. See the module documentation.
pub struct BaseLink<const W: usize = { super::LINK_WINDOW }> {
    agent: AgentId,
    session: Session<W>,
    backlog: VecDeque<Message>,
    watches: [RejectWatch; 3],
    notes: VecDeque<LinkNote>,
}

impl<const W: usize> BaseLink<W> {
    /// The base's end of `agent`'s link, keyed by its link key. `entropy`
    /// seeds the handshake nonces (fresh OS randomness in the daemon);
    /// `boot_hint` is the base's boot counter (a diagnostic in the handshake).
    pub fn new(agent: AgentId, key: LinkKey, entropy: [u8; 32], boot_hint: u32, now: u64) -> Self {
        let config = SessionConfig {
            boot_hint,
            ..SessionConfig::new(AgentId::BASE, agent)
        };
        BaseLink {
            agent,
            session: Session::new(config, key, entropy, now),
            backlog: VecDeque::new(),
            watches: [
                RejectWatch::new(RejectReason::Auth, |total| LinkNote::AuthFailures { total }),
                RejectWatch::new(RejectReason::Misaddressed, |total| LinkNote::Misaddressed {
                    total,
                }),
                RejectWatch::new(RejectReason::StaleSession, |total| LinkNote::StaleSession {
                    total,
                }),
            ],
            notes: VecDeque::new(),
        }
    }

    pub fn agent(&self) -> AgentId {
        self.agent
    }

    pub fn session(&self) -> &Session<W> {
        &self.session
    }

    /// Reliable messages not yet acknowledged: queued here or in the session.
    pub fn pending(&self) -> usize {
        self.backlog.len() + self.session.pending_reliable()
    }

    /// Queues a message for the agent. An interrupt goes ahead of everything
    /// queued except the command it interrupts.
    pub fn enqueue(&mut self, message: Message) -> Result<(), DropReason> {
        if self.pending() >= LINK_SEND_LIMIT {
            return Err(DropReason::Backlog);
        }
        match &message {
            Message::Interrupt(i) => {
                let at = self
                    .backlog
                    .iter()
                    .position(|m| matches!(m, Message::MacroAction(a) if a.command == i.command))
                    .map_or(0, |p| p + 1);
                self.backlog.insert(at, message);
            }
            _ => self.backlog.push_back(message),
        }
        Ok(())
    }

    /// Bytes from a stream transport (serial).
    pub fn handle_bytes(&mut self, now: u64, bytes: &[u8]) -> Received {
        self.session.handle_bytes(now, bytes);
        self.session.received()
    }

    /// One datagram of whole frames (UDP).
    pub fn handle_datagram(&mut self, now: u64, bytes: &[u8]) -> Received {
        self.session.handle_datagram(now, bytes);
        self.session.received()
    }

    /// Runs the session's timers.
    pub fn handle_timeout(&mut self, now: u64) {
        self.session.handle_timeout(now);
    }

    pub fn poll_timeout(&self) -> Option<u64> {
        self.session.poll_timeout()
    }

    /// The next frame to put on the transport: what the window has room for
    /// moves from the backlog into the session first, in order.
    pub fn poll_transmit(&mut self, now: u64, buf: &mut [u8]) -> Option<(usize, FrameKind)> {
        while self.session.can_send() {
            let Some(m) = self.backlog.pop_front() else {
                break;
            };
            let tag = m.tag();
            if let Err(e) = self.session.send(now, m) {
                self.notes.push_back(LinkNote::Dropped {
                    tag,
                    why: DropReason::Refused(e),
                });
            }
        }
        self.session.poll_transmit_kind(now, buf)
    }

    /// The next mapped session event (and reports of refused frames).
    pub fn poll_event(&mut self, now: u64) -> Option<LinkEvent> {
        if let Some(n) = self.notes.pop_front() {
            return Some(LinkEvent::Note(n));
        }
        while let Some(ev) = self.session.poll_event() {
            let mapped = match ev {
                Event::Message(Message::Hello(h)) => LinkEvent::Input(Input::Hello(h)),
                Event::Message(Message::MacroResult(r)) => LinkEvent::Input(Input::Result(r)),
                Event::Message(other) => LinkEvent::Note(LinkNote::Unexpected(other.tag())),
                Event::Telemetry(t) => LinkEvent::Input(Input::Telemetry(t)),
                Event::LinkState(s) => LinkEvent::Input(Input::State(s)),
                Event::PeerRestarted { session } => {
                    LinkEvent::Note(LinkNote::Restarted { session })
                }
                Event::PeerHeartbeat(_) => continue,
            };
            return Some(mapped);
        }
        let stats = self.session.stats();
        self.watches
            .iter_mut()
            .find_map(|w| w.check(now, &stats))
            .map(LinkEvent::Note)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_msgs::{CommandId, Control, ControlKind, Epoch, Interrupt, MacroAction, MacroKind};

    fn link() -> BaseLink {
        BaseLink::new(AgentId(1), LinkKey::new([7; 32]), [1; 32], 0, 0)
    }

    fn command(id: u32) -> Message {
        Message::MacroAction(MacroAction {
            command: CommandId(id),
            epoch: Epoch(1),
            kind: MacroKind::Wait,
            path: heapless::Vec::new(),
            sense_target: None,
            wait_ms: 1,
        })
    }

    fn interrupt(id: u32) -> Message {
        Message::Interrupt(Interrupt {
            epoch: Epoch(1),
            command: CommandId(id),
        })
    }

    fn order(l: &BaseLink) -> Vec<String> {
        l.backlog
            .iter()
            .map(|m| match m {
                Message::MacroAction(a) => format!("A{}", a.command.0),
                Message::Interrupt(i) => format!("I{}", i.command.0),
                Message::Control(_) => "C".to_string(),
                other => format!("{:?}", other.tag()),
            })
            .collect()
    }

    #[test]
    fn an_interrupt_goes_first_but_never_ahead_of_its_command() {
        let mut l = link();
        let stop = Message::Control(Control {
            kind: ControlKind::Stop,
        });
        for m in [command(1), stop, command(2)] {
            l.enqueue(m).unwrap();
        }
        l.enqueue(interrupt(2)).unwrap();
        l.enqueue(interrupt(9)).unwrap();
        l.enqueue(interrupt(1)).unwrap();
        assert_eq!(order(&l), ["I9", "A1", "I1", "C", "A2", "I2"]);
        assert_eq!(l.pending(), 6);
    }

    #[test]
    fn a_full_backlog_refuses_with_a_reason() {
        let mut l = link();
        for i in 0..LINK_SEND_LIMIT {
            l.enqueue(command(i as u32)).unwrap();
        }
        assert_eq!(l.enqueue(command(0)), Err(DropReason::Backlog));
        assert_eq!(l.pending(), LINK_SEND_LIMIT);
    }

    #[test]
    fn the_backlog_moves_into_the_session_only_as_the_window_has_room() {
        let mut l = link();
        let n = super::super::LINK_WINDOW as u32 + 4;
        for i in 0..n {
            l.enqueue(command(i)).unwrap();
        }
        let mut buf = [0u8; shared_msgs::limits::MAX_WIRE_FRAME];
        // No session yet: nothing but handshake traffic may leave, the window fills.
        while l.poll_transmit(0, &mut buf).is_some() {}
        assert_eq!(l.session().pending_reliable(), super::super::LINK_WINDOW);
        assert_eq!(l.backlog.len(), 4);
        assert_eq!(l.pending(), n as usize);
    }
}

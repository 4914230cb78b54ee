//! The sans-IO base station: every agent's [`BaseLink`] and the
//! [`Coordinator`], composed once, driven the same way by the tokio daemon
//! (`base_daemon run`), the lockstep simulator and the test harness.
//!
//! Inputs carry the caller's `now` (ms): bytes or datagrams from a link
//! ([`Station::handle_bytes`], [`Station::handle_datagram`]), an agent's
//! messages for drivers without sessions ([`Station::handle_input`]), operator
//! commands, plan answers ([`Station::handle_plan`]) and [`Station::poll`],
//! which services every session and the coordinator (call it after any input
//! and whenever [`Station::poll_timeout`] is due). Effects come out of
//! [`Station::poll_output`] in the order they must be performed and of
//! [`Station::poll_transmit`] per link.
//!
//! Invariants:
//! - Journal before send: a message reaches its link only when
//!   [`Station::poll_output`] is called after every [`Output::Journal`] before
//!   it was returned, so a driver that stops at a failed append never sends
//!   what depends on it.
//! - Planning is an effect: [`Output::Plan`] asks for a plan and
//!   [`Station::handle_plan`] answers it, so the driver may plan on another
//!   thread while sessions keep acknowledging, retransmitting and
//!   heartbeating. While a plan is out, agent inputs and the coordinator's
//!   timeouts are held in arrival order and delivered after the answer, so the
//!   coordinator sees the same sequence whether planning took 1 ms or 10 s
//!   (operator commands go in at once; a plan overtaken by one is asked for
//!   again).
//! - One router: session events become [`Input`]s in [`BaseLink`], and every
//!   input reaches the coordinator through [`Station::handle_input`]; refusals
//!   come out as [`Output::Refused`], never dropped silently.

mod link;

use std::collections::VecDeque;

use shared_msgs::session::{FrameKind, Received};
use shared_msgs::{AgentId, Epoch, Message};

use crate::coordinator::{
    Action, CoordError, Coordinator, LinkStatus, MissionEvent, MissionSummary, OperatorCommand,
    PlanJob, PlanTicket, Record, TeamStatus,
};
use crate::plan::{Plan, PlanError};

pub use link::{
    BaseLink, DropReason, Input, LINK_SEND_LIMIT, LinkEvent, LinkNote, WARN_INTERVAL_MS,
};

/// Reliable window of each base-side link session: the deployed one.
pub use shared_msgs::session::LINK_WINDOW;

/// What the driver must do or may report, in order.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Output {
    /// Append (and sync) this record before polling again.
    Journal(Record),
    /// Run this plan and answer with [`Station::handle_plan`].
    Plan(PlanJob),
    /// A message went to an agent's link (its backlog, then its session); a
    /// driver whose agents are scripted delivers it itself.
    Sent {
        agent: AgentId,
        message: Message,
    },
    /// A Hello or a result as it arrived from an agent.
    Received {
        agent: AgentId,
        message: Message,
    },
    Replanned {
        epoch: Epoch,
        plan: Plan,
    },
    Mission(MissionEvent),
    /// The mission is over (once).
    Complete(MissionSummary),
    Link {
        agent: AgentId,
        note: LinkNote,
    },
    /// The coordinator refused an agent's input.
    Refused {
        agent: AgentId,
        error: CoordError,
    },
}

/// A refused call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StationError {
    #[error("agent {0} has no link at this station")]
    NoLink(AgentId),
    #[error(transparent)]
    Coordinator(#[from] CoordError),
}

/// One link as the console shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkView {
    pub agent: AgentId,
    pub state: shared_msgs::session::LinkState,
    pub established: bool,
    /// Reliable messages not yet acknowledged.
    pub pending: usize,
    pub stats: shared_msgs::session::SessionStats,
    /// When the last authenticated frame arrived.
    pub last_heard_ms: Option<u64>,
}

/// The team and its links, read-only, for the operator's console.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamView {
    pub team: TeamStatus,
    pub planning: bool,
    pub links: Vec<LinkView>,
}

#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
enum Queued {
    Out(Output),
    Send { agent: AgentId, message: Message },
}

/// The base station. See the module documentation.
pub struct Station<const W: usize = LINK_WINDOW> {
    coord: Coordinator,
    links: Vec<BaseLink<W>>,
    out: VecDeque<Queued>,
    /// Agent inputs held while a plan is out.
    held: VecDeque<(AgentId, Input)>,
    /// A coordinator timeout came due while a plan was out.
    timeout_held: bool,
}

impl<const W: usize> Station<W> {
    /// A station over `links` (one per agent that has one; scripted drivers
    /// pass none and deliver [`Output::Sent`] themselves).
    pub fn new(coord: Coordinator, links: Vec<BaseLink<W>>) -> Self {
        let mut s = Station {
            coord,
            links,
            out: VecDeque::new(),
            held: VecDeque::new(),
            timeout_held: false,
        };
        s.pull();
        s
    }

    pub fn coordinator(&self) -> &Coordinator {
        &self.coord
    }

    pub fn links(&self) -> &[BaseLink<W>] {
        &self.links
    }

    /// A read-only view of the team and its links.
    pub fn view(&self, now: u64) -> TeamView {
        TeamView {
            team: self.coord.status(now),
            planning: self.coord.is_planning(),
            links: self
                .links
                .iter()
                .map(|l| LinkView {
                    agent: l.agent(),
                    state: l.session().link_state(),
                    established: l.session().is_established(),
                    pending: l.pending(),
                    stats: l.session().stats(),
                    last_heard_ms: l.session().last_heard(),
                })
                .collect(),
        }
    }

    fn link_mut(&mut self, agent: AgentId) -> Result<&mut BaseLink<W>, StationError> {
        self.links
            .iter_mut()
            .find(|l| l.agent() == agent)
            .ok_or(StationError::NoLink(agent))
    }

    // ----- inputs ------------------------------------------------------------

    /// Bytes from `agent`'s stream transport. Call [`Self::poll`] after.
    pub fn handle_bytes(
        &mut self,
        now: u64,
        agent: AgentId,
        bytes: &[u8],
    ) -> Result<Received, StationError> {
        Ok(self.link_mut(agent)?.handle_bytes(now, bytes))
    }

    /// One datagram from `agent`'s UDP transport. Call [`Self::poll`] after.
    pub fn handle_datagram(
        &mut self,
        now: u64,
        agent: AgentId,
        bytes: &[u8],
    ) -> Result<Received, StationError> {
        Ok(self.link_mut(agent)?.handle_datagram(now, bytes))
    }

    /// An input from `agent` (what its link's session events map to; drivers
    /// whose agents are scripted call this directly).
    pub fn handle_input(&mut self, now: u64, agent: AgentId, input: Input) {
        let received = match &input {
            Input::Hello(h) => Some(Message::Hello(h.clone())),
            Input::Result(r) => Some(Message::MacroResult(r.clone())),
            Input::Telemetry(_) | Input::State(_) => None,
        };
        if let Some(message) = received {
            self.out
                .push_back(Queued::Out(Output::Received { agent, message }));
        }
        if self.coord.is_planning() && !matches!(input, Input::Telemetry(_)) {
            self.held.push_back((agent, input));
            return;
        }
        self.deliver(now, agent, input);
    }

    /// An operator command (taken at once, even while a plan is out). A
    /// report naming an edge not in the graph is refused and changes nothing.
    pub fn handle_operator(
        &mut self,
        now: u64,
        command: OperatorCommand,
    ) -> Result<(), StationError> {
        let r = self.coord.handle_operator(now, command);
        self.pull();
        Ok(r?)
    }

    /// The answer to an [`Output::Plan`]; then the inputs held meanwhile.
    pub fn handle_plan(
        &mut self,
        now: u64,
        ticket: PlanTicket,
        outcome: Result<Plan, PlanError>,
    ) -> Result<(), StationError> {
        self.coord.handle_plan(now, ticket, outcome)?;
        self.pull();
        self.release(now);
        Ok(())
    }

    /// Services every link (session timers, events into the coordinator) and
    /// the coordinator's timeouts at `now`.
    pub fn poll(&mut self, now: u64) {
        for i in 0..self.links.len() {
            let Some(link) = self.links.get_mut(i) else {
                continue;
            };
            link.handle_timeout(now);
            let agent = link.agent();
            while let Some(ev) = self.links.get_mut(i).and_then(|l| l.poll_event(now)) {
                match ev {
                    LinkEvent::Input(input) => {
                        if let Input::State(s) = input {
                            self.out.push_back(Queued::Out(Output::Link {
                                agent,
                                note: LinkNote::State(s),
                            }));
                        }
                        self.handle_input(now, agent, input);
                    }
                    LinkEvent::Note(note) => self
                        .out
                        .push_back(Queued::Out(Output::Link { agent, note })),
                }
            }
        }
        if self.coord.is_planning() {
            self.timeout_held = true;
        } else {
            self.coord.handle_timeout(now);
            self.pull();
        }
    }

    // ----- outputs -----------------------------------------------------------

    /// The next effect, in order. Messages move to their links here, so a
    /// [`Output::Journal`] must be performed before polling again.
    pub fn poll_output(&mut self) -> Option<Output> {
        let q = self.out.pop_front()?;
        Some(match q {
            Queued::Out(o) => o,
            Queued::Send { agent, message } => {
                if let Some(link) = self.links.iter_mut().find(|l| l.agent() == agent)
                    && let Err(why) = link.enqueue(message.clone())
                {
                    self.out.push_front(Queued::Out(Output::Link {
                        agent,
                        note: LinkNote::Dropped {
                            tag: message.tag(),
                            why,
                        },
                    }));
                }
                Output::Sent { agent, message }
            }
        })
    }

    /// The next frame for `agent`'s transport.
    pub fn poll_transmit(
        &mut self,
        now: u64,
        agent: AgentId,
        buf: &mut [u8],
    ) -> Option<(usize, FrameKind)> {
        self.link_mut(agent).ok()?.poll_transmit(now, buf)
    }

    /// The next time [`Self::poll`] must be called, if any.
    pub fn poll_timeout(&self) -> Option<u64> {
        let links = self.links.iter().filter_map(|l| l.poll_timeout()).min();
        let coord = if self.coord.is_planning() {
            None
        } else {
            self.coord.poll_timeout()
        };
        match (links, coord) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    // ----- internals -----------------------------------------------------------

    fn deliver(&mut self, now: u64, agent: AgentId, input: Input) {
        let r = match input {
            Input::Hello(h) => self.coord.handle_hello(now, agent, h),
            Input::Result(r) => self.coord.handle_result(now, agent, r).map(|_| ()),
            Input::Telemetry(t) => self.coord.handle_telemetry(agent, t),
            Input::State(s) => self
                .coord
                .handle_link_state(now, agent, LinkStatus::from(s)),
        };
        if let Err(error) = r {
            self.out
                .push_back(Queued::Out(Output::Refused { agent, error }));
        }
        self.pull();
    }

    /// Delivers the inputs held while a plan was out, until the next plan.
    fn release(&mut self, now: u64) {
        while !self.coord.is_planning() {
            let Some((agent, input)) = self.held.pop_front() else {
                break;
            };
            self.deliver(now, agent, input);
        }
        if self.timeout_held && !self.coord.is_planning() {
            self.timeout_held = false;
            self.coord.handle_timeout(now);
            self.pull();
        }
    }

    /// Moves the coordinator's actions into the output queue, in order.
    fn pull(&mut self) {
        while let Some(a) = self.coord.poll_action() {
            self.out.push_back(match a {
                Action::Journal(r) => Queued::Out(Output::Journal(r)),
                Action::Plan(job) => Queued::Out(Output::Plan(job)),
                Action::Send { agent, message } => Queued::Send { agent, message },
                Action::Replanned { epoch, plan } => Queued::Out(Output::Replanned { epoch, plan }),
                Action::MissionStatus(e) => Queued::Out(Output::Mission(e)),
                Action::MissionComplete { summary } => Queued::Out(Output::Complete(summary)),
            });
        }
    }
}

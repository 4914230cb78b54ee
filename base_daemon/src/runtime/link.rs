//! One agent's link: the `--link` syntax, its key file, and the tokio task
//! that drives a `shared_msgs` session over a transport — bytes in and out,
//! messages from the coordinator in, agent messages and link states out, and
//! clear warnings when frames fail authentication or come from the wrong id.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use shared_msgs::frame::{LinkKey, RejectReason};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::session::{Event, LinkState, SendError, Session, SessionConfig};
use shared_msgs::{AgentId, Hello, MacroResult, Message, Telemetry};
use tokio::sync::mpsc;

use super::transport::{Transport, TransportSpec};

/// Reliable window of each link session.
pub const WINDOW: usize = 8;
/// Default serial baud rate when a `--link` gives none.
pub const DEFAULT_BAUD: u32 = 115_200;
/// Least time between two warnings of the same kind on one link.
pub const WARN_INTERVAL: Duration = Duration::from_secs(5);

/// A parsed `--link AGENT=TRANSPORT`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LinkSpec {
    pub agent: String,
    pub transport: TransportSpec,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "--link `{spec}`: {why} (expected AGENT=serial:DEVICE[@BAUD] or AGENT=udp:BIND_ADDR:PORT[,PEER_ADDR:PORT])"
)]
pub struct LinkSpecError {
    pub spec: String,
    pub why: String,
}

impl std::str::FromStr for LinkSpec {
    type Err = LinkSpecError;
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let err = |why: &str| LinkSpecError {
            spec: spec.to_string(),
            why: why.to_string(),
        };
        let (agent, rest) = spec.split_once('=').ok_or_else(|| err("no `=`"))?;
        if agent.is_empty() {
            return Err(err("empty agent id"));
        }
        let transport = if let Some(dev) = rest.strip_prefix("serial:") {
            let (path, baud) = match dev.rsplit_once('@') {
                Some((p, b)) => (
                    p,
                    b.parse::<u32>()
                        .ok()
                        .filter(|b| *b > 0)
                        .ok_or_else(|| err(&format!("bad baud rate `{b}`")))?,
                ),
                None => (dev, DEFAULT_BAUD),
            };
            if path.is_empty() {
                return Err(err("empty serial device path"));
            }
            TransportSpec::Serial {
                path: PathBuf::from(path),
                baud,
            }
        } else if let Some(addrs) = rest.strip_prefix("udp:") {
            let (bind, peer) = match addrs.split_once(',') {
                Some((b, p)) => (b, Some(p)),
                None => (addrs, None),
            };
            let bind = bind
                .parse()
                .map_err(|_| err(&format!("bad UDP bind address `{bind}`")))?;
            let peer = peer
                .map(|p| {
                    p.parse()
                        .map_err(|_| err(&format!("bad UDP peer address `{p}`")))
                })
                .transpose()?;
            TransportSpec::Udp { bind, peer }
        } else {
            return Err(err("unknown transport"));
        };
        Ok(LinkSpec {
            agent: agent.to_string(),
            transport,
        })
    }
}

/// An agent's key file that cannot be used (the inner error names the file
/// and never includes key material).
#[derive(Debug, thiserror::Error)]
#[error("agent `{agent}`: {source}")]
pub struct KeyFileError {
    pub agent: String,
    #[source]
    pub source: shared_msgs::keyfile::KeyFileError,
}

/// Reads `DIR/<agent>.key` with the loader every program shares
/// (`shared_msgs::keyfile`: 64 hex digits or 32 raw bytes, owner-only file).
pub fn load_key(dir: &Path, agent: &str) -> Result<LinkKey, KeyFileError> {
    shared_msgs::keyfile::load(&dir.join(format!("{agent}.key"))).map_err(|source| KeyFileError {
        agent: agent.to_string(),
        source,
    })
}

/// What a link task reports to the coordinator task.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum LinkEvent {
    Hello(Hello),
    Result(MacroResult),
    Telemetry(Telemetry),
    State(LinkState),
    /// The agent rebooted (a new session id): it will say Hello again.
    Restarted(u32),
}

/// One report from a link task.
#[derive(Clone, Debug, PartialEq)]
pub struct FromLink {
    pub agent: AgentId,
    pub event: LinkEvent,
}

/// What the coordinator task holds of a running link.
pub struct LinkHandle {
    pub agent: AgentId,
    pub name: String,
    pub tx: mpsc::UnboundedSender<Message>,
    /// Reliable messages not yet acknowledged (queued here or in the session).
    pub pending: Arc<AtomicUsize>,
}

/// Everything a link task needs.
pub struct LinkTask {
    pub agent: AgentId,
    pub name: String,
    pub key: LinkKey,
    /// The base's boot counter (a diagnostic hint in the handshake).
    pub boot: u32,
    /// Fresh OS randomness for this link's handshake nonces.
    pub entropy: [u8; 32],
    pub transport: Transport,
    pub events: mpsc::Sender<FromLink>,
    pub messages: mpsc::UnboundedReceiver<Message>,
    pub pending: Arc<AtomicUsize>,
}

/// Rate-limited warnings for one rejection counter.
struct RejectWatch {
    reason: RejectReason,
    seen: u32,
    last_warn: Option<Instant>,
}

impl RejectWatch {
    fn new(reason: RejectReason) -> Self {
        RejectWatch {
            reason,
            seen: 0,
            last_warn: None,
        }
    }
    /// True when the counter grew and no warning was given recently.
    fn check(&mut self, count: u32) -> bool {
        if count <= self.seen {
            return false;
        }
        self.seen = count;
        let due = self.last_warn.is_none_or(|t| t.elapsed() >= WARN_INTERVAL);
        if due {
            self.last_warn = Some(Instant::now());
        }
        due
    }
}

impl LinkTask {
    /// Runs until the coordinator drops its sender.
    pub async fn run(self) {
        let LinkTask {
            agent,
            name,
            key,
            boot,
            entropy,
            mut transport,
            events,
            mut messages,
            pending,
        } = self;
        let epoch = Instant::now();
        let now = move || u64::try_from(epoch.elapsed().as_millis()).unwrap_or(u64::MAX);
        let mut session: Session<WINDOW> = Session::new(
            SessionConfig {
                boot_hint: boot,
                ..SessionConfig::new(AgentId::BASE, agent)
            },
            key,
            entropy,
            now(),
        );
        let mut backlog: VecDeque<Message> = VecDeque::new();
        let mut frame = [0u8; MAX_WIRE_FRAME];
        let mut auth = RejectWatch::new(RejectReason::Auth);
        let mut misaddressed = RejectWatch::new(RejectReason::Misaddressed);
        let mut stale = RejectWatch::new(RejectReason::StaleSession);
        loop {
            // Queue what fits the reliable window; the rest waits here, in order.
            while let Some(m) = backlog.front() {
                match session.send(now(), m.clone()) {
                    Ok(()) => {}
                    Err(SendError::Full) => break,
                    Err(e) => tracing::error!(agent = %name, error = %e, "message dropped"),
                }
                backlog.pop_front();
            }
            while let Some((n, kind)) = session.poll_transmit_kind(now(), &mut frame) {
                let Some(bytes) = frame.get(..n) else { break };
                if let Err(e) = transport.send(bytes, kind).await {
                    tracing::debug!(agent = %name, error = %e, "send failed");
                }
            }
            while let Some(ev) = session.poll_event() {
                let event = match ev {
                    Event::Message(Message::Hello(h)) => LinkEvent::Hello(h),
                    Event::Message(Message::MacroResult(r)) => LinkEvent::Result(r),
                    Event::Message(other) => {
                        tracing::warn!(agent = %name, tag = ?other.tag(), "unexpected message from the agent ignored");
                        continue;
                    }
                    Event::Telemetry(t) => LinkEvent::Telemetry(t),
                    Event::LinkState(s) => LinkEvent::State(s),
                    Event::PeerRestarted { session } => LinkEvent::Restarted(session),
                    Event::PeerHeartbeat(_) => continue,
                };
                if events.send(FromLink { agent, event }).await.is_err() {
                    return;
                }
            }
            let stats = session.stats();
            if auth.check(stats.rejects.get(auth.reason)) {
                tracing::error!(
                    agent = %name,
                    rejected = auth.seen,
                    "frames from {name} fail authentication: wrong key?"
                );
            }
            if misaddressed.check(stats.rejects.get(misaddressed.reason)) {
                tracing::error!(
                    agent = %name,
                    rejected = misaddressed.seen,
                    "frames on the {name} link are addressed from another agent id (expected agent {agent}): wrong --link?"
                );
            }
            if stale.check(stats.rejects.get(stale.reason)) {
                tracing::warn!(agent = %name, "frames from an older session of {name} refused");
            }
            pending.store(
                backlog.len() + session.pending_reliable(),
                Ordering::Relaxed,
            );

            let deadline = session
                .poll_timeout()
                .map(|t| super::deadline_instant(t, now()));
            tokio::select! {
                r = transport.recv() => match r {
                    Ok(bytes) => {
                        if transport.is_datagram() {
                            session.handle_datagram(now(), &bytes);
                        } else {
                            session.handle_bytes(now(), &bytes);
                        }
                        transport.accepted(session.received());
                    }
                    Err(e) => {
                        tracing::error!(agent = %name, error = %e, "link transport failed");
                        tokio::time::sleep(Duration::from_millis(200)).await;
                    }
                },
                m = messages.recv() => match m {
                    Some(Message::Interrupt(i)) => backlog.push_front(Message::Interrupt(i)),
                    Some(m) => backlog.push_back(m),
                    None => return,
                },
                () = sleep_until_opt(deadline) => session.handle_timeout(now()),
            }
        }
    }
}

async fn sleep_until_opt(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

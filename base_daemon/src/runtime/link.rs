//! One agent's link as IO: the `--link` syntax, its key file, and the tokio
//! task that moves bytes between a transport and the station task. The
//! session itself lives in the station (`base_core::station::BaseLink`): this
//! task only reads and writes.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use shared_msgs::AgentId;
use shared_msgs::frame::LinkKey;
use shared_msgs::session::{FrameKind, Received};
use tokio::sync::mpsc;

use super::transport::{Transport, TransportSpec};

/// Default serial baud rate when a `--link` gives none.
pub const DEFAULT_BAUD: u32 = 115_200;
/// Frames queued from the station task to one link task; when full a frame is
/// dropped (the session retransmits what matters).
pub const LINK_TX_QUEUE: usize = 64;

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
pub struct AgentKeyError {
    pub agent: String,
    #[source]
    pub source: shared_msgs::keyfile::KeyFileError,
}

/// Reads `DIR/<agent>.key` with the loader every program shares
/// (`shared_msgs::keyfile`: 64 hex digits or 32 raw bytes, owner-only file).
pub fn load_key(dir: &Path, agent: &str) -> Result<LinkKey, AgentKeyError> {
    shared_msgs::keyfile::load(&dir.join(format!("{agent}.key"))).map_err(|source| AgentKeyError {
        agent: agent.to_string(),
        source,
    })
}

/// Bytes a link task read, for the station task.
#[derive(Clone, Debug, PartialEq)]
pub struct FromLink {
    pub agent: AgentId,
    pub bytes: Vec<u8>,
    /// One datagram of whole frames (UDP), not a piece of a stream.
    pub datagram: bool,
    /// The datagram's source (UDP).
    pub from: Option<SocketAddr>,
}

/// What the station task asks of a link task, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum ToLink {
    /// What the session accepted of a datagram from `from` (UDP roaming).
    Accepted {
        from: SocketAddr,
        received: Received,
    },
    Frame {
        bytes: Vec<u8>,
        kind: FrameKind,
    },
}

/// One link's IO task.
pub struct LinkIo {
    pub agent: AgentId,
    pub name: String,
    pub transport: Transport,
    pub inbound: mpsc::Sender<FromLink>,
    pub outbound: mpsc::Receiver<ToLink>,
}

impl LinkIo {
    /// Runs until the station task drops its sender or its receiver.
    pub async fn run(self) {
        let LinkIo {
            agent,
            name,
            mut transport,
            inbound,
            mut outbound,
        } = self;
        loop {
            tokio::select! {
                r = transport.recv() => match r {
                    Ok((bytes, from)) => {
                        if bytes.is_empty() {
                            continue;
                        }
                        let datagram = transport.is_datagram();
                        if inbound.send(FromLink { agent, bytes, datagram, from }).await.is_err() {
                            return;
                        }
                    }
                    Err(e) => {
                        tracing::error!(agent = %name, error = %e, "link transport failed");
                        tokio::time::sleep(Duration::from_millis(200)).await;
                    }
                },
                m = outbound.recv() => match m {
                    Some(ToLink::Accepted { from, received }) => transport.accepted(from, received),
                    Some(ToLink::Frame { bytes, kind }) => {
                        if let Err(e) = transport.send(&bytes, kind).await {
                            tracing::debug!(agent = %name, error = %e, "send failed");
                        }
                    }
                    None => return,
                },
            }
        }
    }
}

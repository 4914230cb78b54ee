//! Byte transports under a link session: a serial port (a blocking reader and
//! a blocking writer thread bridged to tokio channels) and a UDP socket (tokio).
//! Both carry whole COBS frames; the session splits the byte stream at 0x00.
//!
//! UDP peers roam as in QUIC and WireGuard: without a pinned `,PEER`, the
//! address frames go to changes only when a datagram carried a frame
//! authenticated under the live session ([`Transport::accepted`]); a
//! handshake answer goes to the source of the handshake message it answers.
//! Junk or replayed datagrams from elsewhere never redirect the link.

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use shared_msgs::session::{FrameKind, Received};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

/// Read timeout of the serial reader thread (how often it checks for shutdown).
pub const SERIAL_READ_TIMEOUT: Duration = Duration::from_millis(50);
/// Datagrams / serial chunks queued toward the link task.
pub const RX_QUEUE: usize = 256;
/// Frames queued toward the serial writer thread. Beyond this the radio is
/// not keeping up: a new frame is dropped (the session retransmits reliable
/// data; telemetry and heartbeats are superseded anyway).
pub const TX_QUEUE: usize = 64;
/// Largest UDP datagram read.
pub const MAX_DATAGRAM: usize = 2048;

/// Where a link's bytes go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TransportSpec {
    /// A serial device (or pseudo-terminal) at a baud rate.
    Serial { path: PathBuf, baud: u32 },
    /// A UDP socket bound to `bind`; it answers `peer` if given (pinned),
    /// otherwise the source of the latest datagram that carried an
    /// authenticated frame of the live session (roaming).
    Udp {
        bind: SocketAddr,
        peer: Option<SocketAddr>,
    },
}

impl std::fmt::Display for TransportSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransportSpec::Serial { path, baud } => write!(f, "serial:{}@{baud}", path.display()),
            TransportSpec::Udp { bind, peer: None } => write!(f, "udp:{bind}"),
            TransportSpec::Udp {
                bind,
                peer: Some(p),
            } => write!(f, "udp:{bind},{p}"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("serial device {path} cannot be opened: {source}")]
    SerialOpen {
        path: PathBuf,
        source: serialport::Error,
    },
    #[error("UDP socket {bind} cannot be bound: {source}")]
    UdpBind {
        bind: SocketAddr,
        source: std::io::Error,
    },
    #[error("transport failed: {0}")]
    Io(#[from] std::io::Error),
}

/// An open transport.
pub enum Transport {
    Serial {
        rx: mpsc::Receiver<std::io::Result<Vec<u8>>>,
        tx: mpsc::Sender<Vec<u8>>,
    },
    Udp {
        socket: UdpSocket,
        /// Where frames of the live session go.
        peer: Option<SocketAddr>,
        fixed_peer: bool,
        /// Where handshake answers go: the source of the latest authentic handshake message.
        handshake_peer: Option<SocketAddr>,
        buf: Vec<u8>,
    },
}

impl Transport {
    /// Opens the device or socket; errors name it.
    pub async fn open(spec: &TransportSpec) -> Result<Transport, TransportError> {
        match spec {
            TransportSpec::Serial { path, baud } => open_serial(path, *baud),
            TransportSpec::Udp { bind, peer } => {
                let socket =
                    UdpSocket::bind(bind)
                        .await
                        .map_err(|source| TransportError::UdpBind {
                            bind: *bind,
                            source,
                        })?;
                Ok(Transport::Udp {
                    socket,
                    peer: *peer,
                    fixed_peer: peer.is_some(),
                    handshake_peer: None,
                    buf: vec![0; MAX_DATAGRAM],
                })
            }
        }
    }

    /// Where a UDP transport is bound (the port the OS chose for a `:0` bind);
    /// `None` for a serial device.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match self {
            Transport::Serial { .. } => None,
            Transport::Udp { socket, .. } => socket.local_addr().ok(),
        }
    }

    /// The next chunk of received bytes, and its source (UDP). Cancel-safe.
    pub async fn recv(&mut self) -> std::io::Result<(Vec<u8>, Option<SocketAddr>)> {
        match self {
            Transport::Serial { rx, .. } => match rx.recv().await {
                Some(r) => r.map(|b| (b, None)),
                None => Err(std::io::Error::new(
                    std::io::ErrorKind::BrokenPipe,
                    "serial reader thread ended",
                )),
            },
            Transport::Udp {
                socket,
                fixed_peer,
                buf,
                peer,
                ..
            } => {
                let (n, from) = socket.recv_from(buf).await?;
                // A pinned peer's link takes datagrams from that address only.
                if *fixed_peer && Some(from) != *peer {
                    return Ok((Vec::new(), None));
                }
                Ok((
                    buf.get(..n).map(<[u8]>::to_vec).unwrap_or_default(),
                    Some(from),
                ))
            }
        }
    }

    /// What the session accepted from a datagram `recv` returned from `from`:
    /// an authenticated live frame moves the peer address there (unless
    /// pinned), an authentic handshake message makes it the target of the answer.
    pub fn accepted(&mut self, from: SocketAddr, received: Received) {
        if let Transport::Udp {
            peer,
            fixed_peer,
            handshake_peer,
            ..
        } = self
        {
            if received.live > 0 && !*fixed_peer && *peer != Some(from) {
                if peer.is_some() {
                    tracing::info!(from = %from, "UDP peer moved (authenticated)");
                }
                *peer = Some(from);
            }
            if received.handshake > 0 {
                *handshake_peer = Some(from);
            }
        }
    }

    /// Whether each received chunk is one datagram of whole frames (UDP).
    pub fn is_datagram(&self) -> bool {
        matches!(self, Transport::Udp { .. })
    }

    /// The address frames of the live session go to (UDP), if known.
    pub fn peer(&self) -> Option<SocketAddr> {
        match self {
            Transport::Udp { peer, .. } => *peer,
            Transport::Serial { .. } => None,
        }
    }

    /// Sends one frame (dropped while a UDP link has no address for it yet).
    pub async fn send(&mut self, frame: &[u8], kind: FrameKind) -> std::io::Result<()> {
        match self {
            Transport::Serial { tx, .. } => match tx.try_send(frame.to_vec()) {
                Ok(()) => Ok(()),
                Err(mpsc::error::TrySendError::Full(_)) => {
                    tracing::debug!("serial writer behind: frame dropped");
                    Ok(())
                }
                Err(mpsc::error::TrySendError::Closed(_)) => Err(std::io::Error::new(
                    std::io::ErrorKind::BrokenPipe,
                    "serial writer thread ended",
                )),
            },
            Transport::Udp {
                socket,
                peer,
                fixed_peer,
                handshake_peer,
                ..
            } => {
                let to = match kind {
                    FrameKind::Data => *peer,
                    FrameKind::Handshake if *fixed_peer => *peer,
                    FrameKind::Handshake => handshake_peer.or(*peer),
                };
                match to {
                    Some(p) => socket.send_to(frame, p).await.map(|_| ()),
                    None => Ok(()),
                }
            }
        }
    }
}

fn open_serial(path: &std::path::Path, baud: u32) -> Result<Transport, TransportError> {
    let open_err = |source| TransportError::SerialOpen {
        path: path.to_path_buf(),
        source,
    };
    let path_str = path.to_string_lossy().into_owned();
    let port = serialport::new(path_str, baud)
        .timeout(SERIAL_READ_TIMEOUT)
        .open_native()
        .map_err(open_err)?;
    let mut writer = port.try_clone_native().map_err(open_err)?;
    let mut reader = port;
    let (rx_tx, rx) = mpsc::channel::<std::io::Result<Vec<u8>>>(RX_QUEUE);
    let (tx, mut tx_rx) = mpsc::channel::<Vec<u8>>(TX_QUEUE);
    let name = path.display().to_string();
    std::thread::Builder::new()
        .name(format!("serial-rx {name}"))
        .spawn(move || {
            let mut buf = [0u8; 512];
            let mut failing = false;
            loop {
                if rx_tx.is_closed() {
                    return;
                }
                match reader.read(&mut buf) {
                    Ok(0) => {}
                    Ok(n) => {
                        failing = false;
                        if rx_tx.blocking_send(Ok(buf[..n].to_vec())).is_err() {
                            return;
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => {
                        // A hung-up pty or an unplugged adapter: say so once, keep trying.
                        if !failing {
                            tracing::warn!(device = %name, error = %e, "serial read failed; retrying");
                            failing = true;
                        }
                        std::thread::sleep(Duration::from_millis(200));
                    }
                }
            }
        })
        .map_err(TransportError::Io)?;
    let name = path.display().to_string();
    std::thread::Builder::new()
        .name(format!("serial-tx {name}"))
        .spawn(move || {
            let mut failing = false;
            while let Some(frame) = tx_rx.blocking_recv() {
                match writer.write_all(&frame).and_then(|()| writer.flush()) {
                    Ok(()) => failing = false,
                    Err(e) => {
                        if !failing {
                            tracing::warn!(device = %name, error = %e, "serial write failed");
                            failing = true;
                        }
                    }
                }
            }
        })
        .map_err(TransportError::Io)?;
    Ok(Transport::Serial { rx, tx })
}

//! Byte transports under a link session: a serial port (a blocking reader and
//! a blocking writer thread bridged to tokio channels) and a UDP socket (tokio).
//! Both carry whole COBS frames; the session splits the byte stream at 0x00.

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::mpsc;

/// Read timeout of the serial reader thread (how often it checks for shutdown).
pub const SERIAL_READ_TIMEOUT: Duration = Duration::from_millis(50);
/// Datagrams / serial chunks queued toward the link task.
pub const RX_QUEUE: usize = 256;
/// Largest UDP datagram read.
pub const MAX_DATAGRAM: usize = 2048;

/// Where a link's bytes go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TransportSpec {
    /// A serial device (or pseudo-terminal) at a baud rate.
    Serial { path: PathBuf, baud: u32 },
    /// A UDP socket bound to `bind`; it answers `peer` if given, otherwise the
    /// source of the latest datagram (the agent's radio).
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
        tx: mpsc::UnboundedSender<Vec<u8>>,
    },
    Udp {
        socket: UdpSocket,
        peer: Option<SocketAddr>,
        fixed_peer: bool,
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
                    buf: vec![0; MAX_DATAGRAM],
                })
            }
        }
    }

    /// The next chunk of received bytes. Cancel-safe.
    pub async fn recv(&mut self) -> std::io::Result<Vec<u8>> {
        match self {
            Transport::Serial { rx, .. } => match rx.recv().await {
                Some(r) => r,
                None => Err(std::io::Error::new(
                    std::io::ErrorKind::BrokenPipe,
                    "serial reader thread ended",
                )),
            },
            Transport::Udp {
                socket,
                peer,
                fixed_peer,
                buf,
            } => {
                let (n, from) = socket.recv_from(buf).await?;
                if !*fixed_peer {
                    *peer = Some(from);
                }
                Ok(buf.get(..n).map(<[u8]>::to_vec).unwrap_or_default())
            }
        }
    }

    /// Sends one frame (dropped while a UDP link has no peer yet).
    pub async fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        match self {
            Transport::Serial { tx, .. } => tx.send(frame.to_vec()).map_err(|_| {
                std::io::Error::new(std::io::ErrorKind::BrokenPipe, "serial writer thread ended")
            }),
            Transport::Udp { socket, peer, .. } => match peer {
                Some(p) => socket.send_to(frame, *p).await.map(|_| ()),
                None => Ok(()),
            },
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
    let (tx, mut tx_rx) = mpsc::unbounded_channel::<Vec<u8>>();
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

//! The radio link of the onboard program: a serial port (`serial:/dev/ttyX@115200`,
//! the `serialport` crate) or UDP (`udp:HOST:PORT`, one frame per datagram). Reads
//! never block for long, so the main loop keeps its rate.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

/// Serial read timeout: how long one read may wait for a byte.
const SERIAL_READ_TIMEOUT: Duration = Duration::from_millis(2);

/// Where the link is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkSpec {
    Serial { path: String, baud: u32 },
    Udp { peer: String },
}

/// A `--link` argument that does not parse.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("bad --link `{spec}`: {problem} (expected serial:/dev/ttyX@BAUD or udp:HOST:PORT)")]
    Spec { spec: String, problem: &'static str },
    #[error("serial port {path}: cannot open it at {baud} baud: {source}")]
    SerialOpen {
        path: String,
        baud: u32,
        source: serialport::Error,
    },
    #[error("udp link to {peer}: {source}")]
    Udp { peer: String, source: io::Error },
    #[error("link {name}: {source}")]
    Io { name: String, source: io::Error },
}

impl LinkSpec {
    /// Parses `serial:PATH@BAUD` or `udp:HOST:PORT`.
    pub fn parse(spec: &str) -> Result<LinkSpec, LinkError> {
        let bad = |problem| LinkError::Spec {
            spec: spec.to_string(),
            problem,
        };
        if let Some(rest) = spec.strip_prefix("serial:") {
            let (path, baud) = parse_serial_port(rest).map_err(bad)?;
            Ok(LinkSpec::Serial {
                path: path.to_string(),
                baud,
            })
        } else if let Some(peer) = spec.strip_prefix("udp:") {
            if !peer.contains(':') {
                return Err(bad("missing :PORT"));
            }
            Ok(LinkSpec::Udp {
                peer: peer.to_string(),
            })
        } else {
            Err(bad("unknown link kind"))
        }
    }
}

enum Inner {
    Serial(Box<dyn serialport::SerialPort>),
    Udp { socket: UdpSocket, peer: SocketAddr },
}

/// An open link.
pub struct HostLink {
    inner: Inner,
    name: String,
}

impl HostLink {
    /// Opens the link; UDP binds `bind` (default: any port on all interfaces).
    pub fn open(spec: &LinkSpec, bind: Option<&str>) -> Result<HostLink, LinkError> {
        match spec {
            LinkSpec::Serial { path, baud } => {
                let port = serialport::new(path, *baud)
                    .timeout(SERIAL_READ_TIMEOUT)
                    .open()
                    .map_err(|source| LinkError::SerialOpen {
                        path: path.clone(),
                        baud: *baud,
                        source,
                    })?;
                Ok(HostLink {
                    inner: Inner::Serial(port),
                    name: path.clone(),
                })
            }
            LinkSpec::Udp { peer } => {
                let udp_err = |source| LinkError::Udp {
                    peer: peer.clone(),
                    source,
                };
                let peer_addr =
                    peer.to_socket_addrs()
                        .map_err(udp_err)?
                        .next()
                        .ok_or_else(|| {
                            udp_err(io::Error::new(
                                io::ErrorKind::InvalidInput,
                                "address resolves to nothing",
                            ))
                        })?;
                let local = bind.unwrap_or(if peer_addr.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                });
                let socket = UdpSocket::bind(local).map_err(|source| LinkError::Udp {
                    peer: format!("{peer} (binding {local})"),
                    source,
                })?;
                socket.set_nonblocking(true).map_err(udp_err)?;
                // Only the base's address may reach the session: the kernel drops
                // datagrams from anyone else before they are read.
                socket.connect(peer_addr).map_err(udp_err)?;
                Ok(HostLink {
                    inner: Inner::Udp {
                        socket,
                        peer: peer_addr,
                    },
                    name: format!("udp:{peer}"),
                })
            }
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Reads what has arrived (0 when nothing did), without blocking for long.
    pub fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let r = match &mut self.inner {
            Inner::Serial(port) => port.read(buf),
            Inner::Udp { socket, .. } => socket.recv(buf),
        };
        match r {
            Ok(n) => Ok(n),
            Err(e) if super::no_data_yet(&e) => Ok(0),
            // A UDP peer that is not listening yet shows up as a refused connection.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(0),
            Err(source) => Err(LinkError::Io {
                name: self.name.clone(),
                source,
            }),
        }
    }

    /// Sends one frame.
    pub fn write_frame(&mut self, frame: &[u8]) -> Result<(), LinkError> {
        let r = match &mut self.inner {
            Inner::Serial(port) => port.write_all(frame).and_then(|()| port.flush()),
            Inner::Udp { socket, peer } => socket.send_to(frame, *peer).map(|_| ()),
        };
        match r {
            Ok(()) => Ok(()),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::ConnectionRefused
                ) =>
            {
                // A frame the radio could not take is lost like a radio loss: the
                // session retransmits reliable traffic.
                Ok(())
            }
            Err(source) => Err(LinkError::Io {
                name: self.name.clone(),
                source,
            }),
        }
    }
}

/// The `PATH@BAUD` part of a `serial:PATH@BAUD` argument (`--link` and `--gps`),
/// or what is wrong with it.
pub(crate) fn parse_serial_port(rest: &str) -> Result<(&str, u32), &'static str> {
    let (path, baud) = rest.rsplit_once('@').ok_or("missing @BAUD")?;
    if path.is_empty() {
        return Err("empty serial port path");
    }
    let baud: u32 = baud.parse().map_err(|_| "baud rate is not a number")?;
    if baud == 0 {
        return Err("baud rate must be positive");
    }
    Ok((path, baud))
}

//! A scripted agent speaking the real wire protocol (a `shared_msgs` session)
//! over a serial port — in tests, the master side of a pseudo-terminal whose
//! slave the daemon opens. It "executes" macro-actions with `exec::execute`
//! under a weather, taking `time_scale` real ms per virtual ms, honours
//! interrupts with the paper's rule, deduplicates commands by id (answering a
//! re-sent finished command with its stored result), keeps its last result
//! pending until the base accepts it, and says Hello (with its state) at start
//! and whenever the base's session changes (a daemon restart).

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use base_core::graph::Graph;
use serialport::{SerialPort, TTYPort};
use shared_msgs::frame::LinkKey;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::{Event, LINK_WINDOW, Session, SessionConfig};
use shared_msgs::{
    AgentId, AgentState, CommandId, ControlKind, Failure, FailureReason, Hello, MacroAction,
    MacroResult, Message, NodeId, Outcome, VehicleClass, Welcome,
};

use super::exec::{Weather, execute};

/// What the agent is and how it behaves.
#[derive(Clone)]
pub struct AgentScript {
    pub id: AgentId,
    /// The link key's bytes (a script is cloned; a `LinkKey` is not).
    pub key: [u8; 32],
    pub speed_mps: f64,
    pub start: NodeId,
    pub graph: Graph,
    pub weather: Weather,
    /// Real milliseconds per virtual millisecond.
    pub time_scale: f64,
    pub boot: u32,
    /// Protocol version put in the Hello (tests of the version check change it).
    pub protocol_version: u16,
}

/// What the agent did, for assertions.
#[derive(Clone, Debug, Default)]
pub struct AgentLog {
    /// Commands started, in order (a repeat would be a duplicate execution).
    pub executed: Vec<CommandId>,
    pub results: Vec<MacroResult>,
    pub welcomes: Vec<Welcome>,
    pub hellos_sent: u32,
    pub interrupts: u32,
    pub node: NodeId,
}

struct Running {
    action: MacroAction,
    started: Instant,
    interrupt_at: Option<u64>,
}

pub struct AgentThread {
    pub log: Arc<Mutex<AgentLog>>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl AgentThread {
    pub fn stop(mut self) -> AgentLog {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        self.log.lock().unwrap().clone()
    }
    pub fn snapshot(&self) -> AgentLog {
        self.log.lock().unwrap().clone()
    }
}

impl Drop for AgentThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A serial port (or anything that reads with a short timeout and writes frames).
pub trait Port: Read + Write + Send + 'static {}
impl<T: Read + Write + Send + 'static> Port for T {}

/// A pty master with a short read timeout.
pub fn pty_port(mut port: TTYPort) -> TTYPort {
    port.set_timeout(Duration::from_millis(5)).unwrap();
    port
}

pub fn spawn(script: AgentScript, port: impl Port) -> AgentThread {
    let log = Arc::new(Mutex::new(AgentLog {
        node: script.start,
        ..AgentLog::default()
    }));
    let stop = Arc::new(AtomicBool::new(false));
    let (l, s) = (log.clone(), stop.clone());
    let handle = std::thread::spawn(move || run(script, port, l, s));
    AgentThread {
        log,
        stop,
        handle: Some(handle),
    }
}

fn run(sc: AgentScript, mut port: impl Port, log: Arc<Mutex<AgentLog>>, stop: Arc<AtomicBool>) {
    let t0 = Instant::now();
    let now = || t0.elapsed().as_millis() as u64;
    let mut session: Session<LINK_WINDOW> = Session::new(
        SessionConfig {
            boot_hint: sc.boot,
            ..SessionConfig::new(sc.id, AgentId::BASE)
        },
        LinkKey::new(sc.key),
        shared_msgs::session::entropy::simulated(u64::from(sc.id.0), 1, sc.boot),
        now(),
    );
    let mut node = sc.start;
    let mut running: Option<Running> = None;
    let mut pending: Option<MacroResult> = None;
    let mut executed: Vec<CommandId> = Vec::new();
    let mut results: Vec<MacroResult> = Vec::new();
    let mut peer = None;
    let mut buf = [0u8; 512];
    let mut frame = [0u8; MAX_WIRE_FRAME];
    let hello = |node: NodeId, executed: &[CommandId], pending: &Option<MacroResult>| Hello {
        protocol_version: sc.protocol_version,
        schema_hash: SCHEMA_HASH,
        agent: sc.id,
        vehicle: VehicleClass::Other,
        boot: sc.boot,
        state: Some(AgentState {
            node,
            last_command: executed.last().copied(),
            pending_result: pending.clone(),
        }),
    };
    while !stop.load(Ordering::SeqCst) {
        match port.read(&mut buf) {
            Ok(n) if n > 0 => session.handle_bytes(now(), &buf[..n]),
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) => {}
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
        if session.poll_timeout().is_some_and(|t| t <= now()) {
            session.handle_timeout(now());
        }
        let mut outbox: Vec<Message> = Vec::new();
        while let Some(ev) = session.poll_event() {
            match ev {
                Event::Message(Message::Welcome(w)) => {
                    if pending.as_ref().map(|p| p.command) == w.result_accepted
                        && w.result_accepted.is_some()
                    {
                        pending = None;
                    }
                    log.lock().unwrap().welcomes.push(w);
                }
                Event::Message(Message::MacroAction(m)) => {
                    if executed.contains(&m.command) {
                        let busy = running
                            .as_ref()
                            .is_some_and(|r| r.action.command == m.command);
                        if !busy && let Some(r) = results.iter().find(|r| r.command == m.command) {
                            outbox.push(Message::MacroResult(r.clone()));
                        }
                    } else {
                        executed.push(m.command);
                        log.lock().unwrap().executed.push(m.command);
                        pending = None;
                        running = Some(Running {
                            action: m,
                            started: Instant::now(),
                            interrupt_at: None,
                        });
                    }
                }
                Event::Message(Message::Interrupt(i)) => {
                    if let Some(r) = &mut running
                        && r.action.command == i.command
                        && r.interrupt_at.is_none()
                    {
                        r.interrupt_at = Some(virtual_ms(r.started, sc.time_scale));
                        log.lock().unwrap().interrupts += 1;
                    }
                }
                Event::Message(Message::Control(c)) if c.kind == ControlKind::Abort => {
                    if let Some(r) = running.take() {
                        let res = MacroResult {
                            command: r.action.command,
                            epoch: r.action.epoch,
                            outcome: Outcome::Failed,
                            final_node: node,
                            observations: heapless::Vec::new(),
                            elapsed_ms: 0,
                            waited_ms: 0,
                            distance_dm: 0,
                            failure: Some(Failure {
                                reason: FailureReason::Aborted,
                                edge: None,
                            }),
                        };
                        results.push(res.clone());
                        outbox.push(Message::MacroResult(res));
                    }
                }
                _ => {}
            }
        }
        // First contact or a restarted base: say Hello with our state.
        if session.session_id() != peer {
            peer = session.session_id();
            outbox.push(Message::Hello(hello(node, &executed, &pending)));
            log.lock().unwrap().hellos_sent += 1;
        }
        if let Some(r) = &running {
            let (res, dur) = execute(
                &sc.graph,
                &sc.weather,
                &r.action,
                sc.speed_mps,
                r.interrupt_at,
            );
            if virtual_ms(r.started, sc.time_scale) >= dur {
                running = None;
                node = res.final_node;
                results.push(res.clone());
                pending = Some(res.clone());
                let mut l = log.lock().unwrap();
                l.results.push(res.clone());
                l.node = node;
                drop(l);
                outbox.push(Message::MacroResult(res));
            }
        }
        for m in outbox {
            let _ = session.send(now(), m);
        }
        while let Some(n) = session.poll_transmit(now(), &mut frame) {
            let _ = port.write_all(&frame[..n]);
        }
    }
}

fn virtual_ms(started: Instant, scale: f64) -> u64 {
    (started.elapsed().as_secs_f64() * 1000.0 / scale) as u64
}

/// An agent's UDP radio: reads with a short timeout, writes to the base.
pub struct UdpPort {
    pub socket: std::net::UdpSocket,
    pub base: std::net::SocketAddr,
}

impl UdpPort {
    pub fn new(base: std::net::SocketAddr) -> UdpPort {
        let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        UdpPort { socket, base }
    }
}

impl Read for UdpPort {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.socket.recv(buf).or_else(|e| match e.kind() {
            std::io::ErrorKind::ConnectionRefused => Ok(0),
            _ => Err(e),
        })
    }
}

impl Write for UdpPort {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = self.socket.send_to(buf, self.base);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

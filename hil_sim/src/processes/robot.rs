//! One simulated robot of a process run: the vehicle and sensor stand-ins the
//! lockstep runner uses, served to a real `agent_fw` over TCP with the simulator
//! sensor protocol (`agent_fw::host::simproto`): each tick the sensor data, then
//! `Tick`; the agent's `Motor` answer drives the vehicle.
//!
//! The physics-and-sensors step is the lockstep runner's ([`crate::hardware`]),
//! measured under the tick's GPS fault; the rest of the hardware fault timeline
//! (motor stalls, reboots) is applied by [`super::faults`], radio faults in the
//! bridge.

use std::io::{ErrorKind, Read};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

use agent_fw::host::simproto::{AgentToSim, FrameDecoder, SimToAgent, encode};
use agent_fw::types::MotorCommand;

use crate::hardware::{Hardware, Measured};
use crate::sensors::gps::GpsFault;
use crate::world::World;

use super::ProcessError;

/// How long to wait for an agent's answer to one tick before giving up.
pub const MOTOR_TIMEOUT: Duration = Duration::from_secs(20);
/// How long an agent may take to connect after it was started.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(30);

/// A robot's sensor connection.
pub struct SensorLink {
    pub agent: String,
    stream: TcpStream,
    decoder: FrameDecoder,
    out: Vec<u8>,
}

/// Moves `hw` one tick and encodes what its sensors measured at `now` (under
/// `gps_fault`), followed by `Tick`, into `out` (the simulator sensor protocol).
pub fn encode_tick(
    hw: &mut Hardware,
    now: u64,
    dt_s: f64,
    world: &World,
    gps_fault: Option<GpsFault>,
    measured: &mut Measured,
    out: &mut Vec<u8>,
) -> Result<(), ProcessError> {
    hw.step(now, dt_s, world, gps_fault, measured);
    let mut put = |m: &SimToAgent| -> Result<(), ProcessError> {
        out.extend_from_slice(&encode(m).map_err(|e| ProcessError::Protocol {
            agent: String::new(),
            why: e.to_string(),
        })?);
        Ok(())
    };
    if !measured.gps.is_empty() {
        put(&SimToAgent::Gps(measured.gps.clone()))?;
    }
    if let (Some(imu), Some(odom)) = (measured.imu, measured.odom) {
        put(&SimToAgent::Imu(imu.into()))?;
        put(&SimToAgent::Odom(odom.into()))?;
    }
    if let Some(scan) = &measured.scan {
        put(&SimToAgent::Scan(scan.into()))?;
    }
    put(&SimToAgent::Tick { now_ms: now })
}

impl SensorLink {
    /// Accepts agent `agent_id`'s connection on `listener` (non-blocking polls, so a
    /// child that died is noticed through `alive`) and checks its Hello.
    pub fn accept(
        listener: &TcpListener,
        agent: &str,
        agent_id: u8,
        mut alive: impl FnMut() -> Result<(), ProcessError>,
    ) -> Result<SensorLink, ProcessError> {
        let io = |e: std::io::Error| ProcessError::Protocol {
            agent: agent.into(),
            why: e.to_string(),
        };
        listener.set_nonblocking(true).map_err(io)?;
        let until = Instant::now() + CONNECT_TIMEOUT;
        let stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    alive()?;
                    if Instant::now() > until {
                        return Err(ProcessError::Protocol {
                            agent: agent.into(),
                            why: format!(
                                "agent_fw did not connect to the simulator within {CONNECT_TIMEOUT:?}"
                            ),
                        });
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(io(e)),
            }
        };
        stream.set_nonblocking(false).map_err(io)?;
        stream.set_nodelay(true).map_err(io)?;
        let mut link = SensorLink {
            agent: agent.into(),
            stream,
            decoder: FrameDecoder::new(),
            out: Vec::new(),
        };
        match link.receive(&mut alive)? {
            AgentToSim::Hello { agent_id: id } if id == agent_id => Ok(link),
            other => Err(ProcessError::Protocol {
                agent: agent.into(),
                why: format!("expected Hello {{ agent_id: {agent_id} }}, got {other:?}"),
            }),
        }
    }

    /// The buffer the next tick's messages are encoded into.
    pub fn outbox(&mut self) -> &mut Vec<u8> {
        self.out.clear();
        &mut self.out
    }

    /// Sends the outbox.
    pub fn flush(&mut self) -> Result<(), ProcessError> {
        use std::io::Write;
        let r = self.stream.write_all(&self.out);
        r.map_err(|e| self.err(format!("sending sensor data: {e}")))
    }

    /// Sends `Shutdown` (best effort).
    pub fn shutdown(&mut self) {
        if let Ok(b) = encode(&SimToAgent::Shutdown) {
            use std::io::Write;
            let _ = self.stream.write_all(&b);
        }
    }

    fn err(&self, why: String) -> ProcessError {
        ProcessError::Protocol {
            agent: self.agent.clone(),
            why,
        }
    }

    /// The agent's next message.
    fn receive(
        &mut self,
        mut alive: impl FnMut() -> Result<(), ProcessError>,
    ) -> Result<AgentToSim, ProcessError> {
        let until = Instant::now() + MOTOR_TIMEOUT;
        let _ = self
            .stream
            .set_read_timeout(Some(Duration::from_millis(50)));
        let mut buf = [0u8; 4096];
        loop {
            match self.decoder.next_message::<AgentToSim>() {
                Ok(Some(m)) => return Ok(m),
                Ok(None) => {}
                Err(e) => return Err(self.err(e.to_string())),
            }
            match self.stream.read(&mut buf) {
                Ok(0) => return Err(self.err("agent_fw closed its simulator connection".into())),
                Ok(n) => self.decoder.push(buf.get(..n).unwrap_or(&[])),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    alive()?;
                    if Instant::now() > until {
                        return Err(self.err(format!("no answer within {MOTOR_TIMEOUT:?}")));
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(self.err(e.to_string())),
            }
        }
    }

    /// The agent's motor command for the tick at `now`.
    pub fn motor(
        &mut self,
        now: u64,
        alive: impl FnMut() -> Result<(), ProcessError>,
    ) -> Result<MotorCommand, ProcessError> {
        match self.receive(alive)? {
            AgentToSim::Motor(m) if m.now_ms == now => Ok(MotorCommand {
                v: m.v,
                omega: m.omega,
            }),
            other => Err(self.err(format!("expected Motor for {now} ms, got {other:?}"))),
        }
    }
}

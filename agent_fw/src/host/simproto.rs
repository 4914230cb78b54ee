//! The simulator sensor protocol (`agent_fw --sensors sim:ADDR`): how a
//! process-in-the-loop simulator (`hil_sim`) serves sensor data and takes motor
//! commands over TCP. The simulator is the server and owns the clock.
//!
//! Framing: every message is `u32 little-endian length ‖ postcard(body)`, the body
//! at most [`MAX_SIM_MESSAGE`] bytes. Bodies are [`SimToAgent`] (server → agent) or
//! [`AgentToSim`] (agent → server); their enum order is the wire contract (append
//! only), and their value types are the plain wire structs below, so the firmware's
//! internal types can change without breaking the simulator.
//!
//! Conversation:
//! 1. The agent connects and sends `AgentToSim::Hello { agent_id }`.
//! 2. For every simulated tick the server sends the sensor data produced since the
//!    previous tick (any of `Gps`, `Imu`, `Odom`, `Scan`; at most one `Imu`, `Odom`
//!    and `Scan` per tick — a later one replaces an earlier one and is counted),
//!    then `Tick { now_ms }`. Simulated time is the agent's `now`.
//! 3. After each `Tick` the agent answers exactly one `AgentToSim::Motor` with the
//!    command to apply from that tick on (lockstep: the server may wait for it).
//! 4. `Shutdown` ends the run: the agent stops its motors, flushes its NV store and exits 0.
//!
//! [`SimSensorClient`] is the agent side; [`encode`] / [`FrameDecoder`] serve both sides.

use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::robot::SensorTick;
use crate::types::{ImuSample, LidarScan, MAX_BEAMS, MotorCommand, OdomSample};

/// Largest message body.
pub const MAX_SIM_MESSAGE: usize = 64 * 1024;
/// Bytes of the length prefix.
pub const LENGTH_PREFIX: usize = 4;

/// IMU sample on the wire (see [`ImuSample`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimImu {
    pub t_ms: u64,
    pub gyro_z: f32,
    pub accel_x: f32,
    pub accel_y: f32,
}

/// Wheel odometry on the wire (see [`OdomSample`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimOdom {
    pub t_ms: u64,
    pub v: f32,
    pub omega: f32,
}

/// A LIDAR scan on the wire (see [`LidarScan`]); at most [`MAX_BEAMS`] ranges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimScan {
    pub t_ms: u64,
    pub angle_min: f32,
    pub angle_increment: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
}

/// A motor command on the wire (see [`MotorCommand`]), for the tick at `now_ms`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimMotor {
    pub now_ms: u64,
    pub v: f32,
    pub omega: f32,
}

/// Simulator → agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SimToAgent {
    /// Simulated time now; the agent steps and answers one `Motor`.
    Tick {
        now_ms: u64,
    },
    /// Raw NMEA bytes from the simulated receiver.
    Gps(Vec<u8>),
    Imu(SimImu),
    Odom(SimOdom),
    Scan(SimScan),
    /// End of run.
    Shutdown,
}

/// Agent → simulator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum AgentToSim {
    /// First message after connecting.
    Hello {
        agent_id: u8,
    },
    Motor(SimMotor),
}

impl From<SimImu> for ImuSample {
    fn from(s: SimImu) -> Self {
        ImuSample {
            t_ms: s.t_ms,
            gyro_z: s.gyro_z,
            accel_x: s.accel_x,
            accel_y: s.accel_y,
        }
    }
}
impl From<ImuSample> for SimImu {
    fn from(s: ImuSample) -> Self {
        SimImu {
            t_ms: s.t_ms,
            gyro_z: s.gyro_z,
            accel_x: s.accel_x,
            accel_y: s.accel_y,
        }
    }
}
impl From<SimOdom> for OdomSample {
    fn from(s: SimOdom) -> Self {
        OdomSample {
            t_ms: s.t_ms,
            v: s.v,
            omega: s.omega,
        }
    }
}
impl From<OdomSample> for SimOdom {
    fn from(s: OdomSample) -> Self {
        SimOdom {
            t_ms: s.t_ms,
            v: s.v,
            omega: s.omega,
        }
    }
}
impl From<&LidarScan> for SimScan {
    fn from(s: &LidarScan) -> Self {
        SimScan {
            t_ms: s.t_ms,
            angle_min: s.angle_min,
            angle_increment: s.angle_increment,
            range_max: s.range_max,
            ranges: s.ranges.iter().copied().collect(),
        }
    }
}

impl SimScan {
    /// The firmware scan; `Err(beams)` when it has more than [`MAX_BEAMS`] ranges.
    pub fn to_scan(&self) -> Result<LidarScan, usize> {
        let ranges = heapless::Vec::from_slice(&self.ranges).map_err(|_| self.ranges.len())?;
        Ok(LidarScan {
            t_ms: self.t_ms,
            angle_min: self.angle_min,
            angle_increment: self.angle_increment,
            range_max: self.range_max,
            ranges,
        })
    }
}

/// A protocol failure.
#[derive(Debug, thiserror::Error)]
pub enum SimProtoError {
    #[error("simulator connection: {0}")]
    Io(#[from] io::Error),
    #[error("simulator message of {len} bytes exceeds {MAX_SIM_MESSAGE}")]
    TooLarge { len: usize },
    #[error("simulator message does not decode: {0}")]
    Decode(postcard::Error),
    #[error("simulator message does not encode: {0}")]
    Encode(postcard::Error),
    #[error("simulator scan has {beams} beams, the firmware takes at most {MAX_BEAMS}")]
    TooManyBeams { beams: usize },
    #[error("the simulator closed the connection")]
    Closed,
}

/// One framed message: length prefix and postcard body.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, SimProtoError> {
    let body = postcard::to_allocvec(msg).map_err(SimProtoError::Encode)?;
    if body.len() > MAX_SIM_MESSAGE {
        return Err(SimProtoError::TooLarge { len: body.len() });
    }
    let len = u32::try_from(body.len()).map_err(|_| SimProtoError::TooLarge { len: body.len() })?;
    let mut out = Vec::with_capacity(LENGTH_PREFIX + body.len());
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// Writes one framed message.
pub fn write_message<W: Write, T: Serialize>(w: &mut W, msg: &T) -> Result<(), SimProtoError> {
    w.write_all(&encode(msg)?)?;
    Ok(())
}

/// Byte stream → messages, for any chunking (blocking or non-blocking readers).
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
}

impl FrameDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message, if one is buffered.
    pub fn next_message<T: DeserializeOwned>(&mut self) -> Result<Option<T>, SimProtoError> {
        let Some(prefix) = self.buf.get(..LENGTH_PREFIX) else {
            return Ok(None);
        };
        let mut len_bytes = [0u8; LENGTH_PREFIX];
        len_bytes.copy_from_slice(prefix);
        let len = u32::from_le_bytes(len_bytes) as usize;
        if len > MAX_SIM_MESSAGE {
            return Err(SimProtoError::TooLarge { len });
        }
        let Some(body) = self.buf.get(LENGTH_PREFIX..LENGTH_PREFIX + len) else {
            return Ok(None);
        };
        let msg = postcard::from_bytes(body).map_err(SimProtoError::Decode)?;
        self.buf.drain(..LENGTH_PREFIX + len);
        Ok(Some(msg))
    }

    /// Bytes buffered (a partial message).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }
}

/// What [`SimSensorClient::poll`] got.
#[derive(Clone, Debug, PartialEq)]
pub enum SimEvent {
    Tick(Box<SensorTick>),
    Shutdown,
}

/// The agent's side of the protocol.
pub struct SimSensorClient {
    stream: TcpStream,
    decoder: FrameDecoder,
    building: SensorTick,
}

impl SimSensorClient {
    /// Connects to the simulator at `addr` and says Hello.
    pub fn connect(addr: &str, agent_id: u8) -> Result<Self, SimProtoError> {
        let mut last = io::Error::new(io::ErrorKind::InvalidInput, "address resolves to nothing");
        for a in addr.to_socket_addrs()? {
            match TcpStream::connect_timeout(&a, Duration::from_secs(5)) {
                Ok(stream) => return Self::from_stream(stream, agent_id),
                Err(e) => last = e,
            }
        }
        Err(SimProtoError::Io(last))
    }

    /// Wraps a connected stream (tests, in-process servers) and says Hello.
    pub fn from_stream(stream: TcpStream, agent_id: u8) -> Result<Self, SimProtoError> {
        stream.set_nodelay(true)?;
        let mut client = SimSensorClient {
            stream,
            decoder: FrameDecoder::new(),
            building: SensorTick::default(),
        };
        write_message(&mut client.stream, &AgentToSim::Hello { agent_id })?;
        Ok(client)
    }

    /// Waits up to `timeout` for the next tick; `Ok(None)` when none completed in time.
    pub fn poll(&mut self, timeout: Duration) -> Result<Option<SimEvent>, SimProtoError> {
        if let Some(ev) = self.take_buffered()? {
            return Ok(Some(ev));
        }
        self.stream
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        let mut buf = [0u8; 8192];
        // Bounded: one timeout's worth of reads, then back to the caller.
        for _ in 0..64 {
            match self.stream.read(&mut buf) {
                Ok(0) => return Err(SimProtoError::Closed),
                Ok(n) => {
                    self.decoder.push(buf.get(..n).unwrap_or(&[]));
                    if let Some(ev) = self.take_buffered()? {
                        return Ok(Some(ev));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => return Ok(None),
                Err(e) => return Err(e.into()),
            }
        }
        Ok(None)
    }

    fn take_buffered(&mut self) -> Result<Option<SimEvent>, SimProtoError> {
        while let Some(msg) = self.decoder.next_message::<SimToAgent>()? {
            let t = &mut self.building;
            match msg {
                SimToAgent::Tick { now_ms } => {
                    let mut tick = std::mem::take(&mut self.building);
                    tick.now_ms = now_ms;
                    return Ok(Some(SimEvent::Tick(Box::new(tick))));
                }
                SimToAgent::Gps(bytes) => t.gps.extend_from_slice(&bytes),
                SimToAgent::Imu(s) => {
                    t.overwritten += u32::from(t.imu.replace(s.into()).is_some());
                }
                SimToAgent::Odom(s) => {
                    t.overwritten += u32::from(t.odom.replace(s.into()).is_some());
                }
                SimToAgent::Scan(s) => {
                    let scan = s
                        .to_scan()
                        .map_err(|beams| SimProtoError::TooManyBeams { beams })?;
                    t.overwritten += u32::from(t.scan.replace(scan).is_some());
                }
                SimToAgent::Shutdown => return Ok(Some(SimEvent::Shutdown)),
            }
        }
        Ok(None)
    }

    /// Answers a tick with the motor command.
    pub fn send_motor(&mut self, now_ms: u64, cmd: MotorCommand) -> Result<(), SimProtoError> {
        let msg = AgentToSim::Motor(SimMotor {
            now_ms,
            v: cmd.v,
            omega: cmd.omega,
        });
        write_message(&mut self.stream, &msg)
    }
}

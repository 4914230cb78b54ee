//! The robot-I/O boundary of the onboard program: where sensor data comes from,
//! where motor commands go, and what an operator's tools are shown. The main
//! loop ([`super::run`]) drives one [`RobotIo`] whatever stands behind it:
//!
//! - [`SimRobot`]: a process-in-the-loop simulator over TCP ([`super::simproto`]),
//!   which owns the clock;
//! - [`WallRobot`]: no robot (link bring-up, bench tests) or only a real NMEA GPS
//!   on a serial port, on the wall clock;
//! - `Ros1Robot` (feature `ros1`, [`super::ros::ros1`]): a ROS 1 robot's drivers —
//!   odometry, IMU, fix and scan in, `cmd_vel` out, path, goal, map and
//!   diagnostics for RViz and Foxglove.
//!
//! A source's contract: `poll` hands over at most one [`SensorTick`] per call
//! (sample times on the agent's clock, `now_ms` monotonic); `command` applies a
//! motor command until the next; `stop` leaves the motors stopped, best effort,
//! whatever state the robot side is in (it runs on every exit path).

use crate::perception::gps::GpsFix;
use crate::types::{ImuSample, LidarScan, MotorCommand, OdomSample, Pose};
use shared_msgs::{EstimatorHealth, PrimitiveKind, session::LinkState};

use super::gps::{GpsError, SerialGps};
use super::simproto::{SimEvent, SimProtoError, SimSensorClient};

/// Main loop period on the wall clock (no simulator).
pub const WALL_TICK: std::time::Duration = std::time::Duration::from_millis(10);
/// How long one wait for a simulator tick may take before the link is serviced.
pub const SIM_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// The sensor data that arrived since the previous tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorTick {
    /// The agent's clock, ms (monotonic).
    pub now_ms: u64,
    /// Raw NMEA bytes (a serial receiver, or the simulator's).
    pub gps: Vec<u8>,
    /// A fix decoded by the robot's driver (ROS `NavSatFix`).
    pub gps_fix: Option<GpsFix>,
    pub imu: Option<ImuSample>,
    pub odom: Option<OdomSample>,
    pub scan: Option<LidarScan>,
    /// Samples replaced by a later one of the same kind within this tick.
    pub overwritten: u32,
}

/// What [`RobotIo::poll`] got.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotEvent {
    Tick(Box<SensorTick>),
    /// The robot side ends the run (a simulator's `Shutdown`).
    Shutdown,
}

/// What a source wants to show this tick (see [`RobotIo::wants_view`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewWants {
    /// Pose, path, goal and health.
    pub state: bool,
    /// The occupancy grid too (large: a low rate).
    pub grid: bool,
}

/// The agent's occupancy window, as ROS `nav_msgs/OccupancyGrid` cells:
/// row-major from the south-west corner, -1 unknown, 0 free, 100 occupied.
#[derive(Clone, Debug, PartialEq)]
pub struct GridView {
    /// ENU metres of the south-west corner of cell (0, 0).
    pub origin: (f32, f32),
    pub resolution_m: f32,
    pub width: u32,
    pub height: u32,
    pub cells: Vec<i8>,
}

/// What the agent shows an operator's tools (built only when a source wants it).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentView {
    pub now_ms: u64,
    /// ENU metres and radians in the mission frame (origin at the datum).
    pub pose: Pose,
    /// The navigator's current path (ENU), empty when not navigating.
    pub path: Vec<(f32, f32)>,
    /// The current navigation goal (the path's end).
    pub goal: Option<(f32, f32)>,
    pub primitive: PrimitiveKind,
    pub estimator: EstimatorHealth,
    pub link: LinkState,
    /// The motor command of this tick.
    pub motor: MotorCommand,
    pub grid: Option<GridView>,
}

/// A robot source that failed.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("simulator {addr}: {source}")]
    Sim { addr: String, source: SimProtoError },
    #[error(transparent)]
    Gps(#[from] GpsError),
    #[error("ROS: {0}")]
    Ros(String),
}

/// The boundary every robot source implements (see the module doc).
pub trait RobotIo {
    /// Waits a short while (at most one tick period) for the next tick.
    fn poll(&mut self) -> Result<Option<RobotEvent>, RobotError>;
    /// The motor command to apply from the tick just polled on.
    fn command(&mut self, now_ms: u64, motor: MotorCommand) -> Result<(), RobotError>;
    /// Whether [`RobotIo::show`] wants a view this tick (none by default).
    fn wants_view(&self, _now_ms: u64) -> ViewWants {
        ViewWants::default()
    }
    /// Shows the agent's state to operators' tools.
    fn show(&mut self, _view: &AgentView) {}
    /// Stops the motors on the way out, best effort (never fails).
    fn stop(&mut self, now_ms: u64);
}

/// A simulator over TCP (`--sensors sim:ADDR`).
pub struct SimRobot {
    client: Box<SimSensorClient>,
    addr: String,
}

impl SimRobot {
    /// Connects to the simulator at `addr` and says Hello as `agent_id`.
    pub fn connect(addr: &str, agent_id: u8) -> Result<SimRobot, RobotError> {
        let client =
            SimSensorClient::connect(addr, agent_id).map_err(|source| RobotError::Sim {
                addr: addr.to_string(),
                source,
            })?;
        Ok(SimRobot {
            client: Box::new(client),
            addr: addr.to_string(),
        })
    }

    fn err(&self, source: SimProtoError) -> RobotError {
        RobotError::Sim {
            addr: self.addr.clone(),
            source,
        }
    }
}

impl RobotIo for SimRobot {
    fn poll(&mut self) -> Result<Option<RobotEvent>, RobotError> {
        match self.client.poll(SIM_POLL) {
            Ok(Some(SimEvent::Tick(t))) => Ok(Some(RobotEvent::Tick(t))),
            Ok(Some(SimEvent::Shutdown)) => Ok(Some(RobotEvent::Shutdown)),
            Ok(None) => Ok(None),
            Err(e) => Err(self.err(e)),
        }
    }

    fn command(&mut self, now_ms: u64, motor: MotorCommand) -> Result<(), RobotError> {
        self.client
            .send_motor(now_ms, motor)
            .map_err(|e| self.err(e))
    }

    fn stop(&mut self, now_ms: u64) {
        // Best effort: the simulator may already be gone.
        let _ = self.client.send_motor(now_ms, MotorCommand::STOP);
    }
}

/// No robot, or only a serial NMEA GPS (`--sensors none [--gps …]`): the wall
/// clock drives a stationary agent.
pub struct WallRobot {
    start: std::time::Instant,
    gps: Option<SerialGps>,
}

impl WallRobot {
    pub fn new(gps: Option<SerialGps>) -> WallRobot {
        WallRobot {
            start: std::time::Instant::now(),
            gps,
        }
    }
}

/// Milliseconds since `start` on the monotonic clock.
pub fn elapsed_ms(start: std::time::Instant) -> u64 {
    u64::try_from(start.elapsed().as_millis()).unwrap_or(u64::MAX)
}

impl RobotIo for WallRobot {
    fn poll(&mut self) -> Result<Option<RobotEvent>, RobotError> {
        std::thread::sleep(WALL_TICK);
        let mut tick = SensorTick {
            now_ms: elapsed_ms(self.start),
            ..SensorTick::default()
        };
        if let Some(g) = &mut self.gps {
            g.read_into(&mut tick.gps)?;
        }
        Ok(Some(RobotEvent::Tick(Box::new(tick))))
    }

    fn command(&mut self, _now_ms: u64, _motor: MotorCommand) -> Result<(), RobotError> {
        Ok(())
    }

    fn stop(&mut self, _now_ms: u64) {}
}

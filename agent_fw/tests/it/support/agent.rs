//! Test support for the whole-agent tests: a small `Agent` (64 × 64 grid, 48 × 20
//! MPPI batch, fast in debug builds), a scripted base station built from a second
//! `shared_msgs` session, and a fake vehicle that integrates the agent's motor
//! commands and produces consistent IMU, odometry, NMEA GPS and LIDAR data.

use agent_fw::agent::{Actuation, Agent, AgentConfig, SensorInputs};
use agent_fw::types::{ImuSample, LidarScan, MotorCommand, OdomSample, Pose};
use shared_msgs::frame::LinkKey;
use shared_msgs::geo::LocalFrame;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::nvstore::{NvBlobStore, NvKey, RamStore};
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::{Event, LINK_WINDOW, Session, SessionConfig};
use shared_msgs::{
    AgentId, CommandId, EdgeId, Enu, Epoch, GeoPoint, Hello, MacroAction, MacroKind, MacroResult,
    Message, NodeId, PROTOCOL_VERSION, PathNode, Telemetry, VehicleClass, Welcome,
};

/// The agent under test: small grid and MPPI batch.
pub type TestAgent = Agent<64, 64, 48, 20>;
pub const AGENT: AgentId = AgentId(3);
/// Main-loop tick of the tests, ms.
pub const TICK_MS: u64 = 10;
pub const KEY: [u8; 32] = [0x5a; 32];

pub fn datum() -> GeoPoint {
    GeoPoint::from_degrees(42.3601, -71.0942)
}

pub fn frame() -> LocalFrame {
    LocalFrame::new(datum())
}

pub fn geo(e: f32, n: f32) -> GeoPoint {
    frame().to_geo(Enu::new(e, n))
}

pub fn config() -> AgentConfig {
    let mut c = AgentConfig::new(AGENT, VehicleClass::Scout, datum(), NodeId(0));
    c.initial_pose = Some(Pose::default());
    c.initial_pose_sigma_m = 0.5;
    c.initial_yaw_sigma_rad = 0.1;
    c.executor.goal_radius_m = 1.0;
    c
}

pub fn key() -> LinkKey {
    LinkKey::new(KEY)
}

pub fn path_node(node: u16, via: Option<u16>, e: f32, n: f32) -> PathNode {
    PathNode {
        node: NodeId(node),
        via: via.map(EdgeId),
        pos: geo(e, n),
        sense: heapless::Vec::new(),
    }
}

pub fn wait_action(command: u32, wait_ms: u32) -> MacroAction {
    let mut path = heapless::Vec::new();
    let _ = path.push(path_node(0, None, 0.0, 0.0));
    MacroAction {
        command: CommandId(command),
        epoch: Epoch(1),
        kind: MacroKind::Wait,
        path,
        sense_target: None,
        wait_ms,
    }
}

pub fn welcome(result_accepted: Option<CommandId>) -> Welcome {
    Welcome {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: SCHEMA_HASH,
        epoch: Epoch(1),
        result_accepted,
    }
}

/// The base's end of the link and everything it received.
pub struct Base {
    pub session: Session<LINK_WINDOW>,
    pub hellos: Vec<Hello>,
    pub results: Vec<MacroResult>,
    pub telemetry: Vec<Telemetry>,
    pub restarts: u32,
}

impl Base {
    pub fn new(key: LinkKey, session_id: u32, now: u64) -> Self {
        Base {
            session: Session::new(
                SessionConfig::new(AgentId::BASE, AGENT),
                key,
                shared_msgs::session::entropy::simulated(0xBA5E, 0, session_id),
                now,
            ),
            hellos: Vec::new(),
            results: Vec::new(),
            telemetry: Vec::new(),
            restarts: 0,
        }
    }

    pub fn send(&mut self, now: u64, msg: Message) {
        self.session
            .send(now, msg)
            .expect("base send window has room");
    }

    fn drain(&mut self) {
        while let Some(ev) = self.session.poll_event() {
            match ev {
                Event::Message(Message::Hello(h)) => self.hellos.push(h),
                Event::Message(Message::MacroResult(r)) => self.results.push(r),
                Event::Telemetry(t) => self.telemetry.push(t),
                Event::PeerRestarted { .. } => self.restarts += 1,
                _ => {}
            }
        }
    }
}

/// The fake vehicle: a unicycle integrating the motor command.
#[derive(Clone, Copy, Debug, Default)]
pub struct Vehicle {
    pub pose: Pose,
    pub v: f32,
    pub omega: f32,
    pub driven_m: f32,
}

impl Vehicle {
    pub fn integrate(&mut self, cmd: MotorCommand, dt_s: f32) {
        self.v = cmd.v.clamp(-1.0, 1.0);
        self.omega = cmd.omega.clamp(-1.5, 1.5);
        self.pose.x += self.v * self.pose.yaw.cos() * dt_s;
        self.pose.y += self.v * self.pose.yaw.sin() * dt_s;
        self.pose.yaw =
            agent_fw::perception::estimator::wrap_angle(self.pose.yaw + self.omega * dt_s);
        self.driven_m += self.v.abs() * dt_s;
    }
}

/// `$body*CS\r\n`.
pub fn nmea(body: &str) -> String {
    let cs = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{cs:02X}\r\n")
}

fn nmea_angle(deg: f64, width: usize) -> String {
    let a = deg.abs();
    let d = a.floor();
    let m = (a - d) * 60.0;
    format!("{:0width$}{:08.5}", d as u32, m, width = width)
}

/// RMC + GGA for the true pose at `now_ms` (8 satellites, HDOP 0.8).
pub fn gps_bytes(now_ms: u64, pose: &Pose, v: f32) -> Vec<u8> {
    let (lat, lon) = frame().to_geo_deg(pose.x as f64, pose.y as f64);
    let secs = now_ms / 1000;
    let hund = (now_ms % 1000) / 10;
    let t = format!(
        "{:02}{:02}{:02}.{:02}",
        (secs / 3600) % 24,
        (secs / 60) % 60,
        secs % 60,
        hund
    );
    let la = nmea_angle(lat, 2);
    let ns = if lat >= 0.0 { "N" } else { "S" };
    let lo = nmea_angle(lon, 3);
    let ew = if lon >= 0.0 { "E" } else { "W" };
    let course = (90.0 - pose.yaw.to_degrees()).rem_euclid(360.0);
    let knots = v.abs() / 0.514_444;
    let rmc = nmea(&format!(
        "GPRMC,{t},A,{la},{ns},{lo},{ew},{knots:.2},{course:.1},131226,,,A"
    ));
    let gga = nmea(&format!(
        "GPGGA,{t},{la},{ns},{lo},{ew},1,08,0.8,10.0,M,0.0,M,,"
    ));
    format!("{rmc}{gga}").into_bytes()
}

/// A scan that sees nothing within range: everything around is free.
pub fn open_scan(t_ms: u64) -> LidarScan {
    let mut ranges = heapless::Vec::new();
    for _ in 0..90 {
        let _ = ranges.push(f32::INFINITY);
    }
    LidarScan {
        t_ms,
        angle_min: -std::f32::consts::PI,
        angle_increment: std::f32::consts::TAU / 90.0,
        range_max: 8.0,
        ranges,
    }
}

/// Agent + scripted base + vehicle + NV store, stepped in lockstep.
pub struct Rig {
    pub agent: Box<TestAgent>,
    pub base: Base,
    pub nv: RamStore,
    pub vehicle: Vehicle,
    pub now: u64,
    /// Frames agent → base pass when true (false: the radio is dead that way).
    pub uplink: bool,
    pub downlink: bool,
    /// Feed sensors (IMU/odom every tick, GPS and scans at 5 Hz).
    pub sensors: bool,
    pub last: Option<Actuation>,
    pub persists: u32,
}

/// The agent's boot entropy in tests: distinct per boot (from the store's
/// boot counter, as a real board's TRNG would be distinct anyway).
fn agent_entropy(nv: &RamStore) -> [u8; 32] {
    use shared_msgs::nvstore::NvStore;
    let boot = nv.clone().load_boot_counter().unwrap_or(0);
    shared_msgs::session::entropy::simulated(0xA6E7, 1, boot)
}

impl Rig {
    pub fn new() -> Self {
        Self::with_store(RamStore::new(), config())
    }

    pub fn with_store(mut nv: RamStore, cfg: AgentConfig) -> Self {
        let agent = Box::new(
            TestAgent::new(cfg, key(), agent_entropy(&nv), &mut nv, 0).expect("agent boots"),
        );
        Rig {
            agent,
            base: Base::new(key(), 1, 0),
            nv,
            vehicle: Vehicle::default(),
            now: 0,
            uplink: true,
            downlink: true,
            sensors: true,
            last: None,
            persists: 0,
        }
    }

    /// Reboots the agent on the same NV store (the base keeps its session).
    pub fn reboot(&mut self, cfg: AgentConfig) {
        *self.agent = TestAgent::new(cfg, key(), agent_entropy(&self.nv), &mut self.nv, self.now)
            .expect("agent reboots");
    }

    fn pump(&mut self) {
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for _ in 0..64 {
            let mut moved = false;
            if let Some(n) = self.agent.poll_transmit(self.now, &mut buf) {
                moved = true;
                if self.uplink {
                    self.base.session.handle_bytes(self.now, &buf[..n]);
                }
            }
            if let Some(n) = self.base.session.poll_transmit(self.now, &mut buf) {
                moved = true;
                if self.downlink {
                    self.agent.handle_link_bytes(self.now, &buf[..n]);
                }
            }
            if !moved {
                break;
            }
        }
        self.base.drain();
        if let Some(r) = self.agent.take_persist() {
            self.store(&r);
        }
    }

    fn store(&mut self, r: &agent_fw::agent::PersistRecord) {
        self.nv
            .write(NvKey::ExecutorState, r.bytes())
            .expect("RAM store takes the record");
        self.persists += 1;
    }

    /// One tick of `TICK_MS`.
    pub fn tick(&mut self) -> Actuation {
        self.now += TICK_MS;
        self.base.session.handle_timeout(self.now);
        let mut gps = Vec::new();
        let mut scan = None;
        let (imu, odom) = if self.sensors {
            if self.now.is_multiple_of(200) {
                gps = gps_bytes(self.now, &self.vehicle.pose, self.vehicle.v);
                scan = Some(open_scan(self.now));
            }
            (
                Some(ImuSample {
                    t_ms: self.now,
                    gyro_z: self.vehicle.omega,
                    accel_x: 0.0,
                    accel_y: 0.0,
                }),
                Some(OdomSample {
                    t_ms: self.now,
                    v: self.vehicle.v,
                    omega: self.vehicle.omega,
                }),
            )
        } else {
            (None, None)
        };
        let inputs = SensorInputs {
            gps_bytes: &gps,
            gps_fix: None,
            imu,
            odom,
            scan: scan.as_ref(),
        };
        let act = self.agent.step(self.now, &inputs);
        if let Some(r) = &act.persist {
            self.store(r);
        }
        self.vehicle.integrate(act.motor, TICK_MS as f32 / 1000.0);
        self.pump();
        self.last = Some(act.clone());
        act
    }

    /// Ticks until `done` or `max_ms` of simulated time pass; returns whether `done` held.
    pub fn run_until(&mut self, max_ms: u64, mut done: impl FnMut(&Rig) -> bool) -> bool {
        let end = self.now + max_ms;
        while self.now < end {
            self.tick();
            if done(self) {
                return true;
            }
        }
        false
    }

    /// Handshake: run until the base has the Hello, answer Welcome, run until healthy.
    pub fn handshake(&mut self) {
        assert!(
            self.run_until(2_000, |r| !r.base.hellos.is_empty()),
            "no Hello"
        );
        self.base.send(self.now, Message::Welcome(welcome(None)));
        assert!(
            self.run_until(2_000, |r| r.agent.is_healthy()),
            "no Welcome"
        );
    }

    pub fn send(&mut self, msg: Message) {
        self.base.send(self.now, msg);
    }
}

impl Default for Rig {
    fn default() -> Self {
        Self::new()
    }
}

//! The ROS 2 transport (`--robot ros2[:DOMAIN_ID]`, feature `ros2`): a ROS 2
//! node on DDS domain `DOMAIN_ID` (default 0), pure Rust (`ros2-client` on
//! RustDDS: building needs no ROS), behind the synchronous [`RobotIo`]
//! boundary. It speaks to a robot on a DDS rmw by the rmw conventions: topic
//! `rt/<name>`, type `<pkg>::msg::dds_::<Type>_`, CDR (the tests drive one on
//! Cyclone DDS).
//!
//! - [`RobotIo::poll`] takes what each subscription (odometry, IMU, fix,
//!   scan, point cloud) has received, once per
//!   [`WALL_TICK`], stamps it with its arrival and feeds the sans-IO
//!   [`RosInputs`]; a message that does not decode is counted and logged.
//! - The `cmd_vel` thread publishes what [`RobotIo::command`] sends (at the
//!   schedule of [`Outputs`]) and is the watchdog: with no command for
//!   `cmd_timeout_ms` (a hung or dead loop) it publishes a zero twist.
//!   [`RobotIo::stop`] (every exit, SIGTERM included) publishes a zero twist
//!   and waits for it to go out.
//! - [`RobotIo::show`] publishes the path, the goal, the occupancy grid and
//!   the diagnostics at their configured rates, for RViz and Foxglove.
//!
//! QoS, from rmw's standard profiles, to match a Clearpath robot's drivers: the
//! sensors are subscribed best effort, volatile, keep last 10 (the sensor-data
//! profile: it matches a reliable and a best-effort publisher alike, and a
//! late sample is worth nothing); `cmd_vel` and the diagnostics are published
//! reliable, volatile, keep last 10 (rclcpp's default profile, which a
//! platform's `cmd_vel` subscriber takes unless told otherwise; a reliable
//! writer also serves a best-effort reader); path, goal and map reliable,
//! transient local, keep last 1 (as nav2 latches its map), so RViz joining late
//! still gets them. `ROS_LOCALHOST_ONLY=1` or
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` keeps DDS on the loopback
//! interface, as they do for rmw.

mod driver;
pub mod msgs;

pub use driver::Ros2Driver;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use self::msgs::{
    DiagnosticArray, Header, Imu, LaserScan, NavSatFix, OccupancyGrid, Odometry, Path, PointCloud2,
    PoseStamped, Twist, TwistStamped,
};
use super::inputs::RosInputs;
use super::msgs::RosHeader;
use super::msgs::feed::{self, Sensor, StateMsgs};
use super::outputs::Outputs;
use super::{RosConfig, wall_ns};
use crate::host::gps::SerialGps;
use crate::host::robot::{
    AgentView, RobotError, RobotEvent, RobotIo, ViewWants, WALL_TICK, elapsed_ms,
};
use crate::types::MotorCommand;

/// Messages taken from one subscription per tick at most (the rest wait).
pub const INBOX: usize = 256;
/// Commands buffered between the loop and the `cmd_vel` thread.
const CMD_QUEUE: usize = 10;
/// How long `stop` waits for the zero twist to be written, and then for the
/// reliable writer to deliver it before the participant goes.
const STOP_FLUSH: Duration = Duration::from_millis(300);
/// How long a reliable `cmd_vel` write may wait for a full send window.
const CMD_WHEN_FULL: WhenFull = WhenFull::Wait(Duration::from_millis(20));

fn ros_err(what: &str, e: impl std::fmt::Debug) -> RobotError {
    RobotError::Ros(format!("{what}: {e:?}"))
}

/// The `[ros]` table's history depth.
fn depth(cfg: &RosConfig) -> usize {
    usize::try_from(cfg.qos_depth).unwrap_or(usize::MAX)
}

/// The sensor-data profile (see the module doc), or reliable with
/// `sensor_reliable`.
fn sensor_qos(cfg: &RosConfig) -> QosProfile {
    let reliability = if cfg.sensor_reliable {
        Reliability::Reliable {
            when_full: WhenFull::Fail,
        }
    } else {
        Reliability::BestEffort
    };
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: depth(cfg) })
}

/// rclcpp's default profile, for commands and diagnostics.
fn command_qos(when_full: WhenFull, cfg: &RosConfig) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: depth(cfg) })
}

/// The latched profile of path, goal and map.
fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Whether the ROS environment asks for localhost-only discovery.
fn localhost_only() -> bool {
    let var = |k: &str| std::env::var(k).unwrap_or_default();
    var("ROS_LOCALHOST_ONLY").trim() == "1"
        || var("ROS_AUTOMATIC_DISCOVERY_RANGE").trim() == "LOCALHOST"
}

/// One subscription, its topic name and its decode failures.
struct Sub<M: 'static> {
    sub: Subscription<M>,
    topic: String,
    errors: u64,
}

impl<M: DeserializeOwned + Sensor + 'static> Sub<M> {
    /// Feeds the messages received since the last call (at most [`INBOX`])
    /// to `inputs`; a message that does not decode is counted, and the first
    /// one logged.
    fn feed(&mut self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        for _ in 0..INBOX {
            match self.sub.take() {
                Ok(Some((m, _info))) => m.feed(inputs, local_ms, wall_ns),
                Ok(None) => break,
                Err(e) => {
                    if self.errors == 0 {
                        tracing::warn!("{}: a message that does not decode: {e:?}", self.topic);
                    }
                    self.errors = self.errors.saturating_add(1);
                }
            }
        }
    }
}

enum CmdOut {
    Drive(f64, f64),
    /// Publish a zero twist and say when it was written.
    Stop(mpsc::Sender<()>),
}

enum CmdPublisher {
    Plain(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>, String),
}

impl CmdPublisher {
    fn publish(&self, v: f64, w: f64) {
        let twist = feed::twist(v, w);
        let r = match self {
            CmdPublisher::Plain(p) => p.publish(twist).map_err(|e| format!("{e:?}")),
            CmdPublisher::Stamped(p, frame) => p
                .publish(TwistStamped {
                    header: Header::at_ns(wall_ns(), frame),
                    twist,
                })
                .map_err(|e| format!("{e:?}")),
        };
        if let Err(e) = r {
            tracing::warn!("publishing cmd_vel: {e}");
        }
    }
}

/// Publishes commands; the watchdog (see the module doc).
fn cmd_thread(p: CmdPublisher, rx: mpsc::Receiver<CmdOut>, timeout: Duration) {
    let mut lapsed = false;
    loop {
        match rx.recv_timeout(timeout) {
            Ok(CmdOut::Drive(v, w)) => {
                lapsed = false;
                p.publish(v, w);
            }
            Ok(CmdOut::Stop(done)) => {
                p.publish(0.0, 0.0);
                let _ = done.send(());
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                p.publish(0.0, 0.0);
                break;
            }
            Err(mpsc::RecvTimeoutError::Timeout) if !lapsed => {
                lapsed = true;
                tracing::warn!(
                    "no motor command for {} ms: the watchdog publishes a zero twist",
                    timeout.as_millis()
                );
                p.publish(0.0, 0.0);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
    }
}

/// The operator topics.
struct Views {
    path: Publisher<Path>,
    goal: Publisher<PoseStamped>,
    map: Publisher<OccupancyGrid>,
    diagnostics: Publisher<DiagnosticArray>,
}

/// A ROS 2 robot (see the module doc).
pub struct Ros2Robot {
    odom: Sub<Odometry>,
    imu: Sub<Imu>,
    fix: Option<Sub<NavSatFix>>,
    scan: Option<Sub<LaserScan>>,
    cloud: Option<Sub<PointCloud2>>,
    views: Views,
    cmd: Option<mpsc::SyncSender<CmdOut>>,
    cmd_thread: Option<std::thread::JoinHandle<()>>,
    inputs: RosInputs,
    outputs: Outputs,
    cfg: RosConfig,
    start: Instant,
    next_tick: Instant,
    cmd_overflow: u64,
    /// An NMEA receiver on a serial port (`--gps`), beside or instead of the ROS fix.
    gps: Option<SerialGps>,
    /// Last: the participant goes after every entity of it.
    _node: Node,
    _context: Context,
}

/// Creates the topic `name` of message type `ty` (one of [`msgs::TYPES`]).
fn topic(
    node: &mut Node,
    name: &str,
    ty: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, RobotError> {
    let n = Name::parse(name).map_err(|e| ros_err(&format!("bad topic name {name}"), e))?;
    node.create_topic(&n, MessageTypeName::new(msgs::package_of(ty), ty), qos)
        .map_err(|e| ros_err(&format!("cannot create topic {name}"), e))
}

fn subscribe<M: DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    ty: &str,
    qos: &QosProfile,
) -> Result<Sub<M>, RobotError> {
    let qos = qos.clone();
    let t = topic(node, name, ty, &qos)?;
    let sub = node
        .create_subscription::<M>(&t, Some(qos))
        .map_err(|e| ros_err(&format!("cannot subscribe to {name}"), e))?;
    Ok(Sub {
        sub,
        topic: name.to_string(),
        errors: 0,
    })
}

fn advertise<M: Serialize>(
    node: &mut Node,
    name: &str,
    ty: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, RobotError> {
    let t = topic(node, name, ty, &qos)?;
    node.create_publisher::<M>(&t, Some(qos))
        .map_err(|e| ros_err(&format!("cannot advertise {name}"), e))
}

/// Joins DDS domain `domain` (loopback only if the ROS environment says so,
/// the returned flag) with node `name`.
fn join(domain: u16, name: &str) -> Result<(Context, Node, bool), RobotError> {
    let mut dp = DomainParticipantBuilder::new(domain);
    let local = localhost_only();
    if local {
        dp = dp.with_only_networks([std::net::Ipv4Addr::LOCALHOST]);
    }
    let dp = dp
        .build()
        .map_err(|e| ros_err(&format!("cannot join DDS domain {domain}"), e))?;
    let context = Context::from_domain_participant(dp)
        .map_err(|e| ros_err("cannot start the ROS 2 context", e))?;
    let node_name =
        NodeName::new("/", name).map_err(|e| ros_err(&format!("bad node name {name}"), e))?;
    let node = context
        .new_node(node_name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| ros_err(&format!("cannot create node {name}"), e))?;
    Ok((context, node, local))
}

impl Ros2Robot {
    /// Joins DDS domain `domain` as agent `agent`'s node, subscribes the
    /// sensors and advertises `cmd_vel` and the operator topics.
    pub fn connect(
        domain: u16,
        cfg: &RosConfig,
        agent: u8,
        uere_m: f32,
        gps: Option<SerialGps>,
    ) -> Result<Ros2Robot, RobotError> {
        let name = cfg.node_name_for(agent);
        let (context, mut node, local) = join(domain, &name)?;
        let t = &cfg.topics;
        let sensors = sensor_qos(cfg);
        let odom = subscribe(&mut node, &cfg.resolve(&t.odom), "Odometry", &sensors)?;
        let imu = subscribe(&mut node, &cfg.resolve(&t.imu), "Imu", &sensors)?;
        let fix = if t.fix.is_empty() {
            None
        } else {
            Some(subscribe(
                &mut node,
                &cfg.resolve(&t.fix),
                "NavSatFix",
                &sensors,
            )?)
        };
        let scan = if t.scan.is_empty() {
            None
        } else {
            Some(subscribe(
                &mut node,
                &cfg.resolve(&t.scan),
                "LaserScan",
                &sensors,
            )?)
        };
        let cloud = if t.cloud.is_empty() {
            None
        } else {
            Some(subscribe(
                &mut node,
                &cfg.resolve(&t.cloud),
                "PointCloud2",
                &sensors,
            )?)
        };
        let cmd_topic = cfg.resolve(&t.cmd_vel);
        let cmd_qos = command_qos(CMD_WHEN_FULL, cfg);
        let cmd_pub = if cfg.cmd_vel_stamped {
            CmdPublisher::Stamped(
                advertise(&mut node, &cmd_topic, "TwistStamped", cmd_qos)?,
                cfg.frames.base.clone(),
            )
        } else {
            CmdPublisher::Plain(advertise(&mut node, &cmd_topic, "Twist", cmd_qos)?)
        };
        let views = Views {
            path: advertise(&mut node, &cfg.resolve(&t.path), "Path", latched_qos())?,
            goal: advertise(
                &mut node,
                &cfg.resolve(&t.goal),
                "PoseStamped",
                latched_qos(),
            )?,
            map: advertise(
                &mut node,
                &cfg.resolve(&t.map),
                "OccupancyGrid",
                latched_qos(),
            )?,
            diagnostics: advertise(
                &mut node,
                &cfg.resolve(&t.diagnostics),
                "DiagnosticArray",
                command_qos(WhenFull::Fail, cfg),
            )?,
        };
        let (cmd, cmd_rx) = mpsc::sync_channel(CMD_QUEUE);
        let timeout = Duration::from_millis(u64::from(cfg.cmd_timeout_ms));
        let cmd_thread = std::thread::Builder::new()
            .name("ros2-cmd_vel".into())
            .spawn(move || cmd_thread(cmd_pub, cmd_rx, timeout))
            .map_err(|e| ros_err("cannot start the cmd_vel thread", e))?;
        tracing::info!(
            domain,
            localhost_only = local,
            node = name.as_str(),
            cmd_vel = cmd_topic.as_str(),
            odom = cfg.resolve(&t.odom).as_str(),
            imu = cfg.resolve(&t.imu).as_str(),
            "ROS 2 robot connected"
        );
        let start = Instant::now();
        Ok(Ros2Robot {
            odom,
            imu,
            fix,
            scan,
            cloud,
            views,
            cmd: Some(cmd),
            cmd_thread: Some(cmd_thread),
            inputs: RosInputs::new(cfg, uere_m, 0),
            outputs: Outputs::new(cfg, agent),
            cfg: cfg.clone(),
            start,
            next_tick: start,
            cmd_overflow: 0,
            gps,
            _node: node,
            _context: context,
        })
    }

    /// Takes what every subscription received and feeds the input gates.
    fn receive(&mut self) {
        let (l, w) = (elapsed_ms(self.start), wall_ns());
        let i = &mut self.inputs;
        self.odom.feed(i, l, w);
        self.imu.feed(i, l, w);
        if let Some(s) = &mut self.fix {
            s.feed(i, l, w);
        }
        if let Some(s) = &mut self.scan {
            s.feed(i, l, w);
        }
        if let Some(s) = &mut self.cloud {
            s.feed(i, l, w);
        }
    }

    /// Messages that did not decode, over every subscription.
    fn decode_errors(&self) -> u64 {
        self.odom.errors
            + self.imu.errors
            + self.fix.as_ref().map_or(0, |s| s.errors)
            + self.scan.as_ref().map_or(0, |s| s.errors)
            + self.cloud.as_ref().map_or(0, |s| s.errors)
    }
}

impl RobotIo for Ros2Robot {
    fn poll(&mut self) -> Result<Option<RobotEvent>, RobotError> {
        let now = Instant::now();
        if let Some(wait) = self.next_tick.checked_duration_since(now) {
            std::thread::sleep(wait);
        }
        self.next_tick = self.next_tick.max(now - WALL_TICK) + WALL_TICK;
        if self.cmd_thread.as_ref().is_some_and(|t| t.is_finished()) {
            return Err(RobotError::Ros("the cmd_vel thread stopped".into()));
        }
        self.receive();
        let mut tick = self.inputs.take_tick(elapsed_ms(self.start));
        if let Some(g) = &mut self.gps {
            g.read_into(&mut tick.gps)?;
        }
        Ok(Some(RobotEvent::Tick(Box::new(tick))))
    }

    fn command(&mut self, now_ms: u64, motor: MotorCommand) -> Result<(), RobotError> {
        let motor = self.inputs.gate_motor(now_ms, motor);
        if let Some((v, w)) = self.outputs.command(now_ms, motor)
            && let Some(cmd) = &self.cmd
            && cmd.try_send(CmdOut::Drive(v, w)).is_err()
        {
            self.cmd_overflow = self.cmd_overflow.saturating_add(1);
        }
        Ok(())
    }

    fn wants_view(&self, now_ms: u64) -> ViewWants {
        self.outputs.wants_view(now_ms)
    }

    fn show(&mut self, view: &AgentView) {
        let world = &self.cfg.frames.world;
        let mut values = self.inputs.stats_values();
        values.push(("decode_errors".into(), self.decode_errors().to_string()));
        values.push(("cmd_vel_overflow".into(), self.cmd_overflow.to_string()));
        if let Some(s) = self.outputs.state(view, &values) {
            let m: StateMsgs<Header, u8> = feed::state(s, world, wall_ns());
            // Best effort: a full send window drops a view (the next replaces it).
            let _ = self.views.path.publish(m.path);
            if let Some(g) = m.goal {
                let _ = self.views.goal.publish(g);
            }
            let _ = self.views.diagnostics.publish(m.diagnostics);
        }
        if let Some(g) = self.outputs.grid(view) {
            let _ = self.views.map.publish(feed::grid(g, world, wall_ns()));
        }
    }

    fn stop(&mut self, _now_ms: u64) {
        let (done, confirmed) = mpsc::channel();
        let sent = self
            .cmd
            .take()
            .is_some_and(|c| c.send(CmdOut::Stop(done)).is_ok())
            && confirmed.recv_timeout(STOP_FLUSH).is_ok();
        // The reliable writer delivers (and repairs) asynchronously: give the
        // zero twist time to arrive before the participant goes.
        std::thread::sleep(STOP_FLUSH);
        if let Some(t) = self.cmd_thread.take() {
            let _ = t.join();
        }
        if sent {
            tracing::info!("zero twist published on cmd_vel");
        } else {
            tracing::warn!("could not confirm the zero twist on cmd_vel");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ros_table_sets_the_sensor_reliability_and_the_history_depth() {
        let mut cfg = RosConfig::default();
        let q = sensor_qos(&cfg);
        assert!(matches!(q.reliability, Reliability::BestEffort));
        assert!(matches!(q.history, History::KeepLast { depth: 10 }));
        cfg.sensor_reliable = true;
        cfg.qos_depth = 3;
        let q = sensor_qos(&cfg);
        assert!(matches!(q.reliability, Reliability::Reliable { .. }));
        assert!(matches!(q.history, History::KeepLast { depth: 3 }));
        let c = command_qos(CMD_WHEN_FULL, &cfg);
        assert!(matches!(c.history, History::KeepLast { depth: 3 }));
        assert!(matches!(c.durability, Durability::Volatile));
    }
}

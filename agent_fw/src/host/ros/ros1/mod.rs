//! The ROS 1 transport (`--robot ros1:http://MASTER:11311`, feature `ros1`):
//! a TCPROS node (`roslibrust`, pure Rust: building needs no ROS) on a small
//! tokio runtime of its own, behind the synchronous [`RobotIo`] boundary.
//!
//! - Subscriber tasks forward each message, stamped with its arrival, through
//!   a bounded channel; [`RobotIo::poll`] drains it into the sans-IO
//!   [`RosInputs`] once per [`WALL_TICK`] and hands the agent one tick.
//! - The `cmd_vel` task publishes what [`RobotIo::command`] sends, and is the
//!   watchdog: with no command for `cmd_timeout_ms` (a hung or dead loop) it
//!   publishes a zero twist. [`RobotIo::stop`] (every exit, SIGTERM included)
//!   publishes a zero twist and waits for it to go out.
//! - The view task publishes the path, the goal, the occupancy grid and the
//!   diagnostics at their configured rates, for RViz and Foxglove.

mod driver;
pub mod msgs;

pub use driver::Ros1Driver;

use std::sync::mpsc as std_mpsc;
use std::time::{Duration, Instant};

use roslibrust::ros1::{NodeHandle, Publisher};
use tokio::sync::{mpsc, oneshot};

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

/// How long the master may take to answer at startup.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// Sensor messages buffered between two ticks at most (the rest are dropped).
pub const INBOX: usize = 256;
/// Commands buffered between the loop and the cmd_vel task; the diagnostics queue.
const QUEUE: usize = 8;
/// How long `stop` waits for the zero twist to be published and flushed.
const STOP_FLUSH: Duration = Duration::from_millis(300);

enum Incoming {
    Odom(Box<Odometry>),
    Imu(Box<Imu>),
    Fix(Box<NavSatFix>),
    Scan(Box<LaserScan>),
    Cloud(Box<PointCloud2>),
}

/// One message and when it arrived (agent clock, ROS time).
struct Arrival {
    msg: Incoming,
    local_ms: u64,
    wall_ns: i64,
}

enum CmdOut {
    Drive(f64, f64),
    /// Publish a zero twist and say when it went out.
    Stop(oneshot::Sender<()>),
}

enum ViewOut {
    State(Box<StateMsgs<Header, i8>>),
    Map(Box<OccupancyGrid>),
}

/// A ROS 1 robot (see the module doc).
pub struct Ros1Robot {
    rt: tokio::runtime::Runtime,
    node: Option<NodeHandle>,
    inbox: std_mpsc::Receiver<Arrival>,
    cmd: mpsc::Sender<CmdOut>,
    view: mpsc::Sender<ViewOut>,
    inputs: RosInputs,
    outputs: Outputs,
    cfg: RosConfig,
    start: Instant,
    next_tick: Instant,
    inbox_overflow: u64,
    /// An NMEA receiver on a serial port (`--gps`), beside or instead of the ROS fix.
    gps: Option<SerialGps>,
}

fn ros_err(what: &str, e: impl std::fmt::Display) -> RobotError {
    RobotError::Ros(format!("{what}: {e}"))
}

/// A one-worker tokio runtime and node `name` registered with the master at
/// `master`.
fn start_node(
    master: &str,
    name: &str,
) -> Result<(tokio::runtime::Runtime, NodeHandle), RobotError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("ros1")
        .enable_all()
        .build()
        .map_err(|e| ros_err("cannot start the ROS runtime", e))?;
    let node = rt
        .block_on(async {
            tokio::time::timeout(CONNECT_TIMEOUT, NodeHandle::new(master, name)).await
        })
        .map_err(|_| {
            RobotError::Ros(format!(
                "the ROS master at {master} did not answer within {} s (is roscore running?)",
                CONNECT_TIMEOUT.as_secs()
            ))
        })?
        .map_err(|e| {
            ros_err(
                &format!("cannot register node {name} with the ROS master at {master}"),
                e,
            )
        })?;
    Ok((rt, node))
}

impl Ros1Robot {
    /// Registers with the master at `master` as agent `agent`'s node, subscribes
    /// the sensors and advertises `cmd_vel` and the operator topics.
    pub fn connect(
        master: &str,
        cfg: &RosConfig,
        agent: u8,
        uere_m: f32,
        gps: Option<SerialGps>,
    ) -> Result<Ros1Robot, RobotError> {
        let name = cfg.node_name_for(agent);
        let (rt, node) = start_node(master, &name)?;
        let start = Instant::now();
        let (tx, inbox) = std_mpsc::sync_channel(INBOX);
        let t = &cfg.topics;
        let queue = usize::try_from(cfg.qos_depth).unwrap_or(usize::MAX);
        rt.block_on(async {
            subscribe(
                &node,
                &cfg.resolve(&t.odom),
                queue,
                start,
                tx.clone(),
                |m| Incoming::Odom(Box::new(m)),
            )
            .await?;
            subscribe(&node, &cfg.resolve(&t.imu), queue, start, tx.clone(), |m| {
                Incoming::Imu(Box::new(m))
            })
            .await?;
            if !t.fix.is_empty() {
                subscribe(&node, &cfg.resolve(&t.fix), queue, start, tx.clone(), |m| {
                    Incoming::Fix(Box::new(m))
                })
                .await?;
            }
            if !t.scan.is_empty() {
                subscribe(
                    &node,
                    &cfg.resolve(&t.scan),
                    queue,
                    start,
                    tx.clone(),
                    |m| Incoming::Scan(Box::new(m)),
                )
                .await?;
            }
            if !t.cloud.is_empty() {
                subscribe(&node, &cfg.resolve(&t.cloud), queue, start, tx, |m| {
                    Incoming::Cloud(Box::new(m))
                })
                .await?;
            }
            Ok::<(), RobotError>(())
        })?;
        let cmd_topic = cfg.resolve(&t.cmd_vel);
        let cmd_pub = rt.block_on(async {
            if cfg.cmd_vel_stamped {
                node.advertise::<TwistStamped>(&cmd_topic, queue, false)
                    .await
                    .map(|p| CmdPublisher::Stamped(p, cfg.frames.base.clone()))
            } else {
                node.advertise::<Twist>(&cmd_topic, queue, false)
                    .await
                    .map(CmdPublisher::Plain)
            }
        });
        let cmd_pub = cmd_pub.map_err(|e| ros_err(&format!("cannot advertise {cmd_topic}"), e))?;
        let (cmd, cmd_rx) = mpsc::channel(QUEUE);
        let timeout = Duration::from_millis(u64::from(cfg.cmd_timeout_ms));
        rt.spawn(cmd_task(cmd_pub, cmd_rx, timeout));
        let views = rt
            .block_on(async {
                Ok::<_, roslibrust::ros1::NodeError>((
                    node.advertise::<Path>(&cfg.resolve(&t.path), 1, true)
                        .await?,
                    node.advertise::<PoseStamped>(&cfg.resolve(&t.goal), 1, true)
                        .await?,
                    node.advertise::<OccupancyGrid>(&cfg.resolve(&t.map), 1, true)
                        .await?,
                    node.advertise::<DiagnosticArray>(&cfg.resolve(&t.diagnostics), QUEUE, false)
                        .await?,
                ))
            })
            .map_err(|e| ros_err("cannot advertise the operator topics", e))?;
        let (view, view_rx) = mpsc::channel(2);
        rt.spawn(view_task(views, view_rx));
        tracing::info!(
            master,
            node = name.as_str(),
            cmd_vel = cmd_topic.as_str(),
            odom = cfg.resolve(&t.odom).as_str(),
            imu = cfg.resolve(&t.imu).as_str(),
            "ROS 1 robot connected"
        );
        Ok(Ros1Robot {
            rt,
            node: Some(node),
            inbox,
            cmd,
            view,
            inputs: RosInputs::new(cfg, uere_m, 0),
            outputs: Outputs::new(cfg, agent),
            cfg: cfg.clone(),
            start,
            next_tick: start,
            inbox_overflow: 0,
            gps,
        })
    }

    fn feed(&mut self, a: Arrival) {
        let (i, l, w) = (&mut self.inputs, a.local_ms, a.wall_ns);
        match &a.msg {
            Incoming::Odom(m) => m.feed(i, l, w),
            Incoming::Imu(m) => m.feed(i, l, w),
            Incoming::Fix(m) => m.feed(i, l, w),
            Incoming::Scan(m) => m.feed(i, l, w),
            Incoming::Cloud(m) => m.feed(i, l, w),
        }
    }
}

async fn subscribe<T: roslibrust::RosMessageType>(
    node: &NodeHandle,
    topic: &str,
    queue: usize,
    start: Instant,
    tx: std_mpsc::SyncSender<Arrival>,
    wrap: fn(T) -> Incoming,
) -> Result<(), RobotError> {
    let mut sub = node
        .subscribe::<T>(topic, queue)
        .await
        .map_err(|e| ros_err(&format!("cannot subscribe to {topic}"), e))?;
    let topic = topic.to_string();
    tokio::spawn(async move {
        let mut warned = false;
        while let Some(r) = sub.next().await {
            match r {
                Ok(m) => {
                    let a = Arrival {
                        msg: wrap(m),
                        local_ms: elapsed_ms(start),
                        wall_ns: wall_ns(),
                    };
                    // A full inbox means the main loop is behind: drop, it is counted there.
                    if let Err(std_mpsc::TrySendError::Disconnected(_)) = tx.try_send(a) {
                        break;
                    }
                }
                Err(e) if !warned => {
                    warned = true;
                    tracing::warn!("{topic}: a message lost or undecodable: {e}");
                }
                Err(_) => {}
            }
        }
    });
    Ok(())
}

enum CmdPublisher {
    Plain(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>, String),
}

impl CmdPublisher {
    async fn publish(&self, v: f64, w: f64) {
        let twist = feed::twist(v, w);
        let r = match self {
            CmdPublisher::Plain(p) => p.publish(&twist).await,
            CmdPublisher::Stamped(p, frame) => {
                let header = Header::at_ns(wall_ns(), frame);
                p.publish(&TwistStamped { header, twist }).await
            }
        };
        if let Err(e) = r {
            tracing::warn!("publishing cmd_vel: {e}");
        }
    }
}

/// Publishes commands; the watchdog (see the module doc).
async fn cmd_task(p: CmdPublisher, mut rx: mpsc::Receiver<CmdOut>, timeout: Duration) {
    let mut lapsed = false;
    loop {
        match tokio::time::timeout(timeout, rx.recv()).await {
            Ok(Some(CmdOut::Drive(v, w))) => {
                lapsed = false;
                p.publish(v, w).await;
            }
            Ok(Some(CmdOut::Stop(done))) => {
                p.publish(0.0, 0.0).await;
                let _ = done.send(());
            }
            Ok(None) => {
                p.publish(0.0, 0.0).await;
                break;
            }
            Err(_) if !lapsed => {
                lapsed = true;
                tracing::warn!(
                    "no motor command for {} ms: the watchdog publishes a zero twist",
                    timeout.as_millis()
                );
                p.publish(0.0, 0.0).await;
            }
            Err(_) => {}
        }
    }
}

type Views = (
    Publisher<Path>,
    Publisher<PoseStamped>,
    Publisher<OccupancyGrid>,
    Publisher<DiagnosticArray>,
);

async fn view_task(p: Views, mut rx: mpsc::Receiver<ViewOut>) {
    while let Some(v) = rx.recv().await {
        let r = match v {
            ViewOut::State(s) => {
                let mut r = p.0.publish(&s.path).await;
                if let (true, Some(goal)) = (r.is_ok(), &s.goal) {
                    r = p.1.publish(goal).await;
                }
                if r.is_ok() {
                    r = p.3.publish(&s.diagnostics).await;
                }
                r
            }
            ViewOut::Map(m) => p.2.publish(&m).await,
        };
        if let Err(e) = r {
            tracing::warn!("publishing the operator topics: {e}");
        }
    }
}

impl RobotIo for Ros1Robot {
    fn poll(&mut self) -> Result<Option<RobotEvent>, RobotError> {
        let now = Instant::now();
        if let Some(wait) = self.next_tick.checked_duration_since(now) {
            std::thread::sleep(wait);
        }
        self.next_tick = self.next_tick.max(now - WALL_TICK) + WALL_TICK;
        if self.node.as_ref().is_some_and(|n| !n.is_ok()) {
            return Err(RobotError::Ros("the ROS node stopped".into()));
        }
        for _ in 0..INBOX {
            match self.inbox.try_recv() {
                Ok(a) => self.feed(a),
                Err(_) => break,
            }
        }
        let mut tick = self.inputs.take_tick(elapsed_ms(self.start));
        if let Some(g) = &mut self.gps {
            g.read_into(&mut tick.gps)?;
        }
        Ok(Some(RobotEvent::Tick(Box::new(tick))))
    }

    fn command(&mut self, now_ms: u64, motor: MotorCommand) -> Result<(), RobotError> {
        let motor = self.inputs.gate_motor(now_ms, motor);
        if let Some((v, w)) = self.outputs.command(now_ms, motor)
            && self.cmd.try_send(CmdOut::Drive(v, w)).is_err()
        {
            self.inbox_overflow = self.inbox_overflow.saturating_add(1);
        }
        Ok(())
    }

    fn wants_view(&self, now_ms: u64) -> ViewWants {
        self.outputs.wants_view(now_ms)
    }

    fn show(&mut self, view: &AgentView) {
        let world = &self.cfg.frames.world;
        if let Some(s) = self.outputs.state(view, &self.inputs.stats_values()) {
            let msgs = feed::state(s, world, wall_ns());
            let _ = self.view.try_send(ViewOut::State(Box::new(msgs)));
        }
        if let Some(g) = self.outputs.grid(view) {
            let grid = feed::grid(g, world, wall_ns());
            let _ = self.view.try_send(ViewOut::Map(Box::new(grid)));
        }
    }

    fn stop(&mut self, _now_ms: u64) {
        let (done, confirmed) = oneshot::channel();
        let cmd = self.cmd.clone();
        let sent = self.rt.block_on(async move {
            cmd.send(CmdOut::Stop(done)).await.is_ok()
                && tokio::time::timeout(STOP_FLUSH, confirmed).await.is_ok()
        });
        // The subscriber connections write asynchronously: give the zero twist
        // time to leave before the node unregisters.
        std::thread::sleep(STOP_FLUSH);
        if sent {
            tracing::info!("zero twist published on cmd_vel");
        } else {
            tracing::warn!("could not confirm the zero twist on cmd_vel");
        }
        self.node = None;
    }
}

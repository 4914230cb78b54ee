//! The simulated robots over ROS (`hil_sim run --processes --robot-io
//! ros1|ros2`): instead of the simulator sensor protocol, each simulated robot
//! gets the drivers a real one has — wheel odometry, an IMU, a GNSS fix
//! (`NavSatFix`, decoded from the simulated receiver's NMEA) and a laser scan
//! published under the namespace `/<robot>`, and a base controller obeying
//! `<robot>/…/cmd_vel` — and each `agent_fw` runs with `--robot ros1:…` or
//! `--robot ros2:…`, as on a Husky. The paper mission then runs end to end
//! with the real binaries talking real ROS.
//!
//! ROS time is wall time, so such a run is real time (`--time-scale 1`). With
//! `ros1` alone hil_sim starts a `roscore` of its own on a free loopback port;
//! `ros1:http://HOST:PORT` uses a running master. Everything is told to stay
//! on loopback (`ROS_IP=127.0.0.1`, `ROS_LOCALHOST_ONLY=1`) unless the
//! environment already says otherwise: the children through their
//! environment, the drivers (in this process) through the `hil_sim` binary's,
//! which it sets before it starts a thread. A library caller sets its own.

use std::path::Path;
use std::str::FromStr;

#[cfg(any(feature = "ros1", feature = "ros2"))]
use agent_fw::host::ros::convert::{ImuIn, ScanIn};
#[cfg(any(feature = "ros1", feature = "ros2"))]
use agent_fw::host::ros::msgs::driver::{
    DriverCounts, DriverOut, OdomOut, RobotDriver, fix_of_gps,
};
#[cfg(any(feature = "ros1", feature = "ros2"))]
use agent_fw::perception::gps::GpsReceiver;
#[cfg(any(feature = "ros1", feature = "ros2"))]
use agent_fw::types::MotorCommand;

#[cfg(any(feature = "ros1", feature = "ros2"))]
use crate::hardware::Measured;

use super::ProcessError;
use super::children::{ChildGuard, SpawnOptions};

/// How long a roscore gets to stop its master and rosout once interrupted.
pub const ROSCORE_GRACE: std::time::Duration = std::time::Duration::from_secs(5);
/// How long the base controller keeps obeying the last twist (a Husky's
/// `cmd_vel` timeout is 0.5 s).
pub const BASE_TIMEOUT_MS: u64 = 500;

/// How the agents reach their simulated robots.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum RobotIoKind {
    /// The simulator sensor protocol over TCP (`agent_fw --robot sim:ADDR`),
    /// every tick answered: simulated time may run faster than the wall.
    #[default]
    Sim,
    /// ROS 1: the master at this URL, or a roscore hil_sim starts (`None`).
    Ros1(Option<String>),
    /// ROS 2 on this DDS domain.
    Ros2(u16),
}

impl FromStr for RobotIoKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sim" => return Ok(RobotIoKind::Sim),
            "ros1" => return Ok(RobotIoKind::Ros1(None)),
            "ros2" => return Ok(RobotIoKind::Ros2(0)),
            _ => {}
        }
        if let Some(url) = s.strip_prefix("ros1:") {
            if !url.starts_with("http://") {
                return Err(format!(
                    "`{s}`: a ROS 1 master is named by its URL, e.g. ros1:http://127.0.0.1:11311"
                ));
            }
            return Ok(RobotIoKind::Ros1(Some(url.to_string())));
        }
        if let Some(d) = s.strip_prefix("ros2:") {
            // rmw's limit: ports must stay below 65536 for domains up to 232.
            return match d.parse::<u16>() {
                Ok(n) if n <= 232 => Ok(RobotIoKind::Ros2(n)),
                _ => Err(format!("`{s}`: a ROS 2 domain id is 0 to 232")),
            };
        }
        Err(format!(
            "`{s}`: expected sim, ros1, ros1:http://HOST:PORT, ros2 or ros2:DOMAIN_ID"
        ))
    }
}

impl std::fmt::Display for RobotIoKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotIoKind::Sim => write!(f, "sim"),
            RobotIoKind::Ros1(None) => write!(f, "ros1"),
            RobotIoKind::Ros1(Some(u)) => write!(f, "ros1:{u}"),
            RobotIoKind::Ros2(d) => write!(f, "ros2:{d}"),
        }
    }
}

impl RobotIoKind {
    pub fn is_ros(&self) -> bool {
        !matches!(self, RobotIoKind::Sim)
    }

    /// Refuses a kind this build cannot run, naming the feature it needs.
    pub fn check_built(&self) -> Result<(), ProcessError> {
        let missing = match self {
            RobotIoKind::Sim => None,
            RobotIoKind::Ros1(_) if !cfg!(feature = "ros1") => Some("ros1"),
            RobotIoKind::Ros2(_) if !cfg!(feature = "ros2") => Some("ros2"),
            _ => None,
        };
        match missing {
            Some(f) => Err(ProcessError::Setup(format!(
                "--robot-io {self}: this hil_sim was built without ROS (rebuild it with `--features {f}`)"
            ))),
            None => Ok(()),
        }
    }
}

/// The node and namespace of robot `name` (its topics are `/<name>/…`).
fn names(name: &str) -> (String, String) {
    (format!("outrider_{name}"), format!("/{name}"))
}

/// The `[ros]` table of robot `name`'s `agent.toml`: the default topics under
/// `/<name>`.
pub fn agent_ros_table(name: &str) -> String {
    let (node, ns) = names(name);
    format!("\n[ros]\nnode_name = \"{node}\"\nnamespace = \"{ns}\"\n")
}

/// The `[ros]` configuration robot `name`'s drivers publish by: the agent's
/// ([`agent_ros_table`]) with the drivers' node name.
pub fn driver_config(name: &str) -> agent_fw::host::ros::RosConfig {
    let (_, namespace) = names(name);
    agent_fw::host::ros::RosConfig {
        node_name: format!("hil_sim_{name}"),
        namespace,
        ..Default::default()
    }
}

/// The environment of every ROS process of a run: loopback only, unless the
/// caller's environment already chose.
pub fn loopback_env() -> Vec<(String, String)> {
    let unset = |k: &str| std::env::var_os(k).is_none();
    let mut env = Vec::new();
    if unset("ROS_IP") && unset("ROS_HOSTNAME") {
        env.push(("ROS_IP".into(), "127.0.0.1".into()));
    }
    if unset("ROS_LOCALHOST_ONLY") && unset("ROS_AUTOMATIC_DISCOVERY_RANGE") {
        env.push(("ROS_LOCALHOST_ONLY".into(), "1".into()));
    }
    env
}

/// A roscore started for the run (stopped with it), or a master given.
pub struct Master {
    pub url: String,
    _roscore: Option<ChildGuard>,
}

/// The ROS 1 master of a run: `given`, or a `roscore` started on a free
/// loopback port (its log in `logs`) once it accepts connections.
pub fn master(given: Option<&str>, logs: &Path) -> Result<Master, ProcessError> {
    if let Some(url) = given {
        return Ok(Master {
            url: url.to_string(),
            _roscore: None,
        });
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| ProcessError::Setup(format!("no free loopback port for roscore: {e}")))?
        .port();
    let mut env = loopback_env();
    env.push((
        "ROS_HOME".into(),
        logs.join("ros_home").display().to_string(),
    ));
    // Interrupted, roscore stops the rosmaster and rosout it started.
    let opts = SpawnOptions {
        env: &env,
        interrupt_first: Some(ROSCORE_GRACE),
        ..SpawnOptions::default()
    };
    let mut core = ChildGuard::spawn_with(
        "roscore",
        Path::new("roscore"),
        &["-p".to_string(), port.to_string()],
        &logs.join("roscore.log"),
        &opts,
    )
    .map_err(|e| match e {
        ProcessError::Spawn { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            ProcessError::Setup(
                "--robot-io ros1 starts a roscore, and none is on PATH: install ROS 1 (Debian: \
                 apt-get install ros-core) or name a running master with --robot-io ros1:http://HOST:PORT"
                    .into(),
            )
        }
        e => e,
    })?;
    let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    while std::net::TcpStream::connect_timeout(&addr, std::time::Duration::from_millis(200))
        .is_err()
    {
        if let Some(s) = core.try_wait() {
            return Err(ProcessError::ChildExited {
                name: "roscore".into(),
                status: s.to_string(),
                log: core.log.clone(),
                tail: core.log_tail(4000),
            });
        }
        if std::time::Instant::now() > until {
            return Err(ProcessError::Setup(format!(
                "roscore did not listen on {addr} within 30 s; its log: {}",
                core.log.display()
            )));
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    Ok(Master {
        url: format!("http://127.0.0.1:{port}"),
        _roscore: Some(core),
    })
}

/// One simulated robot's drivers (see the module doc).
#[cfg(any(feature = "ros1", feature = "ros2"))]
pub struct RosRobot {
    driver: Box<dyn RobotDriver>,
    odom: OdomOut,
    /// When the last odometry sample was taken (simulated ms).
    odom_t_ms: Option<u64>,
    gps: GpsReceiver,
    uere_m: f32,
    /// The newest twist and when it came (simulated ms).
    last_cmd: Option<(u64, MotorCommand)>,
}

#[cfg(any(feature = "ros1", feature = "ros2"))]
impl RosRobot {
    /// Robot `name`'s drivers on `io` (`master`: the ROS 1 master's URL);
    /// `uere_m`: the receiver's range error, for the fix's covariance.
    pub fn connect(
        io: &RobotIoKind,
        master: Option<&str>,
        name: &str,
        uere_m: f32,
    ) -> Result<RosRobot, ProcessError> {
        io.check_built()?;
        let cfg = driver_config(name);
        let err = |e: agent_fw::host::robot::RobotError| ProcessError::Protocol {
            agent: name.to_string(),
            why: e.to_string(),
        };
        let driver: Box<dyn RobotDriver> = match (io, master) {
            #[cfg(feature = "ros1")]
            (RobotIoKind::Ros1(_), Some(url)) => Box::new(
                agent_fw::host::ros::ros1::Ros1Driver::connect(url, &cfg, &cfg.node_name)
                    .map_err(err)?,
            ),
            #[cfg(feature = "ros2")]
            (RobotIoKind::Ros2(domain), _) => Box::new(
                agent_fw::host::ros::ros2::Ros2Driver::connect(*domain, &cfg, &cfg.node_name)
                    .map_err(err)?,
            ),
            _ => {
                return Err(ProcessError::Setup(format!(
                    "robot `{name}`: --robot-io {io} has no ROS drivers here"
                )));
            }
        };
        Ok(RosRobot {
            driver,
            odom: OdomOut::default(),
            odom_t_ms: None,
            gps: GpsReceiver::new(),
            uere_m,
            last_cmd: None,
        })
    }

    /// Publishes what the sensors measured at `now_ms`, stamped `wall_ns`;
    /// the odometry's pose integrates its twists over their own sample times.
    pub fn publish(
        &mut self,
        name: &str,
        now_ms: u64,
        wall_ns: i64,
        m: &Measured,
    ) -> Result<(), ProcessError> {
        let mut fix = None;
        let uere = self.uere_m;
        self.gps
            .push_bytes_each(now_ms, &m.gps, |g| fix = Some(fix_of_gps(g, uere)));
        if let Some(o) = m.odom {
            let (v, w) = (f64::from(o.v), f64::from(o.omega));
            let since = self.odom_t_ms.replace(o.t_ms).unwrap_or(o.t_ms);
            let dt_s = o.t_ms.saturating_sub(since) as f64 / 1000.0;
            let p = &mut self.odom;
            p.x += v * p.yaw.cos() * dt_s;
            p.y += v * p.yaw.sin() * dt_s;
            p.yaw = (p.yaw + w * dt_s).rem_euclid(std::f64::consts::TAU);
            (p.v, p.omega) = (v, w);
        }
        let out = DriverOut {
            odom: m.odom.map(|_| self.odom),
            imu: m.imu.map(|i| ImuIn {
                gyro_z: f64::from(i.gyro_z),
                accel_x: f64::from(i.accel_x),
                accel_y: f64::from(i.accel_y),
            }),
            fix,
            scan: m.scan.as_ref().map(|s| ScanIn {
                angle_min: s.angle_min,
                angle_increment: s.angle_increment,
                range_min: 0.0,
                range_max: s.range_max,
                ranges: &s.ranges,
            }),
        };
        self.driver
            .publish(wall_ns, &out)
            .map_err(|e| ProcessError::Protocol {
                agent: name.to_string(),
                why: e.to_string(),
            })
    }

    /// The base controller at `now_ms`: the newest twist, or a stop once none
    /// came for [`BASE_TIMEOUT_MS`] (a non-finite twist is a stop).
    pub fn motor(&mut self, now_ms: u64) -> MotorCommand {
        if let Some((v, w)) = self.driver.poll_cmd() {
            let cmd = MotorCommand {
                v: v as f32,
                omega: w as f32,
            };
            let finite = cmd.v.is_finite() && cmd.omega.is_finite();
            self.last_cmd = Some((now_ms, if finite { cmd } else { MotorCommand::STOP }));
        }
        match self.last_cmd {
            Some((at, cmd)) if now_ms.saturating_sub(at) <= BASE_TIMEOUT_MS => cmd,
            _ => MotorCommand::STOP,
        }
    }

    /// Messages published and twists received so far.
    pub fn counts(&self) -> DriverCounts {
        self.driver.counts()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_io_names_parse_and_bad_ones_say_what_is_expected() {
        assert_eq!("sim".parse(), Ok(RobotIoKind::Sim));
        assert_eq!("ros1".parse(), Ok(RobotIoKind::Ros1(None)));
        assert_eq!(
            "ros1:http://127.0.0.1:11311".parse(),
            Ok(RobotIoKind::Ros1(Some("http://127.0.0.1:11311".into())))
        );
        assert_eq!("ros2".parse(), Ok(RobotIoKind::Ros2(0)));
        assert_eq!("ros2:42".parse(), Ok(RobotIoKind::Ros2(42)));
        assert_eq!(
            "ros2:233".parse::<RobotIoKind>(),
            Err("`ros2:233`: a ROS 2 domain id is 0 to 232".into())
        );
        assert_eq!(
            "ros1:127.0.0.1:11311".parse::<RobotIoKind>(),
            Err("`ros1:127.0.0.1:11311`: a ROS 1 master is named by its URL, e.g. ros1:http://127.0.0.1:11311".into())
        );
        assert_eq!(
            "devices".parse::<RobotIoKind>(),
            Err(
                "`devices`: expected sim, ros1, ros1:http://HOST:PORT, ros2 or ros2:DOMAIN_ID"
                    .into()
            )
        );
        for k in ["sim", "ros1", "ros1:http://h:1", "ros2:3"] {
            assert_eq!(k.parse::<RobotIoKind>().expect(k).to_string(), k);
        }
    }

    #[test]
    fn the_drivers_and_the_agent_share_the_robots_namespace() {
        let table = agent_ros_table("husky");
        assert!(table.contains("namespace = \"/husky\""), "{table}");
        let d = driver_config("husky");
        assert_eq!(
            d.resolve(&d.topics.cmd_vel),
            "/husky/platform/cmd_vel_unstamped"
        );
        assert_eq!(d.resolve(&d.topics.odom), "/husky/platform/odom");
        assert_ne!(
            d.node_name, "outrider_husky",
            "two nodes cannot share a name"
        );
    }
}

//! Driving a robot through its ROS drivers (`--robot ros1:…`, `--robot
//! ros2[:DOMAIN]`): the `[ros]` table of `agent.toml` ([`RosConfig`]), the
//! sans-IO input side that every ROS transport shares ([`inputs`]: stale,
//! out-of-order, wrong-frame and non-finite samples counted and dropped, silent
//! sensors turned into a safe hold), the sans-IO output side ([`outputs`]: the
//! `cmd_vel` and view schedule, the views in neutral shapes), the conversions
//! to and from the ROS message shapes ([`convert`]), the messages of both ROS
//! versions with the agent's and the robot driver's copies into them
//! ([`msgs`]), and the transports: ROS 1
//! ([`ros1`], feature `ros1`: TCPROS through `roslibrust`) and ROS 2 (`ros2`,
//! feature `ros2`: DDS through `ros2-client` on RustDDS).
//!
//! Frames and units follow REP 103/105: the mission frame is ENU with its origin
//! at the mission datum (published as `frames.world`, default `map`); the body
//! frame is x forward, y left; twists are m/s and rad/s. Sample times come from
//! the message headers (ROS wall-clock time) mapped onto the agent's monotonic
//! clock by their age at arrival.

pub mod cloud;
pub mod convert;
pub mod fixed;
pub mod inputs;
#[cfg(any(feature = "ros1", feature = "ros2"))]
pub mod msgs;
pub mod outputs;
#[cfg(feature = "ros1")]
pub mod ros1;
#[cfg(feature = "ros2")]
pub mod ros2;

/// ROS time now (wall clock), ns since the epoch; 0 if the clock is before it.
#[cfg(any(feature = "ros1", feature = "ros2"))]
pub fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// Topic names (relative names resolve under [`RosConfig::namespace`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RosTopics {
    pub cmd_vel: String,
    pub odom: String,
    pub imu: String,
    /// `NavSatFix`; empty: no ROS fix (use `--gps serial:…` for an NMEA receiver).
    pub fix: String,
    /// `LaserScan`; empty: no LIDAR.
    pub scan: String,
    /// `PointCloud2` flattened to a scan (see [`cloud`]); empty: none.
    pub cloud: String,
    pub path: String,
    pub goal: String,
    pub map: String,
    pub diagnostics: String,
}

/// Frame ids: the ones Outrider publishes in, and the ones it expects on each
/// sensor (empty: any frame id is accepted).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RosFrames {
    /// The mission ENU frame (path, goal, map).
    pub world: String,
    /// The body frame (TwistStamped).
    pub base: String,
    pub odom: String,
    pub imu: String,
    pub gps: String,
    pub scan: String,
}

/// The `[ros]` table: Clearpath-style defaults (their ROS 2 layout, relative to
/// a namespace such as `/a200_0000`).
#[derive(Clone, Debug, PartialEq)]
pub struct RosConfig {
    /// Empty: `outrider_agent_<id>`.
    pub node_name: String,
    /// Prefix of relative topic names, e.g. `/a200_0000`; empty: the root.
    pub namespace: String,
    pub topics: RosTopics,
    pub frames: RosFrames,
    /// Publish `geometry_msgs/TwistStamped` instead of `Twist` on `cmd_vel`.
    pub cmd_vel_stamped: bool,
    /// `cmd_vel` period while driving (a zero command goes out at once).
    pub cmd_period_ms: u32,
    /// The watchdog: with no command from the agent for this long, a zero twist.
    pub cmd_timeout_ms: u32,
    /// A sample older (or further in the future) than this is stale.
    pub stale_ms: u32,
    /// Odometry or IMU silent for this long: the agent holds (zero twist).
    pub sensor_timeout_ms: u32,
    /// Path, goal and diagnostics period.
    pub state_period_ms: u32,
    /// Occupancy grid period.
    pub map_period_ms: u32,
    /// How a `PointCloud2` becomes a scan.
    pub cloud: cloud::Flatten,
    /// QoS: subscribe the sensors reliable (ROS 2) instead of best effort
    /// (rmw's sensor-data profile, which also matches reliable drivers).
    pub sensor_reliable: bool,
    /// QoS: the history depth (ROS 2) or queue size (ROS 1) of the sensor
    /// subscriptions and of `cmd_vel`.
    pub qos_depth: u32,
}

impl Default for RosConfig {
    fn default() -> Self {
        let s = |v: &str| v.to_string();
        RosConfig {
            node_name: String::new(),
            namespace: String::new(),
            topics: RosTopics {
                cmd_vel: s("platform/cmd_vel_unstamped"),
                odom: s("platform/odom"),
                imu: s("sensors/imu_0/data"),
                fix: s("sensors/gps_0/fix"),
                scan: s("sensors/lidar2d_0/scan"),
                cloud: String::new(),
                path: s("outrider/path"),
                goal: s("outrider/goal"),
                map: s("outrider/map"),
                diagnostics: s("/diagnostics"),
            },
            frames: RosFrames {
                world: s("map"),
                base: s("base_link"),
                odom: s("odom"),
                imu: s("imu_0_link"),
                gps: s("gps_0_link"),
                scan: s("lidar2d_0_laser"),
            },
            cmd_vel_stamped: false,
            cmd_period_ms: 50,
            cmd_timeout_ms: 250,
            stale_ms: 500,
            sensor_timeout_ms: 1000,
            state_period_ms: 500,
            map_period_ms: 2000,
            cloud: cloud::Flatten::default(),
            sensor_reliable: false,
            qos_depth: 10,
        }
    }
}

impl RosConfig {
    /// `topic` resolved against the namespace (a name starting with `/` is global).
    pub fn resolve(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            return topic.to_string();
        }
        let ns = self.namespace.trim_end_matches('/');
        if ns.is_empty() {
            format!("/{topic}")
        } else if ns.starts_with('/') {
            format!("{ns}/{topic}")
        } else {
            format!("/{ns}/{topic}")
        }
    }

    /// The node name for agent `agent`.
    pub fn node_name_for(&self, agent: u8) -> String {
        if self.node_name.is_empty() {
            format!("outrider_agent_{agent}")
        } else {
            self.node_name.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_topics_resolve_under_the_namespace_and_global_ones_stay() {
        let mut c = RosConfig::default();
        assert_eq!(c.resolve("platform/odom"), "/platform/odom");
        c.namespace = "/a200_0000/".into();
        assert_eq!(c.resolve("platform/odom"), "/a200_0000/platform/odom");
        c.namespace = "a200_0000".into();
        assert_eq!(c.resolve("platform/odom"), "/a200_0000/platform/odom");
        assert_eq!(c.resolve("/diagnostics"), "/diagnostics");
        assert_eq!(c.node_name_for(3), "outrider_agent_3");
        c.node_name = "scout".into();
        assert_eq!(c.node_name_for(3), "scout");
    }
}

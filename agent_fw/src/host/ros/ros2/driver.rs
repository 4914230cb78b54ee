//! A robot's drivers over ROS 2 ([`RobotDriver`]): publishes a robot's
//! odometry, IMU, fix and scan on the topics of a `[ros]` table (the
//! sensor-data profile, as Clearpath's drivers do) and takes the twists on its
//! `cmd_vel` (reliable, rclcpp's default profile). The simulator (`hil_sim run
//! --processes --robot-io ros2`) stands in for robots with it; the onboard
//! program never uses it.

use ros2_client::qos::WhenFull;
use ros2_client::{Context, Node, Publisher, Subscription};

use super::msgs::{Header, Imu, LaserScan, NavSatFix, Odometry, Twist, TwistStamped};
use super::{INBOX, advertise, command_qos, join, ros_err, sensor_qos, subscribe};
use crate::host::robot::RobotError;
use crate::host::ros::RosConfig;
use crate::host::ros::msgs::driver::{self, DriverCounts, DriverOut, RobotDriver};

enum CmdSub {
    Plain(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

/// One robot's drivers on a DDS domain.
pub struct Ros2Driver {
    odom: Publisher<Odometry>,
    imu: Publisher<Imu>,
    fix: Option<Publisher<NavSatFix>>,
    scan: Option<Publisher<LaserScan>>,
    cmd: CmdSub,
    cfg: RosConfig,
    counts: DriverCounts,
    /// Last: the participant goes after every entity of it.
    _node: Node,
    _context: Context,
}

impl Ros2Driver {
    /// Joins DDS domain `domain` as node `name`, advertises the sensors of
    /// `cfg` and subscribes its `cmd_vel` (a `TwistStamped` if
    /// `cfg.cmd_vel_stamped`).
    pub fn connect(domain: u16, cfg: &RosConfig, name: &str) -> Result<Ros2Driver, RobotError> {
        let (context, mut node, _) = join(domain, name)?;
        let t = &cfg.topics;
        let q = sensor_qos(cfg);
        let odom = advertise(&mut node, &cfg.resolve(&t.odom), "Odometry", q.clone())?;
        let imu = advertise(&mut node, &cfg.resolve(&t.imu), "Imu", q.clone())?;
        let fix = match t.fix.is_empty() {
            true => None,
            false => Some(advertise(
                &mut node,
                &cfg.resolve(&t.fix),
                "NavSatFix",
                q.clone(),
            )?),
        };
        let scan = match t.scan.is_empty() {
            true => None,
            false => Some(advertise(&mut node, &cfg.resolve(&t.scan), "LaserScan", q)?),
        };
        let cmd_topic = cfg.resolve(&t.cmd_vel);
        let cq = command_qos(WhenFull::Fail, cfg);
        let cmd = if cfg.cmd_vel_stamped {
            CmdSub::Stamped(subscribe(&mut node, &cmd_topic, "TwistStamped", &cq)?.sub)
        } else {
            CmdSub::Plain(subscribe(&mut node, &cmd_topic, "Twist", &cq)?.sub)
        };
        Ok(Ros2Driver {
            odom,
            imu,
            fix,
            scan,
            cmd,
            cfg: cfg.clone(),
            counts: DriverCounts::default(),
            _node: node,
            _context: context,
        })
    }
}

impl RobotDriver for Ros2Driver {
    fn publish(&mut self, now_ns: i64, out: &DriverOut<'_>) -> Result<(), RobotError> {
        let f = &self.cfg.frames;
        fn e(e: impl std::fmt::Debug) -> RobotError {
            ros_err("robot driver: publishing its sensors", e)
        }
        if let Some(o) = &out.odom {
            self.odom
                .publish(driver::odometry::<Header>(now_ns, f, o))
                .map_err(e)?;
        }
        if let Some(m) = &out.imu {
            self.imu
                .publish(driver::imu::<Header>(now_ns, &f.imu, m))
                .map_err(e)?;
        }
        if let (Some(p), Some(m)) = (&self.fix, &out.fix) {
            p.publish(driver::fix::<Header>(now_ns, &f.gps, m))
                .map_err(e)?;
        }
        if let (Some(p), Some(m)) = (&self.scan, &out.scan) {
            p.publish(driver::scan::<Header>(now_ns, &f.scan, m))
                .map_err(e)?;
        }
        self.counts.count(out);
        Ok(())
    }

    fn poll_cmd(&mut self) -> Option<(f64, f64)> {
        let sub = &self.cmd;
        driver::newest(&mut self.counts, INBOX, || match sub {
            CmdSub::Plain(s) => s.take().ok().flatten().map(|(m, _)| driver::command(&m)),
            CmdSub::Stamped(s) => s
                .take()
                .ok()
                .flatten()
                .map(|(m, _)| driver::command(&m.twist)),
        })
    }

    fn counts(&self) -> DriverCounts {
        self.counts
    }
}

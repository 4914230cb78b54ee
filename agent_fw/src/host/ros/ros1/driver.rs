//! A robot's drivers over ROS 1 ([`RobotDriver`]): publishes a robot's
//! odometry, IMU, fix and scan on the topics of a `[ros]` table and takes the
//! twists on its `cmd_vel`, as a Husky's base and sensor drivers do. The
//! simulator (`hil_sim run --processes --robot-io ros1`) stands in for robots
//! with it; the onboard program never uses it.

use std::sync::mpsc as std_mpsc;

use roslibrust::ros1::{NodeHandle, Publisher};

use super::msgs::{Header, Imu, LaserScan, NavSatFix, Odometry, Twist, TwistStamped};
use super::{INBOX, ros_err, start_node};
use crate::host::robot::RobotError;
use crate::host::ros::RosConfig;
use crate::host::ros::msgs::driver::{self, DriverCounts, DriverOut, RobotDriver};

/// One robot's drivers on a ROS 1 master.
pub struct Ros1Driver {
    rt: tokio::runtime::Runtime,
    odom: Publisher<Odometry>,
    imu: Publisher<Imu>,
    fix: Option<Publisher<NavSatFix>>,
    scan: Option<Publisher<LaserScan>>,
    cmd: std_mpsc::Receiver<(f64, f64)>,
    cfg: RosConfig,
    counts: DriverCounts,
    /// Last: the node unregisters after its topics.
    _node: NodeHandle,
}

impl Ros1Driver {
    /// Registers node `name` with the master at `master`, advertises the
    /// sensors of `cfg` and subscribes its `cmd_vel` (a `TwistStamped` if
    /// `cfg.cmd_vel_stamped`).
    pub fn connect(master: &str, cfg: &RosConfig, name: &str) -> Result<Ros1Driver, RobotError> {
        let (rt, node) = start_node(master, name)?;
        let t = &cfg.topics;
        let queue = usize::try_from(cfg.qos_depth).unwrap_or(usize::MAX);
        let (tx, cmd) = std_mpsc::sync_channel(INBOX);
        let cmd_topic = cfg.resolve(&t.cmd_vel);
        let stamped = cfg.cmd_vel_stamped;
        let (odom, imu, fix, scan) = rt
            .block_on(async {
                let odom = node.advertise(&cfg.resolve(&t.odom), queue, false).await?;
                let imu = node.advertise(&cfg.resolve(&t.imu), queue, false).await?;
                let fix = match t.fix.is_empty() {
                    true => None,
                    false => Some(node.advertise(&cfg.resolve(&t.fix), queue, false).await?),
                };
                let scan = match t.scan.is_empty() {
                    true => None,
                    false => Some(node.advertise(&cfg.resolve(&t.scan), queue, false).await?),
                };
                if stamped {
                    let mut s = node.subscribe::<TwistStamped>(&cmd_topic, queue).await?;
                    tokio::spawn(async move {
                        while let Some(r) = s.next().await {
                            if let Ok(m) = r
                                && tx.try_send(driver::command(&m.twist)).is_err()
                            {
                                break;
                            }
                        }
                    });
                } else {
                    let mut s = node.subscribe::<Twist>(&cmd_topic, queue).await?;
                    tokio::spawn(async move {
                        while let Some(r) = s.next().await {
                            if let Ok(m) = r
                                && tx.try_send(driver::command(&m)).is_err()
                            {
                                break;
                            }
                        }
                    });
                }
                Ok::<_, roslibrust::ros1::NodeError>((odom, imu, fix, scan))
            })
            .map_err(|e| ros_err(&format!("robot driver {name}: cannot set up its topics"), e))?;
        Ok(Ros1Driver {
            rt,
            odom,
            imu,
            fix,
            scan,
            cmd,
            cfg: cfg.clone(),
            counts: DriverCounts::default(),
            _node: node,
        })
    }
}

impl RobotDriver for Ros1Driver {
    fn publish(&mut self, now_ns: i64, out: &DriverOut<'_>) -> Result<(), RobotError> {
        let f = &self.cfg.frames;
        // The publishers' error type is not exported: keep its text.
        fn e(e: impl std::fmt::Display) -> String {
            e.to_string()
        }
        let r = self.rt.block_on(async {
            if let Some(o) = &out.odom {
                let m = driver::odometry::<Header>(now_ns, f, o);
                self.odom.publish(&m).await.map_err(e)?;
            }
            if let Some(m) = &out.imu {
                let m = driver::imu::<Header>(now_ns, &f.imu, m);
                self.imu.publish(&m).await.map_err(e)?;
            }
            if let (Some(p), Some(m)) = (&self.fix, &out.fix) {
                p.publish(&driver::fix::<Header>(now_ns, &f.gps, m))
                    .await
                    .map_err(e)?;
            }
            if let (Some(p), Some(m)) = (&self.scan, &out.scan) {
                p.publish(&driver::scan::<Header>(now_ns, &f.scan, m))
                    .await
                    .map_err(e)?;
            }
            Ok::<(), String>(())
        });
        r.map_err(|e| ros_err("robot driver: publishing its sensors", e))?;
        self.counts.count(out);
        Ok(())
    }

    fn poll_cmd(&mut self) -> Option<(f64, f64)> {
        let rx = &self.cmd;
        driver::newest(&mut self.counts, INBOX, || rx.try_recv().ok())
    }

    fn counts(&self) -> DriverCounts {
        self.counts
    }
}

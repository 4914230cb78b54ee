//! The robot driver's side of the messages, for both ROS versions: what a
//! robot's ROS drivers publish (wheel odometry, IMU, GNSS fix, laser scan),
//! built from the neutral shapes of [`convert`](super::super::convert), and the
//! twist its base controller obeys. `hil_sim run --processes --robot-io
//! ros1|ros2` stands in for a robot's drivers through [`RobotDriver`], so that
//! the onboard program runs against simulated robots over real ROS, exactly as
//! it would against a Husky's.

use super::{
    Fixed, Imu, LaserScan, NavSatFix, NavSatStatus, Odometry, PoseWithCovariance, Quaternion,
    RosHeader, Twist, TwistWithCovariance, Vector3,
};
use crate::host::robot::RobotError;
use crate::host::ros::RosFrames;
use crate::host::ros::convert::{self, FixIn, ImuIn, ScanIn};

/// Standard gravity, m/s² (an IMU's `linear_acceleration` includes it, REP 145).
pub const GRAVITY: f64 = 9.80665;
/// `NavSatFix.position_covariance_type`: approximated from the dilution.
pub const COVARIANCE_APPROXIMATED: u8 = 1;

/// Wheel odometry: the pose integrated in the odometry frame and the body twist.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OdomOut {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
}

/// What a robot's drivers publish in one tick (each sensor when it is due).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriverOut<'a> {
    pub odom: Option<OdomOut>,
    pub imu: Option<ImuIn>,
    pub fix: Option<FixIn>,
    pub scan: Option<ScanIn<'a>>,
}

/// Messages a driver published and twists it received.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DriverCounts {
    pub odom: u64,
    pub imu: u64,
    pub fix: u64,
    pub scan: u64,
    /// Twists received on `cmd_vel`.
    pub cmd_vel: u64,
}

impl DriverCounts {
    /// Counts what `out` publishes.
    pub fn count(&mut self, out: &DriverOut<'_>) {
        self.odom += u64::from(out.odom.is_some());
        self.imu += u64::from(out.imu.is_some());
        self.fix += u64::from(out.fix.is_some());
        self.scan += u64::from(out.scan.is_some());
    }
}

/// A robot's drivers on one ROS transport.
pub trait RobotDriver {
    /// Publishes `out`, stamped `now_ns` (ROS time).
    fn publish(&mut self, now_ns: i64, out: &DriverOut<'_>) -> Result<(), RobotError>;
    /// The newest twist received on `cmd_vel` since the last call, as
    /// (forward m/s, yaw rate rad/s); `None` if none came.
    fn poll_cmd(&mut self) -> Option<(f64, f64)>;
    fn counts(&self) -> DriverCounts;
}

/// The newest of the twists `next` yields (at most `max` of them), each
/// counted in `counts`.
pub fn newest(
    counts: &mut DriverCounts,
    max: usize,
    mut next: impl FnMut() -> Option<(f64, f64)>,
) -> Option<(f64, f64)> {
    let mut last = None;
    for _ in 0..max {
        let Some(c) = next() else { break };
        counts.cmd_vel += 1;
        last = Some(c);
    }
    last
}

/// The twist as (forward, yaw rate).
pub fn command(t: &Twist) -> (f64, f64) {
    (t.linear.x, t.angular.z)
}

fn yaw_quaternion(yaw: f64) -> Quaternion {
    let [x, y, z, w] = convert::yaw_quaternion(yaw as f32);
    Quaternion { x, y, z, w }
}

/// `nav_msgs/Odometry` in `frames.odom`, child `frames.base`.
pub fn odometry<H: RosHeader>(now_ns: i64, frames: &RosFrames, o: &OdomOut) -> Odometry<H> {
    let mut pose = PoseWithCovariance::default();
    pose.pose.position = Vector3 {
        x: o.x,
        y: o.y,
        z: 0.0,
    };
    pose.pose.orientation = yaw_quaternion(o.yaw);
    Odometry {
        header: H::at_ns(now_ns, &frames.odom),
        child_frame_id: frames.base.clone(),
        pose,
        twist: TwistWithCovariance {
            twist: super::feed::twist(o.v, o.omega),
            covariance: Fixed::default(),
        },
    }
}

/// `sensor_msgs/Imu` in `frame`, without an orientation (covariance −1).
pub fn imu<H: RosHeader>(now_ns: i64, frame: &str, m: &ImuIn) -> Imu<H> {
    let mut no_orientation = Fixed::<9>::default();
    no_orientation.0[0] = -1.0;
    Imu {
        header: H::at_ns(now_ns, frame),
        orientation: Quaternion::default(),
        orientation_covariance: no_orientation,
        angular_velocity: Vector3 {
            x: 0.0,
            y: 0.0,
            z: m.gyro_z,
        },
        angular_velocity_covariance: Fixed::default(),
        linear_acceleration: Vector3 {
            x: m.accel_x,
            y: m.accel_y,
            z: GRAVITY,
        },
        linear_acceleration_covariance: Fixed::default(),
    }
}

/// `sensor_msgs/NavSatFix` in `frame`.
pub fn fix<H: RosHeader>(now_ns: i64, frame: &str, m: &FixIn) -> NavSatFix<H> {
    NavSatFix {
        header: H::at_ns(now_ns, frame),
        status: NavSatStatus {
            status: m.status,
            // SERVICE_GPS.
            service: 1,
        },
        latitude: m.latitude,
        longitude: m.longitude,
        altitude: m.altitude,
        position_covariance: Fixed(m.covariance),
        position_covariance_type: m.covariance_type,
    }
}

/// `sensor_msgs/LaserScan` in `frame`.
pub fn scan<H: RosHeader>(now_ns: i64, frame: &str, m: &ScanIn<'_>) -> LaserScan<H> {
    let beams = m.ranges.len().saturating_sub(1) as f32;
    LaserScan {
        header: H::at_ns(now_ns, frame),
        angle_min: m.angle_min,
        angle_max: m.angle_min + beams * m.angle_increment,
        angle_increment: m.angle_increment,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: m.range_min,
        range_max: m.range_max,
        ranges: m.ranges.to_vec(),
        intensities: Vec::new(),
    }
}

/// A GNSS receiver's fix as a driver reports it: `σ = HDOP × uere_m` on the
/// diagonal (vertical 2σ), approximated; no fix (or no position) is status −1.
pub fn fix_of_gps(g: &crate::perception::gps::GpsFix, uere_m: f32) -> FixIn {
    use crate::perception::gps::FixQuality;
    let sigma = f64::from(g.hdop.unwrap_or(convert::ASSUMED_HDOP) * uere_m);
    let h = sigma * sigma;
    let status = match g.quality {
        FixQuality::Gps => 0,
        q if q.is_measured() => 1,
        _ => -1,
    };
    FixIn {
        status,
        latitude: g.lat_deg,
        longitude: g.lon_deg,
        altitude: g.alt_m.map_or(f64::NAN, f64::from),
        covariance: [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, 4.0 * h],
        covariance_type: COVARIANCE_APPROXIMATED,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::ros::convert::gps_fix;
    use crate::perception::gps::{FixMode, FixQuality, GpsFix};

    /// A header of neither ROS version, for the round trips.
    #[derive(Clone, Debug, Default, PartialEq)]
    struct H(i64, String);

    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct T(i64);

    impl crate::host::ros::msgs::RosTime for T {
        fn ns(&self) -> i64 {
            self.0
        }
        fn from_ns(ns: i64) -> T {
            T(ns)
        }
    }

    impl RosHeader for H {
        type Time = T;
        fn new(stamp: T, frame_id: &str) -> H {
            H(stamp.0, frame_id.into())
        }
        fn stamp(&self) -> T {
            T(self.0)
        }
        fn frame_id(&self) -> &str {
            &self.1
        }
    }

    #[test]
    fn what_a_driver_publishes_is_what_the_agent_reads() {
        use crate::host::ros::RosConfig;
        use crate::host::ros::inputs::RosInputs;
        use crate::host::ros::msgs::feed::Sensor;
        let cfg = RosConfig::default();
        let mut inputs = RosInputs::new(&cfg, 2.5, 0);
        let now_ns = 1_700_000_000_000_000_000;
        let o = OdomOut {
            x: 3.0,
            y: -1.0,
            yaw: 0.5,
            v: 1.25,
            omega: -0.2,
        };
        let odom = odometry::<H>(now_ns, &cfg.frames, &o);
        assert_eq!(
            (odom.header.1.as_str(), odom.child_frame_id.as_str()),
            ("odom", "base_link")
        );
        odom.feed(&mut inputs, 10, now_ns);
        let i = ImuIn {
            gyro_z: 0.3,
            accel_x: 0.1,
            accel_y: -0.05,
        };
        imu::<H>(now_ns, &cfg.frames.imu, &i).feed(&mut inputs, 10, now_ns);
        let ranges = [4.0f32, f32::INFINITY, 7.5];
        let s = ScanIn {
            angle_min: -0.5,
            angle_increment: 0.5,
            range_min: 0.1,
            range_max: 30.0,
            ranges: &ranges,
        };
        let ls = scan::<H>(now_ns, &cfg.frames.scan, &s);
        assert_eq!(ls.angle_max, 0.5);
        ls.feed(&mut inputs, 10, now_ns);
        let tick = inputs.take_tick(10);
        let od = tick.odom.expect("odometry accepted");
        assert_eq!((od.v, od.omega), (1.25, -0.2));
        let im = tick.imu.expect("IMU accepted");
        assert_eq!((im.gyro_z, im.accel_x, im.accel_y), (0.3, 0.1, -0.05));
        let sc = tick.scan.expect("scan accepted");
        assert_eq!(sc.ranges.as_slice(), &ranges);
        assert_eq!((sc.angle_min, sc.angle_increment), (-0.5, 0.5));
    }

    #[test]
    fn the_newest_twist_wins_and_every_one_is_counted_up_to_the_bound() {
        let mut counts = DriverCounts::default();
        let mut queue = vec![(0.5, 0.0), (1.0, 0.1), (1.5, 0.2)].into_iter();
        assert_eq!(newest(&mut counts, 8, || queue.next()), Some((1.5, 0.2)));
        assert_eq!(counts.cmd_vel, 3);
        let mut endless = || Some((2.0, 0.0));
        assert_eq!(newest(&mut counts, 4, &mut endless), Some((2.0, 0.0)));
        assert_eq!(counts.cmd_vel, 7, "bounded by `max`");
        assert_eq!(newest(&mut counts, 4, || None), None);
    }

    #[test]
    fn a_receivers_fix_survives_the_trip_through_navsatfix() {
        let g = GpsFix {
            lat_deg: 47.5,
            lon_deg: 8.25,
            alt_m: Some(412.0),
            quality: FixQuality::Dgps,
            mode: FixMode::Fix3D,
            hdop: Some(1.6),
            sats: 9,
            ..GpsFix::default()
        };
        let m = fix_of_gps(&g, 2.5);
        assert_eq!(m.status, 1);
        assert_eq!(m.covariance[0], 16.0);
        let back = gps_fix(5, &m, 2.5).expect("a fix");
        assert_eq!((back.lat_deg, back.lon_deg), (47.5, 8.25));
        assert!((back.hdop.expect("hdop") - 1.6).abs() < 1e-6);
        assert_eq!(back.quality, FixQuality::Dgps);
        let lost = fix_of_gps(
            &GpsFix {
                quality: FixQuality::None,
                ..g
            },
            2.5,
        );
        assert_eq!(lost.status, -1);
        assert!(gps_fix(5, &lost, 2.5).is_err());
    }
}

//! The ROS 2 instances of the shared messages ([`crate::host::ros::msgs`]):
//! on a DDS wire a ROS 2 message is its IDL struct in plain CDR (XCDR1, little
//! endian after the encapsulation header: each primitive aligned to its size,
//! `u32` lengths before strings, NUL-terminated, and sequences; none before
//! fixed arrays). ROS 2 differs from ROS 1 where it matters here: `Header` has
//! no `seq`, `builtin_interfaces/Time` is `{int32 sec, uint32 nanosec}`, and
//! `DiagnosticStatus.level` is a `byte` (`u8`). [`TYPES`] names each type as
//! DDS sees it (`<pkg>::msg::dds_::<Type>_`: its package and type name).

use serde::{Deserialize, Serialize};

use crate::host::ros::msgs::{self as m, RosHeader, RosTime};

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl RosTime for Time {
    fn ns(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Clamped to the `i32` seconds.
    fn from_ns(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        Time {
            sec: i32::try_from(sec).unwrap_or(if sec < 0 { i32::MIN } else { i32::MAX }),
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl RosHeader for Header {
    type Time = Time;

    fn new(stamp: Time, frame_id: &str) -> Header {
        Header {
            stamp,
            frame_id: frame_id.to_string(),
        }
    }

    fn stamp(&self) -> Time {
        self.stamp
    }

    fn frame_id(&self) -> &str {
        &self.frame_id
    }
}

pub type Twist = m::Twist;
pub type TwistStamped = m::TwistStamped<Header>;
pub type PoseStamped = m::PoseStamped<Header>;
pub type Odometry = m::Odometry<Header>;
pub type Imu = m::Imu<Header>;
pub type NavSatFix = m::NavSatFix<Header>;
pub type LaserScan = m::LaserScan<Header>;
pub type PointCloud2 = m::PointCloud2<Header>;
pub type Path = m::Path<Header>;
pub type OccupancyGrid = m::OccupancyGrid<Header, Time>;
/// `diagnostic_msgs/DiagnosticStatus` (`level` is a ROS 2 `byte`: `u8`).
pub type DiagnosticStatus = m::DiagnosticStatus<u8>;
pub type DiagnosticArray = m::DiagnosticArray<Header, u8>;

macro_rules! ros_messages {
    ($($t:ident = $pkg:literal),* $(,)?) => {
        $( impl ros2_client::Message for $t {} )*
        /// Each message type this transport publishes or subscribes: (Rust
        /// name, ROS 2 package, ROS 2 type name).
        pub const TYPES: &[(&str, &str, &str)] = &[ $( (stringify!($t), $pkg, stringify!($t)) ),* ];
    };
}

ros_messages! {
    Twist = "geometry_msgs",
    TwistStamped = "geometry_msgs",
    PoseStamped = "geometry_msgs",
    Odometry = "nav_msgs",
    Path = "nav_msgs",
    OccupancyGrid = "nav_msgs",
    Imu = "sensor_msgs",
    NavSatFix = "sensor_msgs",
    LaserScan = "sensor_msgs",
    PointCloud2 = "sensor_msgs",
    DiagnosticArray = "diagnostic_msgs",
}

/// The ROS 2 package of message type `rust_name` (one of [`TYPES`]).
pub fn package_of(rust_name: &str) -> &'static str {
    TYPES
        .iter()
        .find(|(n, _, _)| *n == rust_name)
        .map_or("", |t| t.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::ros::msgs::{Fixed, PointField};
    use serde::de::DeserializeOwned;

    fn cdr<T: Serialize>(m: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).expect("serialize")
    }

    fn back<T: DeserializeOwned>(b: &[u8]) -> T {
        cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(b)
            .expect("deserialize")
            .0
    }

    #[test]
    fn dds_names_are_the_rmw_ones() {
        let dds = |ty: &str| ros2_client::MessageTypeName::new(package_of(ty), ty).dds_msg_type();
        assert_eq!(dds("Twist"), "geometry_msgs::msg::dds_::Twist_");
        assert_eq!(dds("NavSatFix"), "sensor_msgs::msg::dds_::NavSatFix_");
        assert_eq!(package_of("DiagnosticArray"), "diagnostic_msgs");
        assert_eq!(package_of("LaserScan"), "sensor_msgs");
        assert_eq!(package_of("Nope"), "");
    }

    #[test]
    fn a_header_is_sec_nanosec_then_the_frame_id_with_its_nul() {
        let h = Header {
            stamp: Time {
                sec: -2,
                nanosec: 7,
            },
            frame_id: "odom".into(),
        };
        let b = cdr(&h);
        assert_eq!(b[..4], (-2i32).to_le_bytes());
        assert_eq!(b[4..8], 7u32.to_le_bytes());
        assert_eq!(b[8..12], 5u32.to_le_bytes(), "the length counts the NUL");
        assert_eq!(&b[12..], b"odom\0");
        assert_eq!(back::<Header>(&b), h);
    }

    #[test]
    fn cdr_aligns_doubles_after_a_header_and_round_trips_an_odometry() {
        let mut o = Odometry {
            header: Header {
                stamp: Time::from_ns(1_700_000_000_123_456_789),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        };
        o.twist.twist.linear.x = 1.25;
        o.pose.covariance = Fixed(core::array::from_fn(|i| i as f64));
        let b = cdr(&o);
        // header 17 → pad to 20, child_frame_id 4 + 10 = 34 → pad to 40,
        // pose 7 + 36 doubles, twist 6 + 36 doubles.
        assert_eq!(b.len(), 40 + 8 * (43 + 42));
        assert_eq!(b[40..48], 0f64.to_le_bytes());
        assert_eq!(back::<Odometry>(&b), o);
    }

    #[test]
    fn a_diagnostic_level_is_one_byte() {
        let d = DiagnosticStatus {
            level: 2,
            name: "n".into(),
            ..DiagnosticStatus::default()
        };
        let b = cdr(&d);
        assert_eq!(b[0], 2);
        assert_eq!(b[1..4], [0, 0, 0], "padding before the name's length");
        assert_eq!(b[4..8], 2u32.to_le_bytes());
        assert_eq!(back::<DiagnosticStatus>(&b), d);
    }

    #[test]
    fn a_cloud_carries_its_fields_bools_as_bytes_and_its_data_as_a_byte_sequence() {
        let c = PointCloud2 {
            header: Header::default(),
            height: 1,
            width: 2,
            fields: vec![PointField {
                name: "x".into(),
                offset: 0,
                datatype: 7,
                count: 1,
            }],
            is_bigendian: true,
            point_step: 4,
            row_step: 8,
            data: vec![1, 2, 3, 4, 5, 6, 7, 8],
            is_dense: true,
        };
        let b = cdr(&c);
        // header: 8 + 4 + 1 ("") = 13, pad to 16; height, width, the
        // fields' count at 24; the field: "x" (length 2 at 28, bytes at 32),
        // offset at 36, datatype at 40, pad, count at 44; then the flag at 48,
        // the steps at 52 and 56, the data's length at 60, its bytes at 64.
        assert_eq!(b[16..20], 1u32.to_le_bytes());
        assert_eq!(b[24..28], 1u32.to_le_bytes(), "one field");
        assert_eq!(b[28..32], 2u32.to_le_bytes());
        assert_eq!(&b[32..34], b"x\0");
        assert_eq!(b[40], 7, "datatype");
        assert_eq!(b[44..48], 1u32.to_le_bytes(), "count");
        assert_eq!(b[48], 1, "is_bigendian: one byte");
        assert_eq!(b[60..64], 8u32.to_le_bytes(), "the data's length");
        assert_eq!(b[64..72], [1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(b[72], 1, "is_dense");
        assert_eq!(b.len(), 73);
        assert_eq!(back::<PointCloud2>(&b), c);
    }

    #[test]
    fn time_from_ns_splits_and_clamps() {
        let t = Time::from_ns(1_500_000_001);
        assert_eq!((t.sec, t.nanosec), (1, 500_000_001));
        assert_eq!(t.ns(), 1_500_000_001);
        assert_eq!(Time::from_ns(i64::MAX).sec, i32::MAX);
        let neg = Time::from_ns(-1);
        assert_eq!((neg.sec, neg.nanosec), (-1, 999_999_999));
    }
}

//! The ROS 1 instances of the shared messages ([`crate::host::ros::msgs`]):
//! ROS 1's `time` and `std_msgs/Header` (with its `seq`), and each message's
//! type name, MD5 sum and full definition for the TCPROS connection header.
//! The ROS 1 wire format is the fields in order, little endian, `u32` lengths
//! before strings and variable arrays. The definitions in `defs/` are the
//! standard ones (`gendeps --cat`), and a test recomputes every MD5 sum from
//! them, so a field typed wrong in the shared structs cannot hide.

use roslibrust::{MessageDescriptor, RosMessageType};
use serde::{Deserialize, Serialize};

use crate::host::ros::msgs::{self as m, RosHeader, RosTime};

macro_rules! messages {
    ($( $(#[$m:meta])* $name:ident = $generic:ty, $ros:literal, $md5:literal, $def:literal; )*) => {
        $(
            $(#[$m])*
            pub type $name = $generic;
            impl RosMessageType for $name {
                const DESCRIPTION: MessageDescriptor = MessageDescriptor::new::<Self>(
                    $ros, $md5, include_str!(concat!("defs/", $def)), "", &[0; 32],
                );
            }
        )*
        /// Every message type above: (ROS name, MD5 sum, definition), for the MD5 test.
        #[cfg(test)]
        pub const ALL: &[(&str, &str, &str)] = &[
            $( ($ros, $md5, include_str!(concat!("defs/", $def))), )*
        ];
    };
}

/// `time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub secs: u32,
    pub nsecs: u32,
}

impl RosTime for Time {
    fn ns(&self) -> i64 {
        i64::from(self.secs) * 1_000_000_000 + i64::from(self.nsecs)
    }

    /// Clamped to the `u32` seconds of ROS 1.
    fn from_ns(ns: i64) -> Time {
        let secs = ns.div_euclid(1_000_000_000);
        Time {
            secs: u32::try_from(secs.max(0)).unwrap_or(u32::MAX),
            nsecs: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub seq: u32,
    pub stamp: Time,
    pub frame_id: String,
}

impl RosHeader for Header {
    type Time = Time;

    fn new(stamp: Time, frame_id: &str) -> Header {
        Header {
            seq: 0,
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

/// `diagnostic_msgs/DiagnosticStatus` (`level` is a ROS 1 `byte`: `int8`).
pub type DiagnosticStatus = m::DiagnosticStatus<i8>;
/// `nav_msgs/MapMetaData`.
pub type MapMetaData = m::MapMetaData<Time>;

messages! {
    /// `geometry_msgs/Twist`.
    Twist = m::Twist, "geometry_msgs/Twist", "9f195f881246fdfa2798d1d3eebca84a", "twist.msg";
    /// `geometry_msgs/TwistStamped`.
    TwistStamped = m::TwistStamped<Header>, "geometry_msgs/TwistStamped", "98d34b0043a2093cf9d9345ab6eef12e", "twiststamped.msg";
    /// `geometry_msgs/PoseStamped`.
    PoseStamped = m::PoseStamped<Header>, "geometry_msgs/PoseStamped", "d3812c3cbc69362b77dc0b19b345f8f5", "posestamped.msg";
    /// `sensor_msgs/Imu`.
    Imu = m::Imu<Header>, "sensor_msgs/Imu", "6a62c6daae103f4ff57a132d6f95cec2", "imu.msg";
    /// `sensor_msgs/NavSatFix`.
    NavSatFix = m::NavSatFix<Header>, "sensor_msgs/NavSatFix", "2d3a8cd499b9b4a0249fb98fd05cfa48", "navsatfix.msg";
    /// `sensor_msgs/LaserScan`.
    LaserScan = m::LaserScan<Header>, "sensor_msgs/LaserScan", "90c7ef2dc6895d81024acba2ac42f369", "laserscan.msg";
    /// `sensor_msgs/PointCloud2`.
    PointCloud2 = m::PointCloud2<Header>, "sensor_msgs/PointCloud2", "1158d486dd51d683ce2f1be655c3c181", "pointcloud2.msg";
    /// `nav_msgs/Odometry`.
    Odometry = m::Odometry<Header>, "nav_msgs/Odometry", "cd5e73d190d741a2f92e81eda573aca7", "odometry.msg";
    /// `nav_msgs/Path`.
    Path = m::Path<Header>, "nav_msgs/Path", "6227e2b7e9cce15051f669a5e197bbf7", "path.msg";
    /// `nav_msgs/OccupancyGrid`.
    OccupancyGrid = m::OccupancyGrid<Header, Time>, "nav_msgs/OccupancyGrid", "3381f2d731d4076ec5c71b0759edbe4e", "occupancygrid.msg";
    /// `diagnostic_msgs/DiagnosticArray`.
    DiagnosticArray = m::DiagnosticArray<Header, i8>, "diagnostic_msgs/DiagnosticArray", "60810da900de1dd6ddd437c3503511da", "diagnosticarray.msg";
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::ros::msgs::{Fixed, PoseWithCovariance, Vector3};

    #[test]
    fn every_md5_sum_is_the_one_computed_from_its_definition() {
        for (name, md5, def) in ALL {
            let computed = roslibrust::md5sum::from_message_definition(name, def)
                .unwrap_or_else(|e| panic!("{name}: {e:?}"));
            assert_eq!(&computed, md5, "{name}");
        }
    }

    #[test]
    fn a_twist_is_six_float64s_on_the_wire() {
        let t = Twist {
            linear: Vector3 {
                x: 1.5,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -0.25,
            },
        };
        let mut bytes = Vec::new();
        t.serialize(&mut roslibrust_serde_rosmsg::Serializer::new(&mut bytes))
            .expect("serialize");
        assert_eq!(bytes.len(), 48);
        assert_eq!(bytes[..8], 1.5f64.to_le_bytes());
        assert_eq!(bytes[40..], (-0.25f64).to_le_bytes());
    }

    #[test]
    fn fixed_arrays_carry_no_length_and_round_trip() {
        let p = PoseWithCovariance {
            covariance: Fixed(core::array::from_fn(|i| i as f64)),
            ..PoseWithCovariance::default()
        };
        let mut bytes = Vec::new();
        p.serialize(&mut roslibrust_serde_rosmsg::Serializer::new(&mut bytes))
            .expect("serialize");
        assert_eq!(bytes.len(), 8 * (7 + 36));
        let back: PoseWithCovariance =
            roslibrust_serde_rosmsg::from_slice_known_length(&bytes, bytes.len() as u32)
                .expect("deserialize");
        assert_eq!(back, p);
    }
}

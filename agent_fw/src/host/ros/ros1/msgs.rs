//! The ROS 1 messages Outrider speaks, as serde structs in field order (the
//! ROS 1 wire format is the fields in order, little endian, `u32` lengths
//! before strings and variable arrays), each with its type name, MD5 sum and
//! full definition for the TCPROS connection header. The definitions in
//! `defs/` are the standard ones (`gendeps --cat`), and a test recomputes every
//! MD5 sum from them, so a field typed wrong here cannot hide.

use roslibrust::{MessageDescriptor, RosMessageType};
use serde::{Deserialize, Serialize};

pub use crate::host::ros::fixed::Fixed;

macro_rules! messages {
    ($( $(#[$m:meta])* $name:ident = $ros:literal, $md5:literal, $def:literal { $($field:ident : $ty:ty),* $(,)? } )*) => {
        $(
            $(#[$m])*
            #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
            pub struct $name { $(pub $field: $ty),* }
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

impl Time {
    /// Nanoseconds (0 for an unset stamp).
    pub fn ns(&self) -> i64 {
        i64::from(self.secs) * 1_000_000_000 + i64::from(self.nsecs)
    }

    /// From nanoseconds since the epoch (clamped to the `u32` seconds of ROS 1).
    pub fn from_ns(ns: i64) -> Time {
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

/// `geometry_msgs/Vector3` (also `Point`: the same fields).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Fixed<36>,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Fixed<36>,
}

/// `sensor_msgs/NavSatStatus`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}

/// `nav_msgs/MapMetaData`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    pub map_load_time: Time,
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    pub origin: Pose,
}

/// `sensor_msgs/PointField`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus` (`level` is a ROS 1 `byte`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: i8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

messages! {
    /// `geometry_msgs/Twist`.
    #[derive(Copy)]
    Twist = "geometry_msgs/Twist", "9f195f881246fdfa2798d1d3eebca84a", "twist.msg" {
        linear: Vector3, angular: Vector3,
    }
    /// `geometry_msgs/TwistStamped`.
    TwistStamped = "geometry_msgs/TwistStamped", "98d34b0043a2093cf9d9345ab6eef12e", "twiststamped.msg" {
        header: Header, twist: Twist,
    }
    /// `geometry_msgs/PoseStamped`.
    PoseStamped = "geometry_msgs/PoseStamped", "d3812c3cbc69362b77dc0b19b345f8f5", "posestamped.msg" {
        header: Header, pose: Pose,
    }
    /// `sensor_msgs/Imu`.
    Imu = "sensor_msgs/Imu", "6a62c6daae103f4ff57a132d6f95cec2", "imu.msg" {
        header: Header,
        orientation: Quaternion,
        orientation_covariance: Fixed<9>,
        angular_velocity: Vector3,
        angular_velocity_covariance: Fixed<9>,
        linear_acceleration: Vector3,
        linear_acceleration_covariance: Fixed<9>,
    }
    /// `sensor_msgs/NavSatFix`.
    NavSatFix = "sensor_msgs/NavSatFix", "2d3a8cd499b9b4a0249fb98fd05cfa48", "navsatfix.msg" {
        header: Header,
        status: NavSatStatus,
        latitude: f64,
        longitude: f64,
        altitude: f64,
        position_covariance: Fixed<9>,
        position_covariance_type: u8,
    }
    /// `sensor_msgs/LaserScan`.
    LaserScan = "sensor_msgs/LaserScan", "90c7ef2dc6895d81024acba2ac42f369", "laserscan.msg" {
        header: Header,
        angle_min: f32,
        angle_max: f32,
        angle_increment: f32,
        time_increment: f32,
        scan_time: f32,
        range_min: f32,
        range_max: f32,
        ranges: Vec<f32>,
        intensities: Vec<f32>,
    }
    /// `sensor_msgs/PointCloud2`.
    PointCloud2 = "sensor_msgs/PointCloud2", "1158d486dd51d683ce2f1be655c3c181", "pointcloud2.msg" {
        header: Header,
        height: u32,
        width: u32,
        fields: Vec<PointField>,
        is_bigendian: bool,
        point_step: u32,
        row_step: u32,
        data: Vec<u8>,
        is_dense: bool,
    }
    /// `nav_msgs/Odometry`.
    Odometry = "nav_msgs/Odometry", "cd5e73d190d741a2f92e81eda573aca7", "odometry.msg" {
        header: Header,
        child_frame_id: String,
        pose: PoseWithCovariance,
        twist: TwistWithCovariance,
    }
    /// `nav_msgs/Path`.
    Path = "nav_msgs/Path", "6227e2b7e9cce15051f669a5e197bbf7", "path.msg" {
        header: Header, poses: Vec<PoseStamped>,
    }
    /// `nav_msgs/OccupancyGrid`.
    OccupancyGrid = "nav_msgs/OccupancyGrid", "3381f2d731d4076ec5c71b0759edbe4e", "occupancygrid.msg" {
        header: Header, info: MapMetaData, data: Vec<i8>,
    }
    /// `diagnostic_msgs/DiagnosticArray`.
    DiagnosticArray = "diagnostic_msgs/DiagnosticArray", "60810da900de1dd6ddd437c3503511da", "diagnosticarray.msg" {
        header: Header, status: Vec<DiagnosticStatus>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

//! The ROS messages Outrider speaks, once for both ROS versions: serde structs
//! in field order, generic over what differs between ROS 1 and ROS 2 — the
//! header (ROS 1's `std_msgs/Header` has a `seq`), the time (`{u32 secs, u32
//! nsecs}` against `{i32 sec, u32 nanosec}`) and the diagnostic level's type
//! (`int8` against `byte`). Each transport names its instances (`ros1::msgs`,
//! `ros2::msgs`) and adds what its middleware needs (ROS 1 MD5 sums and
//! definitions; ROS 2 type names); the wire layout follows from the field order
//! here and is tested there.
//!
//! The copies between these messages and the transport-neutral shapes of
//! [`super::convert`] live here too, written once: the agent's side
//! ([`feed`]: sensors in, views out) and the robot driver's side
//! ([`driver`]: sensors out, `cmd_vel` in) that the simulator uses to stand
//! in for a robot.

use serde::{Deserialize, Serialize};

pub use super::fixed::Fixed;

pub mod driver;
pub mod feed;

/// A ROS time stamp.
pub trait RosTime: Copy + Default {
    /// Nanoseconds since the epoch (0 for an unset stamp).
    fn ns(&self) -> i64;
    /// From nanoseconds since the epoch, clamped to what the type holds.
    fn from_ns(ns: i64) -> Self;
}

/// A `std_msgs/Header` of either ROS version.
pub trait RosHeader: Clone + Default {
    type Time: RosTime;
    /// A header stamped `stamp` in frame `frame_id`.
    fn new(stamp: Self::Time, frame_id: &str) -> Self;
    fn stamp(&self) -> Self::Time;
    fn frame_id(&self) -> &str;
    /// A header stamped `ns` (ROS time) in frame `frame_id`.
    fn at_ns(ns: i64, frame_id: &str) -> Self {
        Self::new(Self::Time::from_ns(ns), frame_id)
    }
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

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped<H> {
    pub header: H,
    pub twist: Twist,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Fixed<36>,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped<H> {
    pub header: H,
    pub pose: Pose,
}

/// `nav_msgs/Odometry`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry<H> {
    pub header: H,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `sensor_msgs/Imu`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu<H> {
    pub header: H,
    pub orientation: Quaternion,
    pub orientation_covariance: Fixed<9>,
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: Fixed<9>,
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: Fixed<9>,
}

/// `sensor_msgs/NavSatStatus`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}

/// `sensor_msgs/NavSatFix`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatFix<H> {
    pub header: H,
    pub status: NavSatStatus,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: Fixed<9>,
    pub position_covariance_type: u8,
}

/// `sensor_msgs/LaserScan`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan<H> {
    pub header: H,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
    pub intensities: Vec<f32>,
}

/// `sensor_msgs/PointField`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// `sensor_msgs/PointCloud2`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2<H> {
    pub header: H,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: Vec<u8>,
    pub is_dense: bool,
}

/// `nav_msgs/Path`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path<H> {
    pub header: H,
    pub poses: Vec<PoseStamped<H>>,
}

/// `nav_msgs/MapMetaData`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData<T> {
    pub map_load_time: T,
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    pub origin: Pose,
}

/// `nav_msgs/OccupancyGrid` (`T`: the header's time).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid<H, T> {
    pub header: H,
    pub info: MapMetaData<T>,
    pub data: Vec<i8>,
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus` (`L`: the level, ROS 1 `int8`, ROS 2 `byte`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus<L> {
    pub level: L,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray<H, L> {
    pub header: H,
    pub status: Vec<DiagnosticStatus<L>>,
}

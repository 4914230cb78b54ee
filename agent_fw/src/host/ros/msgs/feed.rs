//! The agent's side of the messages, for both ROS versions: each sensor message
//! copied into the sans-IO input gates ([`Sensor::feed`]), and the operator
//! views of [`outputs`](super::super::outputs) built as messages.

use super::{
    DiagnosticArray, DiagnosticStatus, Imu, KeyValue, LaserScan, MapMetaData, NavSatFix,
    OccupancyGrid, Odometry, Path, PointCloud2, Pose, PoseStamped, Quaternion, RosHeader, RosTime,
    Twist, Vector3,
};
use crate::host::ros::cloud::{CloudIn, FieldIn};
use crate::host::ros::convert::{self, FixIn, ImuIn, Level, OdomIn, ScanIn};
use crate::host::ros::inputs::RosInputs;
use crate::host::ros::outputs::{GridOut, PoseOut, StateOut};

/// The neutral header of a message's header.
pub fn header<H: RosHeader>(h: &H) -> convert::Header<'_> {
    convert::Header {
        stamp_ns: h.stamp().ns(),
        frame_id: h.frame_id(),
    }
}

/// A sensor message the agent subscribes.
pub trait Sensor {
    /// Passes the message, arrived at `local_ms` (agent clock) and `wall_ns`
    /// (ROS time), through its gate in `inputs`.
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64);
}

impl<H: RosHeader> Sensor for Odometry<H> {
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        let tw = &self.twist.twist;
        let m = OdomIn {
            v: tw.linear.x,
            omega: tw.angular.z,
        };
        inputs.handle_odom(local_ms, wall_ns, &header(&self.header), &m);
    }
}

impl<H: RosHeader> Sensor for Imu<H> {
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        let m = ImuIn {
            gyro_z: self.angular_velocity.z,
            accel_x: self.linear_acceleration.x,
            accel_y: self.linear_acceleration.y,
        };
        inputs.handle_imu(local_ms, wall_ns, &header(&self.header), &m);
    }
}

impl<H: RosHeader> Sensor for NavSatFix<H> {
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        let m = FixIn {
            status: self.status.status,
            latitude: self.latitude,
            longitude: self.longitude,
            altitude: self.altitude,
            covariance: self.position_covariance.0,
            covariance_type: self.position_covariance_type,
        };
        inputs.handle_fix(local_ms, wall_ns, &header(&self.header), &m);
    }
}

impl<H: RosHeader> Sensor for LaserScan<H> {
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        let m = ScanIn {
            angle_min: self.angle_min,
            angle_increment: self.angle_increment,
            range_min: self.range_min,
            range_max: self.range_max,
            ranges: &self.ranges,
        };
        inputs.handle_scan(local_ms, wall_ns, &header(&self.header), &m);
    }
}

impl<H: RosHeader> Sensor for PointCloud2<H> {
    fn feed(&self, inputs: &mut RosInputs, local_ms: u64, wall_ns: i64) {
        let fields: Vec<FieldIn<'_>> = self
            .fields
            .iter()
            .map(|f| FieldIn {
                name: &f.name,
                offset: f.offset,
                datatype: f.datatype,
            })
            .collect();
        let m = CloudIn {
            fields: &fields,
            is_bigendian: self.is_bigendian,
            point_step: self.point_step,
            width: self.width,
            height: self.height,
            row_step: self.row_step,
            data: &self.data,
        };
        inputs.handle_cloud(local_ms, wall_ns, &header(&self.header), &m);
    }
}

/// The body-frame twist (`v` forward, `omega` about z).
pub fn twist(v: f64, omega: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: omega,
        },
    }
}

/// A neutral pose as a message.
pub fn pose(p: PoseOut) -> Pose {
    let [x, y, z] = p.position;
    let [qx, qy, qz, qw] = p.orientation;
    Pose {
        position: Vector3 { x, y, z },
        orientation: Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w: qw,
        },
    }
}

/// The state views as messages.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMsgs<H, L> {
    pub path: Path<H>,
    /// None when the agent is not navigating.
    pub goal: Option<PoseStamped<H>>,
    pub diagnostics: DiagnosticArray<H, L>,
}

/// `s` as messages stamped `now_ns`, path and goal in frame `world`.
pub fn state<H: RosHeader, L: From<Level>>(
    s: StateOut,
    world: &str,
    now_ns: i64,
) -> StateMsgs<H, L> {
    let h = H::at_ns(now_ns, world);
    let stamped = |p| PoseStamped {
        header: h.clone(),
        pose: pose(p),
    };
    let poses = s.path.into_iter().map(stamped).collect();
    let goal = s.goal.map(stamped);
    let status = s
        .status
        .into_iter()
        .map(|d| DiagnosticStatus {
            level: L::from(d.level),
            name: d.name,
            message: d.message,
            hardware_id: s.hardware_id.clone(),
            values: d
                .values
                .into_iter()
                .map(|(key, value)| KeyValue { key, value })
                .collect(),
        })
        .collect();
    StateMsgs {
        diagnostics: DiagnosticArray {
            header: H::at_ns(now_ns, ""),
            status,
        },
        path: Path { header: h, poses },
        goal,
    }
}

/// The occupancy grid view as a message stamped `now_ns` in frame `world`.
pub fn grid<H: RosHeader>(g: GridOut, world: &str, now_ns: i64) -> OccupancyGrid<H, H::Time> {
    let header = H::at_ns(now_ns, world);
    OccupancyGrid {
        info: MapMetaData {
            map_load_time: header.stamp(),
            resolution: g.resolution,
            width: g.width,
            height: g.height,
            origin: pose(g.origin),
        },
        header,
        data: g.cells,
    }
}

#!/usr/bin/env python3
"""A ROS 2 "robot" for Outrider's peer tests, written against the cyclonedds
Python package (Eclipse Cyclone DDS, the DDS under rmw_cyclonedds_cpp): a
unicycle that integrates the last cmd_vel it received and publishes what a
Clearpath robot's drivers publish, with the default topic and frame names of
agent_fw's [ros] table, the way rmw puts them on DDS (topic rt/<name>, type
<pkg>::msg::dds_::<Type>_, plain CDR):

  sub  /platform/cmd_vel_unstamped  geometry_msgs/Twist   reliable, volatile, keep last 10
  pub  /platform/odom               nav_msgs/Odometry     (odom -> base_link), 50 Hz
  pub  /sensors/imu_0/data          sensor_msgs/Imu       (imu_0_link), 50 Hz
  pub  /sensors/gps_0/fix           sensor_msgs/NavSatFix (gps_0_link), 5 Hz
  pub  /sensors/lidar2d_0/scan      sensor_msgs/LaserScan (lidar2d_0_laser), 10 Hz,
                                    an empty world: no returns
  (the sensors reliable, volatile, keep last 10, as rclpy's default publisher)

It has no command timeout of its own: it drives on its last command until
another arrives, so only the agent's zero twist stops it. It writes JSON
lines to --log: {"t", "x", "y", "yaw", "v", "w"} five times a second, and
{"t", "cmd": [v, w]} for every command received; "t" is wall-clock time, s.

--mute-odom-after S stops the odometry after S seconds of driving (a sensor
that goes silent). --bad-odom-every N makes every Nth odometry message bad
(in turn: a wrong frame id, a NaN speed, a stale stamp). --garbage-imu-every N also writes, every N-th IMU sample,
one that does not decode as an Imu (a bare Header under Imu's type name, from
a second participant: a driver built against other message definitions).
--domain picks the DDS domain (ROS_DOMAIN_ID).

It also listens, like RViz would, to what the agent publishes for operators,
and logs one record per message: {"t", "topic": "path", "poses", "frame"},
{"topic": "goal", "x", "y", "frame"}, {"topic": "map", "width", "height",
"resolution", "frame", "known"} and {"topic": "diag", "names", "values"}.
"""

import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int8, int32, sequence, uint8, uint16, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from unicycle import DT, Unicycle, arguments


def ros(pkg, name):
    return f"{pkg}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=ros("builtin_interfaces", "Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=ros("std_msgs", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename=ros("geometry_msgs", "Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename=ros("geometry_msgs", "Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=ros("geometry_msgs", "Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename=ros("geometry_msgs", "Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename=ros("geometry_msgs", "PoseWithCovariance")):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Twist(IdlStruct, typename=ros("geometry_msgs", "Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename=ros("geometry_msgs", "TwistWithCovariance")):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename=ros("nav_msgs", "Odometry")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class Imu(IdlStruct, typename=ros("sensor_msgs", "Imu")):
    header: Header = field(default_factory=Header)
    orientation: Quaternion = field(default_factory=Quaternion)
    orientation_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3 = field(default_factory=Vector3)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3 = field(default_factory=Vector3)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)


@dataclass
class NavSatStatus(IdlStruct, typename=ros("sensor_msgs", "NavSatStatus")):
    status: int8 = 0
    service: uint16 = 0


@dataclass
class NavSatFix(IdlStruct, typename=ros("sensor_msgs", "NavSatFix")):
    header: Header = field(default_factory=Header)
    status: NavSatStatus = field(default_factory=NavSatStatus)
    latitude: float64 = 0.0
    longitude: float64 = 0.0
    altitude: float64 = 0.0
    position_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    position_covariance_type: uint8 = 0


@dataclass
class LaserScan(IdlStruct, typename=ros("sensor_msgs", "LaserScan")):
    header: Header = field(default_factory=Header)
    angle_min: float32 = 0.0
    angle_max: float32 = 0.0
    angle_increment: float32 = 0.0
    time_increment: float32 = 0.0
    scan_time: float32 = 0.0
    range_min: float32 = 0.0
    range_max: float32 = 0.0
    ranges: sequence[float32] = field(default_factory=list)
    intensities: sequence[float32] = field(default_factory=list)


@dataclass
class PoseStamped(IdlStruct, typename=ros("geometry_msgs", "PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Path(IdlStruct, typename=ros("nav_msgs", "Path")):
    header: Header = field(default_factory=Header)
    poses: sequence[PoseStamped] = field(default_factory=list)


@dataclass
class MapMetaData(IdlStruct, typename=ros("nav_msgs", "MapMetaData")):
    map_load_time: Time = field(default_factory=Time)
    resolution: float32 = 0.0
    width: uint32 = 0
    height: uint32 = 0
    origin: Pose = field(default_factory=Pose)


@dataclass
class OccupancyGrid(IdlStruct, typename=ros("nav_msgs", "OccupancyGrid")):
    header: Header = field(default_factory=Header)
    info: MapMetaData = field(default_factory=MapMetaData)
    data: sequence[int8] = field(default_factory=list)


@dataclass
class KeyValue(IdlStruct, typename=ros("diagnostic_msgs", "KeyValue")):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename=ros("diagnostic_msgs", "DiagnosticStatus")):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename=ros("diagnostic_msgs", "DiagnosticArray")):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


@dataclass
class TruncatedImu(IdlStruct, typename=ros("sensor_msgs", "Imu")):
    header: Header = field(default_factory=Header)


def stamp(t):
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int((t - sec) * 1e9))


def main():
    ap = arguments()
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--garbage-imu-every", type=int, default=0)
    a = ap.parse_args()
    bot = Unicycle(a)

    # rmw's default profile, in plain CDR (XCDR1) as rmw_cyclonedds writes it.
    qos = Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    dp = DomainParticipant(a.domain)

    def writer(name, ty):
        return DataWriter(dp, Topic(dp, "rt" + name, ty), qos=qos)

    def reader(name, ty):
        return DataReader(dp, Topic(dp, "rt" + name, ty), qos=qos)

    cmd_reader = reader("/platform/cmd_vel_unstamped", Twist)
    listeners = [
        (reader("/outrider/path", Path), Path, bot.heard_path),
        (reader("/outrider/goal", PoseStamped), PoseStamped, bot.heard_goal),
        (reader("/outrider/map", OccupancyGrid), OccupancyGrid, bot.heard_map),
        (reader("/diagnostics", DiagnosticArray), DiagnosticArray, bot.heard_diag),
    ]
    odom_pub = writer("/platform/odom", Odometry)
    imu_pub = writer("/sensors/imu_0/data", Imu)
    fix_pub = writer("/sensors/gps_0/fix", NavSatFix)
    scan_pub = writer("/sensors/lidar2d_0/scan", LaserScan)

    garbage_pub = None
    if a.garbage_imu_every > 0:
        dp_bad = DomainParticipant(a.domain)
        garbage_pub = DataWriter(dp_bad, Topic(dp_bad, "rt/sensors/imu_0/data", TruncatedImu), qos=qos)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    k = 0
    next_t = time.monotonic()
    while not stop.is_set():
        now = time.time()
        for msg in cmd_reader.take(N=100):
            if isinstance(msg, Twist):  # else an invalid sample (a writer gone)
                bot.command(now, msg.linear.x, msg.angular.z)
        for rd, ty, heard in listeners:
            for msg in rd.take(N=10):
                if isinstance(msg, ty):
                    heard(now, msg)
        accel = bot.step(now)
        x, y, yaw, v, w = bot.x, bot.y, bot.yaw, bot.v, bot.w
        t = stamp(now)

        if not bot.odom_muted(now):
            o = Odometry(header=Header(stamp=t, frame_id="odom"), child_frame_id="base_link")
            o.pose.pose.position.x, o.pose.pose.position.y = x, y
            o.pose.pose.orientation.z = math.sin(yaw / 2)
            o.pose.pose.orientation.w = math.cos(yaw / 2)
            o.twist.twist.linear.x = v
            o.twist.twist.angular.z = w
            spoil = bot.spoil(k)
            if spoil == "frame":
                o.header.frame_id = "wrong_frame"
            elif spoil == "nan":
                o.twist.twist.linear.x = float("nan")
            elif spoil == "stale":
                o.header.stamp = stamp(now - 5.0)
            odom_pub.write(o)

        m = Imu(header=Header(stamp=t, frame_id="imu_0_link"))
        m.orientation_covariance[0] = -1.0  # no orientation estimate
        m.angular_velocity.z = w
        m.linear_acceleration.x = accel
        m.linear_acceleration.y = v * w
        m.linear_acceleration.z = 9.81
        imu_pub.write(m)
        if garbage_pub is not None and k % a.garbage_imu_every == 0:
            garbage_pub.write(TruncatedImu(header=Header(stamp=t, frame_id="imu_0_link")))

        if k % 10 == 0:
            lat, lon = bot.geo()
            f = NavSatFix(
                header=Header(stamp=t, frame_id="gps_0_link"),
                status=NavSatStatus(status=0, service=1),  # STATUS_FIX, SERVICE_GPS
                latitude=lat,
                longitude=lon,
                altitude=10.0,
                position_covariance=[0.25, 0, 0, 0, 0.25, 0, 0, 0, 1.0],
                position_covariance_type=2,  # COVARIANCE_TYPE_DIAGONAL_KNOWN
            )
            fix_pub.write(f)
            bot.pose_record(now)

        if k % 5 == 0:
            n = 360
            sc = LaserScan(
                header=Header(stamp=t, frame_id="lidar2d_0_laser"),
                angle_min=-math.pi,
                angle_max=math.pi - 2 * math.pi / n,
                angle_increment=2 * math.pi / n,
                range_min=0.1,
                range_max=30.0,
                ranges=[float("inf")] * n,
            )
            scan_pub.write(sc)

        k += 1
        next_t += DT
        time.sleep(max(0.0, next_t - time.monotonic()))
    bot.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

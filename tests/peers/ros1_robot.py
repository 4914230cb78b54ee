#!/usr/bin/python3
"""A ROS 1 "robot" for Outrider's peer tests, written against Debian's rospy
(python3-rospy, python3-{geometry,sensor,nav}-msgs): a unicycle that
integrates the last cmd_vel it received and publishes what a Clearpath
robot's drivers publish, with the default topic and frame names of
agent_fw's [ros] table:

  sub  /platform/cmd_vel_unstamped  geometry_msgs/Twist
  pub  /platform/odom               nav_msgs/Odometry     (odom -> base_link), 50 Hz
  pub  /sensors/imu_0/data          sensor_msgs/Imu       (imu_0_link), 50 Hz
  pub  /sensors/gps_0/fix           sensor_msgs/NavSatFix (gps_0_link), 5 Hz
  pub  /sensors/lidar2d_0/scan      sensor_msgs/LaserScan (lidar2d_0_laser), 10 Hz,
                                    an empty world: no returns

It has no command timeout of its own: it drives on its last command until
another arrives, so only the agent's zero twist stops it. It writes JSON
lines to --log: {"t", "x", "y", "yaw", "v", "w"} five times a second, and
{"t", "cmd": [v, w]} for every command received; "t" is ROS time, s.

--mute-odom-after S stops the odometry after S seconds of driving (a sensor
that goes silent). --bad-odom-every N makes every Nth odometry message bad
(in turn: a wrong frame id, a NaN speed, a stale stamp).

It also listens, like RViz would, to what the agent publishes for operators,
and logs one record per message: {"t", "topic": "path", "poses", "frame"},
{"topic": "goal", "x", "y", "frame"}, {"topic": "map", "width", "height",
"resolution", "frame", "known"} and {"topic": "diag", "names", "values"}.
"""

import argparse
import json
import math
import signal
import sys
import threading

import rospy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from sensor_msgs.msg import Imu, LaserScan, NavSatFix, NavSatStatus

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


def enu_to_geo(lat0, lon0, e, n):
    """Flat-earth ENU -> WGS84 around the datum (mm-exact over 100 m)."""
    phi = math.radians(lat0)
    s = 1.0 - WGS84_E2 * math.sin(phi) ** 2
    r_n = WGS84_A / math.sqrt(s)
    r_m = WGS84_A * (1.0 - WGS84_E2) / s ** 1.5
    return lat0 + math.degrees(n / r_m), lon0 + math.degrees(e / (r_n * math.cos(phi)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--datum-lat", type=float, required=True)
    ap.add_argument("--datum-lon", type=float, required=True)
    ap.add_argument("--x", type=float, default=0.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--yaw", type=float, default=0.0)
    ap.add_argument("--log", required=True)
    ap.add_argument("--mute-odom-after", type=float, default=None)
    ap.add_argument("--bad-odom-every", type=int, default=0)
    a = ap.parse_args()

    log = open(a.log, "w", buffering=1)
    lock = threading.Lock()
    state = {"x": a.x, "y": a.y, "yaw": a.yaw, "v": 0.0, "w": 0.0, "cv": 0.0, "cw": 0.0}
    driving_since = [None]

    def write(rec):
        with lock:
            log.write(json.dumps(rec) + "\n")

    def on_cmd(msg):
        with lock:
            state["cv"], state["cw"] = msg.linear.x, msg.angular.z
        write({"t": rospy.get_time(), "cmd": [msg.linear.x, msg.angular.z]})

    rospy.init_node("outrider_test_robot", disable_signals=True)
    rospy.Subscriber("/platform/cmd_vel_unstamped", Twist, on_cmd, queue_size=10)

    def on_path(m):
        write({"t": rospy.get_time(), "topic": "path", "poses": len(m.poses), "frame": m.header.frame_id})

    def on_goal(m):
        p = m.pose.position
        write({"t": rospy.get_time(), "topic": "goal", "x": p.x, "y": p.y, "frame": m.header.frame_id})

    def on_map(m):
        i = m.info
        known = sum(1 for c in m.data if c != -1)
        write({"t": rospy.get_time(), "topic": "map", "width": i.width, "height": i.height,
               "resolution": i.resolution, "frame": m.header.frame_id, "known": known})

    def on_diag(m):
        values = {kv.key: kv.value for st in m.status for kv in st.values}
        write({"t": rospy.get_time(), "topic": "diag", "names": [st.name for st in m.status],
               "values": values})

    rospy.Subscriber("/outrider/path", Path, on_path, queue_size=2)
    rospy.Subscriber("/outrider/goal", PoseStamped, on_goal, queue_size=2)
    rospy.Subscriber("/outrider/map", OccupancyGrid, on_map, queue_size=1)
    rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=2)
    odom_pub = rospy.Publisher("/platform/odom", Odometry, queue_size=10)
    imu_pub = rospy.Publisher("/sensors/imu_0/data", Imu, queue_size=10)
    fix_pub = rospy.Publisher("/sensors/gps_0/fix", NavSatFix, queue_size=10)
    scan_pub = rospy.Publisher("/sensors/lidar2d_0/scan", LaserScan, queue_size=2)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    dt = 0.02
    tau = 0.2  # the base controller's speed lag
    rate = rospy.Rate(1.0 / dt)
    k = 0
    while not stop.is_set() and not rospy.is_shutdown():
        now = rospy.Time.now()
        with lock:
            s = state
            v_prev = s["v"]
            s["v"] += (s["cv"] - s["v"]) * dt / tau
            s["w"] += (s["cw"] - s["w"]) * dt / tau
            s["yaw"] = math.atan2(math.sin(s["yaw"] + s["w"] * dt), math.cos(s["yaw"] + s["w"] * dt))
            s["x"] += s["v"] * math.cos(s["yaw"]) * dt
            s["y"] += s["v"] * math.sin(s["yaw"]) * dt
            x, y, yaw, v, w = s["x"], s["y"], s["yaw"], s["v"], s["w"]
        accel = (v - v_prev) / dt
        if abs(v) > 0.2 and driving_since[0] is None:
            driving_since[0] = now.to_sec()
        muted = (
            a.mute_odom_after is not None
            and driving_since[0] is not None
            and now.to_sec() - driving_since[0] > a.mute_odom_after
        )

        if not muted:
            o = Odometry()
            o.header.stamp = now
            o.header.frame_id = "odom"
            o.child_frame_id = "base_link"
            o.pose.pose.position.x, o.pose.pose.position.y = x, y
            o.pose.pose.orientation.z = math.sin(yaw / 2)
            o.pose.pose.orientation.w = math.cos(yaw / 2)
            o.twist.twist.linear.x = v
            o.twist.twist.angular.z = w
            n_bad = a.bad_odom_every
            if n_bad and k % n_bad == n_bad - 1:
                kind = (k // n_bad) % 3
                if kind == 0:
                    o.header.frame_id = "wrong_frame"
                elif kind == 1:
                    o.twist.twist.linear.x = float("nan")
                else:
                    o.header.stamp = now - rospy.Duration(5.0)
            odom_pub.publish(o)

        m = Imu()
        m.header.stamp = now
        m.header.frame_id = "imu_0_link"
        m.orientation_covariance[0] = -1.0  # no orientation estimate
        m.angular_velocity.z = w
        m.linear_acceleration.x = accel
        m.linear_acceleration.y = v * w
        m.linear_acceleration.z = 9.81
        imu_pub.publish(m)

        if k % 10 == 0:
            lat, lon = enu_to_geo(a.datum_lat, a.datum_lon, x, y)
            f = NavSatFix()
            f.header.stamp = now
            f.header.frame_id = "gps_0_link"
            f.status.status = NavSatStatus.STATUS_FIX
            f.status.service = NavSatStatus.SERVICE_GPS
            f.latitude, f.longitude, f.altitude = lat, lon, 10.0
            f.position_covariance = [0.25, 0, 0, 0, 0.25, 0, 0, 0, 1.0]
            f.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            fix_pub.publish(f)
            write({"t": now.to_sec(), "x": x, "y": y, "yaw": yaw, "v": v, "w": w})

        if k % 5 == 0:
            sc = LaserScan()
            sc.header.stamp = now
            sc.header.frame_id = "lidar2d_0_laser"
            sc.angle_min = -math.pi
            sc.angle_max = math.pi - 2 * math.pi / 360
            sc.angle_increment = 2 * math.pi / 360
            sc.range_min = 0.1
            sc.range_max = 30.0
            sc.ranges = [float("inf")] * 360
            scan_pub.publish(sc)

        k += 1
        try:
            rate.sleep()
        except rospy.ROSInterruptException:
            break
    log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

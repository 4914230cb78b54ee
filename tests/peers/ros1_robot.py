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

import math
import signal
import sys
import threading

import rospy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from sensor_msgs.msg import Imu, LaserScan, NavSatFix, NavSatStatus

from unicycle import DT, Unicycle, arguments


def main():
    a = arguments().parse_args()
    bot = Unicycle(a)

    def heard(record):
        return lambda m: record(rospy.get_time(), m)

    rospy.init_node("outrider_test_robot", disable_signals=True)
    rospy.Subscriber("/platform/cmd_vel_unstamped", Twist,
                     lambda m: bot.command(rospy.get_time(), m.linear.x, m.angular.z), queue_size=10)
    rospy.Subscriber("/outrider/path", Path, heard(bot.heard_path), queue_size=2)
    rospy.Subscriber("/outrider/goal", PoseStamped, heard(bot.heard_goal), queue_size=2)
    rospy.Subscriber("/outrider/map", OccupancyGrid, heard(bot.heard_map), queue_size=1)
    rospy.Subscriber("/diagnostics", DiagnosticArray, heard(bot.heard_diag), queue_size=2)
    odom_pub = rospy.Publisher("/platform/odom", Odometry, queue_size=10)
    imu_pub = rospy.Publisher("/sensors/imu_0/data", Imu, queue_size=10)
    fix_pub = rospy.Publisher("/sensors/gps_0/fix", NavSatFix, queue_size=10)
    scan_pub = rospy.Publisher("/sensors/lidar2d_0/scan", LaserScan, queue_size=2)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    rate = rospy.Rate(1.0 / DT)
    k = 0
    while not stop.is_set() and not rospy.is_shutdown():
        now = rospy.Time.now()
        accel = bot.step(now.to_sec())
        x, y, yaw, v, w = bot.x, bot.y, bot.yaw, bot.v, bot.w

        if not bot.odom_muted(now.to_sec()):
            o = Odometry()
            o.header.stamp = now
            o.header.frame_id = "odom"
            o.child_frame_id = "base_link"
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
            lat, lon = bot.geo()
            f = NavSatFix()
            f.header.stamp = now
            f.header.frame_id = "gps_0_link"
            f.status.status = NavSatStatus.STATUS_FIX
            f.status.service = NavSatStatus.SERVICE_GPS
            f.latitude, f.longitude, f.altitude = lat, lon, 10.0
            f.position_covariance = [0.25, 0, 0, 0, 0.25, 0, 0, 0, 1.0]
            f.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            fix_pub.publish(f)
            bot.pose_record(now.to_sec())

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
    bot.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the two test robots (ros1_robot.py on rospy, ros2_robot.py on Cyclone
DDS) share, so that they differ only in their middleware: the command line,
the unicycle they simulate, the flat-earth fix, the schedule of spoiled
odometry, and the JSON-lines log the Rust tests read (see either robot's
docstring for the records).
"""

import argparse
import json
import math
import threading

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3
# Integration step, s, and the base controller's speed lag, s.
DT = 0.02
TAU = 0.2


def enu_to_geo(lat0, lon0, e, n):
    """Flat-earth ENU -> WGS84 around the datum (mm-exact over 100 m)."""
    phi = math.radians(lat0)
    s = 1.0 - WGS84_E2 * math.sin(phi) ** 2
    r_n = WGS84_A / math.sqrt(s)
    r_m = WGS84_A * (1.0 - WGS84_E2) / s ** 1.5
    return lat0 + math.degrees(n / r_m), lon0 + math.degrees(e / (r_n * math.cos(phi)))


def arguments():
    """The options both robots take (a robot adds its own before parsing)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--datum-lat", type=float, required=True)
    ap.add_argument("--datum-lon", type=float, required=True)
    ap.add_argument("--x", type=float, default=0.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--yaw", type=float, default=0.0)
    ap.add_argument("--log", required=True)
    ap.add_argument("--mute-odom-after", type=float, default=None)
    ap.add_argument("--bad-odom-every", type=int, default=0)
    return ap


class Unicycle:
    """The robot's state, its log, and one integration step at a time."""

    def __init__(self, a):
        self.a = a
        self.lock = threading.Lock()
        self.log = open(a.log, "w", buffering=1)
        self.x, self.y, self.yaw = a.x, a.y, a.yaw
        self.v = self.w = self.cv = self.cw = 0.0
        self.driving_since = None

    def write(self, rec):
        with self.lock:
            self.log.write(json.dumps(rec) + "\n")

    def command(self, t, v, w):
        """A cmd_vel received at time t: driven on until the next one."""
        with self.lock:
            self.cv, self.cw = v, w
        self.write({"t": t, "cmd": [v, w]})

    def step(self, t):
        """Integrates DT; returns the forward acceleration of the step."""
        with self.lock:
            v_prev = self.v
            self.v += (self.cv - self.v) * DT / TAU
            self.w += (self.cw - self.w) * DT / TAU
            yaw = self.yaw + self.w * DT
            self.yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            self.x += self.v * math.cos(self.yaw) * DT
            self.y += self.v * math.sin(self.yaw) * DT
        if abs(self.v) > 0.2 and self.driving_since is None:
            self.driving_since = t
        return (self.v - v_prev) / DT

    def odom_muted(self, t):
        """--mute-odom-after: the odometry is silent this long after driving began."""
        after = self.a.mute_odom_after
        return after is not None and self.driving_since is not None and t - self.driving_since > after

    def spoil(self, k):
        """--bad-odom-every N: how odometry message k is spoiled, in turn
        "frame" (a wrong frame id), "nan" (a NaN speed) or "stale" (5 s old),
        or None."""
        n = self.a.bad_odom_every
        if not n or k % n != n - 1:
            return None
        return ("frame", "nan", "stale")[(k // n) % 3]

    def geo(self):
        return enu_to_geo(self.a.datum_lat, self.a.datum_lon, self.x, self.y)

    def pose_record(self, t):
        self.write({"t": t, "x": self.x, "y": self.y, "yaw": self.yaw, "v": self.v, "w": self.w})

    # What the agent publishes for operators, as an RViz would see it.
    def heard_path(self, t, m):
        self.write({"t": t, "topic": "path", "poses": len(m.poses), "frame": m.header.frame_id})

    def heard_goal(self, t, m):
        p = m.pose.position
        self.write({"t": t, "topic": "goal", "x": p.x, "y": p.y, "frame": m.header.frame_id})

    def heard_map(self, t, m):
        i = m.info
        known = sum(1 for c in m.data if c != -1)
        self.write({"t": t, "topic": "map", "width": i.width, "height": i.height,
                    "resolution": i.resolution, "frame": m.header.frame_id, "known": known})

    def heard_diag(self, t, m):
        values = {kv.key: kv.value for st in m.status for kv in st.values}
        self.write({"t": t, "topic": "diag", "names": [st.name for st in m.status],
                    "values": values})

    def close(self):
        self.log.close()

//! The onboard program drives a ROS 1 robot (#14), against real peers nobody
//! here wrote: Debian's `roscore` and a rospy robot (`tests/peers/ros1_robot.py`,
//! a unicycle that integrates `cmd_vel` and publishes odometry, IMU, a fix and
//! a scan with the Clearpath-style names of agent_fw's `[ros]` defaults). The
//! real `base_daemon` sends the macro-action over a UDP link on loopback, and
//! the real `agent_fw --robot ros1:…` drives the robot.
//!
//! Everything listens on 127.0.0.1 (`ROS_IP`); roscore's port is the only one
//! chosen here (it cannot be asked for port 0): a free one, retried if taken.
//! Outcomes come from the robot's own log (its true pose, every command it
//! received), the daemon's exit status and the agent's log.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use base_recorder::peer::gate;

use crate::ros_rig::{
    HANG_GUARD, Proc, Rig, RobotSide, drives_into_the_goal_region, holds_on_silent_odometry,
    stops_with_a_zero_twist_on_sigterm,
};

/// Debian's Python, where rospy is installed (not a virtualenv's).
const PYTHON: &str = "/usr/bin/python3";

/// roscore and rospy, or a skip (a failure with OUTRIDER_REQUIRE_PEERS=1).
fn ros1_peers() -> Option<()> {
    let roscore = Command::new("sh")
        .args(["-c", "command -v roscore"])
        .output()
        .is_ok_and(|o| o.status.success());
    let rospy = Command::new(PYTHON)
        .args([
            "-c",
            "import rospy, geometry_msgs.msg, sensor_msgs.msg, nav_msgs.msg",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    gate(match (roscore, rospy) {
        (true, true) => Ok(()),
        _ => Err(format!(
            "ROS 1 peers missing (roscore on PATH: {roscore}; rospy under {PYTHON}: {rospy}); \
             apt-get install ros-core python3-rospy python3-geometry-msgs python3-sensor-msgs python3-nav-msgs"
        )),
    })
}

/// The ROS environment every process of a test shares.
fn ros_env(cmd: &mut Command, dir: &Path, master: &str) {
    cmd.env("ROS_MASTER_URI", master)
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOME", dir.join("ros_home"))
        .env_remove("ROS_HOSTNAME");
}

/// roscore on a free loopback port.
fn roscore(dir: &Path) -> (Proc, String) {
    for attempt in 0..3 {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let master = format!("http://127.0.0.1:{port}");
        let mut cmd = Command::new("roscore");
        cmd.args(["-p", &port.to_string()]);
        ros_env(&mut cmd, dir, &master);
        let mut p = Proc::spawn(
            "roscore",
            &mut cmd,
            dir.join(format!("roscore-{attempt}.log")),
        );
        let addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
        let t0 = Instant::now();
        while p.alive() && t0.elapsed() < HANG_GUARD {
            let up = TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok();
            // rosout registers once the master serves: then nodes can start.
            if up && p.log().contains("started core service [/rosout]") {
                return (p, master);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        eprintln!("roscore on port {port} did not come up:\n{}", p.log());
    }
    panic!("roscore did not start in 3 attempts");
}

/// roscore and the rospy robot.
fn ros1_side(dir: &Path) -> RobotSide {
    let (roscore, master) = roscore(dir);
    let mut robot = Command::new(PYTHON);
    robot.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/ros1_robot.py"));
    let env = vec![
        ("ROS_MASTER_URI".into(), master.clone()),
        ("ROS_IP".into(), "127.0.0.1".into()),
        (
            "ROS_HOME".into(),
            dir.join("ros_home").display().to_string(),
        ),
    ];
    RobotSide {
        services: vec![roscore],
        robot,
        robot_name: "the rospy robot",
        env,
        unset: vec!["ROS_HOSTNAME"],
        robot_arg: format!("ros1:{master}"),
    }
}

#[test]
fn the_agent_drives_a_rospy_robot_into_the_goal_region_for_the_base() {
    if ros1_peers().is_none() {
        return;
    }
    // Every 10th odometry message is bad: a wrong frame, a NaN, a stale stamp.
    drives_into_the_goal_region(
        &mut Rig::start("ros1", 15.0, &["--bad-odom-every", "10"], ros1_side),
        "ROS 1 robot connected",
    );
}

/// SIGTERM while the robot drives: the agent's last word on `cmd_vel` is a
/// zero twist (see [`stops_with_a_zero_twist_on_sigterm`]).
#[test]
fn a_terminated_agent_leaves_the_rospy_robot_stopped_with_a_zero_twist() {
    if ros1_peers().is_none() {
        return;
    }
    stops_with_a_zero_twist_on_sigterm(&mut Rig::start("ros1", 80.0, &[], ros1_side));
}

/// The odometry goes silent mid-drive: the agent holds the robot.
#[test]
fn silent_odometry_holds_the_rospy_robot() {
    if ros1_peers().is_none() {
        return;
    }
    holds_on_silent_odometry(&mut Rig::start(
        "ros1",
        80.0,
        &["--mute-odom-after", "2.0"],
        ros1_side,
    ));
}

//! The onboard program drives a ROS 2 robot (#14), against a real DDS peer
//! nobody here wrote: a robot on Eclipse Cyclone DDS (the `cyclonedds` Python
//! package, the DDS of `rmw_cyclonedds_cpp`; `tests/peers/ros2_robot.py`, a
//! unicycle that integrates `cmd_vel` and publishes odometry, IMU, a fix and a
//! scan with the Clearpath-style names of agent_fw's `[ros]` defaults, typed
//! and named on DDS as rmw does). The real `base_daemon` sends the
//! macro-action over a UDP link on loopback, and the real
//! `agent_fw --robot ros2:DOMAIN` (RustDDS) drives the robot.
//!
//! DDS discovers its peers by multicast, and may send it on any interface
//! whatever it is told, so no packet of a test may be able to leave the
//! machine: each test re-runs itself, alone, in a private network namespace
//! (`unshare -n`: only a loopback interface, brought up here with a multicast
//! route on it), where the whole rig (robot, daemon, agent) runs. Both DDS
//! stacks are told to use loopback too: Cyclone through `CYCLONEDDS_URI`
//! (interface `lo`), RustDDS through `ROS_LOCALHOST_ONLY=1`.

use std::path::Path;
use std::process::Command;

use base_recorder::peer::gate;

use crate::netns;

use crate::ros_rig::{
    Rig, RobotSide, drives_into_the_goal_region, holds_on_silent_odometry,
    stops_with_a_zero_twist_on_sigterm,
};

/// The DDS domain of the tests (any: each namespace is a network of its own).
const DOMAIN: u8 = 7;
/// The Python with the `cyclonedds` package (`python3 -m pip install cyclonedds`).
const PYTHON: &str = "python3";

/// The peer (Python's cyclonedds) and a private network namespace, or a skip
/// (a failure with OUTRIDER_REQUIRE_PEERS=1) saying which is missing.
fn ros2_peers() -> Option<()> {
    let cyclonedds = netns::succeeds(Command::new(PYTHON).args([
        "-c",
        "import cyclonedds.domain, cyclonedds.idl, cyclonedds.pub, cyclonedds.sub",
    ]));
    let ns = netns::available();
    gate(match (cyclonedds, ns) {
        (true, Ok(())) => Ok(()),
        (_, ns) => Err(format!(
            "ROS 2 peer tests need Python's cyclonedds ({PYTHON} -m pip install cyclonedds: {}) \
             and, since DDS multicasts and no packet may leave the machine, {}",
            if cyclonedds { "found" } else { "missing" },
            ns.err()
                .unwrap_or_else(|| "a private network namespace (found)".into()),
        )),
    })
}

/// Runs `body` in its own network namespace once the peers are there.
fn in_private_network(name: &str, body: impl FnOnce()) {
    netns::in_private_network(name, &[], ros2_peers, body);
}

/// The Cyclone DDS robot, on loopback.
fn ros2_side(dir: &Path) -> RobotSide {
    let cyclone = dir.join("cyclonedds.xml");
    std::fs::write(
        &cyclone,
        "<CycloneDDS><Domain Id=\"any\"><General><Interfaces>\
         <NetworkInterface name=\"lo\" multicast=\"true\"/>\
         </Interfaces></General></Domain></CycloneDDS>\n",
    )
    .expect("cyclonedds.xml");
    let mut robot = Command::new(PYTHON);
    robot
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/ros2_robot.py"))
        .args(["--domain", &DOMAIN.to_string()]);
    RobotSide {
        services: Vec::new(),
        robot,
        robot_name: "the cyclonedds robot",
        env: vec![
            (
                "CYCLONEDDS_URI".into(),
                format!("file://{}", cyclone.display()),
            ),
            ("ROS_LOCALHOST_ONLY".into(), "1".into()),
        ],
        unset: vec!["ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"],
        robot_arg: format!("ros2:{DOMAIN}"),
    }
}

#[test]
fn the_agent_drives_a_cyclonedds_robot_into_the_goal_region_for_the_base() {
    in_private_network(
        "ros2::the_agent_drives_a_cyclonedds_robot_into_the_goal_region_for_the_base",
        || {
            drives_into_the_goal_region(
                &mut Rig::start("ros2", 15.0, &["--bad-odom-every", "10"], ros2_side),
                "ROS 2 robot connected",
            )
        },
    );
}

/// SIGTERM while the robot drives: the agent's last word on `cmd_vel` is a
/// zero twist, and the robot, which has no command timeout, stops.
#[test]
fn a_terminated_agent_leaves_the_cyclonedds_robot_stopped_with_a_zero_twist() {
    in_private_network(
        "ros2::a_terminated_agent_leaves_the_cyclonedds_robot_stopped_with_a_zero_twist",
        || stops_with_a_zero_twist_on_sigterm(&mut Rig::start("ros2", 80.0, &[], ros2_side)),
    );
}

/// The odometry goes silent mid-drive: the agent holds the robot.
#[test]
fn silent_odometry_holds_the_cyclonedds_robot() {
    in_private_network("ros2::silent_odometry_holds_the_cyclonedds_robot", || {
        holds_on_silent_odometry(&mut Rig::start(
            "ros2",
            80.0,
            &["--mute-odom-after", "2.0"],
            ros2_side,
        ))
    });
}

/// A driver built against other message definitions: IMU samples that do not
/// decode are counted and dropped (logged once), never a crash, and the agent
/// drives on the ones that do.
#[test]
fn undecodable_samples_are_dropped_and_the_cyclonedds_robot_still_reaches_the_goal() {
    in_private_network(
        "ros2::undecodable_samples_are_dropped_and_the_cyclonedds_robot_still_reaches_the_goal",
        || {
            let mut rig = Rig::start(
                "ros2",
                15.0,
                &["--bad-odom-every", "10", "--garbage-imu-every", "5"],
                ros2_side,
            );
            drives_into_the_goal_region(&mut rig, "ROS 2 robot connected");
            let log = rig.agent.log();
            assert!(
                log.contains("/sensors/imu_0/data: a message that does not decode"),
                "no undecodable IMU sample was reported\n{}",
                rig.logs()
            );
        },
    );
}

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
use std::process::{Command, Stdio};

use base_recorder::peer::gate;
use hil_sim::processes::children::{die_with_parent, find_or_build_children};

use crate::ros_rig::{
    Rig, RobotSide, drives_into_the_goal_region, holds_on_silent_odometry,
    stops_with_a_zero_twist_on_sigterm,
};

/// Set (to 1) in the re-run of a test inside its network namespace.
const INSIDE: &str = "OUTRIDER_ROS2_NETNS";
/// The DDS domain of the tests (any: each namespace is a network of its own).
const DOMAIN: u8 = 7;
/// The Python with the `cyclonedds` package (`python3 -m pip install cyclonedds`).
const PYTHON: &str = "python3";

fn succeeds(cmd: &mut Command) -> bool {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The peer (Python's cyclonedds) and a private network namespace, or a skip
/// (a failure with OUTRIDER_REQUIRE_PEERS=1) saying which is missing.
fn ros2_peers() -> Option<()> {
    let cyclonedds = succeeds(Command::new(PYTHON).args([
        "-c",
        "import cyclonedds.domain, cyclonedds.idl, cyclonedds.pub, cyclonedds.sub",
    ]));
    let ip = succeeds(Command::new("ip").arg("-V"));
    let netns = succeeds(Command::new("unshare").args(["-n", "--", "true"]));
    gate(if cyclonedds && ip && netns {
        Ok(())
    } else {
        Err(format!(
            "ROS 2 peer tests need Python's cyclonedds ({PYTHON} -m pip install cyclonedds: {}), \
             iproute2's ip ({}) and a private network namespace (unshare -n, as root or with \
             user namespaces: {}), since DDS multicasts and no packet may leave the machine",
            if cyclonedds { "found" } else { "missing" },
            if ip { "found" } else { "missing" },
            if netns {
                "permitted"
            } else {
                "not permitted here"
            },
        ))
    })
}

/// Runs `body` in a private network namespace: outside, re-runs the test
/// `name` (its path in this test binary) alone under `unshare -n` and checks
/// that it ran and passed; inside, checks that loopback is the only
/// interface, brings it up with a multicast route, and runs `body`.
fn in_private_network(name: &str, body: impl FnOnce()) {
    if std::env::var(INSIDE).is_ok_and(|v| v == "1") {
        loopback_only_network();
        body();
        return;
    }
    if ros2_peers().is_none() {
        return;
    }
    // Built outside, so that nothing inside needs more than loopback.
    find_or_build_children().expect("the binaries");
    let exe = std::env::current_exe().expect("the test binary");
    let mut cmd = Command::new("unshare");
    cmd.args(["-n", "--"])
        .arg(&exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .stdin(Stdio::null());
    die_with_parent(&mut cmd);
    // The re-run's own waits carry the hang guard.
    let child = cmd.output().expect("unshare -n runs the test");
    let out = String::from_utf8_lossy(&child.stdout);
    let err = String::from_utf8_lossy(&child.stderr);
    assert!(
        child.status.success(),
        "{name} in its network namespace: {}\n--- stdout\n{out}\n--- stderr\n{err}",
        child.status
    );
    // A name that matched nothing would pass too: it must have run.
    assert!(
        out.contains("test result: ok. 1 passed"),
        "{name} did not run in its network namespace\n--- stdout\n{out}\n--- stderr\n{err}"
    );
}

/// Inside the namespace: nothing but `lo` (checked first, so that a run
/// marked inside by mistake changes no real network), brought up with a
/// multicast route.
fn loopback_only_network() {
    let links = Command::new("ip")
        .args(["-o", "link", "show"])
        .output()
        .expect("ip link");
    let links = String::from_utf8_lossy(&links.stdout);
    let names: Vec<&str> = links
        .lines()
        .filter_map(|l| l.split(':').nth(1).map(str::trim))
        .collect();
    assert_eq!(names, ["lo"], "not a private network namespace: {links}");
    for args in [
        &["link", "set", "lo", "up"][..],
        &["route", "add", "224.0.0.0/4", "dev", "lo"][..],
    ] {
        let s = Command::new("ip").args(args).status().expect("ip");
        assert!(s.success(), "ip {args:?}: {s}");
    }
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

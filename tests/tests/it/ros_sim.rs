//! hil_sim exposes its simulated robots over ROS (#14): `run --processes
//! --robot-io ros1|ros2` runs the tiny team mission (`examples/tiny`) with the
//! real `base_daemon` and one real `agent_fw --robot ros1:…|ros2:…` per robot,
//! each agent driving its simulated robot through that robot's ROS drivers
//! (odometry, IMU, NavSatFix, LaserScan, `cmd_vel`, under `/<robot>`). ROS 1
//! runs on Debian's `roscore`, which hil_sim starts; ROS 2 on RustDDS at both
//! ends. Each test runs in its own network namespace (see [`netns`]), so
//! nothing can leave the machine; both tell ROS to use loopback besides.
//!
//! The outcome is judged by the processes' own reports, never by how long a
//! loaded machine took: the daemon completes the mission, both simulated
//! vehicles end inside their goal regions, the scout's LIDAR found the blocked
//! edge (it detoured over J3), and the traffic went over ROS (the drivers
//! published every sensor and received the agents' twists). Over ROS 1 the
//! scout is also power-cycled mid-drive (`examples/tiny/reboot.toml`): every
//! boot of every agent joins its own robot's namespace.

use std::path::Path;
use std::process::Command;

use base_core::coordinator::MissionOutcome;
use base_core::speeds::SpeedModel;
use base_recorder::peer::gate;
use hil_sim::processes::{self, ProcessSettings, RobotIoKind};
use hil_sim::scenario::FaultKind;
use hil_sim::setup::Setup;

use crate::netns;

/// roscore (Debian's `ros-core`) and a private network namespace, or a skip
/// (a failure with OUTRIDER_REQUIRE_PEERS=1).
fn ros1_master() -> Option<()> {
    let roscore = netns::succeeds(Command::new("sh").args(["-c", "command -v roscore"]));
    gate(match (roscore, netns::available()) {
        (true, Ok(())) => Ok(()),
        (false, _) => {
            Err("hil_sim over ROS 1 needs roscore on PATH (apt-get install ros-core)".into())
        }
        (true, Err(why)) => Err(format!("hil_sim over ROS 1 is tested in {why}")),
    })
}

/// A private network namespace, or a skip.
fn namespace() -> Option<()> {
    gate(netns::available().map_err(|why| format!("hil_sim over ROS 2 is tested in {why}")))
}

/// Runs the tiny mission `scenario` (J1-J2 blocked) with the robots on `io`,
/// and checks the outcome (see the module doc); `connected`: what each agent
/// logs once its ROS robot is up, at each of its boots.
fn runs_the_team_mission_over(io: RobotIoKind, scenario: &str, connected: &str) {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/tiny")
        .join(scenario);
    let setup = Setup::load(Some(&scenario), None, None).expect("examples/tiny loads");
    let dir = tempfile::tempdir().expect("tempdir");
    let logs = dir.path().join("logs");
    let settings = ProcessSettings {
        planner: "collab".into(),
        max_sim_s: 240.0,
        time_scale: 1.0,
        log_dir: logs.clone(),
        record: None,
        speeds: SpeedModel::Learned,
        speed_profile: None,
        robot_io: io.clone(),
    };
    let run = processes::run(&setup, &settings).unwrap_or_else(|e| panic!("--robot-io {io}: {e}"));
    let read = |name: &str| std::fs::read_to_string(logs.join(name)).unwrap_or_default();
    let context = format!(
        "--robot-io {io}\n--- daemon's summary\n{}\n--- base_daemon.log\n{}\n--- agent_fw-jackal.log\n{}",
        run.daemon_stdout,
        read("base_daemon.log"),
        read("agent_fw-jackal.log")
    );
    assert_eq!(run.daemon_exit, Some(0), "{context}");
    let summary = run
        .summary
        .as_ref()
        .expect("the daemon journaled the mission");
    assert_eq!(summary.outcome, MissionOutcome::Completed, "{context}");
    let report = &run.report.runs[0];
    for (a, goal) in report.agents.iter().zip(["J2", "H1"]) {
        assert!(
            a.reached_goal_region,
            "{}: {} m from {goal}\n{context}",
            a.id, a.final_goal_distance_m
        );
    }
    let scout = &report.agents[0];
    assert_eq!(scout.route, ["J0", "J1", "J3", "J2"], "{context}");
    assert!(
        report.belief.iter().any(|b| b.contains("blocked")),
        "the blocked edge was never observed: {:?}\n{context}",
        report.belief
    );
    for (l, name) in run.load.iter().zip(["jackal", "husky"]) {
        assert_eq!(l.agent, name);
        let [odom, imu, fix, scan] = l.published;
        assert!(
            odom > 0 && imu > 0 && fix > 0 && scan > 0,
            "{name}'s drivers published {:?}\n{context}",
            l.published
        );
        assert!(l.cmd_vel > 0, "{name} never received a twist\n{context}");
        assert!(l.cpu_s.is_some(), "{name}'s CPU was not measured");
        let log = read(&format!("agent_fw-{name}.log"));
        // Every boot drives its own robot: the one in its namespace.
        let boots = log.matches("agent booted").count();
        let node = format!("node=\"outrider_{name}\"");
        let joined = log
            .lines()
            .filter(|l| l.contains(connected) && l.contains(&node))
            .count();
        let reboots = setup
            .scenario
            .faults
            .iter()
            .filter(|f| f.agent == name && f.kind == FaultKind::Reboot)
            .count();
        assert_eq!(boots, 1 + reboots, "{name}'s boots\n{log}");
        assert_eq!(
            joined, boots,
            "{name}: {boots} boots, {joined} joined as {node}\n{log}"
        );
    }
}

/// With the scout power-cycled 5 s in: its drivers stay, the restarted agent
/// joins its own robot again and the mission completes.
#[test]
fn the_team_mission_runs_end_to_end_with_its_robots_on_ros1_through_a_reboot() {
    netns::in_private_network(
        "ros_sim::the_team_mission_runs_end_to_end_with_its_robots_on_ros1_through_a_reboot",
        &[("ROS_IP", "127.0.0.1")],
        ros1_master,
        || {
            runs_the_team_mission_over(
                RobotIoKind::Ros1(None),
                "reboot.toml",
                "ROS 1 robot connected",
            )
        },
    );
}

#[test]
fn the_team_mission_runs_end_to_end_with_its_robots_on_ros2() {
    netns::in_private_network(
        "ros_sim::the_team_mission_runs_end_to_end_with_its_robots_on_ros2",
        &[("ROS_LOCALHOST_ONLY", "1")],
        namespace,
        || {
            runs_the_team_mission_over(
                RobotIoKind::Ros2(9),
                "blocked.toml",
                "ROS 2 robot connected",
            )
        },
    );
}

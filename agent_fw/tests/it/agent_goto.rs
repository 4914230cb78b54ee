//! A whole GoToGoal through the real stack: NMEA GPS, IMU and odometry into the
//! estimator, open LIDAR scans into the grid, the grid planner and MPPI driving a
//! fake vehicle that integrates the motor commands, the runner folding the result.

use crate::support::agent::*;
use shared_msgs::{CommandId, Epoch, MacroAction, MacroKind, Message, NodeId, Outcome};

fn goto(command: u32, to: (f32, f32)) -> MacroAction {
    let mut path = heapless::Vec::new();
    let _ = path.push(path_node(0, None, 0.0, 0.0));
    let _ = path.push(path_node(1, Some(4), to.0, to.1));
    MacroAction {
        command: CommandId(command),
        epoch: Epoch(1),
        kind: MacroKind::GoToGoal,
        path,
        sense_target: None,
        wait_ms: 0,
    }
}

#[test]
fn goto_goal_drives_the_vehicle_to_the_node_and_succeeds() {
    let mut rig = Rig::new();
    rig.handshake();
    let goal = (6.0, 2.0);
    rig.send(Message::MacroAction(goto(70, goal)));
    assert!(
        rig.run_until(40_000, |r| !r.base.results.is_empty()),
        "no result; vehicle at {:?}, agent pose {:?}",
        rig.vehicle.pose,
        rig.agent.pose()
    );
    let res = &rig.base.results[0];
    assert_eq!(res.command, CommandId(70));
    assert_eq!(res.outcome, Outcome::Succeeded, "{res:?}");
    assert_eq!(res.final_node, NodeId(1));
    let p = rig.vehicle.pose;
    let d = ((p.x - goal.0).powi(2) + (p.y - goal.1).powi(2)).sqrt();
    // Inside the goal region (1 m) up to the estimator's error.
    assert!(d < 1.6, "vehicle {p:?} is {d} m from the goal");
    assert!(res.distance_dm >= 40, "drove {} dm", res.distance_dm);
    assert!(rig.agent.stats().gps_fixes > 10);
    assert!(rig.agent.stats().scans_inserted > 5);
    // The agent now stands at node 1: a Wait there is accepted.
    let mut wait = wait_action(71, 100);
    wait.path[0] = path_node(1, None, goal.0, goal.1);
    rig.send(Message::MacroAction(wait));
    assert!(rig.run_until(3_000, |r| {
        r.base.results.iter().any(|x| x.command == CommandId(71))
    }));
    let w = rig
        .base
        .results
        .iter()
        .find(|x| x.command == CommandId(71))
        .expect("wait result");
    assert_eq!(w.outcome, Outcome::Succeeded);
}

#[test]
fn link_loss_mid_drive_finishes_the_edge_holds_and_resumes_when_resent() {
    let mut cfg = config();
    cfg.session.degraded_after_ms = 1_500;
    cfg.session.lost_after_ms = 2_500;
    let mut rig = Rig::with_store(shared_msgs::nvstore::RamStore::new(), cfg);
    rig.handshake();
    let mut action = goto(90, (6.0, 0.0));
    let _ = action.path.push(path_node(2, Some(5), 12.0, 0.0));
    rig.send(Message::MacroAction(action.clone()));
    assert!(rig.run_until(1_000, |r| r.agent.primitive()
        == shared_msgs::PrimitiveKind::Navigate));
    rig.uplink = false;
    rig.downlink = false;
    assert!(
        rig.run_until(30_000, |r| r.agent.primitive()
            == shared_msgs::PrimitiveKind::Hold),
        "no hold; vehicle at {:?}",
        rig.vehicle.pose
    );
    assert!(rig.agent.runner().is_link_lost());
    let held_at = rig.vehicle.pose;
    assert!(
        (held_at.x - 6.0).abs() < 1.6,
        "held at {held_at:?}, not at node 1"
    );
    rig.run_until(3_000, |_| false);
    assert_eq!(rig.agent.primitive(), shared_msgs::PrimitiveKind::Hold);
    assert!(
        (rig.vehicle.pose.x - held_at.x).abs() < 0.2,
        "moved while holding"
    );
    assert!(rig.base.results.is_empty());
    // The link returns and the base re-sends the running command: the agent resumes.
    rig.uplink = true;
    rig.downlink = true;
    rig.send(Message::MacroAction(action));
    assert!(rig.run_until(40_000, |r| !r.base.results.is_empty()));
    let res = &rig.base.results[0];
    assert_eq!(res.command, CommandId(90));
    assert_eq!(res.outcome, Outcome::Succeeded, "{res:?}");
    assert_eq!(res.final_node, NodeId(2));
    assert!(
        res.waited_ms >= 3_000,
        "the hold counts as waiting: {res:?}"
    );
}

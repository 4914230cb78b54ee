//! The whole agent against a scripted base over a real `shared_msgs` session:
//! handshake, Wait → result and its acknowledgement, telemetry, schema refusal,
//! duplicate commands, interrupts, malformed commands, link loss and re-Hello.

use crate::support::agent::*;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::LinkState;
use shared_msgs::{
    CommandId, Control, ControlKind, Epoch, FailureReason, Interrupt, MacroKind, Message, NodeId,
    Outcome, PROTOCOL_VERSION, PrimitiveKind, VehicleClass,
};

#[test]
fn agent_says_hello_with_identity_boot_and_state() {
    let mut rig = Rig::new();
    assert!(rig.run_until(2_000, |r| !r.base.hellos.is_empty()));
    let h = &rig.base.hellos[0];
    assert_eq!(h.protocol_version, PROTOCOL_VERSION);
    assert_eq!(h.schema_hash, SCHEMA_HASH);
    assert_eq!(h.agent, AGENT);
    assert_eq!(h.vehicle, VehicleClass::Scout);
    assert_eq!(h.boot, 1, "first boot of a fresh store");
    let state = h.state.as_ref().expect("state at the start node");
    assert_eq!(state.node, NodeId(0));
    assert_eq!(state.last_command, None);
    assert_eq!(state.pending_result, None);
    assert!(!rig.agent.is_healthy(), "healthy only after the Welcome");
}

#[test]
fn welcome_completes_the_handshake_and_starts_telemetry() {
    let mut rig = Rig::new();
    rig.handshake();
    assert!(rig.agent.is_healthy());
    assert!(rig.run_until(2_000, |r| r.base.telemetry.len() >= 2));
    let t = rig.base.telemetry.last().expect("telemetry");
    assert_eq!(t.primitive, PrimitiveKind::Idle);
    assert!(t.pos.e.abs() < 1.0 && t.pos.n.abs() < 1.0, "{t:?}");
}

#[test]
fn welcome_with_another_schema_is_refused() {
    let mut rig = Rig::new();
    assert!(rig.run_until(2_000, |r| !r.base.hellos.is_empty()));
    let mut w = welcome(None);
    w.schema_hash ^= 1;
    rig.send(Message::Welcome(w));
    rig.run_until(500, |_| false);
    assert!(!rig.agent.is_healthy());
    assert!(rig.agent.handshake_error().is_some());
    assert_eq!(rig.agent.stats().welcomes_refused, 1);
    assert!(
        rig.base.telemetry.is_empty(),
        "no telemetry before a good Welcome"
    );
}

#[test]
fn wait_command_runs_reports_and_is_acknowledged_by_delivery() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(10, 1_000)));
    assert!(rig.run_until(300, |r| r.agent.primitive() == PrimitiveKind::Wait));
    assert!(rig.run_until(3_000, |r| !r.base.results.is_empty()));
    let res = &rig.base.results[0];
    assert_eq!(res.command, CommandId(10));
    assert_eq!(res.outcome, Outcome::Succeeded);
    assert_eq!(res.final_node, NodeId(0));
    assert!(res.elapsed_ms >= 1_000, "{res:?}");
    // The session confirms delivery: the runner no longer holds the result.
    assert!(rig.run_until(2_000, |r| r.agent.runner().pending_results().count() == 0));
    assert_eq!(rig.agent.stats().results_acked, 1);
    assert_eq!(rig.base.results.len(), 1, "reported once");
    assert!(rig.persists >= 2, "accepting and finishing are persisted");
}

#[test]
fn duplicate_command_is_not_executed_twice() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(11, 500)));
    assert!(rig.run_until(3_000, |r| !r.base.results.is_empty()));
    let elapsed = rig.now;
    rig.send(Message::MacroAction(wait_action(11, 500)));
    rig.run_until(1_500, |_| false);
    assert_eq!(rig.agent.stats().duplicates, 1);
    assert_ne!(rig.agent.primitive(), PrimitiveKind::Wait);
    assert!(rig.agent.runner().active_command().is_none());
    // At most a re-report of the same result, never a second execution.
    assert!(rig.base.results.iter().all(|r| r.command == CommandId(11)));
    assert!(rig.now > elapsed);
}

#[test]
fn interrupt_mid_wait_reports_interrupted() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(12, 60_000)));
    assert!(rig.run_until(500, |r| r.agent.primitive() == PrimitiveKind::Wait));
    rig.send(Message::Interrupt(Interrupt {
        epoch: Epoch(1),
        command: CommandId(12),
    }));
    assert!(rig.run_until(2_000, |r| !r.base.results.is_empty()));
    let res = &rig.base.results[0];
    assert_eq!(res.command, CommandId(12));
    assert_eq!(res.outcome, Outcome::Interrupted);
    assert!(res.elapsed_ms < 60_000);
    assert_eq!(rig.agent.motor(), agent_fw::types::MotorCommand::STOP);
}

#[test]
fn malformed_commands_fail_as_invalid_without_panic() {
    let mut rig = Rig::new();
    rig.handshake();
    // A Wait with a path to drive.
    let mut bad_wait = wait_action(20, 100);
    let _ = bad_wait.path.push(path_node(1, Some(0), 5.0, 0.0));
    // A GoToGoal with no path.
    let mut empty = wait_action(21, 0);
    empty.kind = MacroKind::GoToGoal;
    empty.path.clear();
    // A GoToGoal that starts far from the agent.
    let mut far = wait_action(22, 0);
    far.kind = MacroKind::GoToGoal;
    far.path.clear();
    let _ = far.path.push(path_node(7, None, 500.0, 500.0));
    let _ = far.path.push(path_node(8, Some(3), 510.0, 500.0));
    // A Sense without a sense target.
    let mut sense = wait_action(23, 0);
    sense.kind = MacroKind::Sense;
    for a in [bad_wait, empty, far, sense] {
        rig.send(Message::MacroAction(a));
        rig.run_until(300, |_| false);
    }
    assert!(rig.run_until(3_000, |r| r.base.results.len() >= 4));
    for (i, r) in rig.base.results.iter().take(4).enumerate() {
        assert_eq!(r.command, CommandId(20 + i as u32));
        assert_eq!(r.outcome, Outcome::Failed);
        assert_eq!(
            r.failure.map(|f| f.reason),
            Some(FailureReason::InvalidCommand),
            "{r:?}"
        );
    }
    assert!(rig.agent.runner().active_command().is_none());
}

#[test]
fn link_loss_holds_and_return_says_hello_again() {
    let mut rig = Rig::new();
    rig.handshake();
    let hellos = rig.base.hellos.len();
    rig.downlink = false;
    rig.uplink = false;
    assert!(rig.run_until(15_000, |r| r.agent.link_state() == LinkState::Lost));
    assert!(rig.agent.runner().is_link_lost());
    rig.downlink = true;
    rig.uplink = true;
    assert!(rig.run_until(5_000, |r| r.base.hellos.len() > hellos));
    assert_eq!(rig.agent.link_state(), LinkState::Ok);
    assert!(!rig.agent.runner().is_link_lost());
}

#[test]
fn abort_control_fails_the_running_command() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(30, 60_000)));
    assert!(rig.run_until(500, |r| r.agent.primitive() == PrimitiveKind::Wait));
    rig.send(Message::Control(Control {
        kind: ControlKind::Abort,
    }));
    assert!(rig.run_until(2_000, |r| !r.base.results.is_empty()));
    assert_eq!(
        rig.base.results[0].failure.map(|f| f.reason),
        Some(FailureReason::Aborted)
    );
}

#[test]
fn result_is_kept_until_the_base_acknowledges() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(40, 100)));
    assert!(rig.run_until(500, |r| r.agent.primitive() == PrimitiveKind::Wait));
    // The base hears the agent but its acks never arrive.
    rig.downlink = false;
    assert!(rig.run_until(3_000, |r| !r.base.results.is_empty()));
    rig.run_until(3_000, |_| false);
    assert_eq!(rig.agent.runner().pending_results().count(), 1);
    assert!(rig.agent.results_unconfirmed() >= 1);
    rig.downlink = true;
    assert!(rig.run_until(10_000, |r| r.agent.runner().pending_results().count() == 0));
    assert_eq!(rig.agent.results_unconfirmed(), 0);
}

#[test]
fn base_restart_gets_a_new_hello_with_state() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(80, 200)));
    assert!(rig.run_until(3_000, |r| !r.base.results.is_empty()));
    // The base reboots: a fresh session with a higher session id.
    rig.base = Base::new(key(), 2, rig.now);
    assert!(rig.run_until(5_000, |r| !r.base.hellos.is_empty()));
    let state = rig.base.hellos[0].state.as_ref().expect("state");
    assert_eq!(state.last_command, Some(CommandId(80)));
    assert_eq!(state.node, NodeId(0));
}

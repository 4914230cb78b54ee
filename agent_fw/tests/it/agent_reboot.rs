//! Reboots of the whole agent on the same NV store: the boot counter moves on,
//! the persisted executor state is restored, the Hello carries the unacknowledged
//! result, the base's `Welcome.result_accepted` clears it, and a re-sent command
//! is not executed again.

use crate::support::agent::*;
use shared_msgs::{CommandId, Message, NodeId, Outcome, PrimitiveKind};

/// Runs a Wait whose result never reaches the base, then reboots.
fn rig_with_unreported_result() -> Rig {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(50, 300)));
    assert!(rig.run_until(500, |r| r.agent.primitive() == PrimitiveKind::Wait));
    // The radio dies both ways; the Wait finishes and its result stays pending.
    rig.uplink = false;
    rig.downlink = false;
    assert!(rig.run_until(2_000, |r| r.agent.runner().pending_results().count() == 1));
    rig.tick(); // the step after the result persists it
    rig.reboot(config());
    rig.uplink = true;
    rig.downlink = true;
    rig
}

#[test]
fn reboot_restores_state_and_hello_carries_the_pending_result() {
    let mut rig = rig_with_unreported_result();
    let boot = rig.agent.boot_report();
    assert_eq!(boot.session_id, 2, "boot counter bumped");
    assert!(boot.restored);
    assert!(rig.run_until(3_000, |r| r.base.hellos.iter().any(|h| h.boot == 2)));
    let hello = rig.base.hellos.iter().find(|h| h.boot == 2).expect("Hello");
    let state = hello.state.as_ref().expect("state");
    assert_eq!(state.node, NodeId(0));
    assert_eq!(state.last_command, Some(CommandId(50)));
    let pending = state.pending_result.as_ref().expect("pending result");
    assert_eq!(pending.command, CommandId(50));
    assert_eq!(pending.outcome, Outcome::Succeeded);
}

#[test]
fn welcome_result_accepted_clears_the_pending_result() {
    let mut rig = rig_with_unreported_result();
    assert!(rig.run_until(3_000, |r| r.base.hellos.iter().any(|h| h.boot == 2)));
    rig.send(Message::Welcome(welcome(Some(CommandId(50)))));
    assert!(rig.run_until(3_000, |r| r.agent.is_healthy()));
    assert!(rig.run_until(1_000, |r| r.agent.runner().pending_results().count() == 0));
    // And it stays cleared across another reboot.
    rig.tick();
    rig.reboot(config());
    assert!(rig.run_until(3_000, |r| r.base.hellos.iter().any(|h| h.boot == 3)));
    let hello = rig.base.hellos.iter().find(|h| h.boot == 3).expect("Hello");
    let state = hello.state.as_ref().expect("state");
    assert_eq!(state.pending_result, None);
    assert_eq!(state.last_command, Some(CommandId(50)));
}

#[test]
fn command_resent_after_reboot_is_not_executed_again() {
    let mut rig = rig_with_unreported_result();
    assert!(rig.run_until(3_000, |r| r.base.hellos.iter().any(|h| h.boot == 2)));
    rig.send(Message::Welcome(welcome(None)));
    rig.send(Message::MacroAction(wait_action(50, 300)));
    rig.run_until(1_000, |_| false);
    assert_eq!(rig.agent.stats().duplicates, 1);
    assert!(rig.agent.runner().active_command().is_none());
}

#[test]
fn reboot_mid_wait_reports_the_running_command_as_interrupted() {
    let mut rig = Rig::new();
    rig.handshake();
    rig.send(Message::MacroAction(wait_action(60, 60_000)));
    assert!(rig.run_until(500, |r| r.agent.primitive() == PrimitiveKind::Wait));
    rig.run_until(200, |_| false);
    rig.reboot(config());
    assert!(rig.run_until(3_000, |r| r.base.hellos.iter().any(|h| h.boot == 2)));
    let hello = rig.base.hellos.iter().find(|h| h.boot == 2).expect("Hello");
    let pending = hello
        .state
        .as_ref()
        .and_then(|s| s.pending_result.clone())
        .expect("the running command becomes a pending result");
    assert_eq!(pending.command, CommandId(60));
    assert_eq!(pending.outcome, Outcome::Interrupted);
    assert!(rig.agent.runner().active_command().is_none());
}

#[test]
fn corrupt_record_boots_fresh_and_says_so() {
    use shared_msgs::nvstore::{NvBlobStore, NvKey, RamStore};
    let mut nv = RamStore::new();
    nv.write(NvKey::ExecutorState, &[1, 2, 3, 4, 5, 6])
        .expect("write");
    let rig = Rig::with_store(nv, config());
    let boot = rig.agent.boot_report();
    assert!(!boot.restored);
    assert!(boot.record_error.is_some());
    assert_eq!(rig.agent.runner().current_node(), Some(NodeId(0)));
}

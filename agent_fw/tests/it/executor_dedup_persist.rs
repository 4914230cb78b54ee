//! Deduplication by command id, acknowledgement, and reboot: the NV record round
//! trip, re-reporting a pending result after restore without re-running its command,
//! and a reboot in the middle of a macro-action.

use crate::support::executor::{Sim, World, action};
use agent_fw::executor::persist::{PERSIST_CAPACITY, PERSIST_RECENT_COMMANDS, PersistError};
use agent_fw::executor::{
    ExecutorConfig, MAX_PENDING_RESULTS, MacroRunner, PersistedState, Reject,
};
use proptest::prelude::*;
use shared_msgs::limits::MAX_OBSERVATIONS;
use shared_msgs::{
    CommandId, EdgeId, Epoch, Failure, FailureReason, MacroKind, MacroResult, NodeId, Observation,
    Outcome,
};

/// A(0,0) → B(30,0) sensing edge 50 at B → C(60,0).
fn world() -> (World, shared_msgs::MacroAction) {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (30.0, 50.0)]);
    let path = vec![
        w.path_node(0, None, &[]),
        w.path_node(1, Some(1), &[(50, w.nodes[3])]),
        w.path_node(2, Some(2), &[]),
    ];
    (w, action(77, MacroKind::GoToGoal, path, None, 0))
}

fn round_trip(state: &PersistedState) -> PersistedState {
    let mut buf = [0u8; PERSIST_CAPACITY];
    let bytes = state.encode(&mut buf).expect("fits").to_vec();
    PersistedState::decode(&bytes).expect("decodes")
}

#[test]
fn the_same_command_twice_is_executed_once_and_its_result_re_reported() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &a).expect("first copy runs");
    sim.tick();
    assert_eq!(sim.accept(&w, &a), Err(Reject::Duplicate(CommandId(77))));
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(sim.prims.nav_starts().len(), 2, "A→B and B→C once each");
    let log_len = sim.prims.log.len();

    // Re-sent while the result is unacknowledged: re-reported, not re-run.
    assert_eq!(sim.accept(&w, &a), Err(Reject::Duplicate(CommandId(77))));
    let out = sim.tick();
    assert_eq!(out.result.as_ref(), Some(&r));
    assert_eq!(sim.tick().result, None, "re-reported once");
    assert_eq!(sim.prims.log.len(), log_len);

    // After the acknowledgement: silently ignored.
    assert!(sim.runner.ack_result(CommandId(77)));
    assert!(!sim.runner.ack_result(CommandId(77)));
    assert_eq!(sim.accept(&w, &a), Err(Reject::Duplicate(CommandId(77))));
    assert_eq!(sim.tick().result, None);
    assert_eq!(sim.runner.state().and_then(|s| s.pending_result), None);
}

#[test]
fn restore_re_reports_the_pending_result_and_does_not_re_run_the_command() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &a).expect("runs");
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert!(sim.runner.is_dirty());
    let stored = round_trip(&sim.runner.persisted());
    sim.runner.clear_dirty();
    assert!(!sim.runner.is_dirty());

    // Reboot: a fresh runner and fresh primitives at C.
    let mut booted = Sim::new(&w, 2, 3.0);
    booted.runner = MacroRunner::new(ExecutorConfig::default());
    booted.runner.restore(stored);
    let hello = booted.runner.state().expect("knows its node");
    assert_eq!(hello.node, NodeId(2));
    assert_eq!(hello.last_command, Some(CommandId(77)));
    assert_eq!(hello.pending_result.as_ref(), Some(&r));
    assert_eq!(
        booted.tick().result.as_ref(),
        Some(&r),
        "re-reported after boot"
    );
    assert_eq!(booted.accept(&w, &a), Err(Reject::Duplicate(CommandId(77))));
    for _ in 0..20 {
        booted.tick();
    }
    assert!(booted.prims.log.is_empty(), "the command is not run again");
    // Acknowledged (e.g. Welcome.result_accepted): the record changes.
    assert!(booted.runner.ack_result(CommandId(77)));
    assert!(booted.runner.is_dirty());
    assert_eq!(booted.runner.persisted().pending.len(), 0);
}

#[test]
fn a_reboot_mid_macro_reports_it_interrupted_with_the_observations_so_far() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &a).expect("runs");
    // Drive past B (the sense at B is done) towards C, then "reboot".
    for _ in 0..3_000 {
        sim.tick();
        if sim.prims.pose.x > 45.0 {
            break;
        }
    }
    assert!(sim.prims.pose.x > 45.0);
    let stored = round_trip(&sim.runner.persisted());
    let running = stored.running.clone().expect("a macro-action was running");
    assert_eq!(running.command, CommandId(77));

    let mut booted = Sim::new(&w, 0, 3.0);
    booted.runner = MacroRunner::new(ExecutorConfig::default());
    booted.runner.restore(stored);
    assert!(
        booted.runner.is_dirty(),
        "the running record became a result"
    );
    let r = booted.tick().result.expect("reported");
    assert_eq!(r.command, CommandId(77));
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.final_node, NodeId(1), "the last node reached");
    assert_eq!(
        r.observations.as_slice(),
        &[Observation {
            edge: EdgeId(50),
            traversable: true
        }]
    );
    assert!(r.distance_dm > 300, "{}", r.distance_dm);
    assert_eq!(booted.accept(&w, &a), Err(Reject::Duplicate(CommandId(77))));
    assert_eq!(booted.runner.active_command(), None);
}

fn max_result(command: u32) -> MacroResult {
    let mut observations = heapless::Vec::new();
    for _ in 0..MAX_OBSERVATIONS {
        observations
            .push(Observation {
                edge: EdgeId(u16::MAX),
                traversable: true,
            })
            .expect("capacity");
    }
    MacroResult {
        command: CommandId(command),
        epoch: Epoch(u32::MAX),
        outcome: Outcome::Failed,
        final_node: NodeId(u16::MAX),
        observations,
        elapsed_ms: u32::MAX,
        waited_ms: u32::MAX,
        distance_dm: u32::MAX,
        failure: Some(Failure {
            reason: FailureReason::InvalidCommand,
            edge: Some(EdgeId(u16::MAX)),
        }),
    }
}

#[test]
fn the_largest_state_fits_one_nv_blob() {
    let mut state = PersistedState {
        node: Some(NodeId(u16::MAX)),
        last_command: Some(CommandId(u32::MAX)),
        running: Some(max_result(u32::MAX)),
        ..PersistedState::default()
    };
    for i in 0..PERSIST_RECENT_COMMANDS {
        state
            .recent_commands
            .push(CommandId(u32::MAX - i as u32))
            .expect("capacity");
    }
    for i in 0..MAX_PENDING_RESULTS {
        state
            .pending
            .push(max_result(u32::MAX - 1 - i as u32))
            .expect("capacity");
    }
    let mut buf = [0u8; PERSIST_CAPACITY];
    let len = state
        .encode(&mut buf)
        .expect("the largest state fits")
        .len();
    eprintln!("largest NV record: {len} bytes");
    assert!(len <= shared_msgs::nvstore::NV_BLOB_MAX, "{len}");
    assert_eq!(round_trip(&state), state);
}

#[test]
fn a_damaged_record_is_refused() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &a).expect("runs");
    let mut buf = [0u8; PERSIST_CAPACITY];
    let bytes = sim
        .runner
        .persisted()
        .encode(&mut buf)
        .expect("fits")
        .to_vec();
    let mut flipped = bytes.clone();
    flipped[3] ^= 0x10;
    assert_eq!(
        PersistedState::decode(&flipped),
        Err(PersistError::Checksum)
    );
    assert_eq!(
        PersistedState::decode(&bytes[..3]),
        Err(PersistError::Truncated { len: 3 })
    );
    assert_eq!(
        PersistedState::decode(&bytes[..bytes.len() - 1]),
        Err(PersistError::Checksum)
    );
}

proptest! {
    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = PersistedState::decode(&bytes);
    }
}

/// A record holding an unacknowledged result of one command and the running
/// macro-action of the next: after the reboot both are reported, the older first.
#[test]
fn a_reboot_with_a_pending_result_and_a_running_macro_reports_both() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &a).expect("runs");
    let first = sim.run_until_result(3_000, |_| {}).expect("ends");
    // Not acknowledged; the next command starts (back toward A) and runs.
    let back = action(
        78,
        MacroKind::GoToGoal,
        vec![w.path_node(2, None, &[]), w.path_node(1, Some(1), &[])],
        None,
        0,
    );
    sim.accept(&w, &back).expect("runs");
    for _ in 0..20 {
        sim.tick();
    }
    let stored = round_trip(&sim.runner.persisted());
    assert_eq!(stored.pending.len(), 1, "{stored:?}");
    assert!(stored.running.is_some(), "{stored:?}");

    let mut booted = Sim::new(&w, 2, 3.0);
    booted.runner = MacroRunner::new(ExecutorConfig::default());
    booted.runner.restore(stored);
    let mut reported = Vec::new();
    for _ in 0..5 {
        if let Some(r) = booted.tick().result {
            reported.push(r);
        }
    }
    let ids: Vec<CommandId> = reported.iter().map(|r| r.command).collect();
    assert_eq!(ids, [CommandId(77), CommandId(78)], "{reported:?}");
    assert_eq!(reported[0], first);
    assert_eq!(reported[1].outcome, Outcome::Interrupted);
}

/// A record whose pending results fill every slot but whose dedup list kept
/// none of them: after restore each of those commands, and the last one
/// accepted, is still refused as a duplicate.
#[test]
fn restore_deduplicates_every_command_a_full_record_names() {
    let (w, _) = world();
    let result = |c: u32| MacroResult {
        command: CommandId(c),
        epoch: Epoch(1),
        outcome: Outcome::Succeeded,
        final_node: NodeId(0),
        observations: heapless::Vec::new(),
        elapsed_ms: 1,
        waited_ms: 0,
        distance_dm: 0,
        failure: None,
    };
    let mut pending = heapless::Vec::new();
    for c in 0..MAX_PENDING_RESULTS as u32 {
        pending.push(result(100 + c)).expect("fits");
    }
    let last = 100 + MAX_PENDING_RESULTS as u32;
    let state = PersistedState {
        node: Some(NodeId(0)),
        last_command: Some(CommandId(last)),
        recent_commands: heapless::Vec::new(),
        running: None,
        pending,
    };
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.runner.restore(round_trip(&state));
    for c in 100..=last {
        let a = action(
            c,
            MacroKind::Wait,
            vec![w.path_node(0, None, &[])],
            None,
            1_000,
        );
        assert_eq!(
            sim.accept(&w, &a),
            Err(Reject::Duplicate(CommandId(c))),
            "command {c}"
        );
    }
}

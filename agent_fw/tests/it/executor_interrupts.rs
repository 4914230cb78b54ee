//! Interrupt semantics (paper III-G, Fig. 7; DESIGN.md "Interrupts"): the paper's
//! three cases, ignored interrupts, and a property test over random interrupt times.

use crate::support::executor::{Event, Sim, World, action};
use proptest::prelude::*;
use shared_msgs::{
    CommandId, EdgeId, Enu, Epoch, Interrupt, MacroKind, NodeId, Outcome, PrimitiveKind,
};

use agent_fw::types::{MotorCommand, NavFailure};

const A: usize = 0;
const B: usize = 1;
const C: usize = 2;
/// Edge C–D, the unknown edge of Fig. 7.
const CD: u16 = 7;

/// Fig. 7: A(0,0) → B(30,0) → C(60,0), then sense C–D toward D(60,40).
fn fig7() -> (World, shared_msgs::MacroAction) {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (60.0, 40.0)]);
    let path = vec![
        w.path_node(A, None, &[]),
        w.path_node(B, Some(1), &[]),
        w.path_node(C, Some(2), &[(CD, w.nodes[3])]),
    ];
    let a = action(10, MacroKind::Sense, path, Some(CD), 0);
    (w, a)
}

fn interrupt_of(command: u32) -> Interrupt {
    Interrupt {
        epoch: Epoch(1),
        command: CommandId(command),
    }
}

/// Runs Fig. 7 with an interrupt delivered the first time the agent's east
/// coordinate passes `at_east`.
fn fig7_interrupted_at(at_east: f32) -> (World, Sim, shared_msgs::MacroResult) {
    let (w, a) = fig7();
    let mut sim = Sim::new(&w, A, 2.0);
    sim.accept(&w, &a).expect("valid command");
    let mut sent = false;
    let r = sim
        .run_until_result(2_000, |s| {
            if !sent && s.prims.pose.x >= at_east {
                sent = true;
                let now = s.now_ms;
                s.runner.interrupt(now, &interrupt_of(10));
            }
        })
        .expect("macro-action ends");
    assert!(sent, "the interrupt was delivered");
    (w, sim, r)
}

fn assert_holds_afterwards(sim: &mut Sim) {
    let log_len = sim.prims.log.len();
    let pose = sim.prims.pose;
    for _ in 0..50 {
        let out = sim.tick();
        assert_eq!(out.motor, MotorCommand::STOP);
        assert_eq!(out.primitive, PrimitiveKind::Idle);
        assert_eq!(out.result, None, "the result is emitted once");
    }
    assert_eq!(sim.prims.log.len(), log_len, "no primitive after the end");
    assert_eq!(sim.prims.pose, pose, "holds position");
}

#[test]
fn interrupted_between_a_and_b_stops_at_b_without_sensing() {
    let (w, mut sim, r) = fig7_interrupted_at(10.0);
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.final_node, NodeId(B as u16));
    assert!(r.observations.is_empty());
    assert_eq!(sim.prims.nav_starts().len(), 1, "only the drive to B");
    assert!(sim.prims.senses().is_empty());
    assert!(sim.prims.position().distance(&w.nodes[B]) <= 3.0 + 0.3);
    assert!(
        r.distance_dm > 250 && r.distance_dm < 300,
        "{}",
        r.distance_dm
    );
    assert_eq!(sim.runner.current_node(), Some(NodeId(B as u16)));
    assert_holds_afterwards(&mut sim);
}

#[test]
fn interrupted_between_b_and_c_reaches_c_senses_c_d_then_stops() {
    let (w, mut sim, r) = fig7_interrupted_at(40.0);
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.final_node, NodeId(C as u16));
    assert_eq!(r.observations.len(), 1);
    assert_eq!(r.observations[0].edge, EdgeId(CD));
    assert!(r.observations[0].traversable);
    let senses = sim.prims.senses();
    assert_eq!(senses.len(), 1);
    // The probe is 20 m from C toward D.
    assert!(
        senses[0].distance(&Enu::new(60.0, 20.0)) < 0.1,
        "{:?}",
        senses[0]
    );
    assert!(sim.prims.position().distance(&w.nodes[C]) <= 3.0 + 0.3);
    assert_holds_afterwards(&mut sim);
}

#[test]
fn uninterrupted_fig7_succeeds_with_the_observation() {
    let (w, a) = fig7();
    let mut sim = Sim::new(&w, A, 2.0);
    sim.prims.sense_answers.push((Enu::new(60.0, 20.0), false));
    sim.accept(&w, &a).expect("valid command");
    let r = sim.run_until_result(2_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.final_node, NodeId(C as u16));
    assert_eq!(r.observations.len(), 1);
    assert!(!r.observations[0].traversable);
    assert_eq!(r.failure, None);
    assert_eq!(r.command, CommandId(10));
    // About 57 m at 2 m/s: elapsed covers the drive, nothing counted as waiting.
    assert!(r.elapsed_ms >= 27_000, "{}", r.elapsed_ms);
    assert_eq!(r.waited_ms, 0);
}

#[test]
fn interrupted_while_waiting_stops_at_once() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0)]);
    let mut sim = Sim::new(&w, A, 2.0);
    let a = action(
        20,
        MacroKind::Wait,
        vec![w.path_node(A, None, &[])],
        None,
        60_000,
    );
    sim.accept(&w, &a).expect("valid wait");
    for _ in 0..20 {
        let out = sim.tick();
        assert_eq!(out.primitive, PrimitiveKind::Wait);
        assert_eq!(out.motor, MotorCommand::STOP);
        assert_eq!(out.result, None);
    }
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(20));
    let out = sim.tick();
    let r = out.result.expect("the very next step reports");
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.final_node, NodeId(A as u16));
    assert_eq!(r.elapsed_ms, 2_000);
    assert_eq!(r.waited_ms, 2_000);
    assert!(sim.prims.log.is_empty());
}

#[test]
fn a_wait_runs_its_full_duration_when_not_interrupted() {
    let w = World::new(&[(0.0, 0.0)]);
    let mut sim = Sim::new(&w, A, 2.0);
    let a = action(21, MacroKind::Wait, vec![], None, 1_500);
    sim.accept(&w, &a)
        .expect("a wait with no path waits where the agent is");
    let r = sim.run_until_result(100, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.elapsed_ms, 1_500);
    assert_eq!(r.waited_ms, 1_500);
    assert_eq!(r.final_node, NodeId(A as u16));
}

#[test]
fn interrupts_for_other_commands_or_older_epochs_are_ignored() {
    let (w, mut a) = fig7();
    a.epoch = Epoch(5);
    let mut sim = Sim::new(&w, A, 2.0);
    sim.accept(&w, &a).expect("valid command");
    let r = sim
        .run_until_result(2_000, |s| {
            let now = s.now_ms;
            s.runner.interrupt(
                now,
                &Interrupt {
                    epoch: Epoch(5),
                    command: CommandId(11),
                },
            );
            s.runner.interrupt(
                now,
                &Interrupt {
                    epoch: Epoch(4),
                    command: CommandId(10),
                },
            );
        })
        .expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.final_node, NodeId(C as u16));
    assert_eq!(r.observations.len(), 1);
}

#[test]
fn an_interrupt_before_the_first_step_ends_at_the_start_node() {
    let (w, a) = fig7();
    let mut sim = Sim::new(&w, A, 2.0);
    sim.accept(&w, &a).expect("valid command");
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(10));
    let r = sim.tick().result.expect("ends at once");
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.final_node, NodeId(A as u16));
    assert!(sim.prims.log.is_empty());
}

/// A(0,0) → B(40,0) → C(40,40) → D(80,40) → E(80,80), senses at B (1), D (2), E (1),
/// none at C: a multi-edge Sense macro-action. Sense edges are 100+.
fn long_sense_macro() -> (World, shared_msgs::MacroAction, Vec<Vec<u16>>) {
    let w = World::new(&[
        (0.0, 0.0),
        (40.0, 0.0),
        (40.0, 40.0),
        (80.0, 40.0),
        (80.0, 80.0),
    ]);
    let senses: Vec<Vec<(u16, Enu)>> = vec![
        vec![],
        vec![(101, Enu::new(40.0, -30.0))],
        vec![],
        vec![(103, Enu::new(110.0, 40.0)), (104, Enu::new(80.0, 0.0))],
        vec![(105, Enu::new(120.0, 80.0))],
    ];
    let path = (0..5)
        .map(|i| {
            let via = if i == 0 { None } else { Some(i as u16) };
            w.path_node(i, via, &senses[i])
        })
        .collect();
    let a = action(30, MacroKind::Sense, path, Some(105), 0);
    let edges = senses
        .iter()
        .map(|s| s.iter().map(|(e, _)| *e).collect())
        .collect();
    (w, a, edges)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// For any interrupt time: the agent stops at a node (the one it was driving to
    /// or standing at), makes every sense that directly follows that navigation and no
    /// other, and starts no navigation after the interrupt (except goal-adjustment
    /// retries of the current one).
    #[test]
    fn interrupt_stops_at_a_node_keeps_following_senses_and_drives_no_further(
        at_step in 0u64..700,
        blocked_first_goal_at in proptest::option::of(1usize..5),
        answers in proptest::collection::vec(any::<bool>(), 4),
        speed in 1.5f32..4.0,
    ) {
        let (w, a, edges) = long_sense_macro();
        let mut sim = Sim::new(&w, 0, speed);
        if let Some(n) = blocked_first_goal_at {
            sim.prims.blocked_goals.push((w.nodes[n], NavFailure::NoPath));
        }
        let probes = [Enu::new(40.0, -20.0), Enu::new(100.0, 40.0), Enu::new(80.0, 20.0), Enu::new(100.0, 80.0)];
        for (p, ans) in probes.iter().zip(answers.iter()) {
            sim.prims.sense_answers.push((*p, *ans));
        }
        sim.accept(&w, &a).expect("valid command");
        let mut delivered = false;
        let r = sim.run_until_result(5_000, |s| {
            if s.step == at_step {
                delivered = true;
                let now = s.now_ms;
                s.runner.interrupt(now, &interrupt_of(30));
            }
        }).expect("the macro-action ends");
        let sensed: Vec<u16> = r.observations.iter().map(|o| o.edge.0).collect();
        if !delivered {
            // Finished before the interrupt time: everything was done.
            prop_assert_eq!(r.outcome, Outcome::Succeeded);
            prop_assert_eq!(r.final_node, NodeId(4));
            prop_assert_eq!(sensed, edges.concat());
            return Ok(());
        }
        prop_assert_eq!(r.outcome, Outcome::Interrupted);
        // The node targeted by the last navigation started before the interrupt.
        let mut k = 0;
        for e in &sim.prims.log {
            if let Event::NavStart { step, goal } = e {
                if *step < at_step {
                    k = w.nearest(*goal);
                } else {
                    // After the interrupt: only retries of the same navigation.
                    prop_assert_eq!(w.nearest(*goal), k, "navigation started after the interrupt");
                    prop_assert!(goal.distance(&w.nodes[k]) <= 0.5 + 0.1);
                }
            }
        }
        prop_assert_eq!(r.final_node, NodeId(k as u16));
        prop_assert!(sim.prims.position().distance(&w.nodes[k]) <= 3.0 + 0.6, "stopped off-node");
        // Exactly the senses of the nodes up to and including k (those following k's navigation).
        let expected: Vec<u16> = edges[..=k].concat();
        prop_assert_eq!(&sensed, &expected);
        prop_assert_eq!(sim.prims.senses().len(), expected.len());
        // And it stays put.
        let pose = sim.prims.pose;
        for _ in 0..10 {
            let out = sim.tick();
            prop_assert_eq!(out.motor, MotorCommand::STOP);
        }
        prop_assert_eq!(sim.prims.pose, pose);
    }
}

/// The re-send overtaking of issue #18: after a Hello the base re-sends a Wait
/// and then interrupts it, but the interrupt arrives first. It is held and
/// ends the Wait as soon as the Wait arrives, not at its cap.
#[test]
fn an_interrupt_that_overtakes_its_command_is_applied_when_the_command_arrives() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0)]);
    let mut sim = Sim::new(&w, A, 2.0);
    let wait = action(
        40,
        MacroKind::Wait,
        vec![w.path_node(A, None, &[])],
        None,
        1_320_000,
    );
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(40));
    for _ in 0..5 {
        assert_eq!(sim.tick().result, None, "nothing runs before the command");
    }
    sim.accept(&w, &wait).expect("valid wait");
    let r = sim
        .tick()
        .result
        .expect("the held interrupt ends it at once");
    assert_eq!(r.command, CommandId(40));
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert!(r.elapsed_ms < 1_000, "{}", r.elapsed_ms);
}

#[test]
fn a_held_interrupt_is_dropped_by_a_newer_command_and_never_names_an_old_one() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0)]);
    let wait = |id| {
        action(
            id,
            MacroKind::Wait,
            vec![w.path_node(A, None, &[])],
            None,
            3_000,
        )
    };
    // Held for 40, but 41 arrives: 41 runs its full wait, and 40 arriving
    // later (out of order) is not interrupted by the stale hold either.
    let mut sim = Sim::new(&w, A, 2.0);
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(40));
    sim.accept(&w, &wait(41)).expect("valid wait");
    let r = sim.run_until_result(1_000, |_| {}).expect("ends");
    assert_eq!((r.command, r.outcome), (CommandId(41), Outcome::Succeeded));
    assert_eq!(r.elapsed_ms, 3_000);
    sim.runner.ack_result(r.command);
    // An interrupt naming a command already run is not held for a later one.
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(41));
    sim.accept(&w, &wait(42)).expect("valid wait");
    let r = sim.run_until_result(1_000, |_| {}).expect("ends");
    assert_eq!((r.command, r.outcome), (CommandId(42), Outcome::Succeeded));
    sim.runner.ack_result(r.command);
    // A hold for a command still to come survives an older command's arrival.
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(50));
    sim.accept(&w, &wait(43)).expect("valid wait");
    let r = sim.run_until_result(1_000, |_| {}).expect("ends");
    assert_eq!((r.command, r.outcome), (CommandId(43), Outcome::Succeeded));
    sim.runner.ack_result(r.command);
    sim.accept(&w, &wait(50)).expect("valid wait");
    let r = sim.tick().result.expect("held for 50: ends at once");
    assert_eq!(
        (r.command, r.outcome),
        (CommandId(50), Outcome::Interrupted)
    );
}

/// A sense listed at the node the agent starts from follows no navigation, so
/// an interrupt before the first step ends the command at once, without the
/// sense (only senses at a node *reached by navigation* directly follow it).
#[test]
fn an_interrupt_before_a_sense_at_the_start_node_ends_it_without_sensing() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (60.0, 40.0)]);
    let path = vec![w.path_node(C, None, &[(CD, w.nodes[3])])];
    let a = action(11, MacroKind::Sense, path, Some(CD), 0);
    let mut sim = Sim::new(&w, C, 2.0);
    sim.accept(&w, &a).expect("valid command");
    let now = sim.now_ms;
    sim.runner.interrupt(now, &interrupt_of(11));
    let r = sim.tick().result.expect("ended by the interrupt");
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert!(r.observations.is_empty(), "{r:?}");
    assert!(sim.prims.senses().is_empty(), "sensed: {:?}", sim.prims.log);
}

/// The same start-node sense is a safe point for a new command too: one that
/// arrives before the first step supersedes it (not refused as busy).
#[test]
fn a_new_command_supersedes_a_sense_at_the_start_node_before_it_runs() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (60.0, 40.0)]);
    let sense = action(
        11,
        MacroKind::Sense,
        vec![w.path_node(C, None, &[(CD, w.nodes[3])])],
        Some(CD),
        0,
    );
    let back = action(
        12,
        MacroKind::GoToGoal,
        vec![w.path_node(C, None, &[]), w.path_node(B, Some(2), &[])],
        None,
        0,
    );
    let mut sim = Sim::new(&w, C, 2.0);
    sim.accept(&w, &sense).expect("valid command");
    assert_eq!(
        sim.accept(&w, &back),
        Ok(()),
        "refused while nothing ran yet"
    );
    let r = sim.tick().result.expect("the sense command ended");
    assert_eq!(
        (r.command, r.outcome),
        (CommandId(11), Outcome::Interrupted)
    );
    assert!(sim.prims.senses().is_empty(), "sensed: {:?}", sim.prims.log);
}

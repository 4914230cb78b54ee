//! A lost pose estimate: the runner stops a drive at once (mid-edge), resumes
//! toward the same goal when the estimate recovers within the grace period,
//! and fails the macro-action with `EstimatorUnhealthy` (no edge) after it. A
//! Wait needs no pose and runs on; an interrupt ends the hold.

use crate::support::executor::{Event, Sim, World, action};
use agent_fw::executor::ExecutorConfig;
use agent_fw::types::MotorCommand;
use shared_msgs::{
    CommandId, Epoch, FailureReason, Interrupt, MacroKind, NodeId, Outcome, PrimitiveKind,
};

/// A(0,0) → B(40,0), driven at 2 m/s in 100 ms ticks (20 s).
fn drive() -> (World, shared_msgs::MacroAction) {
    let w = World::new(&[(0.0, 0.0), (40.0, 0.0)]);
    let path = vec![w.path_node(0, None, &[]), w.path_node(1, Some(0), &[])];
    (w, action(3, MacroKind::GoToGoal, path, None, 0))
}

/// Ticks `n` times with the estimate lost, checking the robot holds still.
fn hold_lost(sim: &mut Sim, n: usize) {
    let pose = sim.prims.pose;
    for _ in 0..n {
        let now = sim.now_ms;
        sim.runner.estimator_lost(now, true);
        let out = sim.tick();
        assert_eq!(out.motor, MotorCommand::STOP, "driving on a lost estimate");
        assert_eq!(out.primitive, PrimitiveKind::Hold);
        assert_eq!(out.result, None);
    }
    assert_eq!(sim.prims.pose, pose, "the robot moved while lost");
}

fn grace_steps() -> usize {
    (ExecutorConfig::default().estimator_grace_ms / crate::support::executor::DT_MS) as usize
}

#[test]
fn a_short_loss_holds_mid_edge_and_resumes_toward_the_same_goal() {
    let (w, a) = drive();
    let mut sim = Sim::new(&w, 0, 2.0);
    sim.accept(&w, &a).expect("valid command");
    for _ in 0..50 {
        sim.tick();
    }
    let mid = sim.prims.position();
    assert!(mid.e > 5.0 && mid.e < 35.0, "mid-edge: {mid:?}");
    let lost_at = sim.step;
    hold_lost(&mut sim, grace_steps() / 2);
    assert!(
        sim.prims.log.contains(&Event::Cancel { step: lost_at }),
        "navigation cancelled the tick the estimate was lost: {:?}",
        sim.prims.log
    );
    let now = sim.now_ms;
    sim.runner.estimator_lost(now, false);
    let r = sim.run_until_result(1_000, |_| {}).expect("the drive ends");
    assert_eq!(r.outcome, Outcome::Succeeded, "{r:?}");
    assert_eq!(r.final_node, NodeId(1));
    assert_eq!(r.failure, None);
    let starts = sim.prims.nav_starts();
    assert_eq!(starts.len(), 2, "one start, one restart: {starts:?}");
    assert!(starts[0].distance(&starts[1]) < 1e-3, "the same goal");
    // The hold counts as waiting, not as driving time.
    let hold_ms = (grace_steps() / 2) as u64 * crate::support::executor::DT_MS;
    assert!(
        u64::from(r.waited_ms) >= hold_ms,
        "waited {} ms, held {hold_ms} ms",
        r.waited_ms
    );
}

#[test]
fn a_loss_past_the_grace_period_fails_with_estimator_unhealthy_and_no_edge() {
    let (w, a) = drive();
    let mut sim = Sim::new(&w, 0, 2.0);
    sim.accept(&w, &a).expect("valid command");
    for _ in 0..50 {
        sim.tick();
    }
    // One tick short of the grace period: still holding.
    hold_lost(&mut sim, grace_steps());
    let now = sim.now_ms;
    sim.runner.estimator_lost(now, true);
    let r = sim.tick().result.expect("fails at the grace period");
    assert_eq!(r.outcome, Outcome::Failed);
    let f = r.failure.expect("a failure");
    assert_eq!(f.reason, FailureReason::EstimatorUnhealthy);
    assert_eq!(f.edge, None, "the road is not to blame");
    assert_eq!(r.command, CommandId(3));
    // Afterwards: idle, no primitive.
    let out = sim.tick();
    assert_eq!(out.primitive, PrimitiveKind::Idle);
    assert_eq!(out.motor, MotorCommand::STOP);
}

#[test]
fn a_wait_runs_on_while_the_estimate_is_lost() {
    let w = World::new(&[(0.0, 0.0), (40.0, 0.0)]);
    let wait_ms = 45_000; // longer than the grace period
    let a = action(
        4,
        MacroKind::Wait,
        vec![w.path_node(0, None, &[])],
        None,
        wait_ms,
    );
    let mut sim = Sim::new(&w, 0, 2.0);
    sim.accept(&w, &a).expect("valid command");
    let r = sim
        .run_until_result(1_000, |s| {
            let now = s.now_ms;
            s.runner.estimator_lost(now, true);
        })
        .expect("the wait ends");
    assert_eq!(r.outcome, Outcome::Succeeded, "{r:?}");
    assert_eq!(r.failure, None);
    assert!(r.elapsed_ms >= wait_ms, "{r:?}");
}

#[test]
fn an_interrupt_ends_an_estimator_hold_at_once() {
    let (w, a) = drive();
    let mut sim = Sim::new(&w, 0, 2.0);
    sim.accept(&w, &a).expect("valid command");
    for _ in 0..50 {
        sim.tick();
    }
    hold_lost(&mut sim, 10);
    let now = sim.now_ms;
    sim.runner.interrupt(
        now,
        &Interrupt {
            epoch: Epoch(1),
            command: CommandId(3),
        },
    );
    sim.runner.estimator_lost(now, true);
    let r = sim.tick().result.expect("ends on the interrupt");
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.failure, None);
}

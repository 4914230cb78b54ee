//! Goal adjustment (paper III-F): a node goal inside an obstacle is reached through
//! an alternative goal; when the original and all four alternatives fail the
//! macro-action fails after exactly five attempts, naming the reason and the edge.

use crate::support::executor::{Sim, World, action};
use agent_fw::types::NavFailure;
use shared_msgs::{EdgeId, Enu, FailureReason, MacroKind, NodeId, Outcome};

/// A(0,0) → B(30,0) via edge 1 → C(60,0) via edge 2.
fn world() -> (World, shared_msgs::MacroAction) {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0)]);
    let path = vec![
        w.path_node(0, None, &[]),
        w.path_node(1, Some(1), &[]),
        w.path_node(2, Some(2), &[]),
    ];
    let a = action(5, MacroKind::GoToGoal, path, None, 0);
    (w, a)
}

fn goals_near(sim: &Sim, p: Enu) -> Vec<Enu> {
    sim.prims
        .nav_starts()
        .into_iter()
        .filter(|g| g.distance(&p) < 1.0)
        .collect()
}

#[test]
fn goal_in_an_obstacle_is_reached_through_the_first_free_alternative() {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let c = w.nodes[2];
    // The node itself and (x + δ, y) are blocked; (x − δ, y) is free.
    sim.prims.blocked_goals.push((c, NavFailure::NoPath));
    sim.prims
        .blocked_goals
        .push((Enu::new(c.e + 0.5, c.n), NavFailure::Stalled));
    sim.accept(&w, &a).expect("valid command");
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.final_node, NodeId(2));
    assert_eq!(r.failure, None);
    let tried = goals_near(&sim, c);
    assert_eq!(tried.len(), 3, "original, x+δ, then x−δ: {tried:?}");
    assert!(tried[0].distance(&c) < 0.05);
    assert!(tried[1].distance(&Enu::new(60.5, 0.0)) < 0.05);
    assert!(
        tried[2].distance(&Enu::new(59.5, 0.0)) < 0.05,
        "reached via (x − δ, y)"
    );
    // B needed one attempt.
    assert_eq!(goals_near(&sim, w.nodes[1]).len(), 1);
}

/// Every attempt at C fails after driving `drive_steps` steps toward it.
fn all_five_blocked(last: NavFailure, drive_steps: u32) -> (World, Sim, shared_msgs::MacroResult) {
    let (w, a) = world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.prims.fail_after_steps = drive_steps;
    let c = w.nodes[2];
    let alts = [
        (0.0, 0.0, NavFailure::NoPath),
        (0.5, 0.0, NavFailure::Timeout),
        (-0.5, 0.0, NavFailure::NoPath),
        (0.0, 0.5, NavFailure::Stalled),
        (0.0, -0.5, last),
    ];
    for (de, dn, f) in alts {
        sim.prims
            .blocked_goals
            .push((Enu::new(c.e + de, c.n + dn), f));
    }
    sim.accept(&w, &a).expect("valid command");
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    (w, sim, r)
}

#[test]
fn all_alternatives_blocked_fails_after_exactly_five_attempts() {
    let (w, sim, r) = all_five_blocked(NavFailure::NoPath, 3);
    assert_eq!(r.outcome, Outcome::Failed);
    let failure = r.failure.expect("a failure is named");
    // A timeout and a stall among the attempts: no evidence the edge is blocked.
    assert_eq!(failure.reason, FailureReason::NavigationFailed);
    assert_eq!(failure.edge, Some(EdgeId(2)), "the edge B–C being driven");
    assert_eq!(r.final_node, NodeId(1), "the last node reached");
    assert_eq!(goals_near(&sim, w.nodes[2]).len(), 5);
    assert_eq!(sim.prims.nav_starts().len(), 1 + 5);
}

#[test]
fn a_stall_on_the_last_attempt_is_reported_as_stalled() {
    let (_w, sim, r) = all_five_blocked(NavFailure::Stalled, 3);
    assert_eq!(r.outcome, Outcome::Failed);
    assert_eq!(
        r.failure.map(|f| (f.reason, f.edge)),
        Some((FailureReason::Stalled, Some(EdgeId(2))))
    );
    assert_eq!(sim.prims.nav_starts().len(), 6);
}

#[test]
fn a_path_without_edge_ids_fails_with_no_edge() {
    let (w, mut a) = world();
    for n in a.path.iter_mut() {
        n.via = None;
    }
    let mut sim = Sim::new(&w, 0, 3.0);
    for (de, dn) in [(0.0, 0.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5)] {
        sim.prims
            .blocked_goals
            .push((Enu::new(30.0 + de, dn), NavFailure::NoPath));
    }
    sim.accept(&w, &a).expect("valid command");
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Failed);
    assert_eq!(r.final_node, NodeId(0));
    // Every attempt found no path: a barrier, reported as such (with no edge to name).
    assert_eq!(
        r.failure.map(|f| (f.reason, f.edge)),
        Some((FailureReason::PathBlocked, None))
    );
}

#[test]
fn after_a_failure_the_next_command_first_drives_back_to_its_start_node() {
    let (w, mut sim, r) = all_five_blocked(NavFailure::NoPath, 10);
    assert_eq!(r.final_node, NodeId(1));
    let off = sim.prims.position();
    assert!(
        off.distance(&w.nodes[1]) > 3.0,
        "left off-node by the failure"
    );
    assert!(sim.runner.ack_result(r.command));
    let back = action(
        6,
        MacroKind::GoToGoal,
        vec![w.path_node(1, None, &[]), w.path_node(0, Some(1), &[])],
        None,
        0,
    );
    sim.accept(&w, &back).expect("the agent is at node B by id");
    let before = sim.prims.nav_starts().len();
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!((r.outcome, r.final_node), (Outcome::Succeeded, NodeId(0)));
    let goals = &sim.prims.nav_starts()[before..];
    assert_eq!(goals.len(), 2);
    assert!(goals[0].distance(&w.nodes[1]) < 0.05, "B first");
    assert!(goals[1].distance(&w.nodes[0]) < 0.05, "then A");
}

/// The runner counts the failed attempts of finished macro-actions by kind,
/// and their retries, across macro-actions (`MacroRunner::nav_counts`).
#[test]
fn failed_attempts_and_retries_are_counted_across_macro_actions() {
    let (_w, mut sim, _) = all_five_blocked(NavFailure::Stalled, 3);
    let once = sim.runner.nav_counts();
    // Five attempts at C: NoPath, Timeout, NoPath, Stalled, Stalled; four retries.
    assert_eq!(
        (once.no_path, once.timeout, once.stalled, once.retries),
        (2, 1, 2, 4),
        "{once:?}"
    );
    // A second, successful macro-action back to B adds nothing.
    assert!(sim.runner.ack_result(shared_msgs::CommandId(5)));
    let (w, _) = world();
    let back = action(
        6,
        MacroKind::GoToGoal,
        vec![w.path_node(1, None, &[]), w.path_node(0, Some(1), &[])],
        None,
        0,
    );
    sim.accept(&w, &back).expect("valid command");
    sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!(sim.runner.nav_counts(), once);
    assert!(sim.runner.ack_result(shared_msgs::CommandId(6)));
    // A third that fails the same way doubles them.
    let again = action(
        7,
        MacroKind::GoToGoal,
        vec![
            w.path_node(0, None, &[]),
            w.path_node(1, Some(1), &[]),
            w.path_node(2, Some(2), &[]),
        ],
        None,
        0,
    );
    sim.accept(&w, &again).expect("valid command");
    sim.run_until_result(3_000, |_| {}).expect("ends");
    let twice = sim.runner.nav_counts();
    assert_eq!(
        (twice.no_path, twice.timeout, twice.stalled, twice.retries),
        (4, 2, 4, 8),
        "{twice:?}"
    );
}

//! Command handling: malformed macro-actions become `InvalidCommand` results (never
//! a panic, also for arbitrary input), busy and backlog refusals, operator Stop /
//! Resume / Abort, link loss, a blocked path edge found by sensing, and a full
//! observation buffer.

use crate::support::executor::{Event, MockPrims, Sim, World, action};
use agent_fw::executor::{ExecutorConfig, MacroRunner, Reject};
use agent_fw::types::{MotorCommand, Pose};
use proptest::prelude::*;
use shared_msgs::limits::{MAX_OBSERVATIONS, MAX_PATH_NODES, MAX_SENSE_PER_NODE};
use shared_msgs::{
    CommandId, Control, ControlKind, EdgeId, Enu, Epoch, FailureReason, GeoPoint, MacroAction,
    MacroKind, MacroResult, NodeId, Outcome, PathNode, PrimitiveKind, SenseTarget,
};

fn line_world() -> World {
    World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (30.0, 40.0)])
}

fn go_a_b_c(w: &World, command: u32) -> MacroAction {
    let path = vec![
        w.path_node(0, None, &[]),
        w.path_node(1, Some(1), &[(9, w.nodes[3])]),
        w.path_node(2, Some(2), &[]),
    ];
    action(command, MacroKind::GoToGoal, path, None, 0)
}

fn assert_invalid(r: &MacroResult, command: u32) {
    assert_eq!(r.command, CommandId(command));
    assert_eq!(r.outcome, Outcome::Failed);
    assert_eq!(
        r.failure.map(|f| f.reason),
        Some(FailureReason::InvalidCommand)
    );
}

/// Submits `a` and expects it refused for `why`, with an InvalidCommand result next step.
fn expect_refused(sim: &mut Sim, w: &World, a: &MacroAction, why: Reject) {
    assert_eq!(sim.accept(w, a), Err(why));
    assert!(why.reported());
    let r = sim.tick().result.expect("the refusal is reported");
    assert_invalid(&r, a.command.0);
    assert!(sim.prims.log.is_empty(), "nothing was executed");
}

#[test]
fn an_empty_path_is_an_invalid_command() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let a = action(1, MacroKind::GoToGoal, vec![], None, 0);
    expect_refused(&mut sim, &w, &a, Reject::EmptyPath);
    assert_eq!(sim.runner.state().map(|s| s.last_command), Some(None));
}

#[test]
fn a_path_not_starting_at_the_current_node_is_an_invalid_command() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let path = vec![w.path_node(1, None, &[]), w.path_node(2, Some(2), &[])];
    let a = action(2, MacroKind::GoToGoal, path, None, 0);
    expect_refused(&mut sim, &w, &a, Reject::NotAtStart { first: NodeId(1) });
    // Re-sent: the same refusal is re-reported, not re-evaluated.
    assert_eq!(sim.accept(&w, &a), Err(Reject::Duplicate(CommandId(2))));
    assert_invalid(&sim.tick().result.expect("re-reported"), 2);
}

#[test]
fn a_wait_with_a_path_is_an_invalid_command() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let path = vec![w.path_node(0, None, &[]), w.path_node(1, Some(1), &[])];
    let a = action(3, MacroKind::Wait, path, None, 5_000);
    expect_refused(&mut sim, &w, &a, Reject::WaitWithPath);
}

#[test]
fn sense_commands_must_name_a_listed_target() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let path = vec![w.path_node(0, None, &[]), w.path_node(1, Some(1), &[])];
    let a = action(4, MacroKind::Sense, path.clone(), None, 0);
    expect_refused(&mut sim, &w, &a, Reject::MissingSenseTarget);
    let a = action(5, MacroKind::Sense, path, Some(9), 0);
    expect_refused(
        &mut sim,
        &w,
        &a,
        Reject::SenseTargetNotListed { edge: EdgeId(9) },
    );
}

#[test]
fn a_sense_toward_its_own_node_and_bad_positions_are_invalid() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let path = vec![w.path_node(0, None, &[(9, w.nodes[0])])];
    let a = action(6, MacroKind::GoToGoal, path, None, 0);
    expect_refused(
        &mut sim,
        &w,
        &a,
        Reject::DegenerateSense {
            node: NodeId(0),
            edge: EdgeId(9),
        },
    );
    let mut path = vec![w.path_node(0, None, &[]), w.path_node(1, Some(1), &[])];
    path[1].pos = GeoPoint {
        lat_e7: i32::MAX,
        lon_e7: 0,
    };
    let a = action(7, MacroKind::GoToGoal, path, None, 0);
    expect_refused(&mut sim, &w, &a, Reject::BadPosition { node: NodeId(1) });
}

#[test]
fn a_sense_on_an_edge_shorter_than_the_sense_distance_probes_its_far_node() {
    // The edge from A is 10 m long, so the base sends its far node as `toward`: the
    // probe stops there, never 20 m out (10 m past the end of the edge).
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let far_node = Enu::new(6.0, 8.0);
    let path = vec![w.path_node(0, None, &[(9, far_node)])];
    let a = action(30, MacroKind::Sense, path, Some(9), 0);
    sim.accept(&w, &a).expect("valid command");
    let r = sim.run_until_result(100, |_| {}).expect("a result");
    assert_eq!(r.observations.len(), 1);
    assert_eq!(r.observations[0].edge, EdgeId(9));
    let senses = sim.prims.senses();
    assert_eq!(senses.len(), 1);
    assert!(senses[0].distance(&far_node) < 0.05, "{:?}", senses[0]);
}

#[test]
fn a_fresh_agent_places_itself_by_pose_within_the_goal_radius() {
    let w = line_world();
    let frame = w.frame;
    let a = go_a_b_c(&w, 8);
    let mut far = MacroRunner::new(ExecutorConfig::default());
    let off = Pose {
        x: 3.5,
        y: 0.0,
        yaw: 0.0,
    };
    assert_eq!(
        far.accept(0, &a, &frame, &off),
        Err(Reject::NotAtStart { first: NodeId(0) })
    );
    let mut near = MacroRunner::new(ExecutorConfig::default());
    assert_eq!(near.current_node(), None);
    assert_eq!(
        near.state(),
        None,
        "Hello carries no state before a node is known"
    );
    let close = Pose {
        x: 2.5,
        y: 0.5,
        yaw: 0.0,
    };
    assert_eq!(near.accept(0, &a, &frame, &close), Ok(()));
    assert_eq!(near.current_node(), Some(NodeId(0)));
    let nan = Pose {
        x: f32::NAN,
        y: 0.0,
        yaw: 0.0,
    };
    let mut lost = MacroRunner::new(ExecutorConfig::default());
    assert_eq!(
        lost.accept(0, &a, &frame, &nan),
        Err(Reject::NotAtStart { first: NodeId(0) })
    );
}

#[test]
fn a_new_command_mid_drive_is_refused_busy_and_the_running_one_continues() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &go_a_b_c(&w, 10)).expect("runs");
    for _ in 0..10 {
        sim.tick();
    }
    let other = go_a_b_c(&w, 11);
    assert_eq!(
        sim.accept(&w, &other),
        Err(Reject::Busy {
            active: CommandId(10)
        })
    );
    let refusal = sim.tick().result.expect("refusal reported");
    assert_invalid(&refusal, 11);
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!((r.command, r.outcome), (CommandId(10), Outcome::Succeeded));
}

#[test]
fn a_new_command_while_waiting_supersedes_the_wait() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let wait = action(12, MacroKind::Wait, vec![], None, 60_000);
    sim.accept(&w, &wait).expect("waits");
    for _ in 0..5 {
        assert_eq!(sim.tick().primitive, PrimitiveKind::Wait);
    }
    sim.accept(&w, &go_a_b_c(&w, 13))
        .expect("taken at a safe point");
    let first = sim.tick().result.expect("the wait ends");
    assert_eq!(
        (first.command, first.outcome),
        (CommandId(12), Outcome::Interrupted)
    );
    assert_eq!(first.waited_ms, 500);
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!((r.command, r.outcome), (CommandId(13), Outcome::Succeeded));
}

#[test]
fn backlog_refuses_when_results_are_unacknowledged() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    let wait = |c| action(c, MacroKind::Wait, vec![], None, 0);
    for c in [20, 21] {
        sim.accept(&w, &wait(c)).expect("accepted");
        assert!(sim.tick().result.is_some());
    }
    assert_eq!(sim.accept(&w, &wait(22)), Err(Reject::Backlog));
    assert_invalid(&sim.tick().result.expect("one-shot refusal"), 22);
    assert!(sim.runner.ack_result(CommandId(20)));
    // Not remembered: after the acknowledgement the same id is taken.
    sim.accept(&w, &wait(22)).expect("accepted after the ack");
    assert_eq!(
        sim.tick().result.map(|r| r.outcome),
        Some(Outcome::Succeeded)
    );
}

/// Runs A→B→C, applying `pause` when the agent passes x = 10, then `release` after
/// `hold_steps` steps of holding. Returns the result and the steps spent in Hold.
fn paused_run(
    pause: impl Fn(&mut MacroRunner),
    release: impl Fn(&mut Sim),
    hold_steps: usize,
) -> (Sim, MacroResult, usize) {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &go_a_b_c(&w, 30)).expect("runs");
    let mut paused = false;
    let mut held = 0;
    let mut released = false;
    for _ in 0..5_000 {
        if !paused && sim.prims.pose.x > 10.0 {
            paused = true;
            pause(&mut sim.runner);
        }
        let out = sim.tick();
        if let Some(r) = out.result {
            return (sim, r, held);
        }
        if out.primitive == PrimitiveKind::Hold {
            assert_eq!(out.motor, MotorCommand::STOP);
            held += 1;
            if held == hold_steps && !released {
                released = true;
                release(&mut sim);
            }
        }
    }
    panic!("did not end");
}

fn assert_paused_at_b_after_its_sense(sim: &Sim, held: usize) {
    assert_eq!(held, 30);
    // Held at B after the sense that follows the arrival, before the drive to C.
    let hold_start = sim
        .outputs
        .iter()
        .position(|o| o.primitive == PrimitiveKind::Hold)
        .expect("held");
    let sense_step = sim
        .prims
        .log
        .iter()
        .find_map(|e| match e {
            Event::Sense { step, .. } => Some(*step as usize),
            _ => None,
        })
        .expect("sensed at B");
    assert!(sense_step < hold_start);
    let second_nav = sim
        .prims
        .log
        .iter()
        .filter_map(|e| match e {
            Event::NavStart { step, .. } => Some(*step as usize),
            _ => None,
        })
        .nth(1)
        .expect("drove on");
    assert!(second_nav >= hold_start + 30);
}

#[test]
fn stop_finishes_the_primitive_holds_and_resume_continues() {
    let (sim, r, held) = paused_run(
        |rn| {
            rn.control(Control {
                kind: ControlKind::Stop,
            })
        },
        |s| {
            s.runner.control(Control {
                kind: ControlKind::Resume,
            })
        },
        30,
    );
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.final_node, NodeId(2));
    assert_eq!(r.waited_ms, 3_000, "held time counts as waiting");
    assert_paused_at_b_after_its_sense(&sim, held);
}

#[test]
fn link_loss_holds_until_the_base_re_sends_the_command() {
    let w = line_world();
    let (sim, r, held) = paused_run(
        |rn| rn.link_lost(true),
        |s| {
            // The link coming back alone does not resume...
            s.runner.link_lost(false);
            for _ in 0..5 {
                assert_eq!(s.tick().primitive, PrimitiveKind::Hold);
            }
            // ...the base re-sending the command does.
            let a = go_a_b_c(&w, 30);
            assert_eq!(s.accept(&w, &a), Err(Reject::Duplicate(CommandId(30))));
        },
        30,
    );
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.waited_ms, 3_500);
    assert_paused_at_b_after_its_sense(&sim, held);
}

#[test]
fn abort_stops_at_once_and_reports_aborted() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &go_a_b_c(&w, 40)).expect("runs");
    for _ in 0..20 {
        sim.tick();
    }
    sim.runner.control(Control {
        kind: ControlKind::Abort,
    });
    let out = sim.tick();
    assert_eq!(out.motor, MotorCommand::STOP);
    let r = out.result.expect("ends at once");
    assert_eq!(r.outcome, Outcome::Failed);
    assert_eq!(r.failure.map(|f| f.reason), Some(FailureReason::Aborted));
    assert!(matches!(sim.prims.log.last(), Some(Event::Cancel { .. })));
}

#[test]
fn a_blocked_path_edge_found_by_sensing_ends_the_macro_action() {
    let w = line_world();
    let mut sim = Sim::new(&w, 0, 3.0);
    // At B, sense edge 2 (B–C, the next hop) and edge 9; edge 2 is blocked.
    let path = vec![
        w.path_node(0, None, &[]),
        w.path_node(1, Some(1), &[(2, w.nodes[2]), (9, w.nodes[3])]),
        w.path_node(2, Some(2), &[]),
    ];
    sim.prims.sense_answers.push((Enu::new(50.0, 0.0), false));
    sim.accept(&w, &action(50, MacroKind::GoToGoal, path, None, 0))
        .expect("runs");
    let r = sim.run_until_result(3_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Succeeded);
    assert_eq!(r.final_node, NodeId(1));
    let seen: Vec<(u16, bool)> = r
        .observations
        .iter()
        .map(|o| (o.edge.0, o.traversable))
        .collect();
    assert_eq!(
        seen,
        vec![(2, false), (9, true)],
        "the other sense at B still happens"
    );
    assert_eq!(sim.prims.nav_starts().len(), 1, "never drives B–C");
}

#[test]
fn a_full_observation_buffer_ends_the_macro_action_without_dropping() {
    let w = World::new(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (90.0, 0.0)]);
    let ring = |c: Enu| -> Vec<(u16, Enu)> {
        (0..MAX_SENSE_PER_NODE)
            .map(|k| {
                let ang = k as f32 * 1.3 + 0.4;
                (0, Enu::new(c.e + 30.0 * ang.cos(), c.n + 30.0 * ang.sin()))
            })
            .collect()
    };
    let mut path = Vec::new();
    let mut edge = 100u16;
    for i in 0..4 {
        let mut s = ring(w.nodes[i]);
        for t in s.iter_mut() {
            t.0 = edge;
            edge += 1;
        }
        path.push(w.path_node(i, if i == 0 { None } else { Some(i as u16) }, &s));
    }
    let mut sim = Sim::new(&w, 0, 3.0);
    sim.accept(&w, &action(60, MacroKind::GoToGoal, path, None, 0))
        .expect("runs");
    let r = sim.run_until_result(5_000, |_| {}).expect("ends");
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert_eq!(r.observations.len(), MAX_OBSERVATIONS);
    assert_eq!(
        sim.prims.senses().len(),
        MAX_OBSERVATIONS,
        "no sense made and dropped"
    );
    // 4 senses at A and 4 at B fill the buffer: it ends at C before sensing there.
    assert_eq!(r.final_node, NodeId(2));
}

fn arb_geo() -> impl Strategy<Value = GeoPoint> {
    prop_oneof![
        (any::<i32>(), any::<i32>()).prop_map(|(lat_e7, lon_e7)| GeoPoint { lat_e7, lon_e7 }),
        // Near the datum, so some commands are valid.
        (-3_000i32..3_000, -3_000i32..3_000).prop_map(|(a, b)| {
            let d = crate::support::executor::datum();
            GeoPoint {
                lat_e7: d.lat_e7 + a,
                lon_e7: d.lon_e7 + b,
            }
        }),
    ]
}

fn arb_action() -> impl Strategy<Value = MacroAction> {
    let node = (
        0u16..6,
        proptest::option::of(0u16..6),
        arb_geo(),
        proptest::collection::vec((0u16..8, arb_geo()), 0..=MAX_SENSE_PER_NODE),
    )
        .prop_map(|(n, via, pos, senses)| {
            let mut sense = heapless::Vec::new();
            for (e, toward) in senses {
                let _ = sense.push(SenseTarget {
                    edge: EdgeId(e),
                    toward,
                });
            }
            PathNode {
                node: NodeId(n),
                via: via.map(EdgeId),
                pos,
                sense,
            }
        });
    (
        any::<u32>(),
        any::<u32>(),
        prop_oneof![
            Just(MacroKind::GoToGoal),
            Just(MacroKind::Sense),
            Just(MacroKind::Wait)
        ],
        proptest::collection::vec(node, 0..=MAX_PATH_NODES),
        proptest::option::of(0u16..8),
        any::<u32>(),
    )
        .prop_map(|(command, epoch, kind, nodes, sense_target, wait_ms)| {
            let mut path = heapless::Vec::new();
            for n in nodes {
                let _ = path.push(n);
            }
            MacroAction {
                command: CommandId(command),
                epoch: Epoch(epoch),
                kind,
                path,
                sense_target: sense_target.map(EdgeId),
                wait_ms,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Arbitrary macro-actions (and a duplicate of each) never panic; a refusal is
    /// reported as InvalidCommand at the next step; and accepted or refused, the
    /// runner keeps stepping, interrupting and controlling without panicking.
    #[test]
    fn arbitrary_macro_actions_never_panic(
        actions in proptest::collection::vec(arb_action(), 1..4),
        start in 0u16..6,
        pose in (-50.0f32..50.0, -50.0f32..50.0),
        steps in 0usize..60,
    ) {
        let w = World::new(&[(0.0, 0.0)]);
        let mut runner = MacroRunner::new(ExecutorConfig::default());
        runner.set_node(NodeId(start));
        let mut prims = MockPrims::new(Pose { x: pose.0, y: pose.1, yaw: 0.0 }, 5.0);
        let mut now = 0u64;
        for a in &actions {
            let p = prims.pose;
            let verdict = runner.accept(now, a, &w.frame, &p);
            let _ = runner.accept(now, a, &w.frame, &p);
            let p = prims.pose;
            let out = runner.step(now, &p, &mut prims);
            if let Err(why) = verdict
                && why.reported()
            {
                let r = out.result.expect("a refusal is reported");
                prop_assert_eq!(r.command, a.command);
                prop_assert_eq!(r.failure.map(|f| f.reason), Some(FailureReason::InvalidCommand));
            }
            for i in 0..steps {
                now += 100;
                if i == steps / 2 {
                    runner.interrupt(now, &shared_msgs::Interrupt { epoch: a.epoch, command: a.command });
                }
                let p = prims.pose;
                let _ = runner.step(now, &p, &mut prims);
            }
            let _ = runner.persisted();
            runner.control(Control { kind: ControlKind::Abort });
            let p = prims.pose;
            let _ = runner.step(now, &p, &mut prims);
        }
    }
}

//! The coordinator's interrupt round (paper III-G, Fig. 7), failures, finished
//! agents, link loss and return, stale and duplicate results, operator
//! commands, the Hello checks — with scripted agents in virtual time.

use base_core::belief::EdgeState;
use base_core::coordinator::{
    Action, CoordError, FinishReason, MissionEvent, MissionOutcome, OperatorCommand, Phase, Record,
};
use base_core::plan::PlannedAction;
use base_core::station::Output;
use shared_msgs::{
    AgentId, CommandId, ControlKind, EdgeId, Epoch, Failure, FailureReason, MacroKind, MacroResult,
    Message, NodeId, Outcome,
};

use crate::support::exec::Weather;
use crate::support::fig7::{HUSKY, JACKAL, fig7_harness, fig7_with, replans, sends_to};
use crate::support::harness::{Harness, hello, sim_config};
use crate::support::planners::{Scripted, path};
use crate::support::{fig7_mission, graph, mission};

#[test]
fn fig7_interrupted_between_a_and_b_stops_at_b() {
    let (mut h, asked) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    assert_eq!(replans(&h.actions), vec![Epoch(1)]);
    let husky_cmd = h
        .coord()
        .outstanding(HUSKY)
        .expect("husky has a command")
        .command;
    assert_eq!(h.coord().outstanding(HUSKY).unwrap().kind, MacroKind::Sense);

    // The Jackal finishes first (20 m at 8 m/s); the Husky is between A and B.
    let before = h.actions.len();
    assert!(h.step());
    assert_eq!(h.now, 2500);
    let round = h.actions[before..].to_vec();
    let to_husky = sends_to(&round, HUSKY);
    assert!(
        matches!(to_husky.as_slice(), [Message::Interrupt(i)] if i.command == husky_cmd && i.epoch == Epoch(1)),
        "interrupt expected, got {to_husky:?}"
    );
    assert!(
        sends_to(&round, JACKAL).is_empty(),
        "the reporter is not interrupted"
    );
    assert!(
        replans(&round).is_empty(),
        "no replan before every agent reported"
    );
    assert_eq!(h.coord().phase(), Phase::Gathering);
    assert_eq!(h.coord().agent_finished(JACKAL), Some(FinishReason::AtGoal));

    // The Husky completes its navigation to B, stops there, reports.
    let before = h.actions.len();
    assert!(h.step());
    assert_eq!(h.now, 100_000);
    let res = h.agents[1].results.last().unwrap().clone();
    assert_eq!(res.outcome, Outcome::Interrupted);
    assert_eq!(res.final_node, NodeId(1));
    assert!(res.observations.iter().all(|o| o.edge != EdgeId(2)));
    let round = h.actions[before..].to_vec();
    assert_eq!(replans(&round), vec![Epoch(2)]);
    let asked = asked.lock().unwrap().clone();
    assert_eq!(asked.len(), 2);
    assert_eq!(asked[1].at[1], NodeId(1), "replanned with the Husky at B");
    assert!(asked[1].finished[0], "the Jackal is at its goal");
    assert_eq!(asked[1].belief.state(EdgeId(2)), EdgeState::Unknown);
    let next = sends_to(&round, HUSKY);
    assert!(
        matches!(next.as_slice(), [Message::MacroAction(m)] if m.epoch == Epoch(2) && m.path[0].node == NodeId(1)),
        "new macro-action from B expected, got {next:?}"
    );
    assert!(h.run(100));
    assert_eq!(h.coord().agent_node(HUSKY), Some(NodeId(4)));
    assert!(h.duplicate_executions().is_empty());
}

#[test]
fn fig7_interrupted_between_b_and_c_senses_c_d_then_stops() {
    // The Husky drives A-B-C-H-G, sensing C-D on arrival at C; the Jackal waits
    // 150 s, so the interrupt reaches the Husky between B and C.
    let (mut h, asked) = fig7_with(
        PlannedAction::Wait { max_s: 150.0 },
        PlannedAction::GoToGoal {
            path: path(&[0, 1, 2, 7, 4]),
        },
    );
    let first = h.coord().outstanding(HUSKY).unwrap().clone();
    assert_eq!(first.path[2].sense[0].edge, EdgeId(2), "C-D is sensed at C");
    assert!(h.step());
    assert_eq!(h.now, 150_000);
    assert_eq!(h.coord().phase(), Phase::Gathering);
    assert!(h.step());
    assert_eq!(h.now, 200_000, "finishes the navigation to C");
    let res = h.agents[1].results.last().unwrap().clone();
    assert_eq!(res.outcome, Outcome::Interrupted);
    assert_eq!(res.final_node, NodeId(2));
    assert!(
        res.observations
            .iter()
            .any(|o| o.edge == EdgeId(2) && !o.traversable),
        "sensed C-D before stopping: {res:?}"
    );
    let asked = asked.lock().unwrap().clone();
    assert_eq!(asked[1].at, vec![NodeId(5), NodeId(2)]);
    assert_eq!(asked[1].belief.state(EdgeId(2)), EdgeState::Blocked);
    assert!(h.run(100));
    let s = h.coord().summary();
    assert_eq!(s.outcome, MissionOutcome::Completed);
    // Husky: A-B-C (200 m) then the detour C-H-G (2 × 141.42 m).
    let husky = &s.agents[1];
    assert!((husky.graph_distance_m - (200.0 + 2.0 * 20_000f64.sqrt())).abs() < 1e-6);
    // The jackal's planned 150 s, and measured: those plus the 50 s it stood
    // until the husky's result let the team replan.
    assert_eq!(s.agents[0].planned_wait_s, 150.0);
    assert!(
        (s.agents[0].wait_s - 200.0).abs() < 1e-9,
        "{}",
        s.agents[0].wait_s
    );
    assert!(s.makespan_s.unwrap() > 400.0);
    let table = s.to_string();
    assert!(
        table.contains("Graph distance traveled, husky (m)"),
        "{table}"
    );
}

/// S(0) - X(1) - G(2) short, S - Y(3) - G long, every edge known open.
fn short_and_long_way() -> base_core::graph::Graph {
    graph(
        &[
            ("S", 0.0, 0.0),
            ("X", 50.0, 0.0),
            ("G", 100.0, 0.0),
            ("Y", 50.0, 80.0),
        ],
        &[(0, 1, 0.0), (1, 2, 0.0), (0, 3, 0.0), (3, 2, 0.0)],
    )
}

#[test]
fn failure_marks_the_edge_blocked_and_replans() {
    // S(0) - X(1) - G(2) short, S - Y(3) - G long; X-G is impassable in truth.
    let g = short_and_long_way();
    let m = mission("fail", g, &[("husky", 1.0, 0, 2), ("jackal", 8.0, 3, 3)]);
    let weather = Weather::with_blocked(&m.graph, &[1]);
    let (planner, asked) = Scripted::new(vec![]);
    let mut h = Harness::new(m, Box::new(planner), weather, sim_config());
    // Agent ids follow the mission's order: the husky is agent 1 here.
    let (husky, jackal) = (AgentId(1), AgentId(2));
    assert_eq!(h.coord().agent_finished(husky), None);
    assert_eq!(h.coord().agent_finished(jackal), Some(FinishReason::AtGoal));
    assert!(h.step());
    let res = h.agents[0].results.last().unwrap().clone();
    assert_eq!(res.outcome, Outcome::Failed);
    assert_eq!(res.final_node, NodeId(1));
    assert_eq!(h.coord().belief().state(EdgeId(1)), EdgeState::Blocked);
    assert!(h.actions.iter().any(|a| matches!(
        a,
        Output::Mission(MissionEvent::EdgeBlocked {
            edge: EdgeId(1),
            ..
        })
    )));
    let replan = h.coord().outstanding(husky).expect("replanned").clone();
    assert_eq!(replan.epoch, Epoch(2));
    assert_eq!(replan.path[0].node, NodeId(1));
    assert!(replan.path.iter().all(|p| p.via != Some(EdgeId(1))));
    assert_eq!(asked.lock().unwrap()[1].at[0], NodeId(1));
    assert!(h.run(100));
    assert_eq!(h.coord().agent_node(husky), Some(NodeId(2)));
    assert_eq!(h.coord().agent_finished(husky), Some(FinishReason::AtGoal));
}

#[test]
fn goal_unreachable_agent_is_finished_while_the_others_continue() {
    // Neither failure says anything of the edge it names (here C-D, unknown).
    for edge in [None, Some(EdgeId(2))] {
        for (reason, finish) in [
            (
                FailureReason::GoalUnreachable,
                FinishReason::GoalUnreachable,
            ),
            (FailureReason::Aborted, FinishReason::Aborted),
        ] {
            a_failure_finishes_the_agent_alone(reason, edge, finish);
        }
    }
}

fn a_failure_finishes_the_agent_alone(
    reason: FailureReason,
    edge: Option<EdgeId>,
    finish: FinishReason,
) {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let cmd = h.coord().outstanding(JACKAL).unwrap().command;
    h.agents[0].running = None;
    let res = MacroResult {
        command: cmd,
        epoch: Epoch(1),
        outcome: Outcome::Failed,
        final_node: NodeId(5),
        observations: heapless::Vec::new(),
        elapsed_ms: 10,
        waited_ms: 0,
        distance_dm: 0,
        failure: Some(Failure { reason, edge }),
    };
    h.now = 10;
    h.finish_agent(0, res);
    assert_eq!(h.coord().stale_results() + h.coord().duplicate_results(), 0);
    assert_eq!(h.coord().agent_finished(JACKAL), Some(finish));
    assert!(h.actions.iter().any(|a| matches!(
        a,
        Output::Mission(MissionEvent::AgentFinished {
            agent: JACKAL,
            reason,
        }) if *reason == finish
    )));
    assert_eq!(h.coord().belief().state(EdgeId(2)), EdgeState::Unknown);
    assert!(
        !h.actions.iter().any(|a| matches!(
            a,
            Output::Mission(MissionEvent::EdgeBlocked { .. } | MissionEvent::EdgeSuspect { .. })
        )),
        "{reason:?} on {edge:?}"
    );
    assert!(!h.coord().is_complete());
    assert!(h.run(100));
    let s = h.coord().summary();
    assert_eq!(s.outcome, MissionOutcome::Completed);
    assert_eq!(s.agents[0].finish, Some(finish));
    assert_eq!(s.agents[1].finish, Some(FinishReason::AtGoal));
    assert!(s.to_string().contains(&finish.to_string()));
}

#[test]
fn planner_idle_unreachable_finishes_the_agent() {
    // The rover's goal (node 2) is not connected: the baseline says unreachable.
    let g = graph(
        &[("S", 0.0, 0.0), ("G", 10.0, 0.0), ("Island", 500.0, 0.0)],
        &[(0, 1, 0.0)],
    );
    let m = mission("island", g, &[("jackal", 2.0, 0, 1), ("rover", 1.0, 0, 2)]);
    let weather = Weather::all_open(&m.graph);
    let (planner, _) = Scripted::new(vec![]);
    let mut h = Harness::new(m, Box::new(planner), weather, sim_config());
    assert_eq!(
        h.coord().agent_finished(HUSKY),
        Some(FinishReason::GoalUnreachable)
    );
    assert!(h.coord().outstanding(JACKAL).is_some());
    assert!(h.run(10));
    assert_eq!(h.coord().agent_finished(JACKAL), Some(FinishReason::AtGoal));
}

/// A plan that moves nobody: with every agent present the idle ones have no
/// plan and are finished; with one away (absent, still executing) they wait
/// for its news instead.
#[test]
fn an_empty_plan_finishes_the_idle_only_when_nobody_is_away() {
    let idle = || PlannedAction::Idle {
        goal_unreachable: false,
    };
    let (h, _) = fig7_with(idle(), idle());
    assert!(h.coord().is_complete());
    assert_eq!(h.coord().agent_finished(JACKAL), Some(FinishReason::NoPlan));
    assert_eq!(h.coord().agent_finished(HUSKY), Some(FinishReason::NoPlan));

    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, asked) = Scripted::new(vec![
        vec![
            PlannedAction::Wait { max_s: 2.0 },
            PlannedAction::Sense {
                path: path(&[0, 1, 2]),
                edge: EdgeId(2),
            },
        ],
        vec![idle(), idle()],
    ]);
    let mut h = Harness::new(m, Box::new(planner), weather, sim_config());
    h.now = 1000;
    h.disconnect(1);
    assert!(h.step()); // the Jackal's wait ends at 2 s
    assert!(h.step()); // the Husky is absent at 6 s: the team is replanned without it
    assert_eq!(h.now, 6000);
    assert_eq!(asked.lock().unwrap().len(), 2);
    let asked_at: Vec<f64> = h
        .actions
        .iter()
        .filter_map(|a| match a {
            Output::Plan(job) => Some(job.now_s),
            _ => None,
        })
        .collect();
    assert_eq!(asked_at, vec![0.0, 6.0], "mission time of each decision");
    assert_eq!(h.coord().epoch(), Epoch(2));
    assert_eq!(
        h.coord().agent_finished(JACKAL),
        None,
        "waits for the Husky"
    );
    assert!(!h.coord().is_complete());

    // Only the idle agent is finished, not the one already at its goal.
    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, _) = Scripted::new(vec![
        vec![
            PlannedAction::GoToGoal {
                path: path(&[5, 6]),
            },
            idle(),
        ],
        vec![idle(), idle()],
    ]);
    let mut h = Harness::new(m, Box::new(planner), weather, sim_config());
    assert!(h.step()); // the Jackal at its goal: the Husky's empty plan
    let finished: Vec<Vec<(AgentId, FinishReason)>> = h
        .journal
        .iter()
        .filter_map(|r| match r {
            Record::Plan { finished, .. } => Some(finished.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(finished, vec![vec![], vec![(HUSKY, FinishReason::NoPlan)]]);

    // Away without a command: the Husky never said Hello.
    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, asked) = Scripted::new(vec![vec![idle(), idle()]]);
    let config = base_core::coordinator::CoordinatorConfig {
        wait_for_hello: true,
        ..sim_config()
    };
    let mut h = Harness::new(m, Box::new(planner), weather, config);
    assert_eq!(h.hello_on(JACKAL, hello(JACKAL, None)), None);
    h.now = 5_000;
    h.station.poll(5_000);
    h.pump();
    assert_eq!(asked.lock().unwrap().len(), 1, "planned without the Husky");
    assert_eq!(h.coord().outstanding(HUSKY), None);
    assert_eq!(
        h.coord().agent_finished(JACKAL),
        None,
        "waits for the Husky"
    );
}

#[test]
fn link_loss_replans_the_others_and_the_return_folds_the_result_in_once() {
    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, asked) = Scripted::new(vec![
        vec![
            PlannedAction::Wait { max_s: 2.0 },
            PlannedAction::Sense {
                path: path(&[0, 1, 2]),
                edge: EdgeId(2),
            },
        ],
        vec![
            PlannedAction::GoToGoal {
                path: path(&[5, 6]),
            },
            PlannedAction::Idle {
                goal_unreachable: false,
            },
        ],
    ]);
    let mut h = Harness::new(m, Box::new(planner), weather, sim_config());
    let husky_cmd = h.coord().outstanding(HUSKY).unwrap().command;
    h.now = 1000;
    h.disconnect(1);
    // The Jackal's wait ends at 2 s: interrupts go out, the Husky cannot answer.
    assert!(h.step());
    assert_eq!(h.now, 2000);
    assert_eq!(h.coord().phase(), Phase::Gathering);
    // The link timeout (5 s after the loss) ends the wait: replan without the Husky.
    assert!(h.step());
    assert_eq!(h.now, 6000);
    assert!(h.actions.iter().any(|a| matches!(
        a,
        Output::Mission(MissionEvent::AgentAbsent { agent: HUSKY })
    )));
    {
        let asked = asked.lock().unwrap();
        assert_eq!(asked.len(), 2);
        assert_eq!(
            asked[1].at[1],
            NodeId(0),
            "the Husky holds at its last known node"
        );
        assert!(asked[1].finished[1], "the planner relies on no one absent");
    }
    assert_eq!(h.coord().epoch(), Epoch(2));
    assert_eq!(h.coord().outstanding(HUSKY).unwrap().command, husky_cmd);
    // The Jackal reaches its goal; the Husky, out of contact, finishes A-B-C.
    while h.agents[1].held.is_none() {
        assert!(h.step());
    }
    assert_eq!(h.coord().agent_finished(JACKAL), Some(FinishReason::AtGoal));
    assert!(!h.coord().is_complete());
    let held = h.agents[1].held.clone().unwrap();
    assert_eq!(held.final_node, NodeId(2));

    // Back: the Hello carries the pending result; it is folded in, then a replan.
    h.reconnect(1);
    let welcome = h.agents[1].inbox.iter().rev().find_map(|m| match m {
        Message::Welcome(w) => Some(w.clone()),
        _ => None,
    });
    assert_eq!(welcome.unwrap().result_accepted, Some(husky_cmd));
    assert_eq!(h.coord().belief().state(EdgeId(2)), EdgeState::Blocked);
    assert_eq!(h.coord().agent_node(HUSKY), Some(NodeId(2)));
    assert_eq!(h.coord().epoch(), Epoch(3));
    let epoch = h.coord().epoch();
    // The same result again (a retransmission) is a duplicate: nothing changes.
    let out = h.result(1, held);
    assert!(
        out.iter()
            .any(|o| matches!(o, Output::Mission(MissionEvent::DuplicateResult { .. })))
    );
    assert_eq!(h.coord().duplicate_results(), 1);
    assert_eq!(h.coord().epoch(), epoch);
    assert!(h.run(100));
    assert_eq!(h.coord().agent_finished(HUSKY), Some(FinishReason::AtGoal));
    assert!(h.duplicate_executions().is_empty());
    let results: Vec<_> = h
        .journal
        .iter()
        .filter(|r| matches!(r, Record::Result { result, .. } if result.command == husky_cmd))
        .collect();
    assert_eq!(results.len(), 1, "the returning result is journaled once");
}

#[test]
fn stale_results_are_ignored_and_counted() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let belief = h.coord().belief().clone();
    let husky_cmd = h.coord().outstanding(HUSKY).unwrap().command;
    let stale = MacroResult {
        command: CommandId(husky_cmd.0 + 100),
        epoch: Epoch(0),
        outcome: Outcome::Succeeded,
        final_node: NodeId(3),
        observations: heapless::Vec::from_slice(&[shared_msgs::Observation {
            edge: EdgeId(2),
            traversable: false,
        }])
        .unwrap(),
        elapsed_ms: 1,
        waited_ms: 0,
        distance_dm: 0,
        failure: None,
    };
    let n = h.actions.len();
    h.now = 5;
    h.result(1, stale);
    assert_eq!(h.coord().stale_results(), 1);
    assert_eq!(h.coord().belief(), &belief);
    assert_eq!(h.coord().agent_node(HUSKY), Some(NodeId(0)));
    assert_eq!(h.coord().phase(), Phase::Executing);
    assert!(
        h.actions[n..].iter().all(|a| matches!(
            a,
            Output::Mission(MissionEvent::StaleResult { .. }) | Output::Received { .. }
        )),
        "{:?}",
        &h.actions[n..]
    );
    assert!(h.run(100));
}

#[test]
fn stop_defers_the_replan_until_resume_and_abort_ends_the_mission() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    h.now = 1;
    h.operator(OperatorCommand::Stop);
    assert!(
        sends_to(&h.actions, HUSKY)
            .iter()
            .any(|m| matches!(m, Message::Control(c) if c.kind == ControlKind::Stop))
    );
    assert!(h.step()); // jackal result
    assert!(h.step()); // husky interrupted at B
    assert_eq!(
        h.coord().phase(),
        Phase::Gathering,
        "no replan while stopped"
    );
    assert_eq!(h.coord().epoch(), Epoch(1));
    h.operator(OperatorCommand::Resume);
    assert_eq!(h.coord().epoch(), Epoch(2));
    let before = h.actions.len();
    h.operator(OperatorCommand::Abort);
    let out = h.actions[before..].to_vec();
    assert!(h.coord().is_complete());
    assert!(out.iter().any(
        |a| matches!(a, Output::Complete(summary) if summary.outcome == MissionOutcome::Aborted)
    ));
    assert!(
        sends_to(&out, HUSKY)
            .iter()
            .any(|m| matches!(m, Message::Control(c) if c.kind == ControlKind::Abort))
    );
}

/// A stop while stopped, or a resume while running, changes nothing: no
/// record, no control message, no event.
#[test]
fn a_second_stop_and_a_resume_while_running_are_ignored() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    h.now = 1;
    let caused = |h: &mut Harness, command: OperatorCommand| {
        let n = h.actions.len();
        h.operator(command);
        h.actions[n..].to_vec()
    };
    assert_eq!(caused(&mut h, OperatorCommand::Resume), vec![]);
    let stop = caused(&mut h, OperatorCommand::Stop);
    assert!(stop.contains(&Output::Mission(MissionEvent::Stopped)));
    assert_eq!(caused(&mut h, OperatorCommand::Stop), vec![]);
    assert!(h.coord().status(1).stopped);
}

/// A lost agent is absent once its link timeout has passed (not a
/// millisecond before) and journaled absent once; it is given up at the
/// abandon time.
#[test]
fn a_lost_agent_is_absent_at_the_link_timeout_and_given_up_at_the_abandon_time() {
    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, _) = Scripted::new(vec![vec![
        PlannedAction::GoToGoal {
            path: path(&[5, 6]),
        },
        PlannedAction::GoToGoal {
            path: path(&[0, 1]),
        },
    ]]);
    let config = base_core::coordinator::CoordinatorConfig {
        abandon_after_ms: Some(8_000),
        ..sim_config()
    };
    let mut h = Harness::new(m, Box::new(planner), weather, config);
    h.now = 1_000;
    h.disconnect(1);
    let absent_records = |h: &Harness| {
        h.journal
            .iter()
            .filter(|r| matches!(r, Record::AgentAbsent { agent: HUSKY, .. }))
            .count()
    };
    let at = |h: &mut Harness, t: u64| {
        h.now = t;
        h.station.poll(t);
        h.pump();
    };
    assert_eq!(h.station.poll_timeout(), Some(6_000), "lost at 1 s + 5 s");
    at(&mut h, 5_999);
    assert_eq!(absent_records(&h), 0);
    assert!(!h.coord().status(5_999).agents[1].absent);
    at(&mut h, 6_000);
    assert_eq!(absent_records(&h), 1);
    assert!(h.coord().status(6_000).agents[1].absent);
    assert_eq!(
        h.station.poll_timeout(),
        Some(9_000),
        "given up 8 s after the loss"
    );
    at(&mut h, 8_999);
    assert_eq!(absent_records(&h), 1, "absent once");
    assert_eq!(h.coord().agent_finished(HUSKY), None);
    at(&mut h, 9_000);
    assert_eq!(
        h.coord().agent_finished(HUSKY),
        Some(FinishReason::LinkLost)
    );
    assert_eq!(absent_records(&h), 1);
}

#[test]
fn hello_checks_refuse_version_unknown_agent_and_impostor() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let mut bad = hello(JACKAL, None);
    bad.protocol_version += 1;
    let e = h.hello_on(JACKAL, bad).unwrap();
    assert!(matches!(e, CoordError::Handshake { .. }));
    assert!(
        e.to_string().contains("jackal") && e.to_string().contains("version"),
        "{e}"
    );
    let e = h.hello_on(AgentId(9), hello(AgentId(9), None)).unwrap();
    assert_eq!(e, CoordError::UnknownAgent(AgentId(9), 2));
    let e = h.hello_on(JACKAL, hello(HUSKY, None)).unwrap();
    assert!(matches!(e, CoordError::AgentMismatch { .. }));
}

#[test]
fn first_plan_waits_for_every_hello_or_the_link_timeout() {
    let m = fig7_mission();
    let (planner, _) = Scripted::new(vec![]);
    let config = base_core::coordinator::CoordinatorConfig {
        wait_for_hello: true,
        link_timeout_ms: 1000,
        abandon_after_ms: None,
        ..Default::default()
    };
    let weather = Weather::with_blocked(&m.graph, &[]);
    let mut h = Harness::new(m, Box::new(planner), weather, config);
    h.now = 10;
    assert_eq!(h.hello_on(JACKAL, hello(JACKAL, None)), None);
    assert_eq!(h.coord().epoch(), Epoch(0), "husky not heard yet");
    let welcomed = h.actions.iter().any(|a| {
        matches!(
            a,
            Output::Sent {
                agent: JACKAL,
                message: Message::Welcome(_)
            }
        )
    });
    assert!(welcomed);
    assert_eq!(h.station.poll_timeout(), Some(1000));
    h.now = 1000;
    h.station.poll(1000);
    h.pump();
    let c = h.coord();
    assert_eq!(c.epoch(), Epoch(1));
    assert!(c.outstanding(JACKAL).is_some());
    assert!(
        c.outstanding(HUSKY).is_none(),
        "the absent husky gets nothing"
    );
    // The husky turns up: it is folded in by a new round.
    h.now = 1500;
    assert_eq!(h.hello_on(HUSKY, hello(HUSKY, None)), None);
    let c = h.coord();
    assert_eq!(
        c.epoch(),
        Epoch(1),
        "the jackal is still executing: gathering"
    );
    assert_eq!(c.phase(), Phase::Gathering);
}

#[test]
fn command_ids_grow_across_missions() {
    let start_ms = 1_765_000_000_000u64;
    let mk = |t: u64| {
        let (planner, _) = Scripted::new(vec![]);
        let m = fig7_mission();
        let weather = Weather::with_blocked(&m.graph, &[]);
        Harness::new_at(m, Box::new(planner), weather, sim_config(), t)
    };
    let first = mk(start_ms);
    let id = first.coord().outstanding(JACKAL).unwrap().command;
    assert!(id.0 >= (start_ms / 1000) as u32, "{id}");
    let later = mk(start_ms + 60_000);
    assert!(
        later.coord().outstanding(JACKAL).unwrap().command.0
            > first.coord().outstanding(HUSKY).unwrap().command.0
    );
}

/// A result with one observation.
fn result_seeing(command: CommandId, edge: u16, traversable: bool) -> MacroResult {
    MacroResult {
        command,
        epoch: Epoch(1),
        outcome: Outcome::Interrupted,
        final_node: NodeId(0),
        observations: heapless::Vec::from_slice(&[shared_msgs::Observation {
            edge: EdgeId(edge),
            traversable,
        }])
        .unwrap(),
        elapsed_ms: 1,
        waited_ms: 0,
        distance_dm: 0,
        failure: None,
    }
}

#[test]
fn a_late_result_of_a_superseded_command_still_settles_what_it_saw() {
    use base_core::coordinator::Coordinator;
    // A journal in which the husky's first command was superseded by a second
    // one before it answered (as a coordinator that replans one agent while
    // it drives does): resume it, then the first command's result arrives.
    let (h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let first = h.coord().outstanding(HUSKY).unwrap().clone();
    let mut second = first.clone();
    second.command = CommandId(first.command.0 + 50);
    let mut journal: Vec<Record> = h.journal.clone();
    journal.push(Record::Plan {
        epoch: Epoch(2),
        now_ms: 10,
        expected_makespan_ms: None,
        commands: vec![(HUSKY, second.clone())],
        finished: Vec::new(),
    });
    let m = fig7_mission();
    let mut c = Coordinator::open(m.clone(), "scripted", sim_config(), &journal, 20).unwrap();
    while c.poll_action().is_some() {}
    assert_eq!(c.belief().state(EdgeId(2)), EdgeState::Unknown);
    let jackal_cmd = c.outstanding(JACKAL).unwrap().command;

    // A teammate's command id from the husky, and a command never issued: ignored.
    for bogus in [jackal_cmd, CommandId(first.command.0 + 999)] {
        c.handle_result(30, HUSKY, result_seeing(bogus, 2, false))
            .unwrap();
        let acts: Vec<Action> = std::iter::from_fn(|| c.poll_action()).collect();
        assert!(
            !acts.iter().any(|a| matches!(a, Action::Journal(_))),
            "{bogus}: {acts:?}"
        );
        assert_eq!(c.belief().state(EdgeId(2)), EdgeState::Unknown);
    }

    // The husky's own superseded command: its observation settles the edge
    // (and one of an edge past the graph's last, e7, is dropped).
    let mut late = result_seeing(first.command, 2, false);
    late.observations
        .push(shared_msgs::Observation {
            edge: EdgeId(7),
            traversable: true,
        })
        .unwrap();
    c.handle_result(40, HUSKY, late).unwrap();
    let acts: Vec<Action> = std::iter::from_fn(|| c.poll_action()).collect();
    let observed = Record::Observed {
        agent: HUSKY,
        command: first.command,
        observations: vec![shared_msgs::Observation {
            edge: EdgeId(2),
            traversable: false,
        }],
        now_ms: 40,
    };
    assert!(
        acts.iter().any(|a| a == &Action::Journal(observed.clone())),
        "{acts:?}"
    );
    assert!(acts.iter().any(|a| matches!(
        a,
        Action::MissionStatus(MissionEvent::LateObservations { agent, edges, .. })
            if *agent == HUSKY && edges == &vec![EdgeId(2)]
    )));
    assert_eq!(c.belief().state(EdgeId(2)), EdgeState::Blocked);
    assert_eq!(
        c.outstanding(HUSKY).map(|o| o.command),
        Some(second.command)
    );
    assert_eq!(c.stale_results(), 3);

    // Late news never overrides what is known: the same result saying open changes nothing.
    c.handle_result(50, HUSKY, result_seeing(first.command, 2, true))
        .unwrap();
    let acts: Vec<Action> = std::iter::from_fn(|| c.poll_action()).collect();
    assert!(!acts.iter().any(|a| matches!(a, Action::Journal(_))));
    assert_eq!(c.belief().state(EdgeId(2)), EdgeState::Blocked);

    // And the journal with the Observed record resumes to the same belief.
    journal.push(observed);
    let again = Coordinator::open(m, "scripted", sim_config(), &journal, 60).unwrap();
    assert_eq!(again.belief().state(EdgeId(2)), EdgeState::Blocked);
}

/// A stall on an edge every weather has open: the edge is not blocked for good.
#[test]
fn a_stall_makes_the_edge_suspect_not_blocked() {
    use base_core::coordinator::Coordinator;
    let g = short_and_long_way();
    let m = mission("stall", g, &[("husky", 1.0, 0, 2)]);
    let (planner, _) = Scripted::new(vec![]);
    let mut h = Harness::new(
        m.clone(),
        Box::new(planner),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let husky = AgentId(1);
    let stall_on = |h: &mut Harness, edge: u16, at: u16| {
        h.fail_on(0, NodeId(at), FailureReason::Stalled, EdgeId(edge))
    };
    // The first plan drives S → X → G; the husky stalls on X–G.
    stall_on(&mut h, 1, 1);
    assert_eq!(h.coord().belief().state(EdgeId(1)), EdgeState::Unknown);
    assert!(h.actions.iter().any(|a| matches!(
        a,
        Output::Mission(MissionEvent::EdgeSuspect { edge: EdgeId(1), p_blocked, reason: FailureReason::Stalled, .. })
            if (*p_blocked - 0.5).abs() < 1e-12
    )));
    assert!(
        !h.actions
            .iter()
            .any(|a| matches!(a, Output::Mission(MissionEvent::EdgeBlocked { .. })))
    );
    // The next plan prices X–G as likely blocked, not as known open.
    let p_of = |h: &Harness| {
        h.actions
            .iter()
            .rev()
            .find_map(|a| match a {
                Output::Plan(job) => Some(job.graph.edges[1].p_blocked),
                _ => None,
            })
            .unwrap()
    };
    assert_eq!(p_of(&h), 0.5);
    assert_eq!(h.coord().agent_finished(husky), None);
    // A resumed coordinator has the same suspicion.
    let resumed =
        Coordinator::open(m.clone(), "scripted", sim_config(), &h.journal, h.now).unwrap();
    assert_eq!(resumed.belief(), h.coord().belief());

    // Stalling again and again: likelier blocked each time, and three suspect
    // failures in a row finish the agent as failed (it is the robot, not the road).
    stall_on(&mut h, 1, 1);
    assert_eq!(p_of(&h), 0.75);
    stall_on(&mut h, 1, 1);
    assert_eq!(
        h.coord().agent_finished(husky),
        Some(FinishReason::Failed(FailureReason::Stalled))
    );
}

/// A failure that names no edge is the robot's: three in a row (the
/// default `max_consecutive_failures`) finish it as failed; a result that
/// went as commanded starts the count again.
#[test]
fn three_failures_naming_no_edge_in_a_row_finish_the_agent() {
    let g = short_and_long_way();
    let m = mission("lost", g, &[("husky", 1.0, 0, 2)]);
    let (planner, _) = Scripted::new(vec![]);
    let mut h = Harness::new(
        m.clone(),
        Box::new(planner),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let husky = AgentId(1);
    let report = |h: &mut Harness, outcome: Outcome, at: u16| {
        let (_, mut res) = h.finish_of(0).expect("driving");
        res.outcome = outcome;
        res.final_node = NodeId(at);
        res.failure = None;
        h.finish_agent(0, res);
    };
    // Failed on the way (at X, 50 m from S): no evidence of its pace either.
    report(&mut h, Outcome::Failed, 1);
    assert_eq!(h.coord().summary().agents[0].speed.samples(), 0);
    report(&mut h, Outcome::Failed, 1);
    report(&mut h, Outcome::Interrupted, 1);
    report(&mut h, Outcome::Failed, 1);
    report(&mut h, Outcome::Failed, 1);
    assert_eq!(h.coord().agent_finished(husky), None);
    report(&mut h, Outcome::Failed, 1);
    assert_eq!(
        h.coord().agent_finished(husky),
        Some(FinishReason::Failed(FailureReason::NavigationFailed))
    );
    assert!(h.coord().is_complete());
}

/// A stall on an edge with a prior: each suspect failure keeps half of its
/// chance to be open, `1 - (1 - p0) / 2^k`, up to 0.95.
#[test]
fn a_suspect_edge_keeps_half_its_chance_to_be_open_per_stall() {
    let g = graph(
        &[("S", 0.0, 0.0), ("G", 100.0, 0.0), ("Y", 50.0, 80.0)],
        &[(0, 1, 0.2), (0, 2, 0.0), (2, 1, 0.0)],
    );
    let m = mission("prior", g, &[("husky", 1.0, 0, 1)]);
    let (planner, _) = Scripted::new(vec![]);
    let mut h = Harness::new(
        m.clone(),
        Box::new(planner),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let mut seen = Vec::new();
    for _ in 0..5 {
        let failure = Failure {
            reason: FailureReason::Stalled,
            edge: Some(EdgeId(0)),
        };
        let mut res = h.failed_result(0, NodeId(0), Some(failure));
        res.observations.clear();
        h.finish_agent(0, res);
        seen.extend(h.actions.iter().filter_map(|a| match a {
            Output::Mission(MissionEvent::EdgeSuspect { p_blocked, .. }) => Some(*p_blocked),
            _ => None,
        }));
        h.actions.clear();
        if h.coord().is_complete() {
            break;
        }
    }
    // Three suspect failures in a row finish the agent: three events.
    let want = [1.0 - 0.8 / 2.0, 1.0 - 0.8 / 4.0, 1.0 - 0.8 / 8.0];
    assert_eq!(seen.len(), want.len(), "{seen:?}");
    for (got, want) in seen.iter().zip(want) {
        assert!((got - want).abs() < 1e-12, "{seen:?}");
    }
}

/// A barrier found is progress, not the robot failing: an agent that finds
/// three of them in a row (one per route) is not finished, and takes the
/// fourth route to its goal.
#[test]
fn barriers_found_one_after_another_do_not_finish_the_agent() {
    // S(0) to G(1) over four middle nodes M1..M4, every edge known open.
    let g = graph(
        &[
            ("S", 0.0, 0.0),
            ("G", 100.0, 0.0),
            ("M1", 50.0, 10.0),
            ("M2", 50.0, -20.0),
            ("M3", 50.0, 30.0),
            ("M4", 50.0, -40.0),
        ],
        &[
            (0, 2, 0.0),
            (2, 1, 0.0),
            (0, 3, 0.0),
            (3, 1, 0.0),
            (0, 4, 0.0),
            (4, 1, 0.0),
            (0, 5, 0.0),
            (5, 1, 0.0),
        ],
    );
    let m = mission("barriers", g, &[("husky", 1.0, 0, 1)]);
    let (planner, _) = Scripted::new(vec![]);
    let mut h = Harness::new(
        m.clone(),
        Box::new(planner),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let husky = AgentId(1);
    let mut blocked = Vec::new();
    for _ in 0..3 {
        // Blocked on the last edge of the route, at the node before the goal.
        let a = h.coord().outstanding(husky).expect("a route").clone();
        let last = a.path.len() - 1;
        let edge = a.path[last].via.expect("driven");
        h.fail_on(0, a.path[last - 1].node, FailureReason::PathBlocked, edge);
        blocked.push(edge);
        assert_eq!(h.coord().belief().state(edge), EdgeState::Blocked);
    }
    blocked.sort();
    blocked.dedup();
    assert_eq!(blocked.len(), 3, "three routes tried");
    assert_eq!(h.coord().agent_finished(husky), None);
    assert!(h.run(100));
    assert_eq!(h.coord().agent_finished(husky), Some(FinishReason::AtGoal));
}

/// A barrier in the map on every attempt blocks the edge for good.
#[test]
fn a_barrier_in_the_map_blocks_the_edge() {
    let g = graph(
        &[("S", 0.0, 0.0), ("X", 50.0, 0.0), ("G", 100.0, 0.0)],
        &[(0, 1, 0.0), (1, 2, 0.0), (0, 2, 0.0)],
    );
    let m = mission("barrier", g, &[("husky", 1.0, 0, 2)]);
    let (planner, _) = Scripted::new(vec![vec![PlannedAction::GoToGoal {
        path: path(&[0, 1, 2]),
    }]]);
    let mut h = Harness::new(
        m.clone(),
        Box::new(planner),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    h.fail_on(0, NodeId(1), FailureReason::PathBlocked, EdgeId(1));
    assert_eq!(h.coord().belief().state(EdgeId(1)), EdgeState::Blocked);
    assert!(h.actions.iter().any(|a| matches!(
        a,
        Output::Mission(MissionEvent::EdgeBlocked {
            edge: EdgeId(1),
            ..
        })
    )));
}

/// A result naming nodes and edges the graph does not have (a buggy or hostile
/// agent): the bad parts are dropped and announced, the good parts kept, and
/// nothing is indexed out of range.
#[test]
fn a_result_with_out_of_range_ids_keeps_only_its_valid_parts() {
    out_of_range_ids_are_dropped(NodeId(999), EdgeId(999), EdgeId(u16::MAX));
    // One past the last node and edge (Fig. 7 has 8 nodes, 7 edges).
    out_of_range_ids_are_dropped(NodeId(8), EdgeId(7), EdgeId(7));
}

fn out_of_range_ids_are_dropped(node: NodeId, edge: EdgeId, failure_edge: EdgeId) {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let husky_cmd = h.coord().outstanding(HUSKY).unwrap().command;
    let node_before = h.coord().agent_node(HUSKY);
    let hostile = MacroResult {
        command: husky_cmd,
        epoch: Epoch(1),
        outcome: Outcome::Failed,
        final_node: node,
        observations: heapless::Vec::from_slice(&[
            shared_msgs::Observation {
                edge,
                traversable: false,
            },
            shared_msgs::Observation {
                edge: EdgeId(2),
                traversable: false,
            },
        ])
        .unwrap(),
        elapsed_ms: 1_000,
        waited_ms: 0,
        distance_dm: 0,
        failure: Some(Failure {
            reason: FailureReason::PathBlocked,
            edge: Some(failure_edge),
        }),
    };
    h.now = 5;
    let out = h.result(1, hostile);
    assert!(out.iter().any(|o| matches!(
        o,
        Output::Mission(MissionEvent::InvalidResult { agent, command })
            if *agent == HUSKY && *command == husky_cmd
    )));
    assert_eq!(
        h.coord().belief().state(EdgeId(2)),
        EdgeState::Blocked,
        "the valid observation"
    );
    assert_eq!(
        h.coord().agent_node(HUSKY),
        node_before,
        "the node stays the last known one"
    );
    assert!(
        !out.iter()
            .any(|o| matches!(o, Output::Mission(MissionEvent::EdgeBlocked { .. }))),
        "no edge out of range is blocked"
    );
    let journaled = h
        .journal
        .iter()
        .rev()
        .find_map(|r| match r {
            Record::Result { result, .. } if result.command == husky_cmd => Some(result.clone()),
            _ => None,
        })
        .expect("the sanitised result is journaled");
    assert_eq!(journaled.observations.len(), 1);
    assert_eq!(journaled.failure.and_then(|f| f.edge), None);
    assert!(h.run(100), "the mission goes on");
}

/// A node or an edge out of range is enough to announce the result invalid;
/// a result with every id in range is not.
#[test]
fn each_out_of_range_part_alone_makes_the_result_invalid() {
    // Fig. 7 has 8 nodes and 7 edges.
    for (node, edge, invalid) in [
        (NodeId(8), EdgeId(2), true),
        (NodeId(1), EdgeId(7), true),
        (NodeId(1), EdgeId(2), false),
    ] {
        let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
            path: path(&[5, 6]),
        });
        let husky_cmd = h.coord().outstanding(HUSKY).unwrap().command;
        let mut res = result_seeing(husky_cmd, edge.0, false);
        res.final_node = node;
        h.now = 5;
        let out = h.result(1, res);
        let announced = out.iter().any(|o| {
            matches!(
                o,
                Output::Mission(MissionEvent::InvalidResult { agent: HUSKY, command })
                    if *command == husky_cmd
            )
        });
        assert_eq!(announced, invalid, "node {node}, edge {edge}");
    }
}

/// Table I's waits: the planned Wait duration, and the measured standing
/// still, which includes the time between the agent's result and its next
/// command (its Wait ended before the teammate's observation arrived).
#[test]
fn waits_are_reported_planned_and_measured() {
    // The jackal is told to wait 4 s; that ends the round, and the husky is
    // interrupted and drives on to B before it reports.
    let (mut h, _) = fig7_with(
        PlannedAction::Wait { max_s: 4.0 },
        PlannedAction::GoToGoal {
            path: path(&[0, 1, 2, 7, 4]),
        },
    );
    assert!(h.run(100));
    let s = h.coord().summary();
    let jackal = &s.agents[0];
    assert_eq!(jackal.planned_wait_s, 4.0);
    // Its Wait ended before the husky's result, so it stood until then too.
    let husky_result_s = h
        .journal
        .iter()
        .find_map(|r| match r {
            Record::Result { agent, now_ms, .. } if *agent == HUSKY => Some(*now_ms),
            _ => None,
        })
        .unwrap() as f64
        / 1000.0;
    assert!(husky_result_s > 4.0, "{husky_result_s}");
    assert!(
        (jackal.wait_s - husky_result_s).abs() < 0.01,
        "measured {} s, the husky reported at {husky_result_s} s",
        jackal.wait_s
    );
    assert!(s.to_string().contains("| 4.0 / "), "{s}");
}

/// A planner that fails, or whose plan cannot be sent as it stands, ends the
/// mission: the failure is journaled, every agent is told to stop, nothing of
/// the bad plan is sent, and the summary says why.
#[test]
fn a_failed_or_unsendable_plan_stops_the_team_and_ends_the_mission() {
    let go = |nodes: &[u16]| PlannedAction::GoToGoal { path: path(nodes) };
    let cases: [(Option<&str>, Vec<PlannedAction>, String); 3] = [
        (
            Some("no luck"),
            vec![],
            "planner `scripted` cannot handle this problem: no luck".to_string(),
        ),
        (
            None,
            vec![go(&[5, 6])],
            "planner `scripted` returned 1 actions for 2 agents".to_string(),
        ),
        (
            None,
            vec![go(&[5, 6]), go(&[1, 2])],
            "planner `scripted` gave agent `husky` an action that cannot be sent: \
             planned path starts at node 1 but the agent is at node 0"
                .to_string(),
        ),
    ];
    for (fail, plan, message) in cases {
        let m = fig7_mission();
        let weather = Weather::with_blocked(&m.graph, &[2]);
        let (mut planner, _) = Scripted::new(vec![plan]);
        planner.fail = fail.map(str::to_string);
        let h = Harness::new(m, Box::new(planner), weather, sim_config());
        assert!(h.coord().is_complete(), "{message}");
        assert!(
            h.journal.contains(&Record::PlannerFailed {
                message: message.clone(),
                now_ms: 0,
            }),
            "{:?}",
            h.journal
        );
        for agent in [JACKAL, HUSKY] {
            let sent = sends_to(&h.actions, agent);
            assert!(
                sent.iter().all(|m| !matches!(m, Message::MacroAction(_))),
                "{message}: {sent:?}"
            );
            assert!(
                sent.iter()
                    .any(|m| matches!(m, Message::Control(c) if c.kind == ControlKind::Stop))
            );
        }
        let s = h.coord().summary();
        assert_eq!(s.outcome, MissionOutcome::PlannerFailed(message.clone()));
        assert!(s.to_string().starts_with(&format!(
            "Mission `fig7` with planner `scripted`: planner failed: {message}\n"
        )));
    }
}

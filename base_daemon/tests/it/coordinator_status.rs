//! What the coordinator tells the console and the caller: the agents' names
//! and addresses, the team status, the Hello's report of where an idle agent
//! stands (issue #18: mutants of these accessors survived every other test).

use base_core::belief::Belief;
use base_core::coordinator::{
    AgentSummary, CoordinatorConfig, FinishReason, LinkStatus, MissionOutcome, MissionSummary,
    OperatorCommand, Phase, Record,
};
use base_core::plan::PlannedAction;
use base_core::speeds::SpeedEstimate;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::{
    AgentId, AgentState, Control, ControlKind, Epoch, Interrupt, MacroKind, Message, NodeId,
    PROTOCOL_VERSION, Welcome,
};

use crate::support::exec::Weather;
use crate::support::fig7::{HUSKY, JACKAL, fig7_harness, sends_to};
use crate::support::harness::{Harness, hello, sim_config};
use crate::support::planners::{Scripted, path};
use crate::support::{fig7_mission, graph};

#[test]
fn agents_are_found_by_name_and_named_by_address() {
    let (h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let c = h.coord();
    assert_eq!(c.agent_by_name("jackal"), Some(JACKAL));
    assert_eq!(c.agent_by_name("husky"), Some(HUSKY));
    assert_eq!(c.agent_by_name("nobody"), None);
    assert_eq!(c.agent_name(JACKAL), Some("jackal"));
    assert_eq!(c.agent_name(HUSKY), Some("husky"));
    assert_eq!(c.agent_name(AgentId(0)), None, "0 is the base");
    assert_eq!(c.agent_name(AgentId(3)), None);
}

#[test]
fn the_status_shows_each_agent_its_node_command_and_finish() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let husky_cmd = h.coord().outstanding(HUSKY).unwrap().command;
    let jackal_cmd = h.coord().outstanding(JACKAL).unwrap().command;
    // The scripted planner expects a 100 s makespan from the first plan (t = 0).
    let s = h.coord().status(2_000);
    assert_eq!(s.epoch, Epoch(1));
    assert_eq!(s.phase, Phase::Executing);
    assert!(!s.stopped);
    assert_eq!(s.elapsed_ms, 2_000);
    assert_eq!(s.expected_remaining_ms, Some(98_000));
    let names: Vec<(AgentId, &str, &str)> = s
        .agents
        .iter()
        .map(|a| (a.id, a.name.as_str(), a.node_name.as_str()))
        .collect();
    assert_eq!(names, vec![(JACKAL, "jackal", "J0"), (HUSKY, "husky", "A")]);
    assert_eq!(
        s.agents[0].command,
        Some((jackal_cmd, MacroKind::GoToGoal, 2))
    );
    assert_eq!(s.agents[1].command, Some((husky_cmd, MacroKind::Sense, 3)));
    assert!(
        s.agents
            .iter()
            .all(|a| a.link == LinkStatus::Up && !a.absent)
    );
    assert!(s.agents.iter().all(|a| a.finished.is_none()));
    let commands: Vec<u32> = h
        .coord()
        .summary()
        .agents
        .iter()
        .map(|a| a.commands)
        .collect();
    assert_eq!(commands, vec![1, 1]);

    // The Jackal reaches J1 (its goal) at 2.5 s; the Husky is interrupted.
    assert!(h.step());
    let s = h.coord().status(3_000);
    assert_eq!(s.phase, Phase::Gathering);
    assert_eq!(s.agents[0].node, NodeId(6));
    assert_eq!(s.agents[0].node_name, "J1");
    assert_eq!(s.agents[0].command, None);
    assert_eq!(s.agents[0].finished, Some(FinishReason::AtGoal));
    assert_eq!(s.agents[1].command, Some((husky_cmd, MacroKind::Sense, 3)));
    let jackal = &h.coord().summary().agents[0];
    assert_eq!(jackal.finish, Some(FinishReason::AtGoal));
    assert_eq!(jackal.finished_at_s, Some(2.5));
    assert_eq!(jackal.graph_distance_m, 20.0);
    assert_eq!(jackal.driven_m, 20.0, "as it reported it, in dm");
}

#[test]
fn a_hello_moves_an_idle_agent_to_the_node_it_reports_and_only_then() {
    let m = fig7_mission();
    let (planner, asked) = Scripted::new(vec![]);
    let config = CoordinatorConfig {
        wait_for_hello: true,
        abandon_after_ms: None,
        ..Default::default()
    };
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m, Box::new(planner), weather, config);
    let at = |node: u16| {
        Some(AgentState {
            node: NodeId(node),
            last_command: None,
            pending_result: None,
        })
    };
    let agent_at = |h: &Harness| -> Vec<(AgentId, NodeId)> {
        h.journal
            .iter()
            .filter_map(|r| match r {
                Record::AgentAt { agent, node } => Some((*agent, *node)),
                _ => None,
            })
            .collect()
    };
    // The Jackal says it is where the mission starts it: nothing to record.
    assert_eq!(h.hello_on(JACKAL, hello(JACKAL, at(5))), None);
    assert_eq!(agent_at(&h), vec![]);
    assert_eq!(h.coord().agent_node(JACKAL), Some(NodeId(5)));
    // The Husky was moved to B by hand before it connected.
    assert_eq!(h.hello_on(HUSKY, hello(HUSKY, at(1))), None);
    assert_eq!(agent_at(&h), vec![(HUSKY, NodeId(1))]);
    assert_eq!(h.coord().agent_node(HUSKY), Some(NodeId(1)));
    assert!(
        !h.journal
            .iter()
            .any(|r| matches!(r, Record::AgentPresent { .. })),
        "nobody was absent: nobody returns"
    );
    let asked = asked.lock().unwrap().clone();
    assert_eq!(asked.len(), 1, "both said Hello: the first plan");
    assert_eq!(asked[0].at, vec![NodeId(5), NodeId(1)]);
}

/// A one-agent summary (one unknown edge left): the table has one distance
/// and one wait column.
fn solo_summary(speed: SpeedEstimate) -> MissionSummary {
    let g = graph(&[("S", 0.0, 0.0), ("G", 100.0, 0.0)], &[(0, 1, 0.5)]);
    MissionSummary {
        mission: "solo".into(),
        planner: "baseline".into(),
        outcome: MissionOutcome::Completed,
        agents: vec![AgentSummary {
            id: AgentId(1),
            name: "husky".into(),
            graph_distance_m: 100.0,
            wait_s: 12.5,
            planned_wait_s: 10.0,
            driven_m: 101.3,
            node: NodeId(1),
            finish: Some(FinishReason::AtGoal),
            finished_at_s: Some(112.5),
            commands: 2,
            speed,
        }],
        makespan_s: Some(112.5),
        first_expected_makespan_s: Some(100.0),
        epochs: 2,
        stale_results: 1,
        duplicate_results: 0,
        belief: Belief::prior(&g),
    }
}

#[test]
fn a_one_agent_summary_prints_table_one_with_one_column_pair() {
    let s = solo_summary(SpeedEstimate::new(1.0));
    let agent_line = format!(
        "  husky (agent {}): at goal, node {}, driven 101.3 m, 2 commands, finished at 112.5 s",
        AgentId(1),
        NodeId(1)
    );
    let expected = [
        "Mission `solo` with planner `baseline`: completed",
        "| Planner | Graph distance traveled, husky (m) | husky Wait Time, planned / measured (s) | Makespan (s) |",
        "|---|---|---|---|",
        "| baseline | 100.00 | 10.0 / 12.5 | 112.5 |",
        &agent_line,
        "  expected makespan at the first decision: 100.0 s",
        "  2 epochs, 1 unknown edges left, 1 stale and 0 duplicate results ignored",
        "",
    ]
    .join("\n");
    assert_eq!(s.to_string(), expected);

    // An agent whose pace was measured shows its effective speed.
    let mut speed = SpeedEstimate::new(1.0);
    assert!(speed.observe(100.0, 125.0));
    let s = solo_summary(speed);
    let line = format!(
        "{agent_line}, effective speed {:.3} m/s ({:.0}% of 1.000, from 1 results)",
        speed.speed_mps(),
        speed.factor() * 100.0
    );
    assert!(speed.speed_mps() < 1.0);
    assert_eq!(s.to_string().lines().nth(4), Some(line.as_str()));
}

/// The planner's expected makespan is kept to the millisecond when it is a
/// time; a negative, infinite or NaN one is no estimate.
#[test]
fn only_a_finite_non_negative_expected_makespan_is_kept() {
    for (makespan_s, kept_ms) in [
        (Some(12.3456), Some(12_346)),
        (Some(0.0), Some(0)),
        (Some(-5.0), None),
        (Some(f64::INFINITY), None),
        (Some(f64::NAN), None),
        (None, None),
    ] {
        let m = fig7_mission();
        let weather = Weather::with_blocked(&m.graph, &[2]);
        let (mut planner, _) = Scripted::new(vec![vec![
            PlannedAction::GoToGoal {
                path: path(&[5, 6]),
            },
            PlannedAction::GoToGoal {
                path: path(&[0, 1]),
            },
        ]]);
        planner.makespan_s = makespan_s;
        let h = Harness::new(m, Box::new(planner), weather, sim_config());
        let journaled = h.journal.iter().find_map(|r| match r {
            Record::Plan {
                expected_makespan_ms,
                ..
            } => Some(*expected_makespan_ms),
            _ => None,
        });
        assert_eq!(journaled, Some(kept_ms), "{makespan_s:?}");
        assert_eq!(h.coord().status(0).expected_remaining_ms, kept_ms);
        assert_eq!(
            h.coord().summary().first_expected_makespan_s,
            kept_ms.map(|ms| ms as f64 / 1000.0)
        );
    }
}

/// A Hello is answered with a Welcome and what the agent should hold: the
/// stop, its command, the interrupt of its command while the team gathers;
/// once the mission is over, with the Welcome alone.
#[test]
fn a_hello_is_answered_with_what_the_agent_should_hold() {
    let (mut h, _) = fig7_harness(PlannedAction::GoToGoal {
        path: path(&[5, 6]),
    });
    let husky_cmd = h.coord().outstanding(HUSKY).unwrap().clone();
    let answer = |h: &mut Harness| {
        let n = h.actions.len();
        assert_eq!(h.hello_on(HUSKY, hello(HUSKY, None)), None);
        sends_to(&h.actions[n..], HUSKY)
    };
    let welcome = |epoch: Epoch| {
        Message::Welcome(Welcome {
            protocol_version: PROTOCOL_VERSION,
            schema_hash: SCHEMA_HASH,
            epoch,
            result_accepted: None,
        })
    };
    let stop = Message::Control(Control {
        kind: ControlKind::Stop,
    });
    h.now = 1;
    assert_eq!(
        answer(&mut h),
        vec![welcome(Epoch(1)), Message::MacroAction(husky_cmd.clone())]
    );
    h.operator(OperatorCommand::Stop);
    assert_eq!(
        answer(&mut h),
        vec![
            welcome(Epoch(1)),
            stop.clone(),
            Message::MacroAction(husky_cmd.clone())
        ]
    );
    // The Jackal at its goal: the team gathers.
    assert!(h.step());
    assert_eq!(h.coord().phase(), Phase::Gathering);
    assert_eq!(
        answer(&mut h),
        vec![
            welcome(Epoch(1)),
            stop,
            Message::MacroAction(husky_cmd.clone()),
            Message::Interrupt(Interrupt {
                epoch: Epoch(1),
                command: husky_cmd.command,
            }),
        ]
    );
    h.operator(OperatorCommand::Abort);
    assert!(h.coord().is_complete());
    assert_eq!(answer(&mut h), vec![welcome(Epoch(1))]);
}

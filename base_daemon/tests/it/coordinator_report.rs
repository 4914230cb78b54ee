//! The operator's report of an edge (`OperatorCommand::Observe`): it overrides
//! the belief, interrupts and replans only when it is news, is journaled and
//! replays, and an edge not in the graph is refused without a state change.

use base_core::belief::EdgeState;
use base_core::coordinator::{
    CoordError, Coordinator, FinishReason, MissionEvent, OperatorCommand, Phase, Record, Replay,
};
use base_core::graph::Mission;
use base_core::planner::baseline::Baseline;
use base_core::station::{Output, Station, StationError};
use shared_msgs::{AgentId, EdgeId, Epoch, MacroAction, Message, NodeId};

use crate::support::exec::Weather;
use crate::support::harness::{Harness, sim_config};
use crate::support::planners::Scripted;
use crate::support::{fig7_mission, graph, mission};

const ROVER: AgentId = AgentId(1);
/// The direct A–T edge of [`detour`], on the first plan's route.
const A_T: EdgeId = EdgeId(1);

fn report(edge: EdgeId, traversable: bool) -> OperatorCommand {
    OperatorCommand::Observe { edge, traversable }
}

/// S—A—T in a line (100 m each, known open) and a known-open detour A—B—T
/// (about 94 m each). Nodes: 0 S, 1 A, 2 T, 3 B. Edges: 0 S-A, 1 A-T, 2 A-B,
/// 3 B-T. One rover (10 m/s) S → T.
fn detour() -> Mission {
    let g = graph(
        &[
            ("S", 0.0, 0.0),
            ("A", 100.0, 0.0),
            ("T", 200.0, 0.0),
            ("B", 150.0, 80.0),
        ],
        &[(0, 1, 0.0), (1, 2, 0.0), (1, 3, 0.0), (3, 2, 0.0)],
    );
    mission("detour", g, &[("rover", 10.0, 0, 2)])
}

fn detour_harness() -> (
    Harness,
    std::sync::Arc<std::sync::Mutex<Vec<crate::support::planners::Asked>>>,
) {
    let m = detour();
    let w = Weather::all_open(&m.graph);
    let (planner, asked) = Scripted::new(Vec::new());
    (Harness::new(m, Box::new(planner), w, sim_config()), asked)
}

fn edges_of(a: &MacroAction) -> Vec<EdgeId> {
    a.path.iter().filter_map(|p| p.via).collect()
}

fn nodes_of(a: &MacroAction) -> Vec<NodeId> {
    a.path.iter().map(|p| p.node).collect()
}

#[test]
fn a_blocked_report_on_the_route_interrupts_and_the_replan_avoids_it() {
    let (mut h, asked) = detour_harness();
    assert_eq!(h.coord().epoch(), Epoch(1));
    let first = h.coord().outstanding(ROVER).expect("a command").clone();
    assert_eq!(edges_of(&first), [EdgeId(0), A_T], "the direct route");

    // 1 s in: the rover is 10 m along S-A when the operator reports A-T blocked.
    h.now = 1_000;
    let (records, actions) = (h.journal.len(), h.actions.len());
    h.operator(report(A_T, false));
    assert_eq!(h.coord().belief().state(A_T), EdgeState::Blocked);
    assert_eq!(
        h.journal[records..],
        [
            Record::Operator {
                command: report(A_T, false),
                now_ms: 1_000
            },
            Record::InterruptsSent {
                epoch: Epoch(1),
                now_ms: 1_000
            },
        ],
        "journaled as an operator record, then the round's interrupts"
    );
    let out = h.actions[actions..].to_vec();
    assert!(
        out.contains(&Output::Mission(MissionEvent::OperatorObserved {
            edge: A_T,
            traversable: false
        })),
        "{out:?}"
    );
    assert!(
        out.iter().any(|o| matches!(
            o,
            Output::Sent { agent: ROVER, message: Message::Interrupt(i) }
                if i.command == first.command && i.epoch == Epoch(1)
        )),
        "the rover is interrupted: {out:?}"
    );
    assert_eq!(h.coord().phase(), Phase::Gathering);

    // The rover stops at A; the team is replanned with the report in its belief.
    assert!(h.step());
    assert_eq!(h.coord().epoch(), Epoch(2));
    let replan = asked.lock().unwrap().last().cloned().unwrap();
    assert_eq!(replan.at, [NodeId(1)]);
    assert_eq!(replan.belief.state(A_T), EdgeState::Blocked);
    let second = h.coord().outstanding(ROVER).expect("a new command").clone();
    assert_eq!(nodes_of(&second), [NodeId(1), NodeId(3), NodeId(2)]);
    assert!(!edges_of(&second).contains(&A_T), "{second:?}");

    assert!(h.run(100));
    assert_eq!(h.coord().agent_finished(ROVER), Some(FinishReason::AtGoal));
    assert_eq!(h.coord().agent_node(ROVER), Some(NodeId(2)));
    assert_eq!(h.coord().belief().state(A_T), EdgeState::Blocked);
}

#[test]
fn an_open_report_of_an_unknown_edge_is_news_and_a_known_state_is_a_no_op() {
    // Fig. 7: C-D (edge 2) is unknown, A-B (edge 0) known open.
    let m = fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m, Box::new(Baseline), w, sim_config());
    h.now = 1;

    // What the team already knows: nothing journaled, sent or announced.
    let (records, actions) = (h.journal.len(), h.actions.len());
    let status = h.coord().status(h.now);
    h.operator(report(EdgeId(0), true));
    assert_eq!(h.journal.len(), records);
    assert_eq!(h.actions.len(), actions, "{:?}", &h.actions[actions..]);
    assert_eq!(h.coord().status(h.now), status);

    // An unknown edge reported open is news: journaled, the team interrupted.
    h.operator(report(EdgeId(2), true));
    assert_eq!(h.coord().belief().state(EdgeId(2)), EdgeState::Open);
    assert_eq!(h.journal.len(), records + 2, "{:?}", &h.journal[records..]);
    assert_eq!(h.coord().phase(), Phase::Gathering);

    // The same report again is a no-op.
    let (records, actions) = (h.journal.len(), h.actions.len());
    h.operator(report(EdgeId(2), true));
    assert_eq!(h.journal.len(), records);
    assert_eq!(h.actions.len(), actions);

    // The operator overrides the belief either way: open, then blocked.
    h.operator(report(EdgeId(2), false));
    assert_eq!(h.coord().belief().state(EdgeId(2)), EdgeState::Blocked);
    assert_eq!(
        h.journal[records..],
        [Record::Operator {
            command: report(EdgeId(2), false),
            now_ms: 1
        }],
        "already gathering: no second round of interrupts"
    );
    assert!(h.run(1000));
    assert_eq!(h.coord().belief().state(EdgeId(2)), EdgeState::Blocked);
}

#[test]
fn a_report_of_an_edge_not_in_the_graph_is_refused_without_a_state_change() {
    let (mut h, _) = detour_harness();
    h.now = 1_000;
    let (records, actions) = (h.journal.len(), h.actions.len());
    let (belief, status) = (h.coord().belief().clone(), h.coord().status(h.now));
    for edge in [EdgeId(4), EdgeId(u16::MAX)] {
        for traversable in [false, true] {
            let e = h.try_operator(report(edge, traversable)).unwrap_err();
            assert_eq!(
                e,
                StationError::Coordinator(CoordError::UnknownEdge(edge, 4))
            );
            assert!(e.to_string().contains(&format!("e{edge}")), "{e}");
        }
    }
    assert_eq!(h.journal.len(), records);
    assert_eq!(h.actions.len(), actions, "{:?}", &h.actions[actions..]);
    assert_eq!(h.coord().belief(), &belief);
    assert_eq!(h.coord().status(h.now), status);
    // Also once the mission is over.
    assert!(h.run(100));
    assert_eq!(
        h.try_operator(report(EdgeId(9), false))
            .map_err(|e| e.to_string()),
        Err("edge e9 is not in the mission graph, which has 4 edges (e0 is the first)".into())
    );
}

#[test]
fn a_report_replays_from_the_journal_and_a_crash_after_it_resumes_the_round() {
    let (mut h, _) = detour_harness();
    h.now = 1_000;
    // Crash right after the operator record is journaled: the interrupts are lost.
    h.crash_after = Some(h.journal.len() + 1);
    h.operator(report(A_T, false));
    assert!(h.crashed);
    assert!(matches!(
        h.journal.last(),
        Some(Record::Operator {
            command: OperatorCommand::Observe { .. },
            ..
        })
    ));
    let m = detour();
    let replayed = Coordinator::open(m.clone(), "baseline", sim_config(), &h.journal, h.now)
        .expect("resume from journal");
    assert_eq!(replayed.belief().state(A_T), EdgeState::Blocked);

    // The restarted coordinator interrupts the rover and replans around A-T.
    h.restart(Box::new(Baseline));
    assert_eq!(h.coord().belief().state(A_T), EdgeState::Blocked);
    assert_eq!(h.coord().phase(), Phase::Gathering);
    assert!(h.run(100));
    assert_eq!(h.coord().agent_finished(ROVER), Some(FinishReason::AtGoal));
    for r in &h.journal {
        if let Record::Plan { commands, .. } = r
            && let Some((_, a)) = commands.first()
            && a.epoch > Epoch(1)
        {
            assert!(!edges_of(a).contains(&A_T), "{a:?}");
        }
    }

    // The whole journal replays to the live state.
    let full = Coordinator::open(m.clone(), "baseline", sim_config(), &h.journal, h.now).unwrap();
    assert_eq!(full.belief(), h.coord().belief());
    assert_eq!(full.summary(), h.coord().summary());
}

#[test]
fn a_journal_naming_an_edge_not_in_the_graph_replays_without_it() {
    let (h, _) = detour_harness();
    let mut records = h.journal.clone();
    // The detour has edges 0..=3: e4 is one past the last.
    for edge in [EdgeId(77), EdgeId(4)] {
        records.push(Record::Operator {
            command: report(edge, false),
            now_ms: 5,
        });
        records.push(Record::Observed {
            agent: ROVER,
            command: h.coord().outstanding(ROVER).unwrap().command,
            observations: vec![shared_msgs::Observation {
                edge,
                traversable: false,
            }],
            now_ms: 5,
        });
    }
    let c = Coordinator::open(detour(), "baseline", sim_config(), &records, 5)
        .expect("a bad edge is skipped, not a panic");
    assert_eq!(c.belief(), h.coord().belief());
    assert_eq!(
        c.phase(),
        Phase::Executing,
        "nothing changed: no interrupts"
    );
    // A result of the rover's command seeing, and failing on, only an edge
    // out of range.
    let command = h.coord().outstanding(ROVER).unwrap().command;
    records.push(Record::Result {
        agent: ROVER,
        result: shared_msgs::MacroResult {
            command,
            epoch: Epoch(1),
            outcome: shared_msgs::Outcome::Failed,
            final_node: NodeId(0),
            observations: heapless::Vec::from_slice(&[shared_msgs::Observation {
                edge: EdgeId(4),
                traversable: false,
            }])
            .unwrap(),
            elapsed_ms: 1,
            waited_ms: 0,
            distance_dm: 0,
            failure: Some(shared_msgs::Failure {
                reason: shared_msgs::FailureReason::PathBlocked,
                edge: Some(EdgeId(4)),
            }),
        },
        now_ms: 5,
    });
    let mut replay = Replay::new(detour());
    for r in &records {
        replay.apply(r).unwrap();
    }
    assert_eq!(replay.coordinator().belief(), h.coord().belief());
}

#[test]
fn a_report_overtakes_a_plan_in_flight_which_is_asked_for_again() {
    let coord = Coordinator::new(detour(), "baseline", sim_config(), 0);
    let mut station: Station = Station::new(coord, Vec::new());
    let job = std::iter::from_fn(|| station.poll_output())
        .find_map(|o| match o {
            Output::Plan(j) => Some(j),
            _ => None,
        })
        .unwrap();
    assert_eq!(job.belief.state(A_T), EdgeState::Open);
    station.handle_operator(1, report(A_T, false)).unwrap();
    let outcome = job.run(&mut Baseline);
    station.handle_plan(2, job.ticket, outcome).unwrap();
    let after: Vec<Output> = std::iter::from_fn(|| station.poll_output()).collect();
    let again = after
        .iter()
        .find_map(|o| match o {
            Output::Plan(j) => Some(j.clone()),
            _ => None,
        })
        .expect("the stale plan is dropped and asked for again");
    assert!(
        !after.iter().any(|o| matches!(o, Output::Replanned { .. })),
        "{after:?}"
    );
    assert_eq!(again.belief.state(A_T), EdgeState::Blocked);
    // Under a ticket of its own: the old answer, offered again, is refused.
    assert_ne!(again.ticket, job.ticket);
    let refused = station.handle_plan(3, job.ticket, job.run(&mut Baseline));
    assert_eq!(
        refused,
        Err(StationError::Coordinator(CoordError::UnexpectedPlan(
            job.ticket
        )))
    );
    assert_eq!(
        refused.unwrap_err().to_string(),
        format!(
            "plan #{} was not asked for (or was already answered)",
            job.ticket.0
        )
    );
    assert!(station.coordinator().is_planning());
    let outcome = again.run(&mut Baseline);
    station.handle_plan(3, again.ticket, outcome).unwrap();
    assert!(!station.coordinator().is_planning());
    let a = station
        .coordinator()
        .outstanding(ROVER)
        .expect("a command")
        .clone();
    assert_eq!(nodes_of(&a), [NodeId(0), NodeId(1), NodeId(3), NodeId(2)]);
}

#[test]
fn the_report_is_the_last_operator_variant_so_older_journals_still_decode() {
    // Payloads as a daemon without reports wrote them (postcard: the
    // `Record::Operator` tag 8, the command's tag, `now_ms` as a varint).
    let at = |command| Record::Operator {
        command,
        now_ms: 300,
    };
    for (command, tag) in [
        (OperatorCommand::Stop, 0),
        (OperatorCommand::Resume, 1),
        (OperatorCommand::Abort, 2),
    ] {
        let bytes = [8, tag, 0xac, 0x02];
        assert_eq!(postcard::to_stdvec(&at(command)).unwrap(), bytes);
        assert_eq!(postcard::from_bytes::<Record>(&bytes).unwrap(), at(command));
    }
    let r = at(report(EdgeId(5), false));
    let bytes = postcard::to_stdvec(&r).unwrap();
    assert_eq!(bytes, [8, 3, 5, 0, 0xac, 0x02]);
    assert_eq!(postcard::from_bytes::<Record>(&bytes).unwrap(), r);
}

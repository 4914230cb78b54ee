//! Rebuilding the coordinator from its journal records: every prefix of a
//! mission's journal replays to the live state, and a crash after any record
//! resumes to the same final belief with no command executed twice.

use base_core::coordinator::{
    Coordinator, FinishReason, Phase, Record, Replay, ResumeError, mission_fingerprint,
};
use base_core::plan::TeamPlanner;
use base_core::planner::baseline::Baseline;
use base_core::planner::collab::Collab;
use base_core::speeds::SpeedPrior;
use shared_msgs::{AgentId, Epoch, NodeId};

use crate::support::exec::Weather;
use crate::support::harness::{Harness, sim_config};
use crate::support::{fig7_mission, graph, mission};

fn weathers() -> Vec<(base_core::graph::Mission, Weather)> {
    let m = fig7_mission();
    let blocked = Weather::with_blocked(&m.graph, &[2]);
    let open = Weather::all_open(&m.graph);
    // Two agents crossing a diamond with two unknown edges.
    let g = graph(
        &[
            ("S", 0.0, 0.0),
            ("N", 50.0, 50.0),
            ("E", 100.0, 0.0),
            ("W", 50.0, -50.0),
            ("T", 200.0, 0.0),
        ],
        &[
            (0, 1, 0.0),
            (1, 2, 0.4),
            (0, 3, 0.0),
            (3, 2, 0.4),
            (2, 4, 0.0),
            (0, 4, 0.0),
        ],
    );
    let d = mission("diamond", g, &[("a", 2.0, 0, 2), ("b", 1.0, 0, 4)]);
    let dw = Weather::with_blocked(&d.graph, &[1]);
    vec![(m.clone(), blocked), (m, open), (d, dw)]
}

fn harness(m: &base_core::graph::Mission, w: &Weather) -> Harness {
    Harness::new(m.clone(), Box::new(Baseline), w.clone(), sim_config())
}

#[test]
fn every_journal_prefix_replays_to_the_live_state() {
    for (m, w) in weathers() {
        let mut h = harness(&m, &w);
        let mut checked = 0;
        // These missions complete in a few dozen events; a bound turns one
        // that never does into a failure, not a hang.
        for _ in 0..500 {
            let replayed =
                Coordinator::open(m.clone(), "baseline", sim_config(), &h.journal, h.now).unwrap();
            assert_eq!(replayed.belief(), h.coord().belief());
            assert_eq!(replayed.epoch(), h.coord().epoch());
            assert_eq!(replayed.phase(), h.coord().phase());
            assert_eq!(replayed.status(h.now), h.coord().status(h.now));
            assert_eq!(replayed.summary(), h.coord().summary());
            for i in 0..m.agents.len() {
                let id = Coordinator::agent_id(i);
                assert_eq!(replayed.outstanding(id), h.coord().outstanding(id));
            }
            checked += 1;
            if h.coord().is_complete() || !h.step() {
                break;
            }
        }
        assert!(h.coord().is_complete(), "{}", m.name);
        assert!(checked > 3);
    }
}

/// A collab planner small enough for a crash after every record of a mission.
fn collab(m: &base_core::graph::Mission) -> Box<dyn TeamPlanner> {
    let mut s = m.planner.clone();
    s.rollouts = 8;
    Box::new(Collab::new(&s))
}

#[test]
fn a_crash_after_any_record_resumes_to_the_same_final_belief() {
    crash_after_every_record(|_| Box::new(Baseline), true);
}

/// Collab keeps a search tree that a restart loses, so its decisions after a
/// resume may differ from an uninterrupted run's: the mission must still
/// complete with every command answered once and no observation lost.
#[test]
fn collab_resumes_from_a_crash_after_any_record() {
    crash_after_every_record(collab, false);
}

fn crash_after_every_record(
    planner: impl Fn(&base_core::graph::Mission) -> Box<dyn TeamPlanner>,
    same_belief: bool,
) {
    for (m, w) in weathers() {
        let mut reference = Harness::new(m.clone(), planner(&m), w.clone(), sim_config());
        assert!(reference.run(1000));
        assert!(reference.unanswered_executions().is_empty());
        let final_belief = reference.coord().belief().clone();
        let n = reference.journal.len();
        let mut resent = 0;
        for k in 1..=n {
            let mut h = Harness::new(m.clone(), planner(&m), w.clone(), sim_config());
            h.crash_after = Some(k);
            h.pump();
            while !h.crashed && !h.coord().is_complete() && h.step() {}
            if h.crashed {
                h.restart(planner(&m));
            }
            // The resumed coordinator re-sends what was outstanding, under the
            // same id: the agent sees it twice and runs it once.
            resent += h
                .agents
                .iter()
                .map(|a| a.delivered.len() - a.executed.len())
                .sum::<usize>();
            assert!(
                h.run(1000),
                "{}: crash after record {k} did not complete",
                m.name
            );
            if same_belief {
                assert_eq!(
                    h.coord().belief(),
                    &final_belief,
                    "{}: crash after record {k}",
                    m.name
                );
            }
            assert!(
                h.unanswered_executions().is_empty(),
                "{}: crash after record {k}: work done but never answered: {:?}",
                m.name,
                h.unanswered_executions()
            );
            assert!(
                h.duplicate_executions().is_empty(),
                "{}: crash after record {k}: {:?}",
                m.name,
                h.duplicate_executions()
            );
            for a in &h.agents {
                for r in &a.results {
                    for o in &r.observations {
                        assert_eq!(
                            h.coord().belief().state(o.edge) == base_core::belief::EdgeState::Open,
                            o.traversable,
                            "observation of edge {} lost",
                            o.edge
                        );
                    }
                }
            }
            for i in 0..m.agents.len() {
                assert_eq!(
                    h.coord().agent_finished(Coordinator::agent_id(i)),
                    Some(FinishReason::AtGoal)
                );
            }
        }
        assert!(resent > 0, "{}: no crash led to a re-send", m.name);
    }
}

#[test]
fn a_journal_of_another_mission_is_refused() {
    let (m, w) = weathers().remove(0);
    let mut h = harness(&m, &w);
    assert!(h.run(1000));
    let (other, _) = weathers().remove(2);
    let e = Coordinator::open(other, "scripted", sim_config(), &h.journal, 0)
        .err()
        .expect("refused");
    assert!(matches!(e, ResumeError::OtherMission { .. }), "{e}");
    assert!(e.to_string().contains("fig7"), "{e}");
    // A journal without its first record is refused too.
    let e = Coordinator::open(m, "scripted", sim_config(), &h.journal[1..], 0)
        .err()
        .expect("refused");
    assert_eq!(e, ResumeError::NoStart);
}

#[test]
fn a_journal_record_naming_an_agent_not_in_the_mission_is_refused() {
    let (m, w) = weathers().remove(0);
    let mut h = harness(&m, &w);
    assert!(h.run(1000));
    let result = h
        .journal
        .iter()
        .find_map(|r| match r {
            Record::Result { result, .. } => Some(result.clone()),
            _ => None,
        })
        .expect("a result");
    let action = h
        .journal
        .iter()
        .find_map(|r| match r {
            Record::Plan { commands, .. } => commands.first().map(|c| c.1.clone()),
            _ => None,
        })
        .expect("a command");
    // Fig. 7 has agents 1 and 2; 0 is the base.
    for ghost in [AgentId(0), AgentId(3)] {
        let plan = |commands, finished| Record::Plan {
            epoch: Epoch(9),
            now_ms: 1,
            expected_makespan_ms: None,
            commands,
            finished,
        };
        let naming_it = [
            Record::Result {
                agent: ghost,
                result: result.clone(),
                now_ms: 1,
            },
            Record::AgentAt {
                agent: ghost,
                node: NodeId(0),
            },
            Record::AgentAbsent {
                agent: ghost,
                now_ms: 1,
            },
            Record::AgentPresent {
                agent: ghost,
                now_ms: 1,
            },
            Record::AgentFinished {
                agent: ghost,
                reason: FinishReason::AtGoal,
                now_ms: 1,
            },
            Record::Observed {
                agent: ghost,
                command: action.command,
                observations: Vec::new(),
                now_ms: 1,
            },
            Record::SpeedPriors {
                priors: vec![(
                    ghost,
                    SpeedPrior {
                        speed_mps: 1.0,
                        weight_m: 100.0,
                    },
                )],
            },
            plan(vec![(ghost, action.clone())], Vec::new()),
            plan(Vec::new(), vec![(ghost, FinishReason::NoPlan)]),
        ];
        let refused = ResumeError::UnknownAgent {
            index: 1,
            agent: ghost,
        };
        for rec in naming_it {
            let journal = [h.journal[0].clone(), rec];
            let e = Coordinator::open(m.clone(), "baseline", sim_config(), &journal, 0)
                .err()
                .unwrap_or_else(|| panic!("{:?} is refused", journal[1]));
            assert_eq!(e, refused, "{:?}", journal[1]);
            let mut r = Replay::new(m.clone());
            r.apply(&journal[0]).unwrap();
            assert_eq!(r.apply(&journal[1]), Err(refused.clone()));
            assert_eq!(r.applied(), 1, "a refused record is not applied");
        }
    }
}

/// An interrupt record of another epoch (only a damaged journal holds one)
/// leaves the round as it is; the current epoch's starts the gathering.
#[test]
fn only_the_current_epochs_interrupt_record_starts_the_gathering() {
    let (m, w) = weathers().remove(0);
    let h = harness(&m, &w);
    let upto_plan = h
        .journal
        .iter()
        .position(|r| matches!(r, Record::Plan { .. }))
        .expect("the first plan");
    let mut r = Replay::new(m.clone());
    for rec in &h.journal[..=upto_plan] {
        r.apply(rec).unwrap();
    }
    assert_eq!(r.coordinator().phase(), Phase::Executing);
    assert_eq!(r.coordinator().epoch(), Epoch(1));
    r.apply(&Record::InterruptsSent {
        epoch: Epoch(2),
        now_ms: 1,
    })
    .unwrap();
    assert_eq!(r.coordinator().phase(), Phase::Executing);
    r.apply(&Record::InterruptsSent {
        epoch: Epoch(1),
        now_ms: 1,
    })
    .unwrap();
    assert_eq!(r.coordinator().phase(), Phase::Gathering);
}

/// Journals on disk carry their mission's fingerprint: FNV-1a (64-bit) over
/// the node count (u64), the node names (each 0-terminated), the edges (ends
/// as u16, length and prior as f64 bits, all little-endian) and the agents
/// (id 0-terminated, start and goal). Fig. 7's value below was computed
/// outside base_core (a few lines of Python over that layout); if it changed,
/// no journal written before could be resumed.
#[test]
fn the_mission_fingerprint_is_fnv1a_over_the_mission_and_stays_put() {
    let m = fig7_mission();
    assert_eq!(mission_fingerprint(&m), 0x45a3_67b6_a6a6_0d74);
    let mut moved = m.clone();
    moved.agents[1].goal = NodeId(7);
    assert_ne!(mission_fingerprint(&moved), mission_fingerprint(&m));
}

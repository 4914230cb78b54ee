//! Rebuilding the coordinator from its journal records: every prefix of a
//! mission's journal replays to the live state, and a crash after any record
//! resumes to the same final belief with no command executed twice.

use base_core::coordinator::{Coordinator, FinishReason, ResumeError};
use base_core::plan::TeamPlanner;
use base_core::planner::baseline::Baseline;
use base_core::planner::collab::Collab;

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
        loop {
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

//! The coordinator with the project's real planners on the paper's Fig. 1
//! mission: every planner's plans convert and execute to completion, in both
//! weathers of the shortcut, and the collaborative plan makes the Husky wait and saves it the
//! backtrack (the paper's Table I).

use std::path::Path;

use base_core::coordinator::{FinishReason, MissionOutcome};
use base_core::planner::by_name;

use crate::support::exec::Weather;
use crate::support::harness::{Harness, sim_config};

#[test]
fn fig1_completes_with_every_planner_in_both_weathers() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/fig1.toml");
    let m = base_core::load::load_any(&path).expect("fig1 loads");
    let shortcut: Vec<u16> = m
        .graph
        .edges
        .iter()
        .enumerate()
        .filter(|(_, e)| e.is_uncertain())
        .map(|(i, _)| i as u16)
        .collect();
    assert!(!shortcut.is_empty());
    let mut husky_blocked = Vec::new();
    for planner in ["baseline", "collab"] {
        for blocked in [true, false] {
            let w = if blocked {
                Weather::with_blocked(&m.graph, &shortcut)
            } else {
                Weather::all_open(&m.graph)
            };
            let p = by_name(planner, &m.planner).unwrap();
            let mut h = Harness::new(m.clone(), p, w, sim_config());
            assert!(
                h.run(10_000),
                "{planner} blocked={blocked}: did not complete"
            );
            let s = h.coord().summary();
            assert_eq!(s.outcome, MissionOutcome::Completed, "{planner}");
            for a in &s.agents {
                assert_eq!(
                    a.finish,
                    Some(FinishReason::AtGoal),
                    "{planner} blocked={blocked}: {s}"
                );
            }
            assert!(h.duplicate_executions().is_empty());
            if planner == "collab" {
                assert!(
                    s.agents[1].wait_s > 0.0,
                    "the Husky waits for the Jackal: {s}"
                );
            }
            if blocked {
                husky_blocked.push(s.agents[1].graph_distance_m);
            }
        }
    }
    // Table I: with the shortcut blocked, the collaborative Husky drives far less.
    assert!(
        husky_blocked[1] + 50.0 < husky_blocked[0],
        "{husky_blocked:?}"
    );
}

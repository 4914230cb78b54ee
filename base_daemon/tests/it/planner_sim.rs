//! The team simulator: the interrupt rule, blocked edges, livelock guards.

use crate::planner_support::{agent, graph};
use base_core::belief::EdgeState;
use base_core::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use base_core::sim::{SimError, SimLimits, TeamSim, Weather};
use shared_msgs::{EdgeId, NodeId};

fn n(i: u16) -> NodeId {
    NodeId(i)
}

/// Agent B walks 0 -(10)- 1 -(10)- 2; node 1 has unknown edge 1-5 (edge 3),
/// node 2 unknown edge 2-6 (edge 4). Agent A walks 3 -(a_len)- 4 to its goal.
fn interrupt_graph(a_len: f64) -> base_core::graph::Graph {
    graph(
        7,
        &[
            (0, 1, 10.0, 0.0),
            (1, 2, 10.0, 0.0),
            (3, 4, a_len, 0.0),
            (1, 5, 1.0, 0.5),
            (2, 6, 1.0, 0.5),
        ],
    )
}

fn run_step(a_len: f64, b_action: PlannedAction) -> (f64, NodeId, EdgeState, EdgeState, f64) {
    let g = interrupt_graph(a_len);
    let w = Weather::all_open(&g);
    let agents = [agent("A", 1.0, 3, 4), agent("B", 1.0, 0, 2)];
    let mut sim = TeamSim::new(&g, &w, &agents, SimLimits::for_problem(&g, &agents));
    sim.step(&[
        PlannedAction::GoToGoal {
            path: vec![n(3), n(4)],
        },
        b_action,
    ])
    .unwrap();
    assert!(sim.agents[0].finished);
    (
        sim.now_s,
        sim.agents[1].at,
        sim.belief.state(EdgeId(3)),
        sim.belief.state(EdgeId(4)),
        sim.agents[1].distance_m,
    )
}

#[test]
fn interrupted_agent_finishes_its_edge_then_stops() {
    // A finishes at t=1 while B is on 0-1: B completes 0-1, stops at 1 (not 2).
    let (now, at, e15, e26, dist) = run_step(
        1.0,
        PlannedAction::GoToGoal {
            path: vec![n(0), n(1), n(2)],
        },
    );
    assert_eq!((now, at, dist), (10.0, n(1), 10.0));
    assert_eq!(e15, EdgeState::Open, "arriving at 1 senses its edges");
    assert_eq!(e26, EdgeState::Unknown);
}

#[test]
fn interrupted_agent_still_senses_right_after_its_edge() {
    // Sense 2-6 at the end of 0-1-2: interrupted on 0-1 (the sense does not
    // directly follow that edge) B stops at 1 and 2-6 stays unknown ...
    let sense = PlannedAction::Sense {
        path: vec![n(0), n(1), n(2)],
        edge: EdgeId(4),
    };
    let (_, at, _, e26, _) = run_step(1.0, sense.clone());
    assert_eq!((at, e26), (n(1), EdgeState::Unknown));
    // ... interrupted on 1-2 (A finishes at t=15) it completes the edge and the
    // sense that directly follows it.
    let (now, at, _, e26, dist) = run_step(15.0, sense);
    assert_eq!((now, at, dist), (20.0, n(2), 20.0));
    assert_eq!(e26, EdgeState::Open);
}

#[test]
fn waiting_agent_stops_at_once_when_interrupted() {
    let g = interrupt_graph(3.0);
    let w = Weather::all_open(&g);
    let agents = [agent("A", 1.0, 3, 4), agent("B", 1.0, 0, 2)];
    let mut sim = TeamSim::new(&g, &w, &agents, SimLimits::for_problem(&g, &agents));
    sim.step(&[
        PlannedAction::GoToGoal {
            path: vec![n(3), n(4)],
        },
        PlannedAction::Wait { max_s: 100.0 },
    ])
    .unwrap();
    assert_eq!(sim.now_s, 3.0);
    assert_eq!(sim.agents[1].explicit_wait_s, 3.0);
    assert_eq!(sim.agents[1].at, n(0));
}

#[test]
fn macro_action_ends_where_its_next_edge_is_blocked() {
    // Single agent 0-1-2 with 1-2 blocked (revealed on arrival at 1).
    let g = graph(3, &[(0, 1, 4.0, 0.0), (1, 2, 1.0, 0.5), (0, 2, 50.0, 0.0)]);
    let mut w = Weather::all_open(&g);
    w.blocked[1] = true;
    let agents = [agent("A", 2.0, 0, 2)];
    let mut sim = TeamSim::new(&g, &w, &agents, SimLimits::for_problem(&g, &agents));
    sim.step(&[PlannedAction::GoToGoal {
        path: vec![n(0), n(1), n(2)],
    }])
    .unwrap();
    assert_eq!(
        (sim.agents[0].at, sim.now_s, sim.agents[0].finished),
        (n(1), 2.0, false)
    );
    assert_eq!(sim.belief.state(EdgeId(1)), EdgeState::Blocked);
}

/// A planner that always answers the same action.
struct Always(PlannedAction);
impl TeamPlanner for Always {
    fn name(&self) -> &'static str {
        "always"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        Ok(Plan {
            actions: vec![self.0.clone(); req.agents.len()],
            expected_makespan_s: None,
        })
    }
}

#[test]
fn planners_that_never_finish_are_errors_not_hangs() {
    let g = graph(2, &[(0, 1, 1.0, 0.0)]);
    let w = Weather::all_open(&g);
    let agents = [agent("A", 1.0, 0, 1)];
    let limits = SimLimits::for_problem(&g, &agents);
    let mut sim = TeamSim::new(&g, &w, &agents, limits);
    let err = sim
        .run(
            &mut Always(PlannedAction::Wait {
                max_s: f64::INFINITY,
            }),
            |_| {},
        )
        .unwrap_err();
    assert_eq!(
        err,
        SimError::Livelock {
            decisions: limits.max_decisions
        }
    );
    assert!(sim.now_s.is_finite(), "waits are capped");
    let mut sim = TeamSim::new(&g, &w, &agents, limits);
    let err = sim
        .run(
            &mut Always(PlannedAction::Idle {
                goal_unreachable: false,
            }),
            |_| {},
        )
        .unwrap_err();
    assert!(matches!(err, SimError::Stalled { .. }), "{err}");
    let mut sim = TeamSim::new(&g, &w, &agents, limits);
    let err = sim
        .run(
            &mut Always(PlannedAction::GoToGoal { path: vec![n(1)] }),
            |_| {},
        )
        .unwrap_err();
    assert!(err.to_string().contains("path starts at node 1"), "{err}");
}

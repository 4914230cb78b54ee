//! The non-collaborative baseline: optimistic routes, tie-breaking, replanning.

use crate::planner_support::{agent, graph};
use base_core::belief::Belief;
use base_core::plan::{AgentView, PlanRequest, PlannedAction, TeamPlanner};
use base_core::planner::baseline::Baseline;
use base_core::sim::{SimLimits, TeamSim, Weather};
use shared_msgs::NodeId;

#[test]
fn baseline_breaks_ties_toward_known_open_edges() {
    // Two routes of length 2 from 0 to 3: via 1 (1-3 unknown) and via 2 (all
    // known open). Node 1 has the lower index, so without the tie-break a
    // Dijkstra would take the unknown route.
    let g = graph(
        4,
        &[
            (0, 1, 1.0, 0.0),
            (1, 3, 1.0, 0.5),
            (0, 2, 1.0, 0.0),
            (2, 3, 1.0, 0.0),
        ],
    );
    let b = Belief::prior(&g);
    let agents = [AgentView {
        spec: agent("a", 1.0, 0, 3),
        at: NodeId(0),
        finished: false,
    }];
    let plan = Baseline
        .plan(&PlanRequest {
            graph: &g,
            belief: &b,
            agents: &agents,
            now_s: 0.0,
        })
        .unwrap();
    assert_eq!(
        plan.actions,
        vec![PlannedAction::GoToGoal {
            path: vec![NodeId(0), NodeId(2), NodeId(3)]
        }]
    );
}

#[test]
fn baseline_takes_a_shorter_unknown_route_and_replans_when_blocked() {
    // Optimistic route 0-1-3 (2); when 1-3 is blocked it returns: 1 + 1 + 5 = 7.
    let g = graph(
        4,
        &[
            (0, 1, 1.0, 0.0),
            (1, 3, 1.0, 0.5),
            (0, 3, 5.0, 0.0),
            (0, 2, 9.0, 0.0),
        ],
    );
    let agents = [agent("a", 2.0, 0, 3)];
    let mut blocked = Weather::all_open(&g);
    blocked.blocked[1] = true;
    let mut sim = TeamSim::new(&g, &blocked, &agents, SimLimits::for_problem(&g, &agents));
    sim.run(&mut Baseline, |_| {}).unwrap();
    assert_eq!(sim.agents[0].distance_m, 7.0);
    assert_eq!(sim.makespan_s(), 3.5);
    assert_eq!(sim.decisions, 2);

    let open = Weather::all_open(&g);
    let mut sim = TeamSim::new(&g, &open, &agents, SimLimits::for_problem(&g, &agents));
    sim.run(&mut Baseline, |_| {}).unwrap();
    assert_eq!(sim.agents[0].distance_m, 2.0);
    assert_eq!(sim.decisions, 1);
}
